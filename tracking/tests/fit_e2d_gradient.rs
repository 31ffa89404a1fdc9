//! E2d's exact derivatives (barycentric gradients chained with the vertex Jacobians) against
//! central finite differences, with the visible triangle of each pixel held fixed and the pose
//! correctives zeroed (the hand Jacobian holds those constant).

mod fit_common;

use fit_common::{bent_pose, perturbed, scene};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{HandParams, NUM_PARAMS, Side};
use sharpy_tracking::energy::{Energy, EnergyConfig, HandContext, Reference, Workspace};

#[test]
fn e2d_gradient_matches_finite_differences() {
    let mut s = scene(bent_pose(), 0.0, 6, 3, 21);
    let mut model = builtin_hand(Side::Right);
    model.posedirs.iter_mut().for_each(|x| *x = 0.0);
    s.ctx = HandContext::new(&model).expect("model");
    let cfg = EnergyConfig::default();
    let reference = Reference::default();
    let e = Energy {
        ctx: &s.ctx,
        cfg: &cfg,
        data: s.data(),
        reference: &reference,
        lambda: 1.0,
    };
    // Away from the truth, so that the residuals (and the gradient) are not zero.
    let x = perturbed(&s.truth, 0.15);
    let mut ws = Workspace::default();
    let (e0, g) = e
        .e2d_with_visibility_of(&x, &x, &mut ws)
        .expect("e2d")
        .expect("intrinsics");
    assert!(e0 > 0.0);
    let v = x.to_vector();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let gnorm = g.iter().map(|a| a * a).sum::<f64>().sqrt();
    for c in 0..NUM_PARAMS {
        let (mut vp, mut vm) = (v, v);
        vp[c] += h;
        vm[c] -= h;
        let (p, m) = (
            HandParams::from_vector(&vp).expect("p"),
            HandParams::from_vector(&vm).expect("m"),
        );
        let ep = e
            .e2d_with_visibility_of(&p, &x, &mut ws)
            .expect("e2d")
            .expect("i")
            .0;
        let em = e
            .e2d_with_visibility_of(&m, &x, &mut ws)
            .expect("e2d")
            .expect("i")
            .0;
        let fd = (ep - em) / (2.0 * h);
        let err = (fd - g[c]).abs() / (fd.abs().max(1e-3 * gnorm));
        worst = worst.max(err);
        assert!(
            err < 1e-4,
            "column {c}: analytic {} vs finite difference {fd}",
            g[c]
        );
    }
    eprintln!("E2d = {e0:.4}, |∇| = {gnorm:.3}, worst relative column error {worst:.2e}");
}
