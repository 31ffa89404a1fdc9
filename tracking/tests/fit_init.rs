//! The initialise stage: from the flat rest pose, Procrustes + the PCA-space fit recover R and t
//! of a moderately bent hand within a few degrees and millimetres.

mod fit_common;

use fit_common::{bent_pose, keypoint_error, scene};
use sharpy_core::vec3::{mat_mul, transpose};
use sharpy_hand::PosePrior;
use sharpy_hand::rotation::{log_rotation, rodrigues};
use sharpy_hand::segments::label_segment;
use sharpy_tracking::energy::Workspace;
use sharpy_tracking::init::{InitConfig, initialize, rigid_start};

fn angle_between(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = mat_mul(&rodrigues(a), &transpose(&rodrigues(b)));
    let w = log_rotation(&d);
    (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt()
}

#[test]
fn initialisation_recovers_rotation_and_translation() {
    let s = scene(bent_pose(), 0.002, 6, 6, 11);
    let prior = PosePrior::builtin();
    let mut ws = Workspace::default();
    let betas = [0.0; 10];
    let (rigid, rms) = rigid_start(&s.ctx, &s.c3d, &betas, 20, &mut ws).expect("rigid");
    let r = initialize(&s.ctx, &prior, &s.c3d, &betas, &InitConfig::default(), &mut ws).expect("init");
    let rot_err = angle_between(r.params.rot, s.truth.rot).to_degrees();
    let trans_err: f64 = (0..3)
        .map(|k| (r.params.trans[k] - s.truth.trans[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let kp = keypoint_error(&s.ctx, &r.params, &s.keypoints);
    eprintln!(
        "rigid: {:.2}° (rms {:.1} mm); after PCA ({} it): {rot_err:.2}°, t {:.2} mm, keypoints {:.1} mm",
        angle_between(rigid.rot, s.truth.rot).to_degrees(),
        rms * 1e3,
        r.iterations,
        trans_err * 1e3,
        kp * 1e3
    );
    assert!(rot_err < 5.0, "rotation off by {rot_err:.2}°");
    assert!(trans_err < 0.005, "translation off by {:.1} mm", trans_err * 1e3);
    assert!(kp < 0.015, "keypoints off by {:.1} mm", kp * 1e3);
}

#[test]
fn initialisation_is_deterministic_and_rejects_too_few_pairs() {
    let s = scene(bent_pose(), 0.002, 6, 6, 12);
    let prior = PosePrior::builtin();
    let run = || {
        let mut ws = Workspace::default();
        initialize(
            &s.ctx,
            &prior,
            &s.c3d,
            &[0.0; 10],
            &InitConfig::default(),
            &mut ws,
        )
        .expect("init")
    };
    let (a, b) = (run(), run());
    assert_eq!(
        a.params.to_vector().map(f64::to_bits),
        b.params.to_vector().map(f64::to_bits)
    );
    let mut ws = Workspace::default();
    assert!(
        initialize(
            &s.ctx,
            &prior,
            &s.c3d[..2],
            &[0.0; 10],
            &InitConfig::default(),
            &mut ws
        )
        .is_err()
    );
}

#[test]
fn a_degenerate_palm_falls_back_to_all_the_pairs() {
    let mut s = scene(bent_pose(), 0.002, 6, 6, 13);
    let labels = s.ctx.labels.clone();
    let is_palm = |v: u32| labels.get(v as usize).is_some_and(|&l| label_segment(l) == 0);
    let first = s
        .c3d
        .iter()
        .find(|m| is_palm(m.vertex))
        .copied()
        .expect("palm matches");
    // Every palm pixel read as the same vertex (a collapsed correspondence map): the palm-only
    // Procrustes has nothing to turn.
    let mut collapsed = 0;
    for m in s.c3d.iter_mut().filter(|m| is_palm(m.vertex)) {
        m.vertex = first.vertex;
        m.point = first.point;
        collapsed += 1;
    }
    assert!(
        collapsed >= 20,
        "enough palm pairs for the palm-only Procrustes ({collapsed})"
    );
    let mut ws = Workspace::default();
    let r = initialize(
        &s.ctx,
        &PosePrior::builtin(),
        &s.c3d,
        &[0.0; 10],
        &InitConfig::default(),
        &mut ws,
    )
    .expect("all the pairs fix the pose");
    let kp = keypoint_error(&s.ctx, &r.params, &s.keypoints);
    assert!(kp < 0.015, "keypoints off by {:.1} mm", kp * 1e3);
}
