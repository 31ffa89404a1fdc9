//! Exact Jacobians of the posed vertices and keypoints w.r.t. Ω = (R, t, θ, β) (39 columns, order
//! [`crate::pose::PARAM_ROT`] …), by the chain rule through the kinematic tree, for the refine stage.
//!
//! Derivation. A vertex is v = Σ_k w_k·(Q_k·v_p + o_k) + t with o_k = g_k − Q_k·J_k. A parameter φ
//! that turns joint j's local rotation by the world angular velocity ω_φ = Q_parent(j)·J_l(r_j)·∂r_j/∂φ
//! (J_l: left Jacobian of SO(3)) rotates the whole subtree of j about the posed joint g_j, so
//! ∂v/∂φ = ω_φ × (Σ_{k∈sub(j)} w_k·u_k − (Σ_{k∈sub(j)} w_k)·g_j) with u_k = A_k·v_p.
//! β acts three ways: through v_p (∂v_p/∂β = shapedirs, skinned by Σ w_k Q_k), through the rest
//! joints in the chain (∂o_k/∂β with rotations fixed), and through the anatomical axes (which are
//! built from the shaped rest joints and tips, so each joint's axis-angle r_j depends on β); all three
//! are exact.
//!
//! Held constant: the pose-corrective blend shapes posedirs·vec(R − I) are included in v_p but their
//! derivative (w.r.t. θ, R, and β through the axes) is taken as zero, the usual approximation; with
//! zero posedirs the Jacobian is exact.

// Index loops over joints, parameters and axes read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use crate::anatomical::{ANATOMICAL_JOINT, AnatomicalAxes, AnatomicalError, JOINT_PARAMS};
use crate::model::{NUM_BETAS, NUM_JOINTS, NUM_KEYPOINTS, PARENTS};
use crate::pose::{
    HandParams, ManoParams, NUM_ANATOMICAL, NUM_FULL_POSE, NUM_PARAMS, PARAM_BETA, PARAM_ROT, PARAM_THETA,
    PARAM_TRANS,
};
use crate::rotation::left_jacobian;
use crate::skinning::{JointState, KEYPOINT_SOURCES, KeypointSource, SkinOutput, Skinner};
use sharpy_core::vec3::{Vec3, cross, mat_vec, scale, sub};
use thiserror::Error;

/// The Jacobian of one 3-D point: `rows[axis][param]`, params in Ω order.
pub type PointJacobian = [[f64; NUM_PARAMS]; 3];

/// Jacobians of a forward pass.
#[derive(Clone, Debug, Default)]
pub struct JacobianOutput {
    /// One entry per requested vertex (all vertices in order, or the ids given to
    /// [`Skinner::jacobian_for`] in their order).
    pub vertex_jac: Vec<PointJacobian>,
    /// The 21 keypoints in manopth order.
    pub keypoint_jac: Vec<PointJacobian>,
}

/// A Jacobian request could not be served.
#[derive(Debug, Error, PartialEq)]
pub enum JacobianError {
    /// The shaped rest pose gives degenerate anatomical axes.
    #[error(transparent)]
    Anatomical(#[from] AnatomicalError),
    /// A requested vertex is outside the mesh.
    #[error("vertex {vertex} is outside the mesh of {num_vertices} vertices")]
    BadVertex {
        /// The id given.
        vertex: u32,
        /// Vertices in the model.
        num_vertices: usize,
    },
}

/// Per-pose derivative quantities shared by every vertex, from one forward pass
/// ([`Skinner::forward_for_jacobians`]); [`Skinner::vertex_jacobians`] turns them into the
/// Jacobian of any vertex without posing the model again.
#[derive(Clone, Debug)]
pub struct ChainDerivs {
    /// The posed joints of the forward pass these belong to (checks that the caller's
    /// [`SkinOutput`] still holds that pose).
    posed: [Vec3; NUM_JOINTS],
    /// World angular velocity of each global-rotation column.
    omega_rot: [Vec3; 3],
    /// World angular velocity of each θ column (about its joint).
    omega_theta: [Vec3; NUM_ANATOMICAL],
    /// World angular velocity of joint j caused by β_m moving its anatomical axes.
    omega_beta: [[Vec3; NUM_BETAS]; NUM_JOINTS],
    /// ∂g_k/∂β_m with rotations fixed: ∂g_0 = ∂J_0, ∂g_k = Q_p·(∂J_k − ∂J_p) + ∂g_p.
    dg: [[Vec3; NUM_BETAS]; NUM_JOINTS],
    /// ∂o_k/∂β_m with rotations fixed: ∂g_k − Q_k·∂J_k.
    /// Stored axis-major (`doff[k][axis][m]`) so that a vertex's β columns take it as rows.
    doff: [[[f64; NUM_BETAS]; 3]; NUM_JOINTS],
}

impl ChainDerivs {
    /// Whether `out` still holds the pose of the forward pass these quantities belong to.
    fn belongs_to(&self, out: &SkinOutput) -> bool {
        self.posed
            .iter()
            .zip(&out.state.posed)
            .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits))
    }
}

impl Skinner {
    /// Forward pass for Ω plus the Jacobian of every vertex and keypoint.
    pub fn forward_with_jacobian(
        &self,
        params: &HandParams,
        out: &mut SkinOutput,
        jac: &mut JacobianOutput,
    ) -> Result<(), JacobianError> {
        let d = self.forward_chain(params, out)?;
        jac.vertex_jac.resize(self.n, [[0.0; NUM_PARAMS]; 3]);
        for (v, rows) in jac.vertex_jac.iter_mut().enumerate() {
            self.vertex_rows(v, &out.v_posed, &out.state, &d, rows);
        }
        self.keypoint_rows(&out.state, &d, &out.v_posed, &mut jac.keypoint_jac);
        Ok(())
    }

    /// Forward pass for Ω plus the Jacobian of the given vertices only (rows in `ids` order) and
    /// of the keypoints: what the refine stage needs for its matched vertices.
    pub fn jacobian_for(
        &self,
        params: &HandParams,
        ids: &[u32],
        out: &mut SkinOutput,
        jac: &mut JacobianOutput,
    ) -> Result<(), JacobianError> {
        if let Some(&vertex) = ids.iter().find(|&&v| v as usize >= self.n) {
            return Err(JacobianError::BadVertex {
                vertex,
                num_vertices: self.n,
            });
        }
        let d = self.forward_chain(params, out)?;
        jac.vertex_jac.resize(ids.len(), [[0.0; NUM_PARAMS]; 3]);
        for (rows, &v) in jac.vertex_jac.iter_mut().zip(ids) {
            self.vertex_rows(v as usize, &out.v_posed, &out.state, &d, rows);
        }
        self.keypoint_rows(&out.state, &d, &out.v_posed, &mut jac.keypoint_jac);
        Ok(())
    }

    /// Forward pass for Ω into `out` (vertex normals only when `normals`; else `out.normals` is
    /// left empty) and the per-pose quantities from which [`Self::vertex_jacobians`] builds the
    /// Jacobians of any vertices afterwards: one pass serves both the energy's residuals and, once
    /// the caller knows which vertices it needs, their Jacobians.
    pub fn forward_for_jacobians(
        &self,
        params: &HandParams,
        out: &mut SkinOutput,
        normals: bool,
    ) -> Result<ChainDerivs, JacobianError> {
        Ok(self.forward_chain_with(params, out, normals)?)
    }

    /// The Jacobians of the given vertices (rows in `ids` order, into `jac.vertex_jac`; the
    /// keypoint Jacobians are left as they are) at the pose of the forward pass that returned
    /// `chain` and filled `out`, which must not have been re-posed since.
    pub fn vertex_jacobians(
        &self,
        chain: &ChainDerivs,
        ids: &[u32],
        out: &SkinOutput,
        jac: &mut JacobianOutput,
    ) -> Result<(), JacobianError> {
        if let Some(&vertex) = ids.iter().find(|&&v| v as usize >= self.n) {
            return Err(JacobianError::BadVertex {
                vertex,
                num_vertices: self.n,
            });
        }
        debug_assert!(
            chain.belongs_to(out),
            "vertex_jacobians: the SkinOutput was re-posed after forward_for_jacobians"
        );
        jac.vertex_jac.resize(ids.len(), [[0.0; NUM_PARAMS]; 3]);
        for (rows, &v) in jac.vertex_jac.iter_mut().zip(ids) {
            self.vertex_rows(v as usize, &out.v_posed, &out.state, chain, rows);
        }
        Ok(())
    }

    /// The Jacobians of the 21 keypoints (into `jac.keypoint_jac`, manopth order; the vertex
    /// Jacobians are left as they are) at the pose of the forward pass that returned `chain` and
    /// filled `out`, which must not have been re-posed since: the keypoint terms' rows from the
    /// same single pass as [`Self::vertex_jacobians`].
    pub fn keypoint_jacobians(&self, chain: &ChainDerivs, out: &SkinOutput, jac: &mut JacobianOutput) {
        debug_assert!(
            chain.belongs_to(out),
            "keypoint_jacobians: the SkinOutput was re-posed after forward_for_jacobians"
        );
        self.keypoint_rows(&out.state, chain, &out.v_posed, &mut jac.keypoint_jac);
    }

    /// Runs the forward pass and collects the per-joint derivative quantities.
    fn forward_chain(
        &self,
        params: &HandParams,
        out: &mut SkinOutput,
    ) -> Result<ChainDerivs, AnatomicalError> {
        self.forward_chain_with(params, out, true)
    }

    /// [`Self::forward_chain`], with the vertex normals only when `normals`.
    fn forward_chain_with(
        &self,
        params: &HandParams,
        out: &mut SkinOutput,
        normals: bool,
    ) -> Result<ChainDerivs, AnatomicalError> {
        let rest = self.rest_joints(&params.betas);
        let tips = self.rest_tips(&params.betas);
        let (axes, daxes) =
            AnatomicalAxes::with_derivative(&rest, &self.j_shapedirs, &tips, &self.tip_shapedirs, self.side)?;
        let mut pose = [0.0; NUM_FULL_POSE];
        pose[..3].copy_from_slice(&params.rot);
        pose[3..].copy_from_slice(&axes.to_axis_angle(&params.theta));
        let mano = ManoParams {
            pose,
            betas: params.betas,
            trans: params.trans,
        };
        self.forward_with(&mano, out, normals);
        let st = &out.state;
        let jl: Vec<_> = (0..NUM_JOINTS)
            .map(|k| left_jacobian([pose[3 * k], pose[3 * k + 1], pose[3 * k + 2]]))
            .collect();
        let mut d = ChainDerivs {
            posed: st.posed,
            omega_rot: [[0.0; 3]; 3],
            omega_theta: [[0.0; 3]; NUM_ANATOMICAL],
            omega_beta: [[[0.0; 3]; NUM_BETAS]; NUM_JOINTS],
            dg: [[[0.0; 3]; NUM_BETAS]; NUM_JOINTS],
            doff: [[[0.0; NUM_BETAS]; 3]; NUM_JOINTS],
        };
        // Global rotation: ∂R_0/∂r_i·R_0ᵀ = [J_l(r_0)·e_i]×.
        for i in 0..3 {
            d.omega_rot[i] = [jl[0][0][i], jl[0][1][i], jl[0][2][i]];
        }
        // θ_i: r_j = −Σ θ_i·e_i, so ∂r_j/∂θ_i = −e_i; world frame via the parent's rotation.
        for i in 0..NUM_ANATOMICAL {
            let j = ANATOMICAL_JOINT[i];
            let qp = &st.world[PARENTS[j] as usize];
            d.omega_theta[i] = mat_vec(qp, mat_vec(&jl[j], scale(axes.axis(i), -1.0)));
        }
        // β through the axes: ∂r_j/∂β_m = −Σ_i θ_i·∂e_i/∂β_m.
        for j in 1..NUM_JOINTS {
            let qp = &st.world[PARENTS[j] as usize];
            for m in 0..NUM_BETAS {
                let mut dr = [0.0; 3];
                for &i in JOINT_PARAMS[j] {
                    let de = daxes[j][crate::anatomical::ANATOMICAL_AXIS[i] as usize][m];
                    for a in 0..3 {
                        dr[a] -= params.theta[i] * de[a];
                    }
                }
                d.omega_beta[j][m] = mat_vec(qp, mat_vec(&jl[j], dr));
            }
        }
        // β through the rest joints, rotations fixed.
        for k in 0..NUM_JOINTS {
            for m in 0..NUM_BETAS {
                let djk = self.j_shapedirs[k][m];
                d.dg[k][m] = if k == 0 {
                    djk
                } else {
                    let p = PARENTS[k] as usize;
                    let rel = mat_vec(&st.world[p], sub(djk, self.j_shapedirs[p][m]));
                    [
                        rel[0] + d.dg[p][m][0],
                        rel[1] + d.dg[p][m][1],
                        rel[2] + d.dg[p][m][2],
                    ]
                };
                let doff = sub(d.dg[k][m], mat_vec(&st.world[k], djk));
                for a in 0..3 {
                    d.doff[k][a][m] = doff[a];
                }
            }
        }
        Ok(d)
    }

    /// The 3×39 Jacobian of vertex v.
    fn vertex_rows(
        &self,
        v: usize,
        v_posed: &[f64],
        st: &JointState,
        d: &ChainDerivs,
        rows: &mut PointJacobian,
    ) {
        *rows = [[0.0; NUM_PARAMS]; 3];
        let vp = [v_posed[3 * v], v_posed[3 * v + 1], v_posed[3 * v + 2]];
        let (lo, hi) = (self.skin_start[v] as usize, self.skin_start[v + 1] as usize);
        // Subtree sums S_j = Σ_{k∈sub(j)} w_k·u_k and W_j = Σ w_k, over the joints this vertex uses.
        let mut s = [[0.0; 3]; NUM_JOINTS];
        let mut w_sum = [0.0; NUM_JOINTS];
        let mut active: u32 = 0;
        let mut blend = [[0.0; 3]; 3];
        let mut x = [0.0; 3];
        let mut w_total = 0.0;
        for e in lo..hi {
            let (k, w) = (self.skin_joint[e] as usize, self.skin_weight[e]);
            let q = &st.world[k];
            let qv = mat_vec(q, vp);
            let u = [
                w * (qv[0] + st.offset[k][0]),
                w * (qv[1] + st.offset[k][1]),
                w * (qv[2] + st.offset[k][2]),
            ];
            for a in 0..3 {
                x[a] += u[a];
                for c in 0..3 {
                    blend[a][c] += w * q[a][c];
                }
            }
            w_total += w;
            // β through the chain offsets: Σ_k w_k·∂o_k/∂β.
            for (row, doff) in rows.iter_mut().zip(&d.doff[k]) {
                for (dst, o) in row[PARAM_BETA..].iter_mut().zip(doff) {
                    *dst += w * o;
                }
            }
            let mut j = k;
            while j != 0 {
                for a in 0..3 {
                    s[j][a] += u[a];
                }
                w_sum[j] += w;
                active |= 1 << j;
                j = PARENTS[j] as usize;
            }
        }
        // Global rotation about g_0 and translation.
        let arm0 = sub(x, scale(st.posed[0], w_total));
        for i in 0..3 {
            put(rows, PARAM_ROT + i, cross(d.omega_rot[i], arm0));
            rows[i][PARAM_TRANS + i] = 1.0;
        }
        // Joint rotations: θ columns and β through the axes.
        while active != 0 {
            let j = active.trailing_zeros() as usize;
            active &= active - 1;
            let arm = sub(s[j], scale(st.posed[j], w_sum[j]));
            for &i in JOINT_PARAMS[j] {
                put(rows, PARAM_THETA + i, cross(d.omega_theta[i], arm));
            }
            for m in 0..NUM_BETAS {
                add_to(rows, PARAM_BETA + m, cross(d.omega_beta[j][m], arm));
            }
        }
        // β through v_p: (Σ_k w_k·Q_k)·shapedirs_v.
        let n3 = 3 * self.n;
        for m in 0..NUM_BETAS {
            let base = m * n3 + 3 * v;
            let sd = [
                self.shapedirs_t[base],
                self.shapedirs_t[base + 1],
                self.shapedirs_t[base + 2],
            ];
            add_to(rows, PARAM_BETA + m, mat_vec(&blend, sd));
        }
    }

    /// The Jacobians of the 21 keypoints (joints: rotations of strict ancestors; tips: vertices).
    fn keypoint_rows(&self, st: &JointState, d: &ChainDerivs, v_posed: &[f64], out: &mut Vec<PointJacobian>) {
        out.resize(NUM_KEYPOINTS, [[0.0; NUM_PARAMS]; 3]);
        for (rows, src) in out.iter_mut().zip(KEYPOINT_SOURCES) {
            let k = match src {
                KeypointSource::Tip(f) => {
                    self.vertex_rows(self.tips[f] as usize, v_posed, st, d, rows);
                    continue;
                }
                KeypointSource::Joint(k) => k,
            };
            *rows = [[0.0; NUM_PARAMS]; 3];
            let g = st.posed[k];
            for i in 0..3 {
                put(rows, PARAM_ROT + i, cross(d.omega_rot[i], sub(g, st.posed[0])));
                rows[i][PARAM_TRANS + i] = 1.0;
            }
            for m in 0..NUM_BETAS {
                put(rows, PARAM_BETA + m, d.dg[k][m]);
            }
            let mut j = PARENTS[k];
            while j > 0 {
                let ju = j as usize;
                let arm = sub(g, st.posed[ju]);
                for &i in JOINT_PARAMS[ju] {
                    put(rows, PARAM_THETA + i, cross(d.omega_theta[i], arm));
                }
                for m in 0..NUM_BETAS {
                    add_to(rows, PARAM_BETA + m, cross(d.omega_beta[ju][m], arm));
                }
                j = PARENTS[ju];
            }
        }
    }
}

/// Writes a 3-vector into column `col`.
#[inline]
fn put(rows: &mut PointJacobian, col: usize, x: Vec3) {
    rows[0][col] = x[0];
    rows[1][col] = x[1];
    rows[2][col] = x[2];
}

/// Adds a 3-vector into column `col`.
#[inline]
fn add_to(rows: &mut PointJacobian, col: usize, x: Vec3) {
    rows[0][col] += x[0];
    rows[1][col] += x[1];
    rows[2][col] += x[2];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin::builtin_hand;
    use crate::model::Side;

    #[test]
    fn one_pass_jacobians_equal_jacobian_for_bit_for_bit() {
        let s = Skinner::new(&builtin_hand(Side::Right)).expect("valid model");
        let mut p = HandParams {
            rot: [0.3, -0.2, 0.1],
            trans: [0.01, 0.02, 0.5],
            ..HandParams::default()
        };
        for (i, t) in p.theta.iter_mut().enumerate() {
            *t = 0.05 * (i % 5) as f64;
        }
        p.betas[0] = 0.5;
        p.betas[3] = -0.3;
        let ids: Vec<u32> = (0..s.num_vertices() as u32).step_by(7).collect();
        let (mut out_a, mut jac_a) = (SkinOutput::default(), JacobianOutput::default());
        s.jacobian_for(&p, &ids, &mut out_a, &mut jac_a)
            .expect("jacobians");
        let (mut out_b, mut jac_b) = (SkinOutput::default(), JacobianOutput::default());
        let chain = s.forward_for_jacobians(&p, &mut out_b, false).expect("forward");
        s.vertex_jacobians(&chain, &ids, &out_b, &mut jac_b)
            .expect("jacobians");
        assert_eq!(jac_a.vertex_jac, jac_b.vertex_jac);
        assert!(
            jac_b.keypoint_jac.is_empty(),
            "vertex_jacobians leaves the keypoints alone"
        );
        s.keypoint_jacobians(&chain, &out_b, &mut jac_b);
        assert_eq!(jac_a.keypoint_jac, jac_b.keypoint_jac);
        assert_eq!(out_a.vertices, out_b.vertices);
        assert!(out_b.normals.is_empty());
        // The plain forward pass without normals poses the same vertices.
        let mut out_c = SkinOutput::default();
        s.forward_hand_without_normals(&p, &mut out_c).expect("forward");
        assert_eq!(out_a.vertices, out_c.vertices);
        assert_eq!(
            s.vertex_jacobians(&chain, &[s.num_vertices() as u32], &out_b, &mut jac_b),
            Err(JacobianError::BadVertex {
                vertex: s.num_vertices() as u32,
                num_vertices: s.num_vertices()
            })
        );
    }
}
