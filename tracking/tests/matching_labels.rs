//! d(F) per pixel on a rendered frame's ground-truth F agrees with the true segment labels, and
//! unusable F values are invalid rather than clamped into a segment.

mod front_common;

use front_common::{scene, truth_detection};
use sharpy_hand::Side;
use sharpy_messages::LabelledHand;
use sharpy_tracking::labels::{PixelFault, label_detection, label_of_pixel};

#[test]
fn labels_of_truth_f_agree_with_true_segments() {
    for side in [Side::Right, Side::Left] {
        let s = scene(side);
        let det = truth_detection(&s);
        let (lab, stats) = label_detection(&s.space, &det).expect("labels");
        let b = det.bbox;
        let (mut agree, mut on_triangle, mut boundary, mut total) = (0u32, 0u32, 0u32, 0u32);
        for (x, y, &l) in lab.labels.pixels() {
            if l == LabelledHand::INVALID {
                continue;
            }
            total += 1;
            if s.true_labels.get(x + b.x0, y + b.y0) == Some(&l) {
                agree += 1;
            }
            let tri = s.tri_labels.get(x + b.x0, y + b.y0).copied().unwrap_or([255; 3]);
            if tri.contains(&l) {
                on_triangle += 1;
            }
            if tri.iter().any(|&t| t != tri[0]) {
                boundary += 1;
            }
        }
        let pct = |n: u32| 100.0 * n as f64 / total as f64;
        println!(
            "{side:?}: {total} hand pixels; d(F) = label of the dominant vertex {:.2} %, = a label of the \
             visible triangle {:.2} % ({:.2} % of pixels lie on triangles spanning a segment boundary)",
            pct(agree),
            pct(on_triangle),
            pct(boundary)
        );
        let rate = on_triangle as f64 / total as f64;
        // Strict agreement with the dominant vertex is limited by the coarse palm triangles, whose
        // interpolated hue crosses a bin inside the triangle.
        assert!(
            agree as f64 / total as f64 >= 0.90,
            "dominant-vertex agreement {}",
            pct(agree)
        );
        assert!(total > 3000, "hand too small: {total}");
        assert_eq!(stats.labelled, total);
        assert_eq!(stats.mask_pixels, total, "truth F is always valid");
        assert_eq!(lab.pixels_per_label.iter().sum::<u32>(), total);
        assert!(rate >= 0.95, "agreement {rate}");
    }
}

#[test]
fn unusable_f_is_invalid() {
    let s = scene(Side::Right);
    assert_eq!(
        label_of_pixel(&s.space, [f32::NAN, 0.5, 0.5]),
        Err(PixelFault::NonFinite)
    );
    assert_eq!(
        label_of_pixel(&s.space, [0.5, f32::INFINITY, 0.5]),
        Err(PixelFault::NonFinite)
    );
    assert_eq!(
        label_of_pixel(&s.space, [0.5, 1.2, 0.5]),
        Err(PixelFault::OutOfRange)
    );
    assert_eq!(
        label_of_pixel(&s.space, [-0.1, 0.5, 0.5]),
        Err(PixelFault::OutOfRange)
    );
    assert!(label_of_pixel(&s.space, [0.5, 0.5, 0.5]).is_ok());

    let mut det = truth_detection(&s);
    let n = det.correspondence.len();
    // Corrupt a known number of mask pixels.
    let mut corrupted = 0;
    for i in (0..n).step_by(7) {
        if det.mask.data()[i] == 255 {
            det.correspondence.data_mut()[i] = if corrupted % 2 == 0 {
                [f32::NAN; 3]
            } else {
                [2.0, 0.5, 0.5]
            };
            corrupted += 1;
        }
    }
    let (lab, stats) = label_detection(&s.space, &det).expect("labels");
    assert_eq!(stats.non_finite + stats.out_of_range, corrupted);
    assert_eq!(stats.labelled + corrupted, stats.mask_pixels);
    assert_eq!(lab.pixels_per_label.iter().sum::<u32>(), stats.labelled);
    // Off-mask pixels are invalid whatever their F.
    let off = det
        .mask
        .data()
        .iter()
        .zip(lab.labels.data())
        .filter(|(m, l)| **m == 0 && **l != LabelledHand::INVALID);
    assert_eq!(off.count(), 0);
}

#[test]
fn mismatched_crops_are_errors() {
    let s = scene(Side::Right);
    let mut det = truth_detection(&s);
    det.bbox.x1 += 1;
    assert!(label_detection(&s.space, &det).is_err());
}
