//! The refine stage's fit on synthetic correspondences made from the model itself: LM recovers
//! the keypoints from a perturbed start, Adam and L-BFGS lower the energy, garbage is lost, and
//! repeated runs are bit-identical (on a fresh, a reused or a reserved workspace).

mod fit_common;

use fit_common::{Rng, bent_pose, keypoint_error, perturbed, scene};
use sharpy_messages::Match3d;
use sharpy_tracking::energy::{Energy, Reference, Robust, Workspace};
use sharpy_tracking::fit::{FitConfig, FitInput, Pairing, fit};
use sharpy_tracking::solver::Derivatives;
use sharpy_tracking::solver::SolverKind;

fn input<'a>(s: &'a fit_common::Scene, start: sharpy_hand::HandParams) -> FitInput<'a> {
    FitInput {
        data: s.data(),
        start,
        reference: Reference::default(),
        first_frame: true,
    }
}

#[test]
fn lm_recovers_keypoints_from_a_perturbed_start() {
    let s = scene(bent_pose(), 0.002, 3, 2, 1);
    assert!(s.c3d.len() > 800, "{} matches", s.c3d.len());
    let start = perturbed(&s.truth, 1.0);
    let before = keypoint_error(&s.ctx, &start, &s.keypoints);
    let mut ws = Workspace::default();
    let r = fit(&s.ctx, &input(&s, start), &FitConfig::default(), &mut ws).expect("fit");
    let after = keypoint_error(&s.ctx, &r.params, &s.keypoints);
    eprintln!(
        "LM: keypoint error {:.2} mm -> {:.3} mm in {} iterations ({} evaluations), E = {:.3e}, {:?}",
        before * 1e3,
        after * 1e3,
        r.iterations,
        r.evaluations,
        r.energy,
        r.terms
    );
    assert!(before > 0.01);
    assert!(after < 0.002, "mean keypoint error {:.2} mm", after * 1e3);
    assert!(r.lost.is_none(), "{:?}", r.lost);
    assert!(r.jaccard.is_some_and(|j| j > 0.9), "{:?}", r.jaccard);
}

#[test]
fn lm_without_e2d_also_converges() {
    let s = scene(bent_pose(), 0.002, 3, 2, 2);
    let start = perturbed(&s.truth, 0.7);
    let mut cfg = FitConfig::default();
    cfg.energy.e2d = false;
    let mut ws = Workspace::default();
    let r = fit(&s.ctx, &input(&s, start), &cfg, &mut ws).expect("fit");
    let after = keypoint_error(&s.ctx, &r.params, &s.keypoints);
    assert!(after < 0.003, "mean keypoint error {:.2} mm", after * 1e3);
    assert_eq!(r.terms.n2d, 0);
}

#[test]
fn adam_and_lbfgs_lower_the_energy() {
    let s = scene(bent_pose(), 0.002, 3, 2, 3);
    let start = perturbed(&s.truth, 0.5);
    let reference = Reference::default();
    let cfg0 = FitConfig::default();
    let e = Energy {
        ctx: &s.ctx,
        cfg: &cfg0.energy,
        data: s.data(),
        reference: &reference,
        lambda: 1.0,
    };
    let mut ws = Workspace::default();
    let e0 = e
        .evaluate(&start, Derivatives::None, &mut ws)
        .expect("energy")
        .energy;
    for (solver, iters) in [(SolverKind::Adam, 100), (SolverKind::Lbfgs, 30)] {
        let cfg = FitConfig {
            solver,
            max_iterations: iters,
            t_3d: 0.0,
            ..FitConfig::default()
        };
        let r = fit(&s.ctx, &input(&s, start), &cfg, &mut ws).expect("fit");
        let e1 = e
            .evaluate(&r.params, Derivatives::None, &mut ws)
            .expect("energy")
            .energy;
        let err = keypoint_error(&s.ctx, &r.params, &s.keypoints);
        eprintln!(
            "{solver:?}: E {e0:.4e} -> {e1:.4e} in {} iterations, keypoints {:.2} mm",
            r.iterations,
            err * 1e3
        );
        assert!(e1 < 0.5 * e0, "{solver:?}: {e0} -> {e1}");
    }
}

#[test]
fn garbage_matches_are_declared_lost() {
    let s = scene(bent_pose(), 0.002, 3, 2, 4);
    let mut rng = Rng(99);
    // Every point is thrown 5–15 cm off in a random direction; vertices shuffled.
    let garbage: Vec<Match3d> = s
        .c3d
        .iter()
        .map(|m| {
            let mut g = *m;
            for k in 0..3 {
                g.point[k] += (0.1 * (rng.uniform() - 0.5)) as f32;
            }
            g.vertex = (rng.next_u64() % s.ctx.num_vertices() as u64) as u32;
            g
        })
        .collect();
    let data = sharpy_tracking::energy::FrameData {
        c3d: &garbage,
        ..s.data()
    };
    let inp = FitInput {
        data,
        start: s.truth,
        reference: Reference::default(),
        first_frame: false,
    };
    let mut ws = Workspace::default();
    let r = fit(&s.ctx, &inp, &FitConfig::default(), &mut ws).expect("fit");
    eprintln!("garbage: {:?}, rms {:.1} mm", r.lost, r.rms * 1e3);
    assert!(r.lost.is_some());
    // Too few matches is lost as well.
    let few = FitInput {
        data: sharpy_tracking::energy::FrameData {
            c3d: &s.c3d[..10],
            ..s.data()
        },
        ..inp
    };
    let r = fit(&s.ctx, &few, &FitConfig::default(), &mut ws).expect("fit");
    assert!(
        matches!(r.lost, Some(sharpy_tracking::fit::LostReason::TooFewMatches(_))),
        "{:?}",
        r.lost
    );
}

#[test]
fn closest_pairs_undo_correspondences_on_the_far_side_of_the_hand() {
    let s = scene(bent_pose(), 0.001, 3, 2, 6);
    // A detector's mistake on real skin: every point matched to the far side of the hand (the
    // nearest vertex of the true pose that faces away from the camera), which the predicted pairs
    // then pull onto the observed surface.
    let mut skin = s.ctx.skinner.output();
    s.ctx.skinner.forward_hand(&s.truth, &mut skin).expect("pose");
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let far: Vec<u32> = (0..skin.vertices.len() as u32)
        .filter(|&i| dot(skin.vertices[i as usize], skin.normals[i as usize]) > 0.0)
        .collect();
    let dist2 = |v: [f64; 3], p: [f32; 3]| (0..3).map(|k| (v[k] - p[k] as f64).powi(2)).sum::<f64>();
    let far_side: Vec<Match3d> = s
        .c3d
        .iter()
        .map(|m| {
            let nearest = far.iter().copied().min_by(|&a, &b| {
                dist2(skin.vertices[a as usize], m.point)
                    .total_cmp(&dist2(skin.vertices[b as usize], m.point))
            });
            Match3d {
                vertex: nearest.unwrap_or(m.vertex),
                ..*m
            }
        })
        .collect();
    let inp = FitInput {
        data: sharpy_tracking::energy::FrameData {
            c3d: &far_side,
            ..s.data()
        },
        ..input(&s, perturbed(&s.truth, 0.3))
    };
    let error_with = |pairing| {
        let mut cfg = FitConfig {
            pairing,
            ..FitConfig::default()
        };
        // Only the 3D pairs say where the hand is (E2d's colours are the true ones); the loss of
        // the real-frame graphs.
        cfg.energy.e2d = false;
        cfg.energy.point_to_plane = 1.0;
        cfg.energy.robust = Robust::GemanMcClure(0.01);
        let r = fit(&s.ctx, &inp, &cfg, &mut Workspace::default()).expect("fit");
        keypoint_error(&s.ctx, &r.params, &s.keypoints)
    };
    let (predicted, closest) = (error_with(Pairing::Predicted), error_with(Pairing::Closest));
    eprintln!(
        "far-side matches: keypoint error {:.1} mm predicted, {:.1} mm closest",
        predicted * 1e3,
        closest * 1e3
    );
    assert!(predicted > 0.01, "predicted pairs: {:.1} mm", predicted * 1e3);
    assert!(
        closest < 0.6 * predicted,
        "closest pairs: {:.1} mm",
        closest * 1e3
    );
}

#[test]
fn repeated_fits_are_bit_identical() {
    let s = scene(bent_pose(), 0.002, 3, 2, 5);
    let start = perturbed(&s.truth, 1.0);
    let run = || {
        let mut ws = Workspace::default();
        fit(&s.ctx, &input(&s, start), &FitConfig::default(), &mut ws).expect("fit")
    };
    let (a, b) = (run(), run());
    assert_eq!(
        a.params.to_vector().map(f64::to_bits),
        b.params.to_vector().map(f64::to_bits)
    );
    assert_eq!(a.energy.to_bits(), b.energy.to_bits());
    assert_eq!(a.iterations, b.iterations);
    // A reused workspace gives the same bits too.
    let mut ws = Workspace::default();
    let _ = fit(
        &s.ctx,
        &input(&s, perturbed(&s.truth, 0.3)),
        &FitConfig::default(),
        &mut ws,
    );
    let c = fit(&s.ctx, &input(&s, start), &FitConfig::default(), &mut ws).expect("fit");
    assert_eq!(
        a.params.to_vector().map(f64::to_bits),
        c.params.to_vector().map(f64::to_bits)
    );
    // And one sized at start for the frame (what the refine node does for both sides).
    let mut ws = Workspace::default();
    ws.reserve(&s.ctx, s.intr.width, s.intr.height).expect("reserve");
    let d = fit(&s.ctx, &input(&s, start), &FitConfig::default(), &mut ws).expect("fit");
    assert_eq!(
        a.params.to_vector().map(f64::to_bits),
        d.params.to_vector().map(f64::to_bits)
    );
    assert_eq!(a.energy.to_bits(), d.energy.to_bits());
}
