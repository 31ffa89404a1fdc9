//! Skinning weights, joint regressor and pose-corrective blend shapes of the built-in hand, all
//! derived from the surface and the intended joint centres.

use super::cage::THUMB;
use super::params::{FINGER_JOINTS, THUMB_JOINTS};
use crate::model::{NUM_JOINTS, NUM_POSE_FEATURES, PARENTS};
use nalgebra::{Matrix4, Vector4};
use sharpy_core::vec3::{add, dot, normalize_divided, sub};

/// Width (m) over which the weights blend from parent to child across each joint of a chain
/// (MCP/CMC, PIP/MCP, DIP/IP).
const FINGER_BLEND: [f64; 3] = [0.016, 0.012, 0.010];
const THUMB_BLEND: [f64; 3] = [0.022, 0.014, 0.011];

/// Peak outward displacement (m) of the pose correctives at 1 − cos θ = 1.
const BULGE: f64 = 0.0012;

/// The three joints of chain `c` (`CAGE_ORDER`, then the thumb).
pub(crate) fn chain_joints(c: usize) -> [usize; 3] {
    if c == THUMB {
        THUMB_JOINTS
    } else {
        FINGER_JOINTS[c]
    }
}

/// Normal of the blending plane at each joint: bisector of the incoming and outgoing bones.
pub(crate) fn blend_normals(joints: &[[f64; 3]; 16], bone_dirs: &[[f64; 3]; 16]) -> [[f64; 3]; 16] {
    let mut n = [[-1.0, 0.0, 0.0]; 16];
    for j in 1..NUM_JOINTS {
        let parent = PARENTS[j] as usize;
        let incoming = if parent == 0 {
            normalize_divided(sub(joints[j], joints[0])).unwrap_or([0.0; 3])
        } else {
            bone_dirs[parent]
        };
        let b = bone_dirs[j];
        n[j] = normalize_divided(add(incoming, b)).unwrap_or([0.0; 3]);
    }
    n
}

/// C¹ step from 0 to 1 over t ∈ [0, 1].
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Skinning weights: each vertex mixes its chains by membership; along a chain the weight moves
/// from parent to child with a smoothstep across the plane through each joint.
pub(crate) fn skin_weights(
    verts: &[[f64; 3]],
    membership: &[[f64; 5]],
    joints: &[[f64; 3]; 16],
    normals: &[[f64; 3]; 16],
) -> Vec<[f64; NUM_JOINTS]> {
    verts
        .iter()
        .zip(membership)
        .map(|(&p, m)| {
            let mut w = [0.0; NUM_JOINTS];
            for (c, &mc) in m.iter().enumerate() {
                if mc <= 0.0 {
                    continue;
                }
                let js = chain_joints(c);
                let widths = if c == THUMB { THUMB_BLEND } else { FINGER_BLEND };
                let h: [f64; 3] = std::array::from_fn(|i| {
                    let s = dot(sub(p, joints[js[i]]), normals[js[i]]);
                    smoothstep(s / widths[i] + 0.5)
                });
                // Telescoping products: the four weights of the chain sum to exactly 1.
                w[0] += mc * (1.0 - h[0]);
                w[js[0]] += mc * h[0] * (1.0 - h[1]);
                w[js[1]] += mc * h[0] * h[1] * (1.0 - h[2]);
                w[js[2]] += mc * h[0] * h[1] * h[2];
            }
            let total: f64 = w.iter().sum();
            w.map(|x| x / total)
        })
        .collect()
}

/// Weights `w ≥ 0`, `Σ w = 1`, closest to uniform, with `Σ w_i p_i = target` (active-set: drop
/// the most negative vertex and re-solve the equality-constrained least squares).
fn barycentric(points: &[[f64; 3]], target: [f64; 3]) -> Option<Vec<f64>> {
    // Work relative to the target and in centimetres: a well-conditioned 4×4 system.
    let rel: Vec<[f64; 3]> = points
        .iter()
        .map(|p| [0, 1, 2].map(|a| (p[a] - target[a]) * 100.0))
        .collect();
    let mut active: Vec<usize> = (0..points.len()).collect();
    while active.len() >= 4 {
        let k = active.len() as f64;
        let w0 = 1.0 / k;
        let mut aat = Matrix4::<f64>::zeros();
        let mut aw0 = Vector4::<f64>::zeros();
        for &i in &active {
            let a = Vector4::new(rel[i][0], rel[i][1], rel[i][2], 1.0);
            aat += a * a.transpose();
            aw0 += a * w0;
        }
        let b = Vector4::new(0.0, 0.0, 0.0, 1.0);
        // Pseudo-inverse: a ring lying in the joint's plane makes the system rank-deficient.
        let lambda = aat.svd(true, true).solve(&(b - aw0), 1e-12).ok()?;
        let w: Vec<f64> = active
            .iter()
            .map(|&i| {
                let a = Vector4::new(rel[i][0], rel[i][1], rel[i][2], 1.0);
                w0 + a.dot(&lambda)
            })
            .collect();
        let (worst, &min) = w.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
        let residual: f64 = (0..3)
            .map(|a| {
                let r: f64 = active.iter().zip(&w).map(|(&i, &x)| x * rel[i][a]).sum();
                r * r
            })
            .sum::<f64>()
            .sqrt();
        if residual > 1e-6 {
            // The target is outside these vertices' hull: the caller widens the slab.
            return None;
        }
        if min >= 0.0 {
            let mut full = vec![0.0; points.len()];
            let total: f64 = w.iter().sum();
            for (&i, &x) in active.iter().zip(&w) {
                full[i] = x / total;
            }
            return Some(full);
        }
        active.remove(worst);
    }
    None
}

/// Joint regressor: each row averages the vertices of a slab around the joint (in the joint's
/// own chain), reweighted so that it reproduces the intended joint centre exactly.
pub(crate) fn joint_regressor(
    verts: &[[f64; 3]],
    membership: &[[f64; 5]],
    joints: &[[f64; 3]; 16],
    normals: &[[f64; 3]; 16],
) -> Vec<Vec<(u32, f64)>> {
    let chain_of = |j: usize| -> Option<usize> { (0..5).find(|&c| chain_joints(c).contains(&j)) };
    (0..NUM_JOINTS)
        .map(|j| {
            let c = joints[j];
            let n = normals[j];
            let chain = chain_of(j);
            let mut slab = 0.003;
            let radius = if j == 0 || j == 13 { 0.035 } else { 0.02 };
            for _ in 0..6 {
                let idx: Vec<usize> = (0..verts.len())
                    .filter(|&v| {
                        let d = sub(verts[v], c);
                        let in_chain = match chain {
                            Some(ch) if j != 13 => membership[v][ch] >= 0.4,
                            _ => true,
                        };
                        dot(d, n).abs() < slab && dot(d, d).sqrt() < radius && in_chain
                    })
                    .collect();
                let pts: Vec<[f64; 3]> = idx.iter().map(|&v| verts[v]).collect();
                if let Some(w) = barycentric(&pts, c) {
                    return idx
                        .iter()
                        .zip(w)
                        .filter(|(_, x)| *x > 0.0)
                        .map(|(&v, x)| (v as u32, x))
                        .collect();
                }
                slab *= 1.5;
            }
            // Unreachable for the built-in geometry (tests check every joint); keep a sane row.
            let nearest = (0..verts.len())
                .min_by(|&a, &b| {
                    let da = sub(verts[a], c);
                    let db = sub(verts[b], c);
                    dot(da, da).total_cmp(&dot(db, db))
                })
                .unwrap_or(0);
            vec![(nearest as u32, 1.0)]
        })
        .collect()
}

/// Pose correctives: around each joint the surface swells outward by `BULGE · (1 − cos θ)`,
/// peaking where the parent and child weights are equal, to offset the volume loss of linear
/// blend skinning. Expressed on the features R_00 − 1, R_11 − 1, R_22 − 1 of the joint
/// (1 − cos θ = −(tr R − 3)/2 for any axis), so the array is V×3×135 with all other entries zero.
pub(crate) fn pose_correctives(
    verts: &[[f64; 3]],
    weights: &[[f64; NUM_JOINTS]],
    joints: &[[f64; 3]; 16],
    normals: &[[f64; 3]; 16],
) -> Vec<f64> {
    let mut out = vec![0.0; verts.len() * 3 * NUM_POSE_FEATURES];
    for (v, (&p, w)) in verts.iter().zip(weights).enumerate() {
        for k in 1..NUM_JOINTS {
            let parent = PARENTS[k] as usize;
            let bump = 4.0 * w[k] * w[parent];
            if bump < 1e-6 || k == 13 {
                // The thumb's CMC region is the thenar mass: LBS keeps its volume well enough.
                continue;
            }
            let d = sub(p, joints[k]);
            let along = dot(d, normals[k]);
            let radial = normalize_divided([
                d[0] - along * normals[k][0],
                d[1] - along * normals[k][1],
                d[2] - along * normals[k][2],
            ])
            .unwrap_or([0.0; 3]);
            // Dorsal knuckles stretch more than the palmar crease.
            let amp = BULGE * bump * (1.0 + 0.3 * radial[1]);
            for axis in 0..3 {
                for i in 0..3 {
                    let feature = (k - 1) * 9 + 4 * i;
                    // offset = posedir · (R_ii − 1) summed over i = amp·radial·(1 − cos θ).
                    out[(v * 3 + axis) * NUM_POSE_FEATURES + feature] = -0.5 * amp * radial[axis];
                }
            }
        }
    }
    out
}
