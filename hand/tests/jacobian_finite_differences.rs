//! Analytic Jacobians of vertices and keypoints w.r.t. Ω = (R, t, θ, β) against central finite
//! differences of the forward pass.

#![allow(clippy::needless_range_loop)]

mod common;

use common::{Rng, random_vec, synthetic_hand};
use sharpy_hand::jacobian::{JacobianOutput, PointJacobian};
use sharpy_hand::model::{HandModel, Side};
use sharpy_hand::pose::{HandParams, NUM_PARAMS};
use sharpy_hand::skinning::{SkinOutput, Skinner};

/// Central differences of all vertices and keypoints: `[point][axis][param]`.
fn finite_differences(s: &Skinner, p: &HandParams, h: f64) -> (Vec<PointJacobian>, Vec<PointJacobian>) {
    let x0 = p.to_vector();
    let (mut op, mut om) = (s.output(), s.output());
    let mut jv = vec![[[0.0; NUM_PARAMS]; 3]; s.num_vertices()];
    let mut jk = vec![[[0.0; NUM_PARAMS]; 3]; 21];
    for c in 0..NUM_PARAMS {
        let (mut xp, mut xm) = (x0, x0);
        xp[c] += h;
        xm[c] -= h;
        let pp = HandParams::from_vector(&xp).expect("finite");
        let pm = HandParams::from_vector(&xm).expect("finite");
        s.forward_hand(&pp, &mut op).expect("axes");
        s.forward_hand(&pm, &mut om).expect("axes");
        for v in 0..s.num_vertices() {
            for a in 0..3 {
                jv[v][a][c] = (op.vertices[v][a] - om.vertices[v][a]) / (2.0 * h);
            }
        }
        for k in 0..21 {
            for a in 0..3 {
                jk[k][a][c] = (op.keypoints[k][a] - om.keypoints[k][a]) / (2.0 * h);
            }
        }
    }
    (jv, jk)
}

/// Worst per-column relative error ‖J_c − FD_c‖ / max(‖FD_c‖, floor) over all points.
fn column_errors(a: &[[[f64; NUM_PARAMS]; 3]], b: &[[[f64; NUM_PARAMS]; 3]]) -> [f64; NUM_PARAMS] {
    let mut err = [0.0; NUM_PARAMS];
    for c in 0..NUM_PARAMS {
        let (mut d2, mut n2) = (0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            for r in 0..3 {
                d2 += (x[r][c] - y[r][c]).powi(2);
                n2 += y[r][c].powi(2);
            }
        }
        err[c] = d2.sqrt() / n2.sqrt().max(1e-6);
    }
    err
}

fn random_params(rng: &mut Rng) -> HandParams {
    let mut theta: [f64; 23] = random_vec(rng, 0.6);
    theta[2] = theta[2].abs() + 0.1;
    HandParams {
        rot: random_vec(rng, 1.5),
        trans: random_vec(rng, 0.3),
        theta,
        betas: random_vec(rng, 1.5),
    }
}

fn check_exact(model: &HandModel) {
    let s = Skinner::new(model).expect("valid model");
    let mut rng = Rng(11);
    let (mut out, mut jac) = (s.output(), JacobianOutput::default());
    for _ in 0..3 {
        let p = random_params(&mut rng);
        s.forward_with_jacobian(&p, &mut out, &mut jac).expect("axes");
        let (fv, fk) = finite_differences(&s, &p, 1e-6);
        let ev = column_errors(&jac.vertex_jac, &fv);
        let ek = column_errors(&jac.keypoint_jac, &fk);
        for c in 0..NUM_PARAMS {
            assert!(ev[c] < 1e-5, "vertex column {c}: relative error {}", ev[c]);
            assert!(ek[c] < 1e-5, "keypoint column {c}: relative error {}", ek[c]);
        }
    }
}

#[test]
fn exact_without_pose_correctives_right_hand() {
    check_exact(&synthetic_hand(Side::Right, 10, false, 21));
}

#[test]
fn exact_without_pose_correctives_left_hand() {
    check_exact(&synthetic_hand(Side::Left, 10, false, 22));
}

#[test]
fn close_with_pose_correctives_held_constant() {
    let model = synthetic_hand(Side::Right, 10, true, 23);
    let s = Skinner::new(&model).expect("valid model");
    let mut rng = Rng(5);
    let p = random_params(&mut rng);
    let (mut out, mut jac) = (s.output(), JacobianOutput::default());
    s.forward_with_jacobian(&p, &mut out, &mut jac).expect("axes");
    let (fv, _) = finite_differences(&s, &p, 1e-6);
    let ev = column_errors(&jac.vertex_jac, &fv);
    // R and t do not enter vec(R_k − I), k ≥ 1: those columns stay exact; θ and β are approximate.
    for c in 0..6 {
        assert!(ev[c] < 1e-5, "column {c}: {}", ev[c]);
    }
    assert!(ev.iter().all(|e| e.is_finite()));
}

#[test]
fn subset_matches_full_jacobian() {
    let model = synthetic_hand(Side::Right, 10, true, 24);
    let s = Skinner::new(&model).expect("valid model");
    let mut rng = Rng(9);
    let p = random_params(&mut rng);
    let (mut out, mut full, mut sub): (SkinOutput, _, _) =
        (s.output(), JacobianOutput::default(), JacobianOutput::default());
    s.forward_with_jacobian(&p, &mut out, &mut full).expect("axes");
    let ids = [3u32, 77, 5, 120, 3];
    s.jacobian_for(&p, &ids, &mut out, &mut sub)
        .expect("ids in range");
    for (row, &v) in sub.vertex_jac.iter().zip(&ids) {
        assert_eq!(row, &full.vertex_jac[v as usize]);
    }
    assert_eq!(sub.keypoint_jac, full.keypoint_jac);
    assert!(s.jacobian_for(&p, &[1_000_000], &mut out, &mut sub).is_err());
}
