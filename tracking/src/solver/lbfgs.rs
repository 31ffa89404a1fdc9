//! L-BFGS (limited-memory BFGS, two-loop recursion) with a backtracking Armijo line search, the
//! optimiser the reference code initialises with; deterministic and allocation-light.
//!
//! Stops when the step's largest component is below `step_tolerance`, when E decreases by less
//! than `relative_decrease`·E, when the line search finds no decrease, at the iteration limit or
//! at the deadline; returns the best point evaluated.

use super::{Best, Budget, Derivatives, Objective, Report, Settings, Stop};
use std::collections::VecDeque;

const ARMIJO: f64 = 1e-4;
const MAX_BACKTRACKS: usize = 12;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Minimises `obj` from `x0` (see the module doc).
pub fn minimize<E>(
    obj: &mut dyn Objective<Error = E>,
    x0: &[f64],
    budget: Budget,
    s: &Settings,
) -> Result<Report, E> {
    let mut x = x0.to_vec();
    let mut cur = obj.evaluate(&x, Derivatives::Gradient)?;
    let mut evaluations = 1;
    let mut best = Best::new(&x, cur.energy);
    // (s_k, y_k, 1/(y_kᵀs_k)), newest last.
    let mut hist: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::with_capacity(s.lbfgs_history);
    let mut iterations = 0;
    let mut stop = Stop::MaxIterations;
    while iterations < budget.max_iterations {
        if budget.expired() {
            stop = Stop::Deadline;
            break;
        }
        iterations += 1;
        // Two-loop recursion: d = −H_k·g.
        let mut q = cur.gradient.clone();
        let mut alpha = vec![0.0; hist.len()];
        for (k, (sk, yk, rk)) in hist.iter().enumerate().rev() {
            alpha[k] = rk * dot(sk, &q);
            q.iter_mut().zip(yk).for_each(|(qi, y)| *qi -= alpha[k] * y);
        }
        let gamma = hist.back().map_or_else(
            // First step: a unit-length move along −g, scaled to 1e-3 (radians / metres scale).
            || 1e-3 / dot(&cur.gradient, &cur.gradient).sqrt().max(1e-300),
            |(sk, yk, _)| dot(sk, yk) / dot(yk, yk).max(1e-300),
        );
        q.iter_mut().for_each(|qi| *qi *= gamma);
        for (k, (sk, yk, rk)) in hist.iter().enumerate() {
            let b = rk * dot(yk, &q);
            q.iter_mut()
                .zip(sk)
                .for_each(|(qi, si)| *qi += (alpha[k] - b) * si);
        }
        let mut d: Vec<f64> = q.iter().map(|v| -v).collect();
        let mut slope = dot(&cur.gradient, &d);
        if slope.is_nan() || slope >= 0.0 {
            // Not a descent direction (stale curvature): restart along −g.
            hist.clear();
            let g2 = dot(&cur.gradient, &cur.gradient).sqrt().max(1e-300);
            d = cur.gradient.iter().map(|g| -1e-3 * g / g2).collect();
            slope = dot(&cur.gradient, &d);
        }
        // Backtracking line search on E (Armijo condition).
        let mut t = 1.0;
        let mut accepted = None;
        for _ in 0..MAX_BACKTRACKS {
            let trial: Vec<f64> = x.iter().zip(&d).map(|(a, di)| a + t * di).collect();
            let ev = obj.evaluate(&trial, Derivatives::Gradient)?;
            evaluations += 1;
            best.offer(&trial, ev.energy);
            if ev.energy.is_finite() && ev.energy <= cur.energy + ARMIJO * t * slope {
                accepted = Some((trial, ev));
                break;
            }
            t *= 0.5;
        }
        let Some((trial, next)) = accepted else {
            stop = Stop::Stalled;
            break;
        };
        let sk: Vec<f64> = trial.iter().zip(&x).map(|(a, b)| a - b).collect();
        let yk: Vec<f64> = next
            .gradient
            .iter()
            .zip(&cur.gradient)
            .map(|(a, b)| a - b)
            .collect();
        let sy = dot(&sk, &yk);
        let step = sk.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let decrease = cur.energy - next.energy;
        if sy > 1e-12 * dot(&yk, &yk).sqrt() * dot(&sk, &sk).sqrt() {
            if hist.len() == s.lbfgs_history.max(1) {
                hist.pop_front();
            }
            hist.push_back((sk, yk, 1.0 / sy));
        }
        let small = decrease < s.relative_decrease * cur.energy.abs();
        x = trial;
        cur = next;
        if step < s.step_tolerance || small {
            stop = Stop::Converged;
            break;
        }
    }
    Ok(best.report(iterations, evaluations, stop))
}
