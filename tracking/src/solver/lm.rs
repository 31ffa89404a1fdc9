//! Levenberg–Marquardt on the Gauss–Newton normal equations: (H + μ·diag(H))·δ = −∇E, solved
//! by a dense Cholesky (39×39 for the refine stage), with Nielsen's damping update.
//!
//! Stops when the step's largest component is below `step_tolerance`, when an accepted step
//! lowers E by less than `relative_decrease`·E, when μ explodes (no descent left), at the
//! iteration limit or at the deadline; always returns the best point evaluated.

use super::{Best, Budget, Objective, Report, Settings, Stop};
use crate::energy::Derivatives;
use crate::fit::FitError;
use nalgebra::{DMatrix, DVector};

/// Minimises `obj` from `x0` (see the module doc).
pub fn minimize(
    obj: &mut dyn Objective,
    x0: &[f64],
    budget: Budget,
    s: &Settings,
) -> Result<Report, FitError> {
    let n = obj.dim();
    let mut x = x0.to_vec();
    let mut cur = obj.evaluate(&x, Derivatives::GaussNewton)?;
    let mut evaluations = 1;
    let mut best = Best::new(&x, cur.energy);
    let max_diag = (0..n).map(|i| cur.hessian[i * n + i]).fold(0.0f64, f64::max);
    let mut mu = s.lm_damping * max_diag.max(1e-12);
    let mut nu = 2.0;
    let mut stop = Stop::MaxIterations;
    let mut iterations = 0;
    while iterations < budget.max_iterations {
        if budget.expired() {
            stop = Stop::Deadline;
            break;
        }
        iterations += 1;
        // Marquardt's scaling: damp each variable by its own curvature (floored so that a
        // variable the data does not see still gets a finite, small step).
        let floor = 1e-9 * max_diag.max(1e-12);
        let h = DMatrix::from_fn(n, n, |r, c| {
            let d = if r == c {
                mu * cur.hessian[r * n + r].max(floor)
            } else {
                0.0
            };
            cur.hessian[r * n + c] + d
        });
        let g = DVector::from_column_slice(&cur.gradient);
        let Some(chol) = h.cholesky() else {
            mu *= nu;
            nu *= 2.0;
            continue;
        };
        let delta = -chol.solve(&g);
        let step = delta.amax();
        if !step.is_finite() {
            stop = Stop::Stalled;
            break;
        }
        if step < s.step_tolerance {
            stop = Stop::Converged;
            break;
        }
        let trial: Vec<f64> = x.iter().zip(delta.iter()).map(|(a, d)| a + d).collect();
        let next = obj.evaluate(&trial, Derivatives::GaussNewton)?;
        evaluations += 1;
        best.offer(&trial, next.energy);
        // Gain ratio ρ = actual / predicted decrease, predicted = −(gᵀδ + ½·δᵀHδ).
        let hd = DMatrix::from_row_slice(n, n, &cur.hessian) * &delta;
        let predicted = -(g.dot(&delta) + 0.5 * delta.dot(&hd));
        let actual = cur.energy - next.energy;
        if actual > 0.0 && next.energy.is_finite() {
            let rho = if predicted > 0.0 { actual / predicted } else { 1.0 };
            mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            let small = actual < s.relative_decrease * cur.energy.abs();
            x = trial;
            cur = next;
            if small {
                stop = Stop::Converged;
                break;
            }
        } else {
            mu *= nu;
            nu *= 2.0;
            if mu > 1e12 * max_diag.max(1e-12) {
                stop = Stop::Stalled;
                break;
            }
        }
    }
    Ok(best.report(iterations, evaluations, stop))
}
