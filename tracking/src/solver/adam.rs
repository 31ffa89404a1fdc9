//! Adam (Kingma & Ba) as the paper's refinement runs it: learning rate 0.01, β1 = 0.9,
//! β2 = 0.999, 200 iterations on the first frame and 50 later, stop when Σ|Δx| ≤ 1e-3.
//!
//! Only ∇E is used; the best evaluated point is returned (Adam's energy is not monotone).

use super::{Best, Budget, Derivatives, Objective, Report, Settings, Stop};

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

/// Minimises `obj` from `x0` (see the module doc).
pub fn minimize<E>(
    obj: &mut dyn Objective<Error = E>,
    x0: &[f64],
    budget: Budget,
    s: &Settings,
) -> Result<Report, E> {
    let n = obj.dim();
    let mut x = x0.to_vec();
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut best: Option<Best> = None;
    let mut evaluations = 0;
    let mut iterations = 0;
    let mut stop = Stop::MaxIterations;
    while iterations < budget.max_iterations {
        if budget.expired() {
            stop = Stop::Deadline;
            break;
        }
        let ev = obj.evaluate(&x, Derivatives::Gradient)?;
        evaluations += 1;
        match &mut best {
            Some(b) => b.offer(&x, ev.energy),
            None => best = Some(Best::new(&x, ev.energy)),
        }
        iterations += 1;
        let t = iterations as i32;
        let (c1, c2) = (1.0 - BETA1.powi(t), 1.0 - BETA2.powi(t));
        let mut change = 0.0;
        for i in 0..n {
            let g = ev.gradient[i];
            m[i] = BETA1 * m[i] + (1.0 - BETA1) * g;
            v[i] = BETA2 * v[i] + (1.0 - BETA2) * g * g;
            let step = s.adam_lr * (m[i] / c1) / ((v[i] / c2).sqrt() + EPS);
            x[i] -= step;
            change += step.abs();
        }
        if change <= s.adam_change {
            stop = Stop::Converged;
            break;
        }
    }
    // The last update has not been evaluated yet: it may be the best.
    let e = obj.evaluate(&x, Derivatives::None)?.energy;
    evaluations += 1;
    let best = match best {
        Some(mut b) => {
            b.offer(&x, e);
            b
        }
        None => Best::new(&x, e),
    };
    Ok(best.report(iterations, evaluations, stop))
}
