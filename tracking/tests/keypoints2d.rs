//! The 2D landmark term E_kp: its gradient against central finite differences (and its
//! Gauss–Newton Hessian at a zero residual, where that is the exact Hessian), a fit on landmarks
//! alone reaching sub-pixel keypoints, no change at all without landmarks, and the landmarks'
//! say in the lost test.

mod fit_common;

use fit_common::{bent_pose, perturbed, scene};
use sharpy_geometry::Intrinsics;
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{HandParams, NUM_KEYPOINTS, NUM_PARAMS, Side};
use sharpy_messages::Landmarks2d;
use sharpy_tracking::energy::keypoints2d::residual;
use sharpy_tracking::energy::{
    Energy, EnergyConfig, FrameData, HandContext, LandmarkTargets, Reference, Robust, Workspace,
};
use sharpy_tracking::fit::{FitConfig, FitInput, LostReason, fit};
use sharpy_tracking::solver::Derivatives;

/// The projections of `keypoints`, moved by `offset(j)` pixels, all with confidence `c`.
fn landmarks_of(
    keypoints: &[[f64; 3]; NUM_KEYPOINTS],
    intr: &Intrinsics,
    c: f32,
    offset: impl Fn(usize) -> [f64; 2],
) -> Landmarks2d {
    let mut l = Landmarks2d {
        points: [[0.0; 2]; NUM_KEYPOINTS],
        confidence: [c; NUM_KEYPOINTS],
    };
    for (j, k) in keypoints.iter().enumerate() {
        let p = intr.project(*k).expect("keypoint in front of the camera");
        let o = offset(j);
        l.points[j] = [(p[0] + o[0]) as f32, (p[1] + o[1]) as f32];
    }
    l
}

/// `l` as E_kp's targets, pixels counted at the scenes' hand depth.
fn targets(l: &Landmarks2d) -> LandmarkTargets<'_> {
    LandmarkTargets {
        points: l,
        depth: 0.5,
        nearest: [0.0; NUM_KEYPOINTS],
    }
}

/// The posed keypoints of Ω.
fn keypoints(ctx: &HandContext, p: &HandParams) -> [[f64; 3]; NUM_KEYPOINTS] {
    let mut skin = ctx.skinner.output();
    ctx.skinner.forward_hand(p, &mut skin).expect("pose");
    skin.keypoints
}

/// Largest reprojection error (pixels) of Ω's keypoints against `l`.
fn worst_px(ctx: &HandContext, p: &HandParams, l: &Landmarks2d, intr: &Intrinsics) -> f64 {
    keypoints(ctx, p)
        .iter()
        .zip(&l.points)
        .map(|(k, q)| {
            let u = intr.project(*k).expect("in front");
            (u[0] - q[0] as f64).hypot(u[1] - q[1] as f64)
        })
        .fold(0.0, f64::max)
}

#[test]
fn gradient_matches_finite_differences_and_hessian_at_zero_residual() {
    // Pose correctives zeroed: the hand Jacobian holds them constant (fingertips are vertices).
    let mut model = builtin_hand(Side::Right);
    model.posedirs.iter_mut().for_each(|x| *x = 0.0);
    let ctx = HandContext::new(&model).expect("model");
    // fx ≠ fy and an off-centre principal point, so that every entry of ∂r/∂K is exercised.
    let intr = Intrinsics {
        fx: 610.0,
        fy: 590.0,
        cx: 325.0,
        cy: 236.0,
        ..Intrinsics::default_vga()
    };
    let truth = bent_pose();
    // Landmarks a few pixels off and of mixed confidence: residuals of the order of σ, where the
    // Geman–McClure weight is far from 1.
    let mut l = landmarks_of(&keypoints(&ctx, &truth), &intr, 1.0, |j| {
        [4.0 * ((j % 5) as f64 - 2.0), 3.0 * ((j % 3) as f64 - 1.0)]
    });
    for (j, c) in l.confidence.iter_mut().enumerate() {
        *c = 0.3 + 0.7 * (j % 4) as f32 / 3.0;
    }
    l.confidence[7] = 0.0; // skipped
    l.points[11] = [f32::NAN, 0.0]; // skipped
    let cfg = EnergyConfig {
        shape_prior: 0.0,
        limits: 0.0,
        ..EnergyConfig::default()
    };
    let reference = Reference::default();
    let e = Energy {
        ctx: &ctx,
        cfg: &cfg,
        data: FrameData {
            c3d: &[],
            active: &[],
            c2d: &[],
            intrinsics: Some(&intr),
            mask: None,
            landmarks: Some(targets(&l)),
        },
        reference: &reference,
        lambda: 1.0,
    };
    let mut ws = Workspace::default();
    let x = perturbed(&truth, 0.3);
    let ev = e.evaluate(&x, Derivatives::Gradient, &mut ws).expect("E");
    assert_eq!(ev.terms.nkp, NUM_KEYPOINTS - 2);
    assert!(ev.terms.ekp > 0.0);
    assert_eq!(ev.energy, ev.terms.ekp, "only E_kp here: {:?}", ev.terms);
    let g = ev.gradient;
    let gnorm = g.iter().map(|a| a * a).sum::<f64>().sqrt();
    let v = x.to_vector();
    let h = 1e-6;
    let energy_at = |v: &[f64], ws: &mut Workspace| {
        let p = HandParams::from_vector(v).expect("Ω");
        e.evaluate(&p, Derivatives::None, ws).expect("E").energy
    };
    let mut worst: f64 = 0.0;
    for c in 0..NUM_PARAMS {
        let (mut vp, mut vm) = (v, v);
        vp[c] += h;
        vm[c] -= h;
        let fd = (energy_at(&vp, &mut ws) - energy_at(&vm, &mut ws)) / (2.0 * h);
        let err = (fd - g[c]).abs() / fd.abs().max(1e-3 * gnorm);
        worst = worst.max(err);
        assert!(
            err < 1e-4,
            "column {c}: analytic {} vs finite difference {fd}",
            g[c]
        );
    }
    eprintln!(
        "E_kp = {:.4e}, |∇| = {gnorm:.3e}, worst relative column error {worst:.2e}",
        ev.energy
    );

    // At the truth with exact landmarks every r = 0, so 2·JᵀJ is the exact Hessian: compare it
    // with finite differences of the analytic gradient.
    let exact = landmarks_of(&keypoints(&ctx, &truth), &intr, 1.0, |_| [0.0; 2]);
    let e0 = Energy {
        data: FrameData {
            landmarks: Some(targets(&exact)),
            ..e.data
        },
        ..e
    };
    let v = truth.to_vector();
    let ev = e0.evaluate(&truth, Derivatives::GaussNewton, &mut ws).expect("E");
    assert!(ev.energy < 1e-12, "E at the truth {}", ev.energy);
    let hmax = ev.hessian.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let grad_at = |v: &[f64], ws: &mut Workspace| {
        let p = HandParams::from_vector(v).expect("Ω");
        e0.evaluate(&p, Derivatives::Gradient, ws).expect("E").gradient
    };
    let h = 1e-5;
    for c in 0..NUM_PARAMS {
        let (mut vp, mut vm) = (v, v);
        vp[c] += h;
        vm[c] -= h;
        let (gp, gm) = (grad_at(&vp, &mut ws), grad_at(&vm, &mut ws));
        for r in 0..NUM_PARAMS {
            let fd = (gp[r] - gm[r]) / (2.0 * h);
            let an = ev.hessian[r * NUM_PARAMS + c];
            assert!(
                (fd - an).abs() <= 1e-4 * hmax,
                "H[{r}][{c}]: Gauss–Newton {an} vs finite difference {fd} (max |H| {hmax})"
            );
        }
    }
}

#[test]
fn landmarks_alone_fit_to_sub_pixel() {
    let s = scene(bent_pose(), 0.0, 3, 2, 31);
    let l = landmarks_of(&s.keypoints, &s.intr, 0.9, |_| [0.0; 2]);
    let start = perturbed(&s.truth, 0.5);
    let before = worst_px(&s.ctx, &start, &l, &s.intr);
    let input = FitInput {
        data: FrameData {
            c3d: &[],
            active: &[],
            c2d: &[],
            intrinsics: Some(&s.intr),
            mask: None,
            landmarks: Some(targets(&l)),
        },
        start,
        reference: Reference::default(),
        first_frame: true,
    };
    let mut ws = Workspace::default();
    let r = fit(&s.ctx, &input, &FitConfig::default(), &mut ws).expect("fit");
    let after = worst_px(&s.ctx, &r.params, &l, &s.intr);
    eprintln!(
        "landmarks only: worst keypoint error {before:.1} px -> {after:.3} px in {} iterations, median {:?} px, {:?}",
        r.iterations, r.kp_error, r.terms
    );
    assert!(before > 10.0, "the start is {before:.1} px off");
    assert!(after < 1.0, "worst keypoint {after:.3} px off");
    assert!(r.kp_error.is_some_and(|e| e < 1.0), "{:?}", r.kp_error);
    // No 3D matches at all: that check still holds with landmarks.
    assert!(
        matches!(r.lost, Some(LostReason::TooFewMatches(0))),
        "{:?}",
        r.lost
    );
}

#[test]
fn without_landmarks_the_energy_is_unchanged_bit_for_bit() {
    let s = scene(bent_pose(), 0.002, 3, 2, 32);
    let l = landmarks_of(&s.keypoints, &s.intr, 1.0, |j| [3.0, -2.0 + j as f64 * 0.1]);
    let cfg = EnergyConfig::default();
    let off = EnergyConfig { w_kp: 0.0, ..cfg };
    let reference = Reference::default();
    let x = perturbed(&s.truth, 0.4);
    let eval = |cfg: &EnergyConfig, landmarks: Option<&Landmarks2d>| {
        let e = Energy {
            ctx: &s.ctx,
            cfg,
            data: FrameData {
                landmarks: landmarks.map(targets),
                ..s.data()
            },
            reference: &reference,
            lambda: 1.3,
        };
        e.evaluate(&x, Derivatives::GaussNewton, &mut Workspace::default())
            .expect("E")
    };
    let none = eval(&cfg, None);
    assert_eq!((none.terms.ekp, none.terms.nkp), (0.0, 0));
    // The sum of the three terms as before, in the same order.
    assert_eq!(
        none.energy.to_bits(),
        (none.terms.e3d + none.terms.e2d + none.terms.reg).to_bits()
    );
    // Landmarks with the term off are no landmarks.
    let zero = eval(&off, Some(&l));
    assert_eq!(none.energy.to_bits(), zero.energy.to_bits());
    assert_eq!(none.gradient.map(f64::to_bits), zero.gradient.map(f64::to_bits));
    assert_eq!(
        none.hessian.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        zero.hessian.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    // With the term on, the other terms are untouched and E_kp adds on top.
    let with = eval(&cfg, Some(&l));
    assert_eq!(with.terms.e3d.to_bits(), none.terms.e3d.to_bits());
    assert_eq!(with.terms.e2d.to_bits(), none.terms.e2d.to_bits());
    assert_eq!(with.terms.reg.to_bits(), none.terms.reg.to_bits());
    assert_eq!(with.terms.nkp, NUM_KEYPOINTS);
    assert_eq!(with.energy, none.energy + with.terms.ekp);
    // A robust loss of its own: plain least squares gives another E_kp.
    let plain = eval(
        &EnergyConfig {
            robust_kp: Robust::None,
            ..cfg
        },
        Some(&l),
    );
    assert!(plain.terms.ekp > with.terms.ekp);
}

#[test]
fn landmarks_override_the_3d_lost_tests() {
    let s = scene(bent_pose(), 0.002, 3, 2, 33);
    let start = perturbed(&s.truth, 0.3);
    let good = landmarks_of(&s.keypoints, &s.intr, 0.9, |_| [0.0; 2]);
    let mut ws = Workspace::default();
    let run = |l: Option<&Landmarks2d>, cfg: &FitConfig, ws: &mut Workspace| {
        let input = FitInput {
            data: FrameData {
                landmarks: l.map(targets),
                ..s.data()
            },
            start,
            reference: Reference::default(),
            first_frame: true,
        };
        fit(&s.ctx, &input, cfg, ws).expect("fit")
    };
    // An RMS threshold no fit can meet: lost without landmarks, kept with landmarks that agree.
    let mut strict = FitConfig::default();
    strict.lost.max_rms = 1e-9;
    let r = run(None, &strict, &mut ws);
    assert!(
        matches!(r.lost, Some(LostReason::HighResidual(_))),
        "{:?}",
        r.lost
    );
    assert_eq!(r.kp_error, None);
    let r = run(Some(&good), &strict, &mut ws);
    assert!(
        r.lost.is_none(),
        "{:?} (landmark error {:?} px)",
        r.lost,
        r.kp_error
    );
    // Landmarks the fit cannot follow (the 3D term outweighs them with w_kp = 0) are a lost fit
    // however well the 3D matches agree.
    let palm = {
        let [a, b] = [good.points[0], good.points[9]];
        (a[0] - b[0]).hypot(a[1] - b[1]) as f64
    };
    let shifted = landmarks_of(&s.keypoints, &s.intr, 0.9, |_| [0.5 * palm, 0.0]);
    let mut off = FitConfig::default();
    off.energy.w_kp = 0.0;
    let r = run(Some(&shifted), &off, &mut ws);
    match r.lost {
        Some(LostReason::HighReprojection(px)) => assert!(px > 0.4 * palm, "{px} px"),
        other => panic!("{other:?}, rms {} mm", r.rms * 1e3),
    }
    // Landmarks below the confidence threshold leave the decision to the 3D tests.
    let faint = landmarks_of(&s.keypoints, &s.intr, 0.4, |_| [0.5 * palm, 0.0]);
    let r = run(Some(&faint), &off, &mut ws);
    assert!(r.lost.is_none(), "{:?}", r.lost);
    assert_eq!(r.kp_error, None);
}

#[test]
fn moving_a_keypoint_along_its_ray_leaves_the_residual_alone() {
    // The residual counts pixels at the hand's depth, not at the keypoint's: a hand moved towards
    // the camera along its rays gains nothing, so E_kp exerts no pull on the depth.
    let intr = Intrinsics {
        fx: 600.0,
        fy: 610.0,
        cx: 320.0,
        cy: 240.0,
        width: 640,
        height: 480,
    };
    let k = [0.03, -0.02, 0.5];
    let l = [350.0, 200.0];
    let (r, m) = residual(k, l, &intr, 0.5).expect("in front");
    for s in [0.5, 0.8, 1.5] {
        let (rs, _) = residual(k.map(|c| s * c), l, &intr, 0.5).expect("in front");
        assert!(
            (rs[0] - r[0]).abs() < 1e-12 && (rs[1] - r[1]).abs() < 1e-12,
            "{s}: {rs:?} vs {r:?}"
        );
    }
    // And M is the residual's derivative (central differences).
    for a in 0..3 {
        let h = 1e-6;
        let (mut kp, mut km) = (k, k);
        kp[a] += h;
        km[a] -= h;
        let (rp, _) = residual(kp, l, &intr, 0.5).expect("in front");
        let (rm, _) = residual(km, l, &intr, 0.5).expect("in front");
        for b in 0..2 {
            let fd = (rp[b] - rm[b]) / (2.0 * h);
            assert!((fd - m[b][a]).abs() < 1e-6, "d r{b}/d k{a}: {fd} vs {}", m[b][a]);
        }
    }
}

#[test]
fn free_space_pushes_only_keypoints_in_front_of_the_surface_with_an_exact_gradient() {
    let mut model = builtin_hand(Side::Right);
    model.posedirs.iter_mut().for_each(|x| *x = 0.0);
    let ctx = HandContext::new(&model).expect("model");
    let intr = Intrinsics::default_vga();
    let truth = bent_pose();
    let x = perturbed(&truth, 0.3);
    let at_x = keypoints(&ctx, &x);
    let l = landmarks_of(&keypoints(&ctx, &truth), &intr, 0.8, |_| [0.0; 2]);
    // A surface 2 cm behind every third keypoint (free space already), 1.5 cm in front of the
    // others but the last, which has none measured.
    let mut nearest = [0.0f32; NUM_KEYPOINTS];
    for (j, k) in at_x.iter().enumerate().take(NUM_KEYPOINTS - 1) {
        nearest[j] = (k[2] + if j % 3 == 0 { -0.02 } else { 0.015 }) as f32;
    }
    let in_front = (0..NUM_KEYPOINTS - 1).filter(|j| j % 3 != 0).count();
    let cfg = EnergyConfig {
        shape_prior: 0.0,
        limits: 0.0,
        w_kp: 0.0,
        w_free_space: 1000.0,
        ..EnergyConfig::default()
    };
    // E_fs rides on E_kp: with w_kp 0 there are no landmark terms at all.
    let reference = Reference::default();
    let data = FrameData {
        c3d: &[],
        active: &[],
        c2d: &[],
        intrinsics: Some(&intr),
        mask: None,
        landmarks: Some(LandmarkTargets {
            points: &l,
            depth: 0.5,
            nearest,
        }),
    };
    let mut ws = Workspace::default();
    let off = Energy {
        ctx: &ctx,
        cfg: &cfg,
        data,
        reference: &reference,
        lambda: 1.0,
    }
    .evaluate(&x, Derivatives::None, &mut ws)
    .expect("E");
    assert_eq!((off.terms.efs, off.terms.nfs), (0.0, 0));
    let cfg = EnergyConfig { w_kp: 1e-9, ..cfg };
    let e = Energy {
        ctx: &ctx,
        cfg: &cfg,
        data,
        reference: &reference,
        lambda: 1.0,
    };
    let ev = e.evaluate(&x, Derivatives::Gradient, &mut ws).expect("E");
    assert_eq!(ev.terms.nfs, in_front, "{:?}", ev.terms);
    assert!(ev.terms.efs > 0.0);
    assert_eq!(ev.energy, ev.terms.ekp + ev.terms.efs);
    let g = ev.gradient;
    let gnorm = g.iter().map(|a| a * a).sum::<f64>().sqrt();
    let v = x.to_vector();
    let h = 1e-7;
    for c in 0..NUM_PARAMS {
        let (mut vp, mut vm) = (v, v);
        vp[c] += h;
        vm[c] -= h;
        let at = |v: &[f64], ws: &mut Workspace| {
            let p = HandParams::from_vector(v).expect("Ω");
            e.evaluate(&p, Derivatives::None, ws).expect("E").energy
        };
        let fd = (at(&vp, &mut ws) - at(&vm, &mut ws)) / (2.0 * h);
        let err = (fd - g[c]).abs() / fd.abs().max(1e-3 * gnorm);
        assert!(
            err < 1e-4,
            "column {c}: analytic {} vs finite difference {fd}",
            g[c]
        );
    }
    // Moving the hand 3 cm away from the camera clears every keypoint of the surface.
    let away = HandParams {
        trans: [x.trans[0], x.trans[1], x.trans[2] + 0.03],
        ..x
    };
    let ev = e.evaluate(&away, Derivatives::None, &mut ws).expect("E");
    assert_eq!((ev.terms.efs, ev.terms.nfs), (0.0, 0));
}
