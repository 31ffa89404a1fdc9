//! The anatomical pose θ ∈ R^23 of the paper (§2): per-joint bend/splay/twist axes from the shaped
//! rest pose, limits, and conversions to and from MANO's 45-D axis-angle hand pose.
//!
//! Parameter order (index: name, MANO joint, limits in rad):
//!
//! | θ | name | joint | limits |
//! |---|---|---|---|
//! | 0 | index_mcp_bend | 1 | (−1, 1.5) |
//! | 1 | index_mcp_splay | 1 | (−0.5, 0.5) |
//! | 2 | index_pip_bend | 2 | (0.1, 2.5) |
//! | 3 | index_dip_bend | 3 | (−0.5, 1) |
//! | 4–7 | middle_{mcp_bend, mcp_splay, pip_bend, dip_bend} | 4, 4, 5, 6 | as index |
//! | 8–11 | ring_… | 10, 10, 11, 12 | as index |
//! | 12–15 | pinky_… | 7, 7, 8, 9 | as index |
//! | 16–18 | thumb_cmc_{bend, splay, twist} | 13 | (−1, 2), (−1, 1), (−1, 1) |
//! | 19–21 | thumb_mcp_{bend, splay, twist} | 14 | (−1, 2), (−1, 1), (−1, 1) |
//! | 22 | thumb_ip_bend | 15 | (−0.5, 1) |
//!
//! Axes of joint j: twist = unit(child − joint) (the fingertip vertex for distal joints),
//! bend = unit(twist × up), splay = unit(bend × twist), with up = (0,1,0) for fingers and (1,1,1)
//! for the right thumb. Joint rotation = Rodrigues(−(a_bend·bend + a_splay·splay + a_twist·twist)):
//! positive bend is flexion (fingertips move toward −y, the palm side of MANO's right hand).
//!
//! Left hands: the left model is the right one mirrored by a reflection M (this project's built-in
//! left hand mirrors z → −z; MANO's own left file mirrors x → −x; the reflection is detected from the
//! finger direction). The up vectors are mirrored (up_L = M·up_R, e.g. (1,1,−1) for the z-mirrored
//! thumb, (−1,1,1) for the x-mirrored one). Under a reflection the bend axis becomes −M·bend_R while
//! the mirror image of a rotation about ω is a rotation about −M·ω, so bend keeps its meaning but
//! splay and twist would flip: for left hands the splay and twist axes are negated, so the same θ
//! gives mirror-image poses on both hands and the limits mean the same anatomically.

use crate::model::{HandModel, NUM_BETAS, NUM_JOINTS, Side};
use crate::pose::{NUM_ANATOMICAL, NUM_HAND_POSE};
use crate::rotation::{log_rotation, rodrigues, twist_angle};
use sharpy_core::vec3::{Vec3, cross, dot, mat_mul, norm, scale, sub, transpose};
use thiserror::Error;

/// Names of the 23 anatomical parameters, in θ order.
pub const ANATOMICAL_NAMES: [&str; NUM_ANATOMICAL] = [
    "index_mcp_bend",
    "index_mcp_splay",
    "index_pip_bend",
    "index_dip_bend",
    "middle_mcp_bend",
    "middle_mcp_splay",
    "middle_pip_bend",
    "middle_dip_bend",
    "ring_mcp_bend",
    "ring_mcp_splay",
    "ring_pip_bend",
    "ring_dip_bend",
    "pinky_mcp_bend",
    "pinky_mcp_splay",
    "pinky_pip_bend",
    "pinky_dip_bend",
    "thumb_cmc_bend",
    "thumb_cmc_splay",
    "thumb_cmc_twist",
    "thumb_mcp_bend",
    "thumb_mcp_splay",
    "thumb_mcp_twist",
    "thumb_ip_bend",
];

/// MANO joint that each anatomical parameter rotates.
pub const ANATOMICAL_JOINT: [usize; NUM_ANATOMICAL] = [
    1, 1, 2, 3, 4, 4, 5, 6, 10, 10, 11, 12, 7, 7, 8, 9, 13, 13, 13, 14, 14, 14, 15,
];

/// Which local axis of its joint a parameter rotates about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisKind {
    /// Flexion/extension (sagittal plane).
    Bend = 0,
    /// Abduction/adduction (coronal plane).
    Splay = 1,
    /// Rotation about the bone (transverse plane).
    Twist = 2,
}

use AxisKind::{Bend as B, Splay as S, Twist as T};

/// Axis of each anatomical parameter.
pub const ANATOMICAL_AXIS: [AxisKind; NUM_ANATOMICAL] = [
    B, S, B, B, B, S, B, B, B, S, B, B, B, S, B, B, B, S, T, B, S, T, B,
];

const MCP: (f64, f64) = (-1.0, 1.5);
const SPLAY: (f64, f64) = (-0.5, 0.5);
const PIP: (f64, f64) = (0.1, 2.5);
const DIP: (f64, f64) = (-0.5, 1.0);
const TH_BEND: (f64, f64) = (-1.0, 2.0);
const TH_ONE: (f64, f64) = (-1.0, 1.0);

/// Reference limits (min, max) in radians of each anatomical parameter (DESIGN.md).
pub const ANATOMICAL_LIMITS: [(f64, f64); NUM_ANATOMICAL] = [
    MCP, SPLAY, PIP, DIP, MCP, SPLAY, PIP, DIP, MCP, SPLAY, PIP, DIP, MCP, SPLAY, PIP, DIP, TH_BEND, TH_ONE,
    TH_ONE, TH_BEND, TH_ONE, TH_ONE, DIP,
];

/// Anatomical parameters of each MANO joint (empty for the wrist, whose rotation is the global R).
pub const JOINT_PARAMS: [&[usize]; NUM_JOINTS] = [
    &[],
    &[0, 1],
    &[2],
    &[3],
    &[4, 5],
    &[6],
    &[7],
    &[12, 13],
    &[14],
    &[15],
    &[8, 9],
    &[10],
    &[11],
    &[16, 17, 18],
    &[19, 20, 21],
    &[22],
];

/// What a joint's twist axis points at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Child {
    /// Another joint.
    Joint(usize),
    /// A fingertip vertex, by index into `tip_vertices` (thumb, index, middle, ring, pinky).
    Tip(usize),
}

/// Child of each joint along its finger (unused for the wrist).
pub const JOINT_CHILD: [Child; NUM_JOINTS] = [
    Child::Joint(4),
    Child::Joint(2),
    Child::Joint(3),
    Child::Tip(1),
    Child::Joint(5),
    Child::Joint(6),
    Child::Tip(2),
    Child::Joint(8),
    Child::Joint(9),
    Child::Tip(4),
    Child::Joint(11),
    Child::Joint(12),
    Child::Tip(3),
    Child::Joint(14),
    Child::Joint(15),
    Child::Tip(0),
];

/// A joint's axes could not be built.
#[derive(Debug, Error, PartialEq)]
pub enum AnatomicalError {
    /// Joint and child coincide, or the bone is parallel to the up vector.
    #[error("joint {joint}: degenerate anatomical axes (bone of zero length or parallel to up)")]
    DegenerateAxis {
        /// The MANO joint.
        joint: usize,
    },
    /// A tip vertex index is outside the mesh.
    #[error("tip vertex {vertex} is outside the mesh of {num_vertices} vertices")]
    BadTip {
        /// The vertex index.
        vertex: u32,
        /// Vertices in the model.
        num_vertices: usize,
    },
}

/// Rotation axes of every joint, from the shaped rest pose: `axes[j] = [bend, splay, twist]`
/// (already signed for the hand side, see the module notes). The wrist's entry is unused.
#[derive(Clone, Debug, PartialEq)]
pub struct AnatomicalAxes {
    /// Per joint: [bend, splay, twist] unit axes.
    pub axes: [[Vec3; 3]; NUM_JOINTS],
    /// Per joint: the up vector used.
    pub up: [Vec3; NUM_JOINTS],
    /// ±1: −1 for left hands (splay and twist axes negated).
    pub sign: f64,
}

/// Derivatives of every axis w.r.t. each β: `d[j][axis][m]`.
pub type AxesDerivative = [[[Vec3; NUM_BETAS]; 3]; NUM_JOINTS];

/// Up vectors for the right hand: fingers (0,1,0), thumb (1,1,1) (unnormalised, as the paper).
const UP_FINGER: Vec3 = [0.0, 1.0, 0.0];
const UP_THUMB: Vec3 = [1.0, 1.0, 1.0];

/// Shaped rest-pose positions of the five tip vertices (v_template + shapedirs·β).
pub fn shaped_tips(model: &HandModel, betas: &[f64; NUM_BETAS]) -> Result<[Vec3; 5], AnatomicalError> {
    let mut tips = [[0.0; 3]; 5];
    for (f, &v) in model.tip_vertices.iter().enumerate() {
        let vi = v as usize;
        let base = model.v_template.get(vi).ok_or(AnatomicalError::BadTip {
            vertex: v,
            num_vertices: model.num_vertices(),
        })?;
        for a in 0..3 {
            let row = (vi * 3 + a) * NUM_BETAS;
            let s: f64 = match model.shapedirs.get(row..row + NUM_BETAS) {
                Some(dirs) => dirs.iter().zip(betas).map(|(d, b)| d * b).sum(),
                None => 0.0,
            };
            tips[f][a] = base[a] + s;
        }
    }
    Ok(tips)
}

impl AnatomicalAxes {
    /// Axes of a model at shape β (joints regressed from the shaped rest mesh).
    pub fn from_model(model: &HandModel, betas: &[f64; NUM_BETAS]) -> Result<Self, AnatomicalError> {
        let tips = shaped_tips(model, betas)?;
        let mut joints = [[0.0; 3]; NUM_JOINTS];
        for (j, row) in model.j_regressor.iter().enumerate().take(NUM_JOINTS) {
            for &(v, w) in row {
                let p = shaped_vertex(model, v as usize, betas);
                for a in 0..3 {
                    joints[j][a] += w * p[a];
                }
            }
        }
        Self::from_rest(&joints, &tips, model.side)
    }

    /// Axes from shaped rest-pose joints and tip vertices.
    pub fn from_rest(
        joints: &[Vec3; NUM_JOINTS],
        tips: &[Vec3; 5],
        side: Side,
    ) -> Result<Self, AnatomicalError> {
        let zero = [[[0.0; 3]; NUM_BETAS]; NUM_JOINTS];
        let zt = [[[0.0; 3]; NUM_BETAS]; 5];
        Self::with_derivative(joints, &zero, tips, &zt, side).map(|(a, _)| a)
    }

    /// Axes and their derivatives w.r.t. β, given the derivatives of the rest joints and tips
    /// (`djoints[j][m]` = ∂J_j/∂β_m).
    pub fn with_derivative(
        joints: &[Vec3; NUM_JOINTS],
        djoints: &[[Vec3; NUM_BETAS]; NUM_JOINTS],
        tips: &[Vec3; 5],
        dtips: &[[Vec3; NUM_BETAS]; 5],
        side: Side,
    ) -> Result<(Self, Box<AxesDerivative>), AnatomicalError> {
        let mirror = mirror_of(joints, side);
        let sign = if side == Side::Left { -1.0 } else { 1.0 };
        let mut axes = [[[0.0; 3]; 3]; NUM_JOINTS];
        let mut up = [[0.0; 3]; NUM_JOINTS];
        let mut d = Box::new([[[[0.0; 3]; NUM_BETAS]; 3]; NUM_JOINTS]);
        for j in 1..NUM_JOINTS {
            let base = if j >= 13 { UP_THUMB } else { UP_FINGER };
            let u = [base[0] * mirror[0], base[1] * mirror[1], base[2] * mirror[2]];
            up[j] = u;
            let (c, dc) = match JOINT_CHILD[j] {
                Child::Joint(k) => (joints[k], djoints[k]),
                Child::Tip(f) => (tips[f], dtips[f]),
            };
            let mut dd = [[0.0; 3]; NUM_BETAS];
            for m in 0..NUM_BETAS {
                dd[m] = sub(dc[m], djoints[j][m]);
            }
            let (frame, dframe) = joint_frame(j, sub(c, joints[j]), &dd, u, sign)?;
            axes[j] = frame;
            d[j] = dframe;
        }
        Ok((Self { axes, up, sign }, d))
    }

    /// The signed rotation axis of anatomical parameter `i`.
    pub fn axis(&self, i: usize) -> Vec3 {
        self.axes[ANATOMICAL_JOINT[i]][ANATOMICAL_AXIS[i] as usize]
    }

    /// θ → MANO's 45-D hand pose: r_j = −Σ_i θ_i·axis_i over joint j's parameters.
    pub fn to_axis_angle(&self, theta: &[f64; NUM_ANATOMICAL]) -> [f64; NUM_HAND_POSE] {
        let mut pose = [0.0; NUM_HAND_POSE];
        for (i, &a) in theta.iter().enumerate() {
            let j = ANATOMICAL_JOINT[i];
            let e = self.axis(i);
            for k in 0..3 {
                pose[3 * (j - 1) + k] -= a * e[k];
            }
        }
        pose
    }

    /// MANO's 45-D hand pose → θ, exact for poses in the image of [`Self::to_axis_angle`]
    /// (with rotation angles below π). Otherwise a projection per joint: 3-DoF thumb joints are
    /// exact (the axes are a basis); 2-DoF finger MCPs drop the twist about the bone by a
    /// swing–twist split and keep the swing's bend/splay; 1-DoF hinges keep the twist of the
    /// rotation about the hinge axis, the closest rotation about it in the quaternion metric.
    pub fn from_axis_angle(&self, pose: &[f64; NUM_HAND_POSE]) -> [f64; NUM_ANATOMICAL] {
        let mut theta = [0.0; NUM_ANATOMICAL];
        for (j, params) in JOINT_PARAMS.iter().enumerate().skip(1) {
            let r = [pose[3 * (j - 1)], pose[3 * (j - 1) + 1], pose[3 * (j - 1) + 2]];
            let [bend, splay, twist] = self.axes[j];
            match params.len() {
                3 => {
                    for &i in params.iter() {
                        theta[i] = -dot(self.axis(i), r);
                    }
                }
                2 => {
                    let rot = rodrigues(r);
                    let tau = twist_angle(&rot, twist);
                    let swing = mat_mul(&rot, &transpose(&rodrigues(scale(twist, tau))));
                    let w = log_rotation(&swing);
                    theta[params[0]] = -dot(bend, w);
                    theta[params[1]] = -dot(splay, w);
                }
                _ => theta[params[0]] = -twist_angle(&rodrigues(r), bend),
            }
        }
        theta
    }
}

/// Clamps θ to [`ANATOMICAL_LIMITS`].
pub fn clamp_to_limits(theta: &mut [f64; NUM_ANATOMICAL]) {
    for (t, (lo, hi)) in theta.iter_mut().zip(ANATOMICAL_LIMITS) {
        *t = t.clamp(lo, hi);
    }
}

/// θ clamped to [`ANATOMICAL_LIMITS`].
pub fn clamped(mut theta: [f64; NUM_ANATOMICAL]) -> [f64; NUM_ANATOMICAL] {
    clamp_to_limits(&mut theta);
    theta
}

/// Parameters per long finger in θ: MCP bend, MCP splay, PIP bend, DIP bend.
pub const LONG_FINGER_PARAMS: usize = 4;
/// Offset of a long finger's MCP bend among its [`LONG_FINGER_PARAMS`].
pub const MCP_BEND: usize = 0;
/// Offset of a long finger's MCP splay.
pub const MCP_SPLAY: usize = 1;
/// Offset of a long finger's PIP bend.
pub const PIP_BEND: usize = 2;
/// Offset of a long finger's DIP bend.
pub const DIP_BEND: usize = 3;
/// The first of the thumb's seven θ (CMC bend, splay, twist; MCP bend, splay, twist; IP bend),
/// after the long fingers'.
pub const THUMB_THETA: usize = 4 * LONG_FINGER_PARAMS;

/// θ index of parameter `offset` (e.g. [`MCP_SPLAY`]) of the `k`-th long finger in
/// [`sharpy_core::Finger::LONG`] order (index finger 0 … little finger 3).
pub const fn long_finger_theta(k: usize, offset: usize) -> usize {
    LONG_FINGER_PARAMS * k + offset
}

/// θ from the long fingers' `[MCP bend, MCP splay, PIP bend, DIP bend]` (in
/// [`sharpy_core::Finger::LONG`] order) and the thumb's seven values, clamped to the limits.
pub fn theta_from(long_fingers: [[f64; LONG_FINGER_PARAMS]; 4], thumb: [f64; 7]) -> [f64; NUM_ANATOMICAL] {
    let mut t = [0.0; NUM_ANATOMICAL];
    for (k, f) in long_fingers.iter().enumerate() {
        let at = long_finger_theta(k, MCP_BEND);
        t[at..at + LONG_FINGER_PARAMS].copy_from_slice(f);
    }
    t[THUMB_THETA..].copy_from_slice(&thumb);
    clamp_to_limits(&mut t);
    t
}

/// Shaped rest position of vertex v (v_template + shapedirs·β, MANO eq. for T_P without pose).
fn shaped_vertex(model: &HandModel, v: usize, betas: &[f64; NUM_BETAS]) -> Vec3 {
    let mut p = model.v_template.get(v).copied().unwrap_or([0.0; 3]);
    for (a, pa) in p.iter_mut().enumerate() {
        let row = (v * 3 + a) * NUM_BETAS;
        if let Some(dirs) = model.shapedirs.get(row..row + NUM_BETAS) {
            *pa += dirs.iter().zip(betas).map(|(d, b)| d * b).sum::<f64>();
        }
    }
    p
}

/// The reflection taking the right hand to this one, as a diagonal (all ones for a right hand).
/// Fingers along +x mean MANO's x-mirrored left file; otherwise the z-mirror of the built-in hand.
fn mirror_of(joints: &[Vec3; NUM_JOINTS], side: Side) -> Vec3 {
    if side == Side::Right {
        return [1.0, 1.0, 1.0];
    }
    let finger = sub(joints[4], joints[0]);
    if finger[0] > 0.0 && finger[0].abs() > finger[2].abs() {
        [-1.0, 1.0, 1.0]
    } else {
        [1.0, 1.0, -1.0]
    }
}

/// One joint's [bend, splay, twist] frame and its β-derivatives, from the bone vector d = child −
/// joint and its derivatives dd: t = d/‖d‖, b = unit(t × up), s = b × t (unit since b ⊥ t).
fn joint_frame(
    joint: usize,
    d: Vec3,
    dd: &[Vec3; NUM_BETAS],
    up: Vec3,
    sign: f64,
) -> Result<([Vec3; 3], [[Vec3; NUM_BETAS]; 3]), AnatomicalError> {
    let len = norm(d);
    if len < 1e-9 {
        return Err(AnatomicalError::DegenerateAxis { joint });
    }
    let t = scale(d, 1.0 / len);
    let u = cross(t, up);
    let ulen = norm(u);
    if ulen < 1e-6 * norm(up) {
        return Err(AnatomicalError::DegenerateAxis { joint });
    }
    let b = scale(u, 1.0 / ulen);
    let s = cross(b, t);
    let mut deriv = [[[0.0; 3]; NUM_BETAS]; 3];
    for m in 0..NUM_BETAS {
        // d(x/‖x‖) = (I − x̂x̂ᵀ)·dx/‖x‖.
        let dt = scale(sub(dd[m], scale(t, dot(t, dd[m]))), 1.0 / len);
        let du = cross(dt, up);
        let db = scale(sub(du, scale(b, dot(b, du))), 1.0 / ulen);
        let ds = [
            cross(db, t)[0] + cross(b, dt)[0],
            cross(db, t)[1] + cross(b, dt)[1],
            cross(db, t)[2] + cross(b, dt)[2],
        ];
        deriv[0][m] = db;
        deriv[1][m] = scale(ds, sign);
        deriv[2][m] = scale(dt, sign);
    }
    Ok(([b, scale(s, sign), scale(t, sign)], deriv))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sharpy_core::Finger;

    #[test]
    fn the_theta_layout_matches_the_names() {
        for (k, f) in Finger::LONG.iter().enumerate() {
            for (offset, dof) in [
                (MCP_BEND, "mcp_bend"),
                (MCP_SPLAY, "mcp_splay"),
                (PIP_BEND, "pip_bend"),
                (DIP_BEND, "dip_bend"),
            ] {
                assert_eq!(
                    ANATOMICAL_NAMES[long_finger_theta(k, offset)],
                    format!("{}_{dof}", f.name())
                );
            }
            // Each θ moves a joint of its own finger.
            assert!(
                f.mano_joints()
                    .contains(&ANATOMICAL_JOINT[long_finger_theta(k, MCP_BEND)])
            );
        }
        assert_eq!(ANATOMICAL_NAMES[THUMB_THETA], "thumb_cmc_bend");
        let t = theta_from([[9.0, 0.1, 0.2, 0.3]; 4], [0.0; 7]);
        assert_eq!(
            t[long_finger_theta(2, MCP_BEND)],
            ANATOMICAL_LIMITS[8].1,
            "clamped"
        );
        assert_eq!(t[long_finger_theta(3, DIP_BEND)], 0.3);
    }
}
