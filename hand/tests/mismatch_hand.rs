//! The mismatched hand lies outside the built-in hand's shape space: no β reproduces it, while the
//! built-in hand at any β is reproduced exactly; its mesh is the finer one and its joints moved as
//! the bone scales say.

use nalgebra::{DMatrix, DVector};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::builtin::mismatch::{Mismatch, mismatched_hand};
use sharpy_hand::{HandModel, NUM_BETAS, Side, Skinner};

/// RMS (m) of `target` − (v_template + shapedirs·β) over the built-in hand's vertices, at the
/// least-squares best β.
fn best_shape_residual(model: &HandModel, target: &[[f64; 3]]) -> f64 {
    let n = model.num_vertices();
    let a = DMatrix::from_fn(3 * n, NUM_BETAS, |r, k| model.shapedirs[r * NUM_BETAS + k]);
    let b = DVector::from_fn(3 * n, |r, _| {
        target[r / 3][r % 3] - model.v_template[r / 3][r % 3]
    });
    let beta = a.clone().svd(true, true).solve(&b, 1e-12).expect("least squares");
    let r = &a * beta - b;
    (r.norm_squared() / n as f64).sqrt()
}

/// J_regressor · v_template, through the skinner (which also checks the model is well formed).
fn joints(m: &HandModel) -> Vec<[f64; 3]> {
    Skinner::new(m)
        .expect("skinnable model")
        .rest_joints(&[0.0; NUM_BETAS])
        .to_vec()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn mismatched_hand_is_outside_the_shape_space() {
    let plain = builtin_hand(Side::Right);
    let n = plain.num_vertices();
    let odd = mismatched_hand(Side::Right, &Mismatch::default());
    assert_eq!(odd.faces.len(), 4 * plain.faces.len(), "one midpoint subdivision");
    assert!(odd.num_vertices() > 3 * n);
    // A built-in hand of some β is matched by its own shape directions to numerical precision.
    let beta = [1.2, -0.8, 0.5, 1.5, -1.0, 0.7, -1.3, 0.9, -0.4, 1.1];
    let shaped: Vec<[f64; 3]> = (0..n)
        .map(|v| {
            std::array::from_fn(|a| {
                plain.v_template[v][a]
                    + (0..NUM_BETAS)
                        .map(|k| plain.shapedirs[(v * 3 + a) * NUM_BETAS + k] * beta[k])
                        .sum::<f64>()
            })
        })
        .collect();
    assert!(best_shape_residual(&plain, &shaped) < 1e-9);
    // The mismatched hand's original vertices (same indices) are not: over a millimetre RMS remains
    // (1.3 mm; the palm, most of the vertices, barely changes).
    let residual = best_shape_residual(&plain, &odd.v_template[..n]);
    assert!(residual > 0.001, "best-β residual {:.2} mm", 1e3 * residual);
    // Bones: the index proximal phalanx (joint 1 → 2) is 12 % longer, the pinky's (7 → 8) 15 %
    // shorter, within the blur of the weights around the joints.
    let (j, k) = (joints(&plain), joints(&odd));
    let ratio = |a: usize, b: usize| dist(k[a], k[b]) / dist(j[a], j[b]);
    assert!(
        (ratio(1, 2) - 1.12).abs() < 0.04,
        "index proximal ×{:.3}",
        ratio(1, 2)
    );
    assert!(
        (ratio(7, 8) - 0.85).abs() < 0.04,
        "pinky proximal ×{:.3}",
        ratio(7, 8)
    );
}
