//! The `oracle` detector: exact ground truth when clean; each corruption is deterministic per seed
//! and does what it says (fractions measured); no visible hand gives an empty `Hands`.

#[path = "../../tracking/tests/front_common/mod.rs"]
mod front_common;

use front_common::{scene, truth_detection};
use sharpy_hand::segments::{label_finger, label_segment};
use sharpy_hand::{CorrespondenceSpace, Side};
use sharpy_messages::{DetectedHand, Frame};
use sharpy_nodes::detect::oracle::{Corruption, detect};

fn spaces(s: &front_common::Scene) -> Vec<(Side, CorrespondenceSpace)> {
    vec![(Side::Right, s.space.clone())]
}

fn run(frame: &Frame, s: &front_common::Scene, c: Corruption) -> DetectedHand {
    let mut d = detect(frame, &spaces(s), &c, 50);
    assert_eq!(d.len(), 1);
    d.remove(0)
}

/// F and mask of a detection at a frame pixel (mask 0 outside the box).
fn at(d: &DetectedHand, x: u32, y: u32) -> (u8, [f32; 3]) {
    if !d.bbox.contains(x, y) {
        return (0, [0.0; 3]);
    }
    let (u, v) = (x - d.bbox.x0, y - d.bbox.y0);
    (
        *d.mask.get(u, v).unwrap_or(&0),
        *d.correspondence.get(u, v).unwrap_or(&[0.0; 3]),
    )
}

#[test]
fn clean_oracle_is_the_ground_truth() {
    let s = scene(Side::Right);
    let d = run(&s.frame, &s, Corruption::default());
    let t = truth_detection(&s);
    assert_eq!(d.bbox, t.bbox);
    assert_eq!(d.mask, t.mask);
    assert_eq!(d.correspondence, t.correspondence);
    assert_eq!(d.side, Side::Right);
}

#[test]
fn no_visible_hand_gives_no_detection() {
    let mut s = scene(Side::Right);
    let gt = s.frame.ground_truth.as_mut().expect("truth");
    gt.hand_index.as_mut().expect("index").fill(0);
    assert!(detect(&s.frame, &spaces(&s), &Corruption::default(), 50).is_empty());
    s.frame.ground_truth = None;
    assert!(detect(&s.frame, &spaces(&s), &Corruption::default(), 50).is_empty());
}

fn all_on(seed: u64) -> Corruption {
    Corruption {
        f_noise: 0.02,
        edge_blur: 2.0,
        mislabel: 0.1,
        dropout: 0.05,
        dropout_blobs: 3,
        false_pixels: 0.02,
        false_margin: 12,
        seed,
    }
}

#[test]
fn corruptions_are_deterministic_per_seed() {
    let s = scene(Side::Right);
    let a = run(&s.frame, &s, all_on(7));
    let b = run(&s.frame, &s, all_on(7));
    assert_eq!(a, b);
    let c = run(&s.frame, &s, all_on(8));
    assert_ne!(a, c);
    // Another frame index draws another stream.
    let mut f2 = s.frame.clone();
    f2.index = 1;
    assert_ne!(run(&f2, &s, all_on(7)).correspondence, a.correspondence);
}

#[test]
fn mislabel_moves_the_stated_fraction_of_finger_pixels_to_a_neighbour() {
    let s = scene(Side::Right);
    let t = truth_detection(&s);
    for frac in [0.1f32, 0.3] {
        let d = run(
            &s.frame,
            &s,
            Corruption {
                mislabel: frac,
                seed: 3,
                ..Default::default()
            },
        );
        assert_eq!(d.mask, t.mask, "mislabel keeps the mask");
        let (mut finger_px, mut moved, mut to_non_neighbour) = (0u32, 0u32, 0u32);
        for (x, y, &m) in t.mask.pixels() {
            if m == 0 {
                continue;
            }
            let lt = s.space.label_of(*t.correspondence.get(x, y).expect("F"));
            if label_segment(lt) == 0 {
                continue;
            }
            finger_px += 1;
            let ld = s.space.label_of(*d.correspondence.get(x, y).expect("F"));
            if label_finger(ld) != label_finger(lt) {
                moved += 1;
                if label_finger(ld).abs_diff(label_finger(lt)) != 1 {
                    to_non_neighbour += 1;
                }
            }
        }
        let measured = moved as f32 / finger_px as f32;
        println!(
            "mislabel {frac}: measured {:.3} of {finger_px} finger pixels",
            measured
        );
        assert!((measured - frac).abs() < 0.02, "measured {measured} for {frac}");
        assert_eq!(to_non_neighbour, 0);
    }
}

#[test]
fn dropout_false_pixels_blur_and_noise_do_what_they_say() {
    let s = scene(Side::Right);
    let t = truth_detection(&s);
    let hand = t.mask.data().iter().filter(|&&m| m > 0).count() as f32;

    let d = run(
        &s.frame,
        &s,
        Corruption {
            dropout: 0.1,
            dropout_blobs: 2,
            seed: 1,
            ..Default::default()
        },
    );
    let kept = d.mask.data().iter().filter(|&&m| m > 0).count() as f32;
    assert!(
        ((hand - kept) / hand - 0.1).abs() < 0.005,
        "dropped {}",
        (hand - kept) / hand
    );

    let d = run(
        &s.frame,
        &s,
        Corruption {
            false_pixels: 0.05,
            false_margin: 10,
            seed: 1,
            ..Default::default()
        },
    );
    let (mut extra, mut far) = (0u32, 0u32);
    for y in d.bbox.y0..d.bbox.y1 {
        for x in d.bbox.x0..d.bbox.x1 {
            let truth_on = at(&t, x, y).0 > 0;
            if at(&d, x, y).0 > 0 && !truth_on {
                extra += 1;
                let near = (x.saturating_sub(10)..=x + 10)
                    .any(|xx| (y.saturating_sub(10)..=y + 10).any(|yy| at(&t, xx, yy).0 > 0));
                far += u32::from(!near);
            }
        }
    }
    assert!(
        (extra as f32 / hand - 0.05).abs() < 0.002,
        "false pixels {}",
        extra as f32 / hand
    );
    assert_eq!(far, 0, "spurious pixels stay within the margin");

    let d = run(
        &s.frame,
        &s,
        Corruption {
            edge_blur: 3.0,
            ..Default::default()
        },
    );
    let soft = d.mask.data().iter().filter(|&&m| m > 0 && m < 255).count();
    assert!(soft > 500, "soft silhouette pixels {soft}");
    assert!(d.bbox.width() > t.bbox.width(), "F bleeds outside");

    let sigma = 0.05;
    let d = run(
        &s.frame,
        &s,
        Corruption {
            f_noise: sigma,
            seed: 2,
            ..Default::default()
        },
    );
    let (mut sum2, mut n) = (0.0f64, 0u32);
    for (x, y, &m) in t.mask.pixels() {
        let (f0, f1) = (
            t.correspondence.get(x, y).expect("F"),
            d.correspondence.get(x, y).expect("F"),
        );
        // Channels away from the clamp at 0 and 1.
        if m > 0 && f0[1] > 0.2 && f0[1] < 0.8 {
            sum2 += ((f1[1] - f0[1]) as f64).powi(2);
            n += 1;
        }
    }
    let measured = (sum2 / n as f64).sqrt();
    assert!((measured - sigma as f64).abs() < 0.003, "noise σ {measured}");
}
