//! Jacobians on the built-in hand against central finite differences: exact with its pose
//! correctives zeroed; with them, the R and t columns stay exact.

use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::jacobian::JacobianOutput;
use sharpy_hand::model::Side;
use sharpy_hand::pose::{HandParams, NUM_PARAMS};
use sharpy_hand::skinning::Skinner;

/// Per-column relative error of vertices and keypoints, ‖J_c − FD_c‖ / ‖FD_c‖.
fn column_errors(s: &Skinner, p: &HandParams) -> Vec<f64> {
    let (mut out, mut jac) = (s.output(), JacobianOutput::default());
    s.forward_with_jacobian(p, &mut out, &mut jac).expect("axes");
    let x0 = p.to_vector();
    let h = 1e-6;
    let (mut op, mut om) = (s.output(), s.output());
    (0..NUM_PARAMS)
        .map(|c| {
            let (mut xp, mut xm) = (x0, x0);
            xp[c] += h;
            xm[c] -= h;
            s.forward_hand(&HandParams::from_vector(&xp).expect("finite"), &mut op)
                .expect("axes");
            s.forward_hand(&HandParams::from_vector(&xm).expect("finite"), &mut om)
                .expect("axes");
            let (mut d2, mut n2) = (0.0, 0.0);
            let pts = op
                .vertices
                .iter()
                .zip(&om.vertices)
                .chain(op.keypoints.iter().zip(&om.keypoints));
            let rows = jac.vertex_jac.iter().chain(&jac.keypoint_jac);
            for ((a, b), r) in pts.zip(rows) {
                for k in 0..3 {
                    let fd = (a[k] - b[k]) / (2.0 * h);
                    d2 += (r[k][c] - fd).powi(2);
                    n2 += fd * fd;
                }
            }
            d2.sqrt() / n2.sqrt().max(1e-6)
        })
        .collect()
}

fn params() -> HandParams {
    let mut p = HandParams {
        rot: [0.4, -1.1, 0.3],
        trans: [0.05, -0.02, 0.6],
        ..HandParams::default()
    };
    for (i, t) in p.theta.iter_mut().enumerate() {
        *t = 0.15 + 0.04 * i as f64 * if i % 2 == 0 { 1.0 } else { -0.5 };
    }
    for (k, b) in p.betas.iter_mut().enumerate() {
        *b = 0.8 - 0.17 * k as f64;
    }
    p
}

#[test]
fn exact_on_the_built_in_hand_without_correctives() {
    for side in [Side::Right, Side::Left] {
        let mut model = builtin_hand(side);
        model.posedirs.iter_mut().for_each(|x| *x = 0.0);
        let s = Skinner::new(&model).expect("valid model");
        let err = column_errors(&s, &params());
        for (c, e) in err.iter().enumerate() {
            assert!(*e < 1e-5, "{side:?} column {c}: {e}");
        }
    }
}

#[test]
fn rotation_and_translation_exact_with_correctives() {
    let s = Skinner::new(&builtin_hand(Side::Right)).expect("valid model");
    let err = column_errors(&s, &params());
    println!("relative errors with correctives held constant: {err:?}");
    for (c, e) in err.iter().enumerate().take(6) {
        assert!(*e < 1e-5, "column {c}: {e}");
    }
    assert!(err.iter().all(|e| *e < 0.2));
}
