//! The learned detector on tiny ONNX fixtures made by `tools/make_detector_fixtures.py`: the dense
//! model finds a painted blob (box, side, mask, F), the tracking crop maps boxes back to the full
//! frame and matches the training recipe, the side memory keeps a tracked hand's side, and models
//! that break the contract are refused. The `network` node itself: `nodes/tests/network_node.rs`.

use sharpy_detection::network::decode::DecodeConfig;
use sharpy_detection::network::decode::Roi;
use sharpy_detection::network::model::{ModelError, NetworkModel};
use sharpy_detection::network::{
    DEFAULT_ROI_MARGIN, NetworkDetector, NetworkError, SideMemory, depth_plane, roi_for,
};
use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{BBox, DetectedHand, Hands};
use std::path::Path;

mod painted_common;
use painted_common::{bbox, close, filled, fixture, painted};

/// The node's default tracking-crop margin, as the detector takes it.
const MARGIN: f32 = DEFAULT_ROI_MARGIN as f32;

/// No depth: the RGB fixtures ignore it.
fn no_depth() -> Image<u16> {
    Image::new(0, 0, 0)
}

fn mask_iou(h: &DetectedHand, truth: BBox) -> f32 {
    let (mut inter, mut count) = (0u32, 0u32);
    for (x, y, &m) in h.mask.pixels() {
        if m == 255 {
            count += 1;
            if truth.contains(h.bbox.x0 + x, h.bbox.y0 + y) {
                inter += 1;
            }
        }
    }
    let area = truth.width() * truth.height();
    inter as f32 / (count + area - inter) as f32
}

#[test]
fn rgbd_model_reads_the_depth_plane() {
    let det = NetworkDetector::load(
        &fixture("detector_rgbd.onnx"),
        160,
        120,
        DecodeConfig::default(),
        MARGIN,
    )
    .expect("load");
    assert!(det.takes_depth());
    // A flat grey scene at 1 m with a box 20 cm in front of it: the fixture calls everything nearer
    // than the median depth a left hand; colour carries nothing.
    let near = BBox {
        x0: 100,
        y0: 80,
        x1: 180,
        y1: 160,
    };
    let depth = Image::from_fn(320, 240, |x, y| if near.contains(x, y) { 800u16 } else { 1000 });
    let (hands, _) = det.detect(&painted(&[]), &depth, None).expect("detect");
    assert_eq!(hands.len(), 1, "{hands:?}");
    assert_eq!(hands[0].side, Side::Left);
    assert!(close(hands[0].bbox, near, 2), "{:?} vs {near:?}", hands[0].bbox);
    assert!(mask_iou(&hands[0], near) > 0.9);
    // Without depth registered to colour the RGB-D model cannot run: a clear error, not a guess.
    let err = det
        .detect(&painted(&[]), &no_depth(), None)
        .expect_err("no depth");
    assert!(matches!(err, NetworkError::DepthNotRegistered { .. }), "{err}");
    let err = err.to_string();
    assert!(
        err.contains("registered to colour") && err.contains("0x0"),
        "{err}"
    );
}

#[test]
fn depth_plane_is_relative_to_the_median_and_clipped() {
    // 4x2 frame (mm): one pixel unmeasured; the 7 measured values sorted are
    // 500 900 1000 1000 1000 1100 3000, so the upper median (element 3) is 1000 mm.
    let mm = [[1000u16, 1000, 900, 0], [500, 1100, 3000, 1000]];
    let depth = Image::from_fn(4, 2, |x, y| mm[y as usize][x as usize]);
    let full = Roi {
        x0: 0.0,
        y0: 0.0,
        width: 4.0,
        height: 2.0,
    };
    let plane = depth_plane(&depth, &full, 4, 2);
    let want = [0.0, 0.0, -0.4, 0.0, -2.0, 0.4, 4.0, 0.0];
    for (k, (p, w)) in plane.iter().zip(want).enumerate() {
        assert!((p - w).abs() < 1e-5, "cell {k}: {p} vs {w}");
    }
    // Half the resolution: nearest samples at the floor of each cell centre (x = 1, 3; y = 1).
    let half = depth_plane(&depth, &full, 2, 1);
    assert_eq!(half.len(), 2);
    // Samples 1100 and 1000 mm; median (element 1 of 2) 1100.
    assert!(
        (half[0] - 0.0).abs() < 1e-5 && (half[1] + 0.4).abs() < 1e-5,
        "{half:?}"
    );
    // No measurement at all: zeros.
    assert!(
        depth_plane(&Image::new(4, 2, 0), &full, 4, 2)
            .iter()
            .all(|&v| v == 0.0)
    );
}

#[test]
fn dense_model_finds_the_painted_hands() {
    let det = NetworkDetector::load(
        &fixture("detector_dense.onnx"),
        160,
        120,
        DecodeConfig::default(),
        MARGIN,
    )
    .expect("load");
    let left = BBox {
        x0: 40,
        y0: 60,
        x1: 100,
        y1: 140,
    };
    let right = BBox {
        x0: 200,
        y0: 30,
        x1: 260,
        y1: 90,
    };
    let img = painted(&[(left, [255, 0, 0]), (right, [0, 255, 0])]);
    let (hands, roi) = det.detect(&img, &no_depth(), None).expect("detect");
    assert_eq!(
        (roi.width, roi.height),
        (320.0, 240.0),
        "full frame without previous hands"
    );
    assert_eq!(hands.len(), 2, "{hands:?}");
    assert_eq!(hands[0].side, Side::Left);
    assert_eq!(hands[1].side, Side::Right);
    assert!(close(hands[0].bbox, left, 2), "{:?} vs {left:?}", hands[0].bbox);
    assert!(close(hands[1].bbox, right, 2), "{:?} vs {right:?}", hands[1].bbox);
    assert!(mask_iou(&hands[0], left) > 0.9);
    assert!(mask_iou(&hands[1], right) > 0.9);
    assert!(hands.iter().all(|h| h.score > 0.5 && h.score <= 1.0));
    // F is the image itself in this model: red inside the left hand's mask, away from its edge.
    let c = hands[0].correspondence.get(30, 40).copied().unwrap_or_default();
    assert!((c[0] - 1.0).abs() < 1e-3 && c[1] < 1e-3 && c[2] < 1e-3, "{c:?}");
    assert_eq!(
        hands[0].mask.size(),
        (hands[0].bbox.width(), hands[0].bbox.height())
    );
    // No hand: nothing.
    let (none, _) = det.detect(&painted(&[]), &no_depth(), None).expect("detect");
    assert!(none.is_empty());
}

#[test]
fn roi_crop_maps_boxes_back_to_the_frame() {
    // A margin of a third of the previous box's longer side (60 px): 20 px.
    let det = NetworkDetector::load(
        &fixture("detector_dense.onnx"),
        64,
        48,
        DecodeConfig::default(),
        1.0 / 3.0,
    )
    .expect("load");
    let hand = BBox {
        x0: 200,
        y0: 150,
        x1: 240,
        y1: 200,
    };
    let img = painted(&[(hand, [255, 0, 0])]);
    let prev = Hands {
        frame: 0,
        hands: vec![DetectedHand {
            side: Side::Left,
            score: 1.0,
            bbox: BBox {
                x0: 195,
                y0: 145,
                x1: 245,
                y1: 205,
            },
            mask: Image::new(50, 60, 255),
            correspondence: Image::new(50, 60, [0.0; 3]),
            detector: None,
            landmarks: None,
        }],
    };
    let (hands, roi) = det.detect(&img, &no_depth(), Some(&prev)).expect("detect");
    // Union ± 20 px: 175..265 × 125..225 (90×100), widened to 4:3 → 134×100 around the centre.
    assert_eq!((roi.width, roi.height), (134.0, 100.0), "{roi:?}");
    assert_eq!((roi.x0, roi.y0), (153.0, 125.0), "{roi:?}");
    assert_eq!(hands.len(), 1);
    // At 64×48 on a 134×100 crop a network pixel is ~2.1 px of the frame.
    assert!(close(hands[0].bbox, hand, 3), "{:?} vs {hand:?}", hands[0].bbox);
    assert!(mask_iou(&hands[0], hand) > 0.85);
    // The same hand at full frame on 64×48 is coarser (5 px per network pixel) but still mapped back.
    let (full, _) = det.detect(&img, &no_depth(), None).expect("detect");
    assert!(close(full[0].bbox, hand, 5), "{:?}", full[0].bbox);
    // Crops near the border stay inside the frame.
    let edge = Hands {
        frame: 0,
        hands: vec![DetectedHand {
            bbox: BBox {
                x0: 300,
                y0: 220,
                x1: 320,
                y1: 240,
            },
            ..prev.hands[0].clone()
        }],
    };
    let r = roi_for(320, 240, Some(&edge), 1.0, (64, 48));
    assert!(
        r.x0 >= 0.0 && r.x0 + r.width <= 320.0 && r.y0 >= 0.0 && r.y0 + r.height <= 240.0,
        "{r:?}"
    );
    assert_eq!(
        roi_for(320, 240, Some(&Hands::default()), 1.0, (64, 48)).width,
        320.0,
        "lost: full frame"
    );
}

/// The tracking crop scales with the hand: the same scene at twice the frame size gives twice the
/// crop (the network sees the hand at one scale), and a crop never shrinks below the input's size.
#[test]
fn the_tracking_crop_follows_the_hands_size_and_never_magnifies() {
    let at = |scale: u32, bbox: BBox| {
        let prev = Hands {
            frame: 0,
            hands: vec![filled(Side::Right, bbox)],
        };
        roi_for(640 * scale, 480 * scale, Some(&prev), 0.2, (160, 120))
    };
    let hand = |s: u32| BBox {
        x0: 250 * s,
        y0: 150 * s,
        x1: 450 * s,
        y1: 330 * s,
    };
    // 200×180 ± 40 px → 280×260, widened to 4:3: 347×260 (ceil).
    let small = at(1, hand(1));
    assert_eq!((small.width, small.height), (347.0, 260.0), "{small:?}");
    let large = at(2, hand(2));
    assert!(
        (large.width - 2.0 * small.width).abs() <= 1.0,
        "{large:?} vs {small:?}"
    );
    assert!(
        (large.height - 2.0 * small.height).abs() <= 1.0,
        "{large:?} vs {small:?}"
    );
    // A 30×30 box ± 6 px would be a 56×42 crop, magnified ~3× to 160×120: it is the input's size.
    let tiny = at(
        1,
        BBox {
            x0: 300,
            y0: 200,
            x1: 330,
            y1: 230,
        },
    );
    assert_eq!((tiny.width, tiny.height), (160.0, 120.0), "{tiny:?}");
    assert!(tiny.x0 <= 300.0 && tiny.x0 + tiny.width >= 330.0, "{tiny:?}");
}

#[test]
fn a_fixed_input_of_another_size_is_refused_naming_the_input_and_its_shape() {
    assert!(NetworkModel::load(&fixture("detector_fixed_64x48.onnx"), 64, 48).is_ok());
    let err = NetworkModel::load(&fixture("detector_fixed_64x48.onnx"), 80, 60)
        .map(|_| ())
        .unwrap_err();
    assert!(matches!(err, ModelError::InputShape { .. }), "{err}");
    let err = err.to_string();
    assert!(
        err.contains("input `image`") && err.contains("[1, 3, 60, 80]"),
        "{err}"
    );
    // A file that is not there is named.
    let err = NetworkModel::load(Path::new("/nonexistent/detector.onnx"), 64, 48)
        .map(|_| ())
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "model file /nonexistent/detector.onnx does not exist"
    );
}

#[test]
fn inference_is_bit_identical_on_any_thread_count() {
    // Real convolutions (tools/make_conv_fixture.py); the panel gate off, so even this small
    // model's matrix products are split across the pool.
    tract_linalg::multithread::set_threading_panel_threshold(0);
    let load = || NetworkModel::load(&fixture("detector_conv_64x48.onnx"), 64, 48).expect("load");
    let image: Vec<f32> = (0..3 * 64 * 48)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
        .collect();
    let one = load();
    assert_eq!(one.threads(), 1);
    let reference = one.run(&image, None).expect("run");
    for threads in [2, 3] {
        let model = load().with_threads(threads).expect("threads");
        assert_eq!(model.threads(), threads);
        assert_eq!(
            model.run(&image, None).expect("run"),
            reference,
            "{threads} threads"
        );
    }
}

/// `filled` with a score.
fn read(side: Side, b: BBox, score: f32) -> DetectedHand {
    DetectedHand {
        score,
        ..filled(side, b)
    }
}

/// 100 frames of `hand` read confidently as right: a settled belief.
fn confident_right(memory: &mut SideMemory, hand: BBox) {
    for _ in 0..100 {
        sides_after(memory, vec![read(Side::Right, hand, 0.97)]);
    }
}

/// The sides `memory` settles for one frame's detections.
fn sides_after(memory: &mut SideMemory, hands: Vec<DetectedHand>) -> Vec<(Side, BBox)> {
    let mut hands = hands;
    memory.apply(&mut hands);
    hands.iter().map(|h| (h.side, h.bbox)).collect()
}

#[test]
fn a_tracked_hand_keeps_its_side_and_stays_one_hand() {
    let hand = bbox(100, 100, 200, 220);
    let mut memory = SideMemory::new();
    confident_right(&mut memory, hand);
    // The whole hand read as a left one for a few frames as it turns: it stays right.
    for _ in 0..12 {
        let out = sides_after(
            &mut memory,
            vec![read(Side::Left, bbox(105, 100, 205, 215), 0.97)],
        );
        assert_eq!(out, vec![(Side::Right, bbox(105, 100, 205, 215))]);
    }
    confident_right(&mut memory, hand);
    // Split by a confused side into a left and a right part: one right hand over both parts.
    let mut hands = vec![
        read(Side::Left, bbox(100, 100, 150, 210), 0.7),
        read(Side::Right, bbox(150, 100, 200, 215), 0.7),
    ];
    memory.apply(&mut hands);
    assert_eq!(
        hands.len(),
        1,
        "{:?}",
        hands.iter().map(|h| (h.side, h.bbox)).collect::<Vec<_>>()
    );
    assert_eq!(
        (hands[0].side, hands[0].bbox),
        (Side::Right, bbox(100, 100, 200, 215))
    );
    let covered = hands[0].mask.data().iter().filter(|&&m| m == 255).count();
    assert_eq!(covered, 50 * 110 + 50 * 115);
    // Most of it read as left and its fingers, just beyond the previous box, as a right patch:
    // still one right hand.
    let out = sides_after(
        &mut memory,
        vec![
            read(Side::Left, bbox(105, 110, 200, 220), 0.8),
            read(Side::Right, bbox(100, 85, 150, 108), 0.7),
        ],
    );
    assert_eq!(out, vec![(Side::Right, bbox(100, 85, 200, 220))]);
}

/// A detection read as `side` whose F hue runs 0.1 → 0.9 across the box (saturation 0.4, value 0.8).
fn hue_ramp(side: Side, b: BBox) -> DetectedHand {
    let mut h = read(side, b, 0.97);
    let w = b.width().max(2) - 1;
    for (x, y, m) in h.mask.clone().pixels() {
        if *m == 255 {
            h.correspondence
                .set(x, y, [0.1 + 0.8 * x as f32 / w as f32, 0.4, 0.8]);
        }
    }
    h
}

#[test]
fn a_hand_kept_against_the_network_reading_gets_its_hue_mirrored() {
    let hand = bbox(100, 100, 200, 220);
    let mut memory = SideMemory::new();
    confident_right(&mut memory, hand);
    // Read as a left hand: kept right, and its F was read as a left hand's, whose hue runs the
    // other way (towards the thumb): h → 1 − h, saturation and value as read.
    let mut hands = vec![hue_ramp(Side::Left, hand)];
    memory.apply(&mut hands);
    assert_eq!(hands[0].side, Side::Right);
    let f = |h: &DetectedHand, x: u32| *h.correspondence.get(x, 5).expect("pixel");
    let (first, last) = (f(&hands[0], 0), f(&hands[0], 99));
    assert!(
        (first[0] - 0.9).abs() < 1e-6 && (last[0] - 0.1).abs() < 1e-6,
        "{first:?} {last:?}"
    );
    assert_eq!((first[1], first[2]), (0.4, 0.8));
    // Read as right, as it is kept: F untouched.
    let mut hands = vec![hue_ramp(Side::Right, hand)];
    memory.apply(&mut hands);
    assert!((f(&hands[0], 0)[0] - 0.1).abs() < 1e-6);
    // Two parts, one read left and one right, merged into one right hand: only the left part's
    // hue is mirrored.
    confident_right(&mut memory, hand);
    let mut hands = vec![
        hue_ramp(Side::Left, bbox(100, 100, 150, 220)),
        hue_ramp(Side::Right, bbox(150, 100, 200, 220)),
    ];
    memory.apply(&mut hands);
    assert_eq!(hands.len(), 1);
    assert_eq!(hands[0].side, Side::Right);
    assert!(
        (f(&hands[0], 0)[0] - 0.9).abs() < 1e-6,
        "left part mirrored: {:?}",
        f(&hands[0], 0)
    );
    assert!(
        (f(&hands[0], 50)[0] - 0.1).abs() < 1e-6,
        "right part as read: {:?}",
        f(&hands[0], 50)
    );
}

#[test]
fn a_hand_fallen_apart_into_small_pieces_keeps_its_side() {
    // As on tour seed 7001 in the ball rotation: a tracked right hand is seen as two small
    // pieces, neither overlapping its box by IoU 0.3, then whole again, read as left.
    let hand = bbox(289, 180, 391, 327);
    let mut memory = SideMemory::new();
    confident_right(&mut memory, hand);
    let out = sides_after(
        &mut memory,
        vec![
            read(Side::Left, bbox(291, 197, 344, 276), 0.59),
            read(Side::Right, bbox(317, 182, 389, 209), 0.72),
        ],
    );
    assert_eq!(out, vec![(Side::Right, bbox(291, 182, 389, 276))]);
    let out = sides_after(
        &mut memory,
        vec![read(Side::Left, bbox(287, 183, 387, 367), 0.87)],
    );
    assert_eq!(out, vec![(Side::Right, bbox(287, 183, 387, 367))]);
}

#[test]
fn a_side_read_consistently_for_several_frames_wins_over_the_memory() {
    let hand = bbox(100, 100, 200, 220);
    let mut memory = SideMemory::new();
    // A first reading that was wrong, held for long enough to saturate the belief…
    for _ in 0..200 {
        sides_after(&mut memory, vec![read(Side::Left, hand, 0.99)]);
    }
    // …gives way to a confident contrary reading within half a second, not never.
    let switched = (1..=20)
        .find(|_| sides_after(&mut memory, vec![read(Side::Right, hand, 0.99)])[0].0 == Side::Right)
        .expect("the side changes");
    assert_eq!(switched, 14);
    // A lost hand is forgotten: the next detection starts from the network's reading.
    sides_after(&mut memory, vec![]);
    let out = sides_after(&mut memory, vec![read(Side::Left, hand, 0.6)]);
    assert_eq!(out[0].0, Side::Left);
}

#[test]
fn two_tracked_hands_keep_their_sides_and_a_new_hand_its_own() {
    let mut memory = SideMemory::new();
    let both = vec![
        filled(Side::Left, bbox(220, 100, 320, 220)),
        filled(Side::Right, bbox(100, 100, 200, 220)),
    ];
    for _ in 0..10 {
        sides_after(&mut memory, both.clone());
    }
    // Crossing: nothing changes.
    let crossing = vec![
        filled(Side::Left, bbox(200, 100, 300, 220)),
        filled(Side::Right, bbox(120, 100, 220, 220)),
    ];
    let mut hands = crossing.clone();
    memory.apply(&mut hands);
    assert_eq!(hands, crossing);
    // One hand tracked; a second one entering far from it keeps the side the network gave it.
    let mut memory = SideMemory::new();
    for _ in 0..10 {
        sides_after(&mut memory, vec![filled(Side::Right, bbox(100, 100, 200, 220))]);
    }
    let out = sides_after(
        &mut memory,
        vec![
            filled(Side::Left, bbox(400, 50, 480, 150)),
            filled(Side::Right, bbox(100, 100, 200, 220)),
        ],
    );
    assert_eq!(
        out,
        vec![
            (Side::Left, bbox(400, 50, 480, 150)),
            (Side::Right, bbox(100, 100, 200, 220))
        ]
    );
    // Read with the tracked hand's side far from it, it is the other hand.
    let out = sides_after(
        &mut memory,
        vec![
            read(Side::Right, bbox(100, 100, 200, 220), 0.95),
            read(Side::Right, bbox(400, 50, 480, 150), 0.6),
        ],
    );
    assert_eq!(
        out,
        vec![
            (Side::Left, bbox(400, 50, 480, 150)),
            (Side::Right, bbox(100, 100, 200, 220))
        ]
    );
}

#[test]
fn the_tracking_crop_matches_the_training_recipe() {
    // tools/make_crop_fixture.py: training/crop.py, the crop evaluate.py measures the model on.
    let text = std::fs::read_to_string(fixture("crop_rule.json")).expect("fixture");
    let fixture: serde_json::Value = serde_json::from_str(&text).expect("json");
    let cases = fixture["cases"].as_array().expect("cases");
    assert!(cases.len() > 100, "{} cases", cases.len());
    let n = |v: &serde_json::Value| v.as_u64().expect("integer") as u32;
    for (k, c) in cases.iter().enumerate() {
        let hands = Hands {
            frame: 0,
            hands: c["boxes"]
                .as_array()
                .expect("boxes")
                .iter()
                .map(|b| filled(Side::Right, bbox(n(&b[0]), n(&b[1]), n(&b[2]), n(&b[3]))))
                .collect(),
        };
        let margin = c["margin"].as_f64().expect("margin") as f32;
        let r = roi_for(
            n(&c["frame"][0]),
            n(&c["frame"][1]),
            Some(&hands),
            margin,
            (n(&c["input"][0]), n(&c["input"][1])),
        );
        let want = f32s(&c["crop"], "crop");
        assert_eq!(
            [r.x0, r.y0, r.x0 + r.width, r.y0 + r.height],
            [want[0], want[1], want[2], want[3]],
            "case {k}: {c}"
        );
    }
}

#[test]
fn depth_plane_matches_the_training_recipe() {
    // tools/make_depth_plane_fixture.py: training/dataset.py's resample + depth_plane.
    let text = std::fs::read_to_string(fixture("depth_plane_case.json")).expect("fixture");
    let case: serde_json::Value = serde_json::from_str(&text).expect("json");
    let n = |v: &serde_json::Value| v.as_u64().expect("integer") as u32;
    let (w, h) = (n(&case["width"]), n(&case["height"]));
    let mm: Vec<u16> = case["depth_mm"]
        .as_array()
        .expect("depth")
        .iter()
        .map(|v| n(v) as u16)
        .collect();
    let depth = Image::from_fn(w, h, |x, y| mm[(y * w + x) as usize]);
    let r = f32s(&case["roi"], "roi");
    let roi = Roi {
        x0: r[0],
        y0: r[1],
        width: r[2],
        height: r[3],
    };
    let (iw, ih) = (
        n(&case["input_size"][0]) as usize,
        n(&case["input_size"][1]) as usize,
    );
    let plane = depth_plane(&depth, &roi, iw, ih);
    let want = case["plane"].as_array().expect("plane");
    assert_eq!(plane.len(), want.len());
    for (k, (p, q)) in plane.iter().zip(want).enumerate() {
        let q = q.as_f64().expect("number") as f32;
        assert!((p - q).abs() <= 1e-6, "cell {k}: node {p} vs recipe {q}");
    }
}

#[test]
#[cfg(feature = "embedded-models")]
fn the_shipped_calibration_belongs_to_the_shipped_model() {
    use sharpy_detection::calibration::Calibration;
    use sharpy_detection::network::{SHIPPED_CALIBRATION, SHIPPED_MODEL};
    let model = SHIPPED_MODEL.expect("the embedded-models build embeds the detector");
    let text = SHIPPED_CALIBRATION.expect("the embedded-models build embeds its calibration");
    let c = Calibration::parse("shipped", text).expect("parses");
    assert_eq!(
        c.model_crc32,
        crc32fast::hash(model),
        "models/detector.calibration.json was measured for another model: rerun examples/calibrate_detector.ron"
    );
}

#[test]
fn a_frame_whose_model_outputs_are_not_finite_has_no_hands_and_is_counted() {
    // correspondence = log(image): finite on this frame, −∞ once one pixel is black.
    let det = NetworkDetector::load(
        &fixture("detector_log_corr.onnx"),
        160,
        120,
        DecodeConfig::default(),
        MARGIN,
    )
    .expect("load");
    let blob = BBox {
        x0: 40,
        y0: 40,
        x1: 120,
        y1: 120,
    };
    let img = painted(&[(blob, [200, 30, 30])]);
    let (hands, _) = det.detect(&img, &no_depth(), None).expect("detect");
    assert_eq!(hands.len(), 1, "{hands:?}");
    assert!(
        hands[0]
            .correspondence
            .data()
            .iter()
            .flatten()
            .all(|v| v.is_finite())
    );
    assert_eq!(det.non_finite_frames(), 0);
    // A 4×4 black patch: black still after the resize to the model's input.
    let mut dark = img.clone();
    for (x, y) in (296..300).flat_map(|x| (200..204).map(move |y| (x, y))) {
        dark.set(x, y, [0, 0, 0]);
    }
    let (hands, _) = det.detect(&dark, &no_depth(), None).expect("no error, no hands");
    assert!(hands.is_empty(), "{hands:?}");
    assert_eq!(det.non_finite_frames(), 1);
    // The next good frame is detected again.
    let (hands, _) = det.detect(&img, &no_depth(), None).expect("detect");
    assert_eq!((hands.len(), det.non_finite_frames()), (1, 1));
}

#[test]
fn a_model_the_onnx_parser_panics_on_is_a_bad_model_not_a_crash() {
    // Found by the fuzz replay: a graph output no node produces made tract panic.
    let path = fixture("detector_dangling_output.onnx");
    let err = NetworkDetector::load(&path, 160, 120, DecodeConfig::default(), MARGIN)
        .expect_err("refused")
        .to_string();
    assert!(
        err.contains("detector_dangling_output.onnx") && err.contains("not a loadable ONNX model"),
        "{err}"
    );
    // The guard leaves other panics alone, and a good model still loads after it.
    NetworkDetector::load(
        &fixture("detector_dense.onnx"),
        160,
        120,
        DecodeConfig::default(),
        MARGIN,
    )
    .expect("loads");
}

/// A fixture's array of numbers (`what` names it when it is not one).
fn f32s(v: &serde_json::Value, what: &str) -> Vec<f32> {
    v.as_array()
        .expect(what)
        .iter()
        .map(|v| v.as_f64().expect("number") as f32)
        .collect()
}
