//! Levenberg–Marquardt on the Gauss–Newton normal equations: (H + μ·diag(H))·δ = −∇E, solved
//! by a dense Cholesky (39×39 for the refine stage), with Nielsen's damping update.
//!
//! Stops when the step's largest component is below `step_tolerance`, when an accepted step
//! lowers E by less than `relative_decrease`·E, when the next step's predicted decrease is below
//! that (see below), when μ explodes (no descent left), at the iteration limit or at the deadline;
//! always returns the best point evaluated.
//!
//! Predicted-decrease test. The Gauss–Newton model predicts the step's decrease
//! L(δ) = −(gᵀδ + ½·δᵀHδ) before E is evaluated there (Madsen, Nielsen & Tingleff, "Methods for
//! non-linear least squares problems", 2004, §3.2: the gain ratio's denominator). When the model
//! has just been confirmed (the previous step was accepted, so μ is not inflated by rejections)
//! and L(δ) < `relative_decrease`·E, the step is expected to be the last one (its decrease would
//! fail the decrease test): it is evaluated for E only (no Jacobians, no H), kept if it lowers E,
//! and the solver stops.

use super::{Best, Budget, Derivatives, Objective, Report, Settings, Stop};
use nalgebra::{DMatrix, DVector};

/// Minimises `obj` from `x0` (see the module doc).
pub fn minimize<E>(
    obj: &mut dyn Objective<Error = E>,
    x0: &[f64],
    budget: Budget,
    s: &Settings,
) -> Result<Report, E> {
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
    // Whether the model was confirmed by an accepted step since μ last grew (the first step
    // counts as confirmed: μ starts small). Gates the predicted-decrease test (module doc).
    let mut confirmed = true;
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
            confirmed = false;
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
        // Predicted decrease L(δ) = −(gᵀδ + ½·δᵀHδ) (the gain ratio's denominator).
        let hd = DMatrix::from_row_slice(n, n, &cur.hessian) * &delta;
        let predicted = -(g.dot(&delta) + 0.5 * delta.dot(&hd));
        let trial: Vec<f64> = x.iter().zip(delta.iter()).map(|(a, d)| a + d).collect();
        if confirmed && predicted < s.relative_decrease * cur.energy.abs() {
            let last = obj.evaluate(&trial, Derivatives::None)?;
            evaluations += 1;
            best.offer(&trial, last.energy);
            stop = Stop::Converged;
            break;
        }
        let next = obj.evaluate(&trial, Derivatives::GaussNewton)?;
        evaluations += 1;
        best.offer(&trial, next.energy);
        // Gain ratio ρ = actual / predicted decrease.
        let actual = cur.energy - next.energy;
        if actual > 0.0 && next.energy.is_finite() {
            let rho = if predicted > 0.0 { actual / predicted } else { 1.0 };
            mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            let small = actual < s.relative_decrease * cur.energy.abs();
            x = trial;
            cur = next;
            confirmed = true;
            if small {
                stop = Stop::Converged;
                break;
            }
        } else {
            confirmed = false;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Eval;

    /// E(x) = x_0² + (x_1 − 1)² + (x_2 − 2)² + (x_0 + x_1 − 1)² + (x_0 − 1)²: linear least squares
    /// (Gauss–Newton is exact) with a non-zero minimum, E = 0.6 at x = (0.4, 0.8, 2).
    struct Quadratic {
        gauss_newton: usize,
        energy_only: usize,
    }

    impl Objective for Quadratic {
        type Error = std::convert::Infallible;
        fn dim(&self) -> usize {
            3
        }
        fn evaluate(&mut self, x: &[f64], want: Derivatives) -> Result<Eval, Self::Error> {
            let r = [x[0], x[1] - 1.0, x[2] - 2.0, x[0] + x[1] - 1.0, x[0] - 1.0];
            let j = [
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                [1.0, 1.0, 0.0],
                [1.0, 0.0, 0.0],
            ];
            let energy = r.iter().map(|v| v * v).sum();
            let (mut gradient, mut hessian) = (Vec::new(), Vec::new());
            match want {
                Derivatives::None => self.energy_only += 1,
                _ => {
                    self.gauss_newton += 1;
                    gradient = (0..3)
                        .map(|c| 2.0 * (0..5).map(|k| j[k][c] * r[k]).sum::<f64>())
                        .collect();
                    hessian = (0..9)
                        .map(|e| 2.0 * (0..5).map(|k| j[k][e / 3] * j[k][e % 3]).sum::<f64>())
                        .collect();
                }
            }
            Ok(Eval {
                energy,
                gradient,
                hessian,
            })
        }
    }

    #[test]
    fn predicted_decrease_test_ends_with_an_energy_only_evaluation() {
        let mut obj = Quadratic {
            gauss_newton: 0,
            energy_only: 0,
        };
        let r = minimize(
            &mut obj,
            &[5.0, -3.0, 0.0],
            Budget::iterations(20),
            &Settings::default(),
        )
        .expect("solves");
        assert_eq!(r.stop, Stop::Converged);
        for (x, want) in r.x.iter().zip([0.4, 0.8, 2.0]) {
            assert!((x - want).abs() < 1e-3, "{:?}", r.x);
        }
        assert!((r.energy - 0.6).abs() < 1e-6);
        // Every evaluation is counted; the last one (the step the model says gains too little) is
        // an E-only evaluation, and there is exactly one of those.
        assert_eq!(obj.energy_only, 1);
        assert_eq!(r.evaluations, obj.gauss_newton + obj.energy_only);
    }
}
