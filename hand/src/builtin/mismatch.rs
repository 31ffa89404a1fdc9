//! A hand the tracker's model cannot be: the built-in hand with a finer mesh, bone proportions that
//! none of its 10 shape directions span and a bumpy surface, for rendering test frames ("a real
//! hand is never the tracker's model"). The tracker keeps fitting the plain built-in hand.
//!
//! - **Finer mesh**: one midpoint subdivision (every triangle into four; a new vertex per edge
//!   with the averaged template, blend shapes and skinning weights); the original vertices keep
//!   their indices, so the joint regressor and the fingertip vertices stay valid.
//! - **Proportions**: every bone j (from joint j to its child, or to the tip) scaled by its own
//!   factor s_j. The joints move hierarchically, J'_j = J'_p + s_p (J_j − J_p) for the parent p,
//!   and each vertex follows its skinning weights, v' = Σ_j w_vj (J'_j + s_j (v − J_j)), which is
//!   continuous across the joints and the identity when every s_j = 1.
//! - **Surface detail**: a displacement along the rest-pose normal of `detail_m` ·
//!   sin(2πx/λ₁) sin(2πy/λ₂) sin(2πz/λ₃) (wavelengths 7, 9 and 11 mm).

use crate::model::{HandModel, NUM_JOINTS, PARENTS, Side};
use crate::skinning::vertex_normals;
use std::collections::HashMap;

/// How the mismatched hand differs from the built-in one.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// Scale of each joint's bone (MANO joint order; 0 = the wrist → knuckles).
    pub bone_scale: [f64; NUM_JOINTS],
    /// Amplitude of the surface detail (m).
    pub detail_m: f64,
}

impl Default for Mismatch {
    /// Index and thumb longer, ring and pinky shorter, the distal phalanges uneven (ratios the
    /// 10 shape directions cannot express: they scale whole fingers, never one phalanx), and a
    /// 0.8 mm bumpy skin.
    fn default() -> Self {
        // MANO order: 0 wrist; index 1–3, middle 4–6, pinky 7–9, ring 10–12, thumb 13–15.
        Mismatch {
            bone_scale: [
                1.04, // palm
                1.12, 0.9, 1.15, // index: long proximal, short middle, long distal
                1.0, 1.1, 0.88, // middle
                0.85, 1.12, 0.9, // pinky
                0.92, 0.9, 1.12, // ring
                1.1, 0.9, 1.15, // thumb
            ],
            detail_m: 0.0008,
        }
    }
}

/// The built-in hand of `side` changed by `m` (see the module docs).
pub fn mismatched_hand(side: Side, m: &Mismatch) -> HandModel {
    let model = subdivided(&super::builtin_hand(side));
    let joints = rest_joints(&model);
    let mut moved = joints;
    for j in 1..NUM_JOINTS {
        let p = PARENTS[j] as usize;
        moved[j] = [0, 1, 2].map(|a| moved[p][a] + m.bone_scale[p] * (joints[j][a] - joints[p][a]));
    }
    let mut normals = vec![[0.0; 3]; model.num_vertices()];
    vertex_normals(&model.faces, &model.v_template, &mut normals);
    let mut out = model;
    for (v, (w, n)) in out.v_template.iter_mut().zip(out.weights.iter().zip(&normals)) {
        let rest = *v;
        let mut p = [0.0; 3];
        for (j, &wj) in w.iter().enumerate() {
            for a in 0..3 {
                p[a] += wj * (moved[j][a] + m.bone_scale[j] * (rest[a] - joints[j][a]));
            }
        }
        let wave = |x: f64, l: f64| (std::f64::consts::TAU * x / l).sin();
        let bump = m.detail_m * wave(rest[0], 0.007) * wave(rest[1], 0.009) * wave(rest[2], 0.011);
        *v = [0, 1, 2].map(|a| p[a] + bump * n[a]);
    }
    out
}

/// J_regressor · v_template.
fn rest_joints(m: &HandModel) -> [[f64; 3]; NUM_JOINTS] {
    let mut j = [[0.0; 3]; NUM_JOINTS];
    for (row, out) in m.j_regressor.iter().zip(j.iter_mut()) {
        for &(v, w) in row {
            let p = m.v_template[v as usize];
            for a in 0..3 {
                out[a] += w * p[a];
            }
        }
    }
    j
}

/// One midpoint subdivision: a vertex per edge (attributes averaged), four triangles per
/// triangle; original vertices keep their indices.
fn subdivided(m: &HandModel) -> HandModel {
    let mut out = m.clone();
    let (nb, np) = (
        m.shapedirs.len() / (3 * m.num_vertices()).max(1),
        m.posedirs.len() / (3 * m.num_vertices()).max(1),
    );
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut edge = |a: u32, b: u32, out: &mut HandModel| -> u32 {
        let key = (a.min(b), a.max(b));
        if let Some(&k) = mid.get(&key) {
            return k;
        }
        let (ia, ib) = (a as usize, b as usize);
        let k = out.v_template.len() as u32;
        let (va, vb) = (out.v_template[ia], out.v_template[ib]);
        out.v_template.push([0, 1, 2].map(|x| 0.5 * (va[x] + vb[x])));
        let (wa, wb) = (out.weights[ia], out.weights[ib]);
        out.weights.push(std::array::from_fn(|j| 0.5 * (wa[j] + wb[j])));
        for axis in 0..3 {
            for (dirs, n) in [(&mut out.shapedirs, nb), (&mut out.posedirs, np)] {
                for c in 0..n {
                    let avg = 0.5 * (dirs[(ia * 3 + axis) * n + c] + dirs[(ib * 3 + axis) * n + c]);
                    dirs.push(avg);
                }
            }
        }
        mid.insert(key, k);
        k
    };
    let mut faces = Vec::with_capacity(4 * m.faces.len());
    for &[a, b, c] in &m.faces {
        let (ab, bc, ca) = (edge(a, b, &mut out), edge(b, c, &mut out), edge(c, a, &mut out));
        faces.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    out.faces = faces;
    out
}
