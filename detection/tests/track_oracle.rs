//! The `oracle` detector: exact ground truth when clean; each corruption is deterministic per seed
//! and does what it says (fractions measured); no visible hand gives an empty `Hands`.

#[path = "../../tracking/tests/front_common/mod.rs"]
mod front_common;

use front_common::{scene, truth_detection};
use sharpy_detection::oracle::{Corruption, detect};
use sharpy_geometry::Image;
use sharpy_hand::segments::{label_finger, label_segment};
use sharpy_hand::{CorrespondenceSpace, PerSide, Side};
use sharpy_messages::{DetectedHand, Frame, GroundTruth};

/// The scene has only a right hand: the left space is never read.
fn spaces(s: &front_common::Scene) -> PerSide<CorrespondenceSpace> {
    PerSide::new(s.space.clone(), s.space.clone())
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
        smooth: 1.5,
        smooth_scale: 2,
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

/// A 640×480 frame whose "hand" is the rectangle [x0, x1) × [y0, y1), F given per pixel.
fn block_frame(x0: u32, x1: u32, y0: u32, y1: u32, f: impl Fn(u32, u32) -> [f32; 3]) -> Frame {
    let intr = sharpy_geometry::Intrinsics::default_vga();
    let (w, h) = (intr.width, intr.height);
    let on = |x: u32, y: u32| x >= x0 && x < x1 && y >= y0 && y < y1;
    Frame {
        index: 3,
        timestamp_ns: 0,
        intrinsics: intr,
        color: Image::new(w, h, [0u8; 3]),
        depth: Image::new(w, h, 500u16),
        ground_truth: Some(GroundTruth {
            hands: vec![
                scene(Side::Right)
                    .frame
                    .ground_truth
                    .expect("truth")
                    .hands
                    .remove(0),
            ],
            hand_index: Some(Image::from_fn(w, h, |x, y| u8::from(on(x, y)))),
            correspondence: Some(Image::from_fn(
                w,
                h,
                |x, y| if on(x, y) { f(x, y) } else { [0.0; 3] },
            )),
        }),
    }
}

fn detect_one(frame: &Frame, c: Corruption) -> DetectedHand {
    let spaces = PerSide::from_fn(|s| {
        CorrespondenceSpace::new(&sharpy_hand::builtin::builtin_hand(s)).expect("space")
    });
    let mut d = detect(frame, &spaces, &c, 50);
    assert_eq!(d.len(), 1);
    d.remove(0)
}

fn smoothing(smooth: f32, smooth_scale: u32) -> Corruption {
    Corruption {
        smooth,
        smooth_scale,
        ..Default::default()
    }
}

#[test]
fn smoothing_is_mask_normalised_no_background_bleeds_in() {
    // A constant F stays exactly constant up to the mask's edge, and the mask is untouched.
    let c = [0.3, 0.6, 0.9];
    let frame = block_frame(101, 171, 203, 260, |_, _| c);
    let clean = detect_one(&frame, Corruption::default());
    for corruption in [smoothing(3.0, 1), smoothing(0.0, 4), smoothing(2.0, 3)] {
        let d = detect_one(&frame, corruption);
        assert_eq!(d.bbox, clean.bbox);
        assert_eq!(d.mask, clean.mask);
        for (x, y, f) in d.correspondence.pixels() {
            for k in 0..3 {
                assert!((f[k] - c[k]).abs() < 1e-5, "{corruption:?} at {x},{y}: {f:?}");
            }
        }
    }
}

#[test]
fn smoothing_blends_a_colour_step_symmetrically_over_a_few_sigma() {
    // Two "fingers" touching at x = 140: hue 0.2 left, 0.6 right.
    let (a, b) = (0.2f32, 0.6f32);
    let frame = block_frame(100, 180, 200, 260, |x, _| [if x < 140 { a } else { b }, 0.5, 0.5]);
    let sigma = 2.0;
    let d = detect_one(&frame, smoothing(sigma, 1));
    let hue = |x: u32| d.correspondence.get(x - d.bbox.x0, 230 - d.bbox.y0).expect("F")[0];
    // Symmetric about the step: h(139 − k) + h(140 + k) = a + b.
    for k in 0..10 {
        assert!((hue(139 - k) + hue(140 + k) - (a + b)).abs() < 1e-5, "k {k}");
    }
    // Monotone across the step, half a pixel from it Φ(0.5/σ) of the way, untouched beyond 3σ.
    assert!((140..150).all(|x| hue(x) <= hue(x + 1) + 1e-6));
    let phi = 0.5987; // Φ(0.25)
    assert!(
        (hue(140) - (a + (b - a) * phi)).abs() < 0.01,
        "h(140) = {}",
        hue(140)
    );
    assert!((hue(147) - b).abs() < 1e-6 && (hue(132) - a).abs() < 1e-6);
    // Channels that do not change across the step stay put.
    assert!(
        d.correspondence
            .pixels()
            .all(|(_, _, f)| (f[1] - 0.5).abs() < 1e-5)
    );

    // The low-resolution head: the step spreads over about one block on each side.
    let d = detect_one(&frame, smoothing(0.0, 4));
    let hue = |x: u32| d.correspondence.get(x - d.bbox.x0, 230 - d.bbox.y0).expect("F")[0];
    assert!((hue(139) + hue(140) - (a + b)).abs() < 1e-5);
    assert!(hue(139) > a + 0.05 && hue(140) < b - 0.05);
    assert!((hue(133) - a).abs() < 1e-6 && (hue(146) - b).abs() < 1e-6);
}

#[test]
fn smoothing_on_a_rendered_hand_stays_within_the_colours_it_mixes() {
    let s = scene(Side::Right);
    let t = truth_detection(&s);
    let mut last = 0.0;
    for sigma in [1.0, 3.0] {
        let (mut moved, mut n) = (0.0f64, 0u32);
        let d = run(&s.frame, &s, smoothing(sigma, 1));
        assert_eq!(d.mask, t.mask);
        assert_eq!(d, run(&s.frame, &s, smoothing(sigma, 1)), "deterministic");
        for (x, y, &m) in t.mask.pixels() {
            let (f0, f1) = (
                t.correspondence.get(x, y).expect("F"),
                d.correspondence.get(x, y).expect("F"),
            );
            if m > 0 {
                assert!(f1.iter().all(|c| (0.0..=1.0).contains(c)));
                moved += f64::from((f1[0] - f0[0]).abs());
                n += 1;
            } else {
                assert_eq!(*f1, [0.0; 3]);
            }
        }
        // More blur, larger mean hue change.
        let mean = moved / f64::from(n);
        assert!(mean > last, "σ {sigma}: mean hue change {mean}");
        last = mean;
    }
}
