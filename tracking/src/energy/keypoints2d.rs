//! E_kp: the model's 21 keypoints K_j(Ω) against an image detector's 2D landmarks l_j (confidence
//! c_j), E_kp = Σ_j c_j·ρ(‖r_j‖²) with r_j = (π(K_j) − l_j)·ẑ/f, f = (fx + fy)/2 and ẑ the observed
//! hand's depth (metres of reprojection error at the hand).
//!
//! ẑ is a constant of the frame, not K_j's own depth: with z_j in its place the residual would be
//! the point's offset from the landmark's ray, which shrinks with the hand's distance, and a strong
//! E_kp would pull the hand towards the camera. ∂r/∂K = (ẑ/f)·[[fx/z, 0, −fx·x/z²], [0, fy/z,
//! −fy·y/z²]] (the projection's Jacobian), so keypoint j contributes ∇ = 2·c·ρ'·J_Kᵀ·Mᵀ·r and
//! Gauss–Newton H = 2·c·ρ'·(M·J_K)ᵀ(M·J_K) with M = ∂r/∂K, two rows of 39.
//!
//! E_fs: free space in front of the landmarks. The camera saw the nearest surface d_j around
//! landmark j, so keypoint j (a joint inside the finger, or a part hidden behind that surface)
//! lies behind it: E_fs = Σ_j c_j·ρ(max(0, d_j − z_j)²), one-sided, so a finger hidden behind an
//! object is not pulled onto the object. The landmarks fix a hand's place in the image but not
//! its depth, and this keeps a finger from curling towards the camera where it curls away.

use super::normal::NormalEquations;
use super::{Energy, LandmarkTargets, Workspace};
use sharpy_geometry::Intrinsics;
use sharpy_hand::NUM_PARAMS;
use sharpy_messages::Landmarks2d;

/// Keypoints at or behind this camera depth (m) give no residual: their projection is undefined.
pub const MIN_DEPTH: f64 = 1e-3;

/// Landmark j as (pixel, confidence) when it takes part: a finite point with a finite confidence
/// above 0 (a detector's "not seen").
pub fn usable(landmarks: &Landmarks2d, j: usize) -> Option<([f64; 2], f64)> {
    let (p, c) = (landmarks.points.get(j)?, *landmarks.confidence.get(j)?);
    let p = p.map(f64::from);
    (c.is_finite() && c > 0.0 && p.iter().all(|x| x.is_finite())).then_some((p, f64::from(c)))
}

/// The residual r = (π(K) − l)·ẑ/f (m at depth `depth` = ẑ) of keypoint `k` against landmark
/// pixel `l`, and its Jacobian M = ∂r/∂K; `None` at or behind [`MIN_DEPTH`].
pub fn residual(
    k: [f64; 3],
    l: [f64; 2],
    intr: &Intrinsics,
    depth: f64,
) -> Option<([f64; 2], [[f64; 3]; 2])> {
    // NaN depth fails the comparison as well.
    if k[2].is_nan() || k[2] <= MIN_DEPTH {
        return None;
    }
    let s = depth / (0.5 * (intr.fx + intr.fy));
    let [x, y, z] = k;
    let (u, v) = (intr.fx * x / z + intr.cx, intr.fy * y / z + intr.cy);
    let r = [s * (u - l[0]), s * (v - l[1])];
    let m = [
        [s * intr.fx / z, 0.0, -s * intr.fx * x / (z * z)],
        [0.0, s * intr.fy / z, -s * intr.fy * y / (z * z)],
    ];
    Some((r, m))
}

/// The reprojection error of keypoint `k` against landmark pixel `l`, in pixels; `None` at or
/// behind [`MIN_DEPTH`].
pub fn reprojection_px(k: [f64; 3], l: [f64; 2], intr: &Intrinsics) -> Option<f64> {
    if k[2].is_nan() || k[2] <= MIN_DEPTH {
        return None;
    }
    let [u, v] = intr.project(k)?;
    Some((u - l[0]).hypot(v - l[1]))
}

/// Σ_j c_j·ρ(s_j) over the usable landmarks in front of the camera (unweighted) and their count;
/// with `derivs`, adds w·∇ to the gradient and the rows √(w·c·ρ')·M·J_K to the normal equations
/// (`ws.jac.keypoint_jac` must hold the keypoint Jacobians of the pose in `ws.skin`).
pub(crate) fn accumulate(
    e: &Energy<'_>,
    targets: LandmarkTargets<'_>,
    intr: &Intrinsics,
    w: f64,
    derivs: bool,
    ws: &mut Workspace,
) -> (f64, usize) {
    let landmarks = targets.points;
    let robust = e.cfg.robust_kp;
    let (mut energy, mut count) = (0.0, 0usize);
    for (j, &k) in ws.skin.keypoints.iter().enumerate() {
        let Some((l, c)) = usable(landmarks, j) else {
            continue;
        };
        let Some((r, m)) = residual(k, l, intr, targets.depth) else {
            continue;
        };
        let s = r[0] * r[0] + r[1] * r[1];
        energy += c * robust.rho(s);
        count += 1;
        if !derivs {
            continue;
        }
        let Some(jk) = ws.jac.keypoint_jac.get(j) else {
            continue;
        };
        // M·J_K: two full rows (a keypoint's Jacobian has no per-vertex grouping to reuse).
        let mut mj = [[0.0; NUM_PARAMS]; 2];
        for (row, mrow) in mj.iter_mut().zip(&m) {
            for (a, &ma) in mrow.iter().enumerate() {
                if ma != 0.0 {
                    for (dst, x) in row.iter_mut().zip(&jk[a]) {
                        *dst += ma * x;
                    }
                }
            }
        }
        add_rows(&mut ws.normal, &mut mj, &r, w * c * robust.weight(s));
    }
    (energy, count)
}

/// One keypoint's residuals `r` with their Jacobian rows and robust weight `rw`: adds
/// 2·rw·Σ r_a·row_a to the gradient and the rows √rw·row_a to the normal equations (the rows are
/// scaled in place).
fn add_rows(normal: &mut NormalEquations, rows: &mut [[f64; NUM_PARAMS]], r: &[f64], rw: f64) {
    for (row, &ra) in rows.iter().zip(r) {
        for (dst, x) in normal.gradient.iter_mut().zip(row.iter()) {
            *dst += 2.0 * rw * ra * x;
        }
    }
    if normal.collect && rw > 0.0 {
        let sw = rw.sqrt();
        for row in rows.iter_mut() {
            row.iter_mut().for_each(|x| *x *= sw);
            normal.push(row);
        }
    }
}

/// Σ_j c_j·ρ(max(0, d_j − z_j)²) over the usable landmarks with a nearest surface d_j (unweighted)
/// and the count of keypoints in front of it; with `derivs`, adds w·∇ and the rows
/// √(w·c·ρ')·(−∂z_j/∂Ω) (`ws.jac.keypoint_jac` must hold the keypoint Jacobians).
pub(crate) fn accumulate_free_space(
    e: &Energy<'_>,
    targets: LandmarkTargets<'_>,
    w: f64,
    derivs: bool,
    ws: &mut Workspace,
) -> (f64, usize) {
    let robust = e.cfg.robust_kp;
    let (mut energy, mut count) = (0.0, 0usize);
    for (j, &k) in ws.skin.keypoints.iter().enumerate() {
        let Some((_, c)) = usable(targets.points, j) else {
            continue;
        };
        let d = targets.nearest.get(j).map_or(0.0, |&d| f64::from(d));
        // In front of the camera, behind the surface, or no surface measured: no residual.
        if !(d > 0.0 && k[2] > MIN_DEPTH && k[2] < d) {
            continue;
        }
        let r = d - k[2];
        let s = r * r;
        energy += c * robust.rho(s);
        count += 1;
        if !derivs {
            continue;
        }
        let Some(jk) = ws.jac.keypoint_jac.get(j) else {
            continue;
        };
        // ∂r/∂Ω = −∂z_j/∂Ω.
        let mut row = [[0.0; NUM_PARAMS]];
        for (dst, x) in row[0].iter_mut().zip(&jk[2]) {
            *dst = -x;
        }
        add_rows(&mut ws.normal, &mut row, &[r], w * c * robust.weight(s));
    }
    (energy, count)
}
