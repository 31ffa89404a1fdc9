//! Levenberg–Marquardt on the Gauss–Newton normal equations: (H + μ·diag(H))·δ = −∇E, solved
//! by a dense Cholesky (39×39 for the refine stage), with Nielsen's damping update; μ is
//! dimensionless (it scales each variable's own curvature). After a rejected step μ is raised
//! until the scaled step ‖D·δ‖ (D² = diag H) is at most half the rejected one before E is
//! evaluated again: near μ ≈ 0 Nielsen's doubling alone would spend several evaluations on
//! almost the same step.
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

use super::{Best, Budget, Derivatives, Eval, Objective, Report, Settings, Stop};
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
    // μ is dimensionless: it scales each variable's own curvature (Marquardt), so it must not
    // also carry E's scale (that would damp every step by a factor set by the energy's units).
    let mut mu = s.lm_damping;
    let mut nu = 2.0;
    let mut stop = Stop::MaxIterations;
    let mut iterations = 0;
    // Whether the model was confirmed by an accepted step since μ last grew (the first step
    // counts as confirmed: μ starts small). Gates the predicted-decrease test (module doc).
    let mut confirmed = true;
    // After a rejected step: the scaled length the next step must not exceed (half the rejected
    // one's), reached by raising μ without evaluating E (a 39×39 solve costs far less than an
    // evaluation, and near μ ≈ 0 doubling μ barely shortens the step).
    let mut limit: Option<f64> = None;
    // Marquardt's scaling: damp each variable by its own curvature (floored so that a variable
    // the data does not see still gets a finite, small step).
    let floor = 1e-9 * max_diag.max(1e-12);
    let mut diag = damping_diagonal(&cur, n, floor);
    while iterations < budget.max_iterations {
        if budget.expired() {
            stop = Stop::Deadline;
            break;
        }
        iterations += 1;
        let g = DVector::from_column_slice(&cur.gradient);
        let mut delta = None;
        while mu <= MAX_DAMPING {
            match damped_step(&cur, &diag, &g, mu) {
                Some(d) if limit.is_none_or(|l| scaled_norm(&diag, &d) <= l) => {
                    delta = Some(d);
                    break;
                }
                // Not positive definite, or still too long: more damping (which the next
                // predicted-decrease test must not trust as confirmed).
                _ => {
                    mu *= 4.0;
                    confirmed = false;
                }
            }
        }
        limit = None;
        let Some(delta) = delta else {
            stop = Stop::Stalled;
            break;
        };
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
            // (Floored: a μ that underflowed could not be raised again by multiplying.)
            mu = (mu * (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3))).max(MIN_DAMPING);
            nu = 2.0;
            let small = actual < s.relative_decrease * cur.energy.abs();
            x = trial;
            cur = next;
            diag = damping_diagonal(&cur, n, floor);
            confirmed = true;
            if small {
                stop = Stop::Converged;
                break;
            }
        } else {
            confirmed = false;
            limit = Some(0.5 * scaled_norm(&diag, &delta));
            mu *= nu;
            nu *= 2.0;
        }
    }
    Ok(best.report(iterations, evaluations, stop))
}

/// Damping past which no step is left worth taking (μ multiplies each variable's curvature).
const MAX_DAMPING: f64 = 1e12;

/// The least damping: far below any that changes a step, far above underflow.
const MIN_DAMPING: f64 = 1e-20;

/// D² = diag(H) floored at `floor`: what μ scales, and the metric of the step's length.
fn damping_diagonal(cur: &Eval, n: usize, floor: f64) -> Vec<f64> {
    (0..n).map(|i| cur.hessian[i * n + i].max(floor)).collect()
}

/// The damped Gauss–Newton step: (H + μ·D²)·δ = −g; `None` when the damped matrix is not
/// positive definite.
fn damped_step(cur: &Eval, diag: &[f64], g: &DVector<f64>, mu: f64) -> Option<DVector<f64>> {
    let n = diag.len();
    let h = DMatrix::from_fn(n, n, |r, c| {
        let d = if r == c { mu * diag[r] } else { 0.0 };
        cur.hessian[r * n + c] + d
    });
    Some(-h.cholesky()?.solve(g))
}

/// ‖D·δ‖: the step's length in the metric Marquardt's damping uses.
fn scaled_norm(diag: &[f64], delta: &DVector<f64>) -> f64 {
    diag.iter()
        .zip(delta.iter())
        .map(|(w, d)| w * d * d)
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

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
            match want {
                Derivatives::None => self.energy_only += 1,
                _ => self.gauss_newton += 1,
            }
            Ok(least_squares(&r, &j, want))
        }
    }

    /// E = Σ r_k², with ∇E = 2·Jᵀr and H = 2·JᵀJ when asked for (J row k = ∂r_k/∂x).
    fn least_squares<const N: usize>(r: &[f64], j: &[[f64; N]], want: Derivatives) -> Eval {
        let energy = r.iter().map(|v| v * v).sum();
        if want == Derivatives::None {
            return Eval {
                energy,
                gradient: Vec::new(),
                hessian: Vec::new(),
            };
        }
        let gradient = (0..N)
            .map(|c| 2.0 * j.iter().zip(r).map(|(row, rk)| row[c] * rk).sum::<f64>())
            .collect();
        let hessian = (0..N * N)
            .map(|e| 2.0 * j.iter().map(|row| row[e / N] * row[e % N]).sum::<f64>())
            .collect();
        Eval {
            energy,
            gradient,
            hessian,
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

    /// Rosenbrock's function as least squares, E = scale·(100·(x_1 − x_0²)² + (1 − x_0)²): curved
    /// enough that Gauss–Newton steps from (−1.2, 1) get rejected.
    struct Rosenbrock {
        scale: f64,
    }

    impl Objective for Rosenbrock {
        type Error = std::convert::Infallible;
        fn dim(&self) -> usize {
            2
        }
        fn evaluate(&mut self, x: &[f64], want: Derivatives) -> Result<Eval, Self::Error> {
            let k = self.scale.sqrt();
            let r = [k * 10.0 * (x[1] - x[0] * x[0]), k * (1.0 - x[0])];
            let j = [[-k * 20.0 * x[0], k * 10.0], [-k, 0.0]];
            Ok(least_squares(&r, &j, want))
        }
    }

    #[test]
    fn the_path_does_not_depend_on_the_energy_scale() {
        // μ multiplies each variable's own curvature, so E's units must not change the steps: a
        // damping that carried E's scale took 3× shorter steps on the refine energy.
        let settings = Settings {
            relative_decrease: 1e-12,
            ..Settings::default()
        };
        let run = |scale| {
            minimize(
                &mut Rosenbrock { scale },
                &[-1.2, 1.0],
                Budget::iterations(100),
                &settings,
            )
            .expect("solves")
        };
        let (a, b) = (run(1.0), run(1e6));
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.evaluations, b.evaluations);
        for (p, q) in a.x.iter().zip(&b.x) {
            assert!((p - q).abs() < 1e-9, "{:?} vs {:?}", a.x, b.x);
        }
        for v in &a.x {
            assert!((v - 1.0).abs() < 1e-6, "{:?}", a.x);
        }
        // Rejected steps are shortened by raising μ without evaluating E: the curved valley costs
        // a few dozen evaluations, not hundreds.
        assert!(a.evaluations < 40, "{} evaluations", a.evaluations);
    }
}
