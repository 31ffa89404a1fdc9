//! The anatomical pose: θ ↔ 45-D axis-angle round trips, the projection of arbitrary poses, the
//! meaning of the signs (flexion toward the palm) and mirror symmetry between hands.

mod common;

use common::{Rng, synthetic_hand};
use sharpy_hand::anatomical::{
    ANATOMICAL_JOINT, ANATOMICAL_LIMITS, ANATOMICAL_NAMES, AnatomicalAxes, JOINT_PARAMS, clamp_to_limits,
};
use sharpy_hand::model::Side;
use sharpy_hand::pose::HandParams;
use sharpy_hand::skinning::Skinner;

fn random_theta(rng: &mut Rng) -> [f64; 23] {
    let mut t = [0.0; 23];
    for (x, (lo, hi)) in t.iter_mut().zip(ANATOMICAL_LIMITS) {
        *x = rng.range(lo, hi);
    }
    t
}

#[test]
fn tables_are_consistent() {
    for (j, params) in JOINT_PARAMS.iter().enumerate() {
        for &i in params.iter() {
            assert_eq!(ANATOMICAL_JOINT[i], j, "{}", ANATOMICAL_NAMES[i]);
        }
    }
    assert_eq!(JOINT_PARAMS.iter().map(|p| p.len()).sum::<usize>(), 23);
    assert!(ANATOMICAL_LIMITS.iter().all(|(lo, hi)| lo < hi));
}

#[test]
fn theta_to_axis_angle_and_back_is_exact() {
    let mut rng = Rng(1);
    for side in [Side::Right, Side::Left] {
        let model = synthetic_hand(side, 4, false, 2);
        let axes = AnatomicalAxes::from_model(&model, &[0.2; 10]).expect("axes");
        for _ in 0..50 {
            let theta = random_theta(&mut rng);
            let back = axes.from_axis_angle(&axes.to_axis_angle(&theta));
            for i in 0..23 {
                assert!(
                    (back[i] - theta[i]).abs() < 1e-9,
                    "{}: {} vs {}",
                    ANATOMICAL_NAMES[i],
                    back[i],
                    theta[i]
                );
            }
        }
    }
}

#[test]
fn projection_of_arbitrary_poses_is_idempotent_and_keeps_hinge_angles() {
    let model = synthetic_hand(Side::Right, 4, false, 2);
    let axes = AnatomicalAxes::from_model(&model, &[0.0; 10]).expect("axes");
    let mut rng = Rng(3);
    for _ in 0..50 {
        let mut pose = [0.0; 45];
        pose.iter_mut().for_each(|x| *x = rng.range(-0.8, 0.8));
        let theta = axes.from_axis_angle(&pose);
        let again = axes.from_axis_angle(&axes.to_axis_angle(&theta));
        for i in 0..23 {
            assert!((again[i] - theta[i]).abs() < 1e-9);
        }
    }
    // A pure hinge rotation plus a small off-axis part keeps (about) its hinge angle.
    let mut theta = [0.0; 23];
    theta[2] = 1.0;
    let mut pose = axes.to_axis_angle(&theta);
    pose[3] += 0.01;
    let back = axes.from_axis_angle(&pose);
    assert!((back[2] - 1.0).abs() < 0.02);
}

#[test]
fn positive_bend_is_flexion_toward_the_palm() {
    for side in [Side::Right, Side::Left] {
        let model = synthetic_hand(side, 4, false, 2);
        let s = Skinner::new(&model).expect("valid model");
        let mut out = s.output();
        s.forward_hand(&HandParams::default(), &mut out).expect("axes");
        let rest = out.keypoints;
        for (i, kp) in [(0usize, 8usize), (4, 12), (8, 16), (12, 20), (19, 4)] {
            let mut p = HandParams::default();
            p.theta[i] = 0.8;
            s.forward_hand(&p, &mut out).expect("axes");
            assert!(
                out.keypoints[kp][1] < rest[kp][1] - 0.01,
                "{side:?} {}",
                ANATOMICAL_NAMES[i]
            );
        }
    }
}

#[test]
fn same_theta_gives_mirror_image_poses_on_both_hands() {
    let right = synthetic_hand(Side::Right, 6, false, 4);
    let left = synthetic_hand(Side::Left, 6, false, 4);
    let (sr, sl) = (
        Skinner::new(&right).expect("right"),
        Skinner::new(&left).expect("left"),
    );
    let (mut or, mut ol) = (sr.output(), sl.output());
    let mut rng = Rng(8);
    for _ in 0..5 {
        let p = HandParams {
            theta: random_theta(&mut rng),
            betas: [0.5; 10],
            ..HandParams::default()
        };
        sr.forward_hand(&p, &mut or).expect("axes");
        sl.forward_hand(&p, &mut ol).expect("axes");
        for (a, b) in or.vertices.iter().zip(&ol.vertices) {
            assert!(
                (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12 && (a[2] + b[2]).abs() < 1e-12
            );
        }
    }
}

#[test]
fn clamping_respects_limits() {
    let mut t = [10.0; 23];
    clamp_to_limits(&mut t);
    for (x, (_, hi)) in t.iter().zip(ANATOMICAL_LIMITS) {
        assert_eq!(*x, hi);
    }
}
