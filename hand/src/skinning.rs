//! Linear blend skinning of a MANO-format hand exactly as smplx/manopth compute it: posed vertices,
//! vertex normals, the 16 joints and the 21 keypoints, with a reusable workspace (no allocation).

use crate::anatomical::{AnatomicalAxes, AnatomicalError};
use crate::model::{HandModel, NUM_BETAS, NUM_JOINTS, NUM_KEYPOINTS, NUM_POSE_FEATURES, PARENTS, Side};
use crate::pose::{HandParams, ManoParams, NUM_FULL_POSE};
use crate::rotation::rodrigues;
use sharpy_core::vec3::{IDENTITY, Mat3, Vec3, cross, mat_mul, mat_vec, norm, sub};
use thiserror::Error;

/// Where a keypoint comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeypointSource {
    /// A posed joint.
    Joint(usize),
    /// A fingertip vertex, by index into `tip_vertices` (thumb, index, middle, ring, pinky).
    Tip(usize),
}

use KeypointSource::{Joint as Jt, Tip as Tp};

/// The 21 keypoints in manopth order: wrist, then thumb, index, middle, ring, pinky, each
/// base-to-tip (3 joints + fingertip vertex).
pub const KEYPOINT_SOURCES: [KeypointSource; NUM_KEYPOINTS] = [
    Jt(0),
    Jt(13),
    Jt(14),
    Jt(15),
    Tp(0),
    Jt(1),
    Jt(2),
    Jt(3),
    Tp(1),
    Jt(4),
    Jt(5),
    Jt(6),
    Tp(2),
    Jt(10),
    Jt(11),
    Jt(12),
    Tp(3),
    Jt(7),
    Jt(8),
    Jt(9),
    Tp(4),
];

/// Keypoint index (manopth order) of each MANO joint.
pub const JOINT_TO_KEYPOINT: [usize; NUM_JOINTS] = [0, 5, 6, 7, 9, 10, 11, 17, 18, 19, 13, 14, 15, 1, 2, 3];

/// Keypoint index of each fingertip (thumb, index, middle, ring, pinky).
pub const TIP_TO_KEYPOINT: [usize; 5] = [4, 8, 12, 16, 20];

/// The model's arrays do not fit together.
#[derive(Debug, Error, PartialEq)]
pub enum SkinError {
    /// An array has the wrong length for the model's vertex count.
    #[error("model array `{array}`: expected {expected} values, got {got}")]
    ArrayLength {
        /// The MANO array name.
        array: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An index (face, regressor, tip) points outside the mesh.
    #[error("model array `{array}`: index {index} is outside 0..{limit}")]
    BadIndex {
        /// The MANO array name.
        array: &'static str,
        /// Offending index.
        index: usize,
        /// Exclusive bound.
        limit: usize,
    },
    /// The kinematic tree is not MANO's.
    #[error("model kinematic tree {got:?} is not MANO's {PARENTS:?}")]
    KinematicTree {
        /// The model's parents.
        got: [i32; NUM_JOINTS],
    },
}

/// A run of non-zero entries of one `posedirs` column (feature).
#[derive(Clone, Debug)]
pub(crate) struct PoseColumn {
    /// Pose feature p (0..135).
    pub feature: usize,
    /// First coordinate (v·3 + axis) of the run.
    pub lo: usize,
    /// Start of this column's values in `Skinner::posedirs_t`.
    pub offset: usize,
    /// Number of coordinates stored.
    pub len: usize,
}

/// Per-joint kinematic state of one pose: G_k = [Q_k | g_k], A_k = [Q_k | g_k − Q_k·J_k].
#[derive(Clone, Debug, PartialEq)]
pub struct JointState {
    /// Shaped rest joints J = J_regressor·(v_template + shapedirs·β).
    pub rest: [Vec3; NUM_JOINTS],
    /// Local rotations R_k = Rodrigues(pose_k).
    pub local: [Mat3; NUM_JOINTS],
    /// World rotations Q_k = Q_parent·R_k.
    pub world: [Mat3; NUM_JOINTS],
    /// Posed joints g_k (before the translation t).
    pub posed: [Vec3; NUM_JOINTS],
    /// Translation of A_k: g_k − Q_k·J_k.
    pub offset: [Vec3; NUM_JOINTS],
}

impl Default for JointState {
    fn default() -> Self {
        Self {
            rest: [[0.0; 3]; NUM_JOINTS],
            local: [IDENTITY; NUM_JOINTS],
            world: [IDENTITY; NUM_JOINTS],
            posed: [[0.0; 3]; NUM_JOINTS],
            offset: [[0.0; 3]; NUM_JOINTS],
        }
    }
}

/// Result and workspace of a forward pass; reuse it across calls so nothing is allocated.
#[derive(Clone, Debug, Default)]
pub struct SkinOutput {
    /// Posed vertices (metres).
    pub vertices: Vec<Vec3>,
    /// Area-weighted unit vertex normals.
    pub normals: Vec<Vec3>,
    /// The 16 posed joints in MANO order (translation included).
    pub joints: [Vec3; NUM_JOINTS],
    /// The 21 keypoints in manopth order ([`KEYPOINT_SOURCES`]).
    pub keypoints: [Vec3; NUM_KEYPOINTS],
    /// Kinematic state of the last pose.
    pub state: JointState,
    /// Vertices with shape and pose correctives, before skinning (3·V, flat).
    pub(crate) v_posed: Vec<f64>,
}

/// A model prepared for fast skinning: blend shapes stored feature-major, the joint regressor
/// folded into the shape space, sparse skinning weights. Immutable, so one can serve many threads.
#[derive(Clone, Debug)]
pub struct Skinner {
    pub(crate) side: Side,
    pub(crate) n: usize,
    pub(crate) template: Vec<f64>,
    /// shapedirs transposed: `[m][v·3 + axis]`.
    pub(crate) shapedirs_t: Vec<f64>,
    /// Runs of non-zero posedirs entries, per feature.
    pub(crate) posedirs_t: Vec<f64>,
    pub(crate) pose_columns: Vec<PoseColumn>,
    /// J_regressor·v_template.
    pub(crate) j_template: [Vec3; NUM_JOINTS],
    /// ∂J_j/∂β_m = J_regressor·shapedirs.
    pub(crate) j_shapedirs: [[Vec3; NUM_BETAS]; NUM_JOINTS],
    /// Tip vertices at rest and their shape directions.
    pub(crate) tip_template: [Vec3; 5],
    pub(crate) tip_shapedirs: [[Vec3; NUM_BETAS]; 5],
    /// CSR skinning weights: vertex v uses entries `skin_start[v]..skin_start[v+1]`.
    pub(crate) skin_start: Vec<u32>,
    pub(crate) skin_joint: Vec<u8>,
    pub(crate) skin_weight: Vec<f64>,
    pub(crate) faces: Vec<[u32; 3]>,
    pub(crate) tips: [u32; 5],
}

/// Checks an array length.
fn expect_len(array: &'static str, got: usize, expected: usize) -> Result<(), SkinError> {
    if got == expected {
        Ok(())
    } else {
        Err(SkinError::ArrayLength { array, expected, got })
    }
}

impl Skinner {
    /// Prepares a model, checking that its arrays fit together.
    pub fn new(model: &HandModel) -> Result<Self, SkinError> {
        let n = model.num_vertices();
        let n3 = 3 * n;
        expect_len("shapedirs", model.shapedirs.len(), n3 * NUM_BETAS)?;
        expect_len("posedirs", model.posedirs.len(), n3 * NUM_POSE_FEATURES)?;
        expect_len("weights", model.weights.len(), n)?;
        expect_len("J_regressor", model.j_regressor.len(), NUM_JOINTS)?;
        if model.parents != PARENTS {
            return Err(SkinError::KinematicTree { got: model.parents });
        }
        for f in &model.faces {
            for &i in f {
                if i as usize >= n {
                    return Err(SkinError::BadIndex {
                        array: "f",
                        index: i as usize,
                        limit: n,
                    });
                }
            }
        }
        for &t in &model.tip_vertices {
            if t as usize >= n {
                return Err(SkinError::BadIndex {
                    array: "tip_vertices",
                    index: t as usize,
                    limit: n,
                });
            }
        }
        let template: Vec<f64> = model.v_template.iter().flatten().copied().collect();
        let mut shapedirs_t = vec![0.0; NUM_BETAS * n3];
        for i in 0..n3 {
            for m in 0..NUM_BETAS {
                shapedirs_t[m * n3 + i] = model.shapedirs[i * NUM_BETAS + m];
            }
        }
        let (posedirs_t, pose_columns) = pack_posedirs(&model.posedirs, n3);
        // J = J_regressor·v_shaped is linear in β: fold the regressor into template and shapedirs.
        let mut j_template = [[0.0; 3]; NUM_JOINTS];
        let mut j_shapedirs = [[[0.0; 3]; NUM_BETAS]; NUM_JOINTS];
        for (j, row) in model.j_regressor.iter().enumerate() {
            for &(v, w) in row {
                let v = v as usize;
                if v >= n {
                    return Err(SkinError::BadIndex {
                        array: "J_regressor",
                        index: v,
                        limit: n,
                    });
                }
                for a in 0..3 {
                    j_template[j][a] += w * template[3 * v + a];
                    for m in 0..NUM_BETAS {
                        j_shapedirs[j][m][a] += w * shapedirs_t[m * n3 + 3 * v + a];
                    }
                }
            }
        }
        let mut tip_template = [[0.0; 3]; 5];
        let mut tip_shapedirs = [[[0.0; 3]; NUM_BETAS]; 5];
        for (f, &t) in model.tip_vertices.iter().enumerate() {
            let t = t as usize;
            for a in 0..3 {
                tip_template[f][a] = template[3 * t + a];
                for m in 0..NUM_BETAS {
                    tip_shapedirs[f][m][a] = shapedirs_t[m * n3 + 3 * t + a];
                }
            }
        }
        let mut skin_start = Vec::with_capacity(n + 1);
        let (mut skin_joint, mut skin_weight) = (Vec::new(), Vec::new());
        skin_start.push(0);
        for w in &model.weights {
            for (k, &wk) in w.iter().enumerate() {
                if wk != 0.0 {
                    skin_joint.push(k as u8);
                    skin_weight.push(wk);
                }
            }
            skin_start.push(skin_joint.len() as u32);
        }
        Ok(Self {
            side: model.side,
            n,
            template,
            shapedirs_t,
            posedirs_t,
            pose_columns,
            j_template,
            j_shapedirs,
            tip_template,
            tip_shapedirs,
            skin_start,
            skin_joint,
            skin_weight,
            faces: model.faces.clone(),
            tips: model.tip_vertices,
        })
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.n
    }

    /// Which hand the model is.
    pub fn side(&self) -> Side {
        self.side
    }

    /// A workspace sized for this model.
    pub fn output(&self) -> SkinOutput {
        SkinOutput {
            vertices: vec![[0.0; 3]; self.n],
            normals: vec![[0.0; 3]; self.n],
            v_posed: vec![0.0; 3 * self.n],
            ..SkinOutput::default()
        }
    }

    /// Shaped rest joints J(β) = J_regressor·(v_template + shapedirs·β).
    pub fn rest_joints(&self, betas: &[f64; NUM_BETAS]) -> [Vec3; NUM_JOINTS] {
        let mut j = self.j_template;
        for (jj, dirs) in j.iter_mut().zip(&self.j_shapedirs) {
            for (d, b) in dirs.iter().zip(betas) {
                for a in 0..3 {
                    jj[a] += b * d[a];
                }
            }
        }
        j
    }

    /// Shaped rest positions of the tip vertices (thumb, index, middle, ring, pinky).
    pub fn rest_tips(&self, betas: &[f64; NUM_BETAS]) -> [Vec3; 5] {
        let mut t = self.tip_template;
        for (tt, dirs) in t.iter_mut().zip(&self.tip_shapedirs) {
            for (d, b) in dirs.iter().zip(betas) {
                for a in 0..3 {
                    tt[a] += b * d[a];
                }
            }
        }
        t
    }

    /// Anatomical axes of the shaped rest pose at β.
    pub fn anatomical_axes(&self, betas: &[f64; NUM_BETAS]) -> Result<AnatomicalAxes, AnatomicalError> {
        AnatomicalAxes::from_rest(&self.rest_joints(betas), &self.rest_tips(betas), self.side)
    }

    /// Ω → MANO parameters: the anatomical θ through the axes of the shaped rest pose.
    pub fn hand_to_mano(&self, params: &HandParams) -> Result<ManoParams, AnatomicalError> {
        let axes = self.anatomical_axes(&params.betas)?;
        let mut pose = [0.0; NUM_FULL_POSE];
        pose[..3].copy_from_slice(&params.rot);
        pose[3..].copy_from_slice(&axes.to_axis_angle(&params.theta));
        Ok(ManoParams {
            pose,
            betas: params.betas,
            trans: params.trans,
        })
    }

    /// Forward pass for Ω (anatomical pose); see [`Self::forward`].
    pub fn forward_hand(&self, params: &HandParams, out: &mut SkinOutput) -> Result<(), AnatomicalError> {
        let mano = self.hand_to_mano(params)?;
        self.forward(&mano, out);
        Ok(())
    }

    /// Forward pass for Ω without the vertex normals (`out.normals` is left empty): for callers
    /// that only need positions, such as the model fit, whose terms use the observed normals.
    pub fn forward_hand_without_normals(
        &self,
        params: &HandParams,
        out: &mut SkinOutput,
    ) -> Result<(), AnatomicalError> {
        let mano = self.hand_to_mano(params)?;
        self.forward_with(&mano, out, false);
        Ok(())
    }

    /// Forward pass (MANO/smplx LBS): vertices, normals, joints and keypoints into `out`.
    /// Non-finite parameters give non-finite outputs, never a panic.
    pub fn forward(&self, params: &ManoParams, out: &mut SkinOutput) {
        self.forward_with(params, out, true);
    }

    /// [`Self::forward`], with the area-weighted normals only when `normals` (else emptied).
    pub(crate) fn forward_with(&self, params: &ManoParams, out: &mut SkinOutput, normals: bool) {
        if out.vertices.len() != self.n || out.v_posed.len() != 3 * self.n {
            *out = self.output();
        }
        let rest = self.rest_joints(&params.betas);
        kinematics(&params.pose, &rest, &mut out.state);
        self.posed_rest(&params.betas, &out.state, &mut out.v_posed);
        let st = &out.state;
        for (v, dst) in out.vertices.iter_mut().enumerate() {
            let vp = [out.v_posed[3 * v], out.v_posed[3 * v + 1], out.v_posed[3 * v + 2]];
            let p = self.skin_vertex(v, st, vp);
            *dst = [
                p[0] + params.trans[0],
                p[1] + params.trans[1],
                p[2] + params.trans[2],
            ];
        }
        if normals {
            out.normals.resize(self.n, [0.0; 3]);
            vertex_normals(&self.faces, &out.vertices, &mut out.normals);
        } else {
            out.normals.clear();
        }
        for k in 0..NUM_JOINTS {
            for a in 0..3 {
                out.joints[k][a] = st.posed[k][a] + params.trans[a];
            }
        }
        for (kp, src) in out.keypoints.iter_mut().zip(KEYPOINT_SOURCES) {
            *kp = match src {
                KeypointSource::Joint(j) => out.joints[j],
                KeypointSource::Tip(f) => out.vertices[self.tips[f] as usize],
            };
        }
    }

    /// v_posed = v_template + shapedirs·β + posedirs·vec(R_k − I) (MANO eq. 2–3).
    fn posed_rest(&self, betas: &[f64; NUM_BETAS], st: &JointState, vp: &mut [f64]) {
        let n3 = 3 * self.n;
        vp.copy_from_slice(&self.template);
        for (m, &b) in betas.iter().enumerate() {
            if b != 0.0 {
                axpy(b, &self.shapedirs_t[m * n3..(m + 1) * n3], vp);
            }
        }
        let mut feat = [0.0; NUM_POSE_FEATURES];
        for k in 1..NUM_JOINTS {
            for r in 0..3 {
                for c in 0..3 {
                    feat[9 * (k - 1) + 3 * r + c] = st.local[k][r][c] - IDENTITY[r][c];
                }
            }
        }
        for col in &self.pose_columns {
            let f = feat[col.feature];
            if f != 0.0 {
                let src = &self.posedirs_t[col.offset..col.offset + col.len];
                axpy(f, src, &mut vp[col.lo..col.lo + col.len]);
            }
        }
    }

    /// Σ_k w_vk·A_k·v_posed for one vertex (no translation).
    #[inline]
    pub(crate) fn skin_vertex(&self, v: usize, st: &JointState, vp: Vec3) -> Vec3 {
        let (lo, hi) = (self.skin_start[v] as usize, self.skin_start[v + 1] as usize);
        let mut m = [[0.0; 3]; 3];
        let mut o = [0.0; 3];
        for e in lo..hi {
            let (k, w) = (self.skin_joint[e] as usize, self.skin_weight[e]);
            let (q, t) = (&st.world[k], &st.offset[k]);
            for r in 0..3 {
                for c in 0..3 {
                    m[r][c] += w * q[r][c];
                }
                o[r] += w * t[r];
            }
        }
        let p = mat_vec(&m, vp);
        [p[0] + o[0], p[1] + o[1], p[2] + o[2]]
    }
}

/// y += a·x.
#[inline]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Zero gaps shorter than this (coordinates) are stored rather than splitting a run.
const RUN_GAP: usize = 8;

/// posedirs (V·3×135, row-major) → its non-zero columns as runs of non-zero coordinates (pose
/// correctives are local to a joint: storing and visiting only the runs skips the zeros).
fn pack_posedirs(posedirs: &[f64], n3: usize) -> (Vec<f64>, Vec<PoseColumn>) {
    let mut data = Vec::new();
    let mut cols = Vec::new();
    for p in 0..NUM_POSE_FEATURES {
        let at = |i: usize| posedirs[i * NUM_POSE_FEATURES + p];
        let mut i = 0;
        while i < n3 {
            if at(i) == 0.0 {
                i += 1;
                continue;
            }
            let lo = i;
            let mut hi = i + 1;
            let mut zeros = 0;
            let mut j = i + 1;
            while j < n3 && zeros < RUN_GAP {
                if at(j) != 0.0 {
                    hi = j + 1;
                    zeros = 0;
                } else {
                    zeros += 1;
                }
                j += 1;
            }
            let offset = data.len();
            data.extend((lo..hi).map(at));
            cols.push(PoseColumn {
                feature: p,
                lo,
                offset,
                len: hi - lo,
            });
            i = hi;
        }
    }
    (data, cols)
}

/// The kinematic chain: R_k = Rodrigues(pose_k); G_0 = [R_0 | J_0] (root rotation pivots about
/// J_0); G_k = G_parent·[R_k | J_k − J_parent]; A_k = G_k·[I | −J_k] (smplx `batch_rigid_transform`).
pub(crate) fn kinematics(pose: &[f64; NUM_FULL_POSE], rest: &[Vec3; NUM_JOINTS], st: &mut JointState) {
    st.rest = *rest;
    for k in 0..NUM_JOINTS {
        st.local[k] = rodrigues([pose[3 * k], pose[3 * k + 1], pose[3 * k + 2]]);
        if k == 0 {
            st.world[0] = st.local[0];
            st.posed[0] = rest[0];
        } else {
            let p = PARENTS[k] as usize;
            st.world[k] = mat_mul(&st.world[p], &st.local[k]);
            let d = mat_vec(&st.world[p], sub(rest[k], rest[p]));
            st.posed[k] = [
                st.posed[p][0] + d[0],
                st.posed[p][1] + d[1],
                st.posed[p][2] + d[2],
            ];
        }
        st.offset[k] = sub(st.posed[k], mat_vec(&st.world[k], rest[k]));
    }
}

/// Area-weighted vertex normals: Σ over incident faces of (p1 − p0) × (p2 − p0), normalised.
pub(crate) fn vertex_normals(faces: &[[u32; 3]], vertices: &[Vec3], normals: &mut [Vec3]) {
    normals.fill([0.0; 3]);
    for f in faces {
        let (i0, i1, i2) = (f[0] as usize, f[1] as usize, f[2] as usize);
        let p0 = vertices[i0];
        let n = cross(sub(vertices[i1], p0), sub(vertices[i2], p0));
        for i in [i0, i1, i2] {
            let d = &mut normals[i];
            d[0] += n[0];
            d[1] += n[1];
            d[2] += n[2];
        }
    }
    for n in normals.iter_mut() {
        let l = norm(*n);
        if l > 0.0 {
            let s = 1.0 / l;
            *n = [n[0] * s, n[1] * s, n[2] * s];
        }
    }
}
