//! Ereg (paper §4, after Mueller et al.): shape prior w·‖β‖², anatomical limits as soft penalties
//! (quadratic outside the limits), temporal smoothness against the previous frame's estimate.
//!
//! Every term is a weighted squared residual of one parameter, so its gradient and Hessian are
//! exact and diagonal: they go straight into ∇E and H's diagonal.

use super::normal::NormalEquations;
use super::{EnergyConfig, Reference};
use sharpy_hand::pose::{PARAM_BETA, PARAM_ROT, PARAM_THETA, PARAM_TRANS};
use sharpy_hand::{ANATOMICAL_LIMITS, HandParams, NUM_BETAS, NUM_PARAMS};

/// Adds w·(x_i − target)² to E (returned), and with `derivs` its gradient and Hessian.
#[inline]
fn quad(
    i: usize,
    xi: f64,
    target: f64,
    w: f64,
    derivs: bool,
    grad: &mut [f64; NUM_PARAMS],
    ne: &mut NormalEquations,
) -> f64 {
    let r = xi - target;
    if derivs {
        grad[i] += 2.0 * w * r;
        ne.diagonal[i] += 2.0 * w;
    }
    w * r * r
}

/// Ereg at Ω; gradient into `grad`, Hessian diagonal into `ne`.
pub(crate) fn accumulate(
    cfg: &EnergyConfig,
    reference: &Reference,
    x: &HandParams,
    derivs: bool,
    grad: &mut [f64; NUM_PARAMS],
    ne: &mut NormalEquations,
) -> f64 {
    let v = x.to_vector();
    let mut e = 0.0;
    // E_shape = w_s·‖β‖².
    if cfg.shape_prior > 0.0 {
        for k in 0..NUM_BETAS {
            e += quad(
                PARAM_BETA + k,
                v[PARAM_BETA + k],
                0.0,
                cfg.shape_prior,
                derivs,
                grad,
                ne,
            );
        }
    }
    // E_pose: quadratic outside [lo, hi] per anatomical parameter (zero inside).
    if cfg.limits > 0.0 {
        for (k, (lo, hi)) in ANATOMICAL_LIMITS.iter().enumerate() {
            let t = v[PARAM_THETA + k];
            let bound = if t < *lo {
                *lo
            } else if t > *hi {
                *hi
            } else {
                continue;
            };
            e += quad(PARAM_THETA + k, t, bound, cfg.limits, derivs, grad, ne);
        }
    }
    // E_temp against the previous frame: w_r‖R − R'‖² + w_t‖t − t'‖² + w_θ‖θ − θ'‖².
    let tw = cfg.temporal;
    if let Some(prev) = &reference.previous {
        let p = prev.to_vector();
        let groups = [
            (PARAM_ROT, PARAM_TRANS, tw.rot),
            (PARAM_TRANS, PARAM_THETA, tw.trans),
            (PARAM_THETA, PARAM_BETA, tw.pose),
        ];
        for (lo, hi, w) in groups {
            if w > 0.0 {
                for i in lo..hi {
                    e += quad(i, v[i], p[i], w, derivs, grad, ne);
                }
            }
        }
    }
    // β against the sequence's accumulated shape, weight w_β·confidence.
    if let Some((target, conf)) = &reference.shape {
        let w = tw.shape * conf;
        if w > 0.0 {
            for k in 0..NUM_BETAS {
                e += quad(PARAM_BETA + k, v[PARAM_BETA + k], target[k], w, derivs, grad, ne);
            }
        }
    }
    e
}
