//! Orthogonal Procrustes (Kabsch, no scale) for the initialise stage (paper §4): the rigid motion
//! (R, t) that best maps the matched rest-pose model vertices onto their data points.
//!
//! Minimises Σ w_i·‖R·a_i + t − b_i‖² in closed form: centre both sets, SVD of the weighted
//! cross-covariance H = Σ w_i (a_i − ā)(b_i − b̄)ᵀ = U Σ Vᵀ, R = V·diag(1, 1, det(V Uᵀ))·Uᵀ (the sign
//! fix excludes reflections), t = b̄ − R·ā.

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// Why no rigid motion could be estimated.
#[derive(Debug, Error, PartialEq)]
pub enum ProcrustesError {
    /// Fewer than three pairs, or the two lists differ in length.
    #[error("Procrustes needs at least 3 paired points with positive weight (got {got})")]
    TooFewPoints {
        /// Usable pairs.
        got: usize,
    },
    /// The points are (nearly) collinear, so the rotation about their line is undetermined.
    #[error("Procrustes: the points are degenerate (collinear or coincident)")]
    Degenerate,
    /// A point or weight is NaN or infinite.
    #[error("Procrustes: a point or weight is not finite")]
    NonFinite,
}

/// A rigid motion x ↦ R·x + t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Rotation matrix (row-major).
    pub rotation: [[f64; 3]; 3],
    /// Translation (m).
    pub translation: [f64; 3],
}

impl Rigid {
    /// R·x + t.
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2] + self.translation[i])
    }
}

/// The weighted Kabsch solution mapping `from[i]` onto `to[i]` (weights `w`, or all 1 when `None`).
pub fn kabsch(from: &[[f64; 3]], to: &[[f64; 3]], w: Option<&[f64]>) -> Result<Rigid, ProcrustesError> {
    let weight = |i: usize| w.map_or(1.0, |w| w.get(i).copied().unwrap_or(0.0));
    if from.len() != to.len() {
        return Err(ProcrustesError::TooFewPoints {
            got: from.len().min(to.len()),
        });
    }
    let finite = |p: &[f64; 3]| p.iter().all(|x| x.is_finite());
    if !from.iter().chain(to).all(finite) || !(0..from.len()).all(|i| weight(i).is_finite()) {
        return Err(ProcrustesError::NonFinite);
    }
    let used = (0..from.len()).filter(|&i| weight(i) > 0.0).count();
    if used < 3 {
        return Err(ProcrustesError::TooFewPoints { got: used });
    }
    let (mut ca, mut cb, mut sw) = (Vector3::zeros(), Vector3::zeros(), 0.0);
    for (i, (a, b)) in from.iter().zip(to).enumerate() {
        let wi = weight(i).max(0.0);
        ca += wi * Vector3::from(*a);
        cb += wi * Vector3::from(*b);
        sw += wi;
    }
    ca /= sw;
    cb /= sw;
    let mut h = Matrix3::zeros();
    let mut spread = 0.0;
    for (i, (a, b)) in from.iter().zip(to).enumerate() {
        let wi = weight(i).max(0.0);
        let (da, db) = (Vector3::from(*a) - ca, Vector3::from(*b) - cb);
        h += wi * da * db.transpose();
        spread += wi * da.norm_squared();
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(ProcrustesError::Degenerate);
    };
    // Two non-zero singular values fix the rotation; the third only its handedness.
    let mut sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    if spread <= 0.0 || sv[1] <= 1e-9 * sv[0].max(1e-300) {
        return Err(ProcrustesError::Degenerate);
    }
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    // The sign goes on the direction of the smallest singular value.
    let smallest = svd.singular_values.imin();
    let mut diag = Vector3::new(1.0, 1.0, 1.0);
    diag[smallest] = d;
    let r = v * Matrix3::from_diagonal(&diag) * u.transpose();
    let t = cb - r * ca;
    Ok(Rigid {
        rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
        translation: [t[0], t[1], t[2]],
    })
}
