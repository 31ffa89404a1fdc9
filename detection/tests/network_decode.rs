//! The `yolact` decoding against an independent numpy reference: `tools/make_detector_fixtures.py`
//! wrote a tiny model with constant outputs and, next to it, what its reference decoding makes of
//! them (boxes, sides, scores, cropped masks on the prototype grid).

use sharpy_detection::network::decode::{
    DEFAULT_MIN_RELATIVE_SIZE, DecodeConfig, DenseCues, GuidedSides, Instance, Planes, decode_dense,
    decode_yolact, iou,
};
use sharpy_detection::network::model::{Layout, NetworkModel, RawOutputs};
use sharpy_detection::network::{NetworkDetector, crop_resize};
use sharpy_geometry::Image;
use sharpy_hand::Side;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn expected() -> serde_json::Value {
    let text = std::fs::read_to_string(fixture("detector_yolact_expected.json")).expect("expected json");
    serde_json::from_str(&text).expect("json")
}

fn f(v: &serde_json::Value) -> f32 {
    v.as_f64().expect("number") as f32
}

#[test]
fn yolact_decoding_matches_the_numpy_reference() {
    let exp = expected();
    let cfg = DecodeConfig {
        score_threshold: f(&exp["score_threshold"]),
        nms_iou: f(&exp["nms_iou"]),
        max_hands: exp["max_hands"].as_u64().expect("max_hands") as usize,
        min_relative_size: DEFAULT_MIN_RELATIVE_SIZE as f32,
        guided_sides: GuidedSides::Fused,
    };
    let model = NetworkModel::load(&fixture("detector_yolact.onnx"), 64, 48).expect("load");
    assert_eq!(model.layout(), Layout::Yolact);
    let out = model
        .run(
            &crop_resize(&Image::new(64, 48, [10, 20, 30]), &full(64, 48), 64, 48),
            None,
        )
        .expect("run");
    let RawOutputs::Yolact { raw, correspondence } = out else {
        panic!("layout")
    };
    assert_eq!(
        (raw.priors_count, raw.k, raw.proto_height, raw.proto_width),
        (6, 4, 8, 8)
    );
    assert_eq!(
        (
            correspondence.channels,
            correspondence.height,
            correspondence.width
        ),
        (3, 16, 16)
    );
    let got = decode_yolact(&raw, &cfg);
    let want = exp["detections"].as_array().expect("detections");
    assert_eq!(got.len(), want.len());
    // The reference orders by score; the node orders left first.
    for w in want {
        let side = if w["side"] == "left" {
            Side::Left
        } else {
            Side::Right
        };
        let g = got.iter().find(|g| g.side == side).expect("side");
        assert!(
            (g.score - f(&w["score"])).abs() < 1e-5,
            "{} vs {}",
            g.score,
            w["score"]
        );
        for (a, b) in g.bbox.iter().zip(w["box"].as_array().expect("box")) {
            assert!((a - f(b)).abs() < 1e-5, "{:?} vs {}", g.bbox, w["box"]);
        }
        let m = w["mask"].as_array().expect("mask");
        assert_eq!(g.mask.data.len(), m.len());
        for (a, b) in g.mask.data.iter().zip(m) {
            assert!((a - f(b)).abs() < 1e-5);
        }
    }
    // Looser threshold, more hands: the suppressed twin of prior 0 stays suppressed by NMS.
    let many = decode_yolact(&raw, &DecodeConfig { max_hands: 10, ..cfg });
    assert_eq!(many.len(), 3);
    for a in &many {
        for b in &many {
            if a.side == b.side && a != b {
                assert!(iou(&a.bbox, &b.bbox) <= cfg.nms_iou);
            }
        }
    }
    // Without NMS the twin comes back.
    assert_eq!(
        decode_yolact(
            &raw,
            &DecodeConfig {
                max_hands: 10,
                nms_iou: 1.0,
                ..cfg
            }
        )
        .len(),
        4
    );
}

fn full(w: u32, h: u32) -> sharpy_detection::network::decode::Roi {
    sharpy_detection::network::decode::Roi {
        x0: 0.0,
        y0: 0.0,
        width: w as f32,
        height: h as f32,
    }
}

#[test]
fn yolact_detections_map_to_the_frame() {
    let exp = expected();
    let cfg = DecodeConfig {
        score_threshold: 0.5,
        nms_iou: 0.5,
        max_hands: 2,
        min_relative_size: DEFAULT_MIN_RELATIVE_SIZE as f32,
        guided_sides: GuidedSides::Fused,
    };
    let det = NetworkDetector::load(
        &fixture("detector_yolact.onnx"),
        64,
        48,
        cfg,
        sharpy_detection::network::DEFAULT_ROI_MARGIN as f32,
    )
    .expect("load");
    let (hands, _) = det
        .detect(&Image::new(640, 480, [0, 0, 0]), &Image::new(0, 0, 0), None)
        .expect("detect");
    assert_eq!(hands.len(), 2);
    let left = exp["detections"]
        .as_array()
        .expect("d")
        .iter()
        .find(|d| d["side"] == "left")
        .expect("left")
        .clone();
    let b: Vec<f32> = left["box"].as_array().expect("box").iter().map(f).collect();
    let h = &hands[0];
    assert_eq!(h.side, Side::Left);
    assert_eq!(h.bbox.x0, (b[0] * 640.0).floor() as u32);
    assert_eq!(h.bbox.y0, (b[1] * 480.0).floor() as u32);
    assert_eq!(h.bbox.x1, (b[2] * 640.0).ceil() as u32);
    assert_eq!(h.bbox.y1, (b[3] * 480.0).ceil() as u32);
    // F lies in [0, 1] and is zero off the mask.
    for ((_, _, &m), (_, _, c)) in h.mask.pixels().zip(h.correspondence.pixels()) {
        assert!(c.iter().all(|v| (0.0..=1.0).contains(v)));
        if m == 0 {
            assert_eq!(*c, [0.0; 3]);
        }
    }
    assert!(h.mask.data().contains(&255));
}

/// Dense logits over a `w × h` grid: 0 = background, 1 = left, 2 = right at each cell, as
/// one-hot logits (4 for the class, 0 for the others).
fn dense_logits(w: usize, h: usize, class_at: impl Fn(usize, usize) -> u8) -> Planes {
    let mut data = vec![0f32; 3 * w * h];
    for y in 0..h {
        for x in 0..w {
            data[(class_at(x, y) as usize * h + y) * w + x] = 4.0;
        }
    }
    Planes {
        channels: 3,
        width: w,
        height: h,
        data,
    }
}

fn inside(x: usize, y: usize, (x0, y0, x1, y1): (usize, usize, usize, usize)) -> bool {
    (x0..x1).contains(&x) && (y0..y1).contains(&y)
}

fn sides(found: &[Instance]) -> Vec<Side> {
    found.iter().map(|i| i.side).collect()
}

const DENSE: DecodeConfig = DecodeConfig {
    score_threshold: 0.5,
    nms_iou: 0.5,
    max_hands: 2,
    min_relative_size: DEFAULT_MIN_RELATIVE_SIZE as f32,
    guided_sides: GuidedSides::Fused,
};

#[test]
fn dense_decoding_drops_a_stray_patch_but_keeps_two_real_hands() {
    let right = (40, 10, 70, 50); // 1200 cells
    // A stray left patch far from the right hand, 6 % of its size: no second hand.
    let stray = dense_logits(80, 60, |x, y| {
        if inside(x, y, right) {
            2
        } else if inside(x, y, (5, 5, 17, 11)) {
            1
        } else {
            0
        }
    });
    assert_eq!(
        sides(&decode_dense(&stray, &DenseCues::default(), &DENSE)),
        [Side::Right]
    );
    let keep_all = DecodeConfig {
        min_relative_size: 0.0,
        ..DENSE
    };
    assert_eq!(
        sides(&decode_dense(&stray, &DenseCues::default(), &keep_all)),
        [Side::Left, Side::Right]
    );
    // A confused patch inside the right hand (its side flipped), 43 % of the rest of the hand and
    // surrounded by it: no second hand either.
    let embedded = dense_logits(80, 60, |x, y| {
        if inside(x, y, (45, 20, 63, 40)) {
            1
        } else if inside(x, y, right) {
            2
        } else {
            0
        }
    });
    let found = decode_dense(&embedded, &DenseCues::default(), &keep_all);
    assert_eq!(
        sides(&found),
        [Side::Right],
        "{:?}",
        found.iter().map(|i| i.bbox).collect::<Vec<_>>()
    );
    // Two hands side by side that touch along one edge, the left one 60 % of the right's size:
    // both are real.
    let touching = dense_logits(80, 60, |x, y| {
        if inside(x, y, right) {
            2
        } else if inside(x, y, (16, 14, 40, 44)) {
            1
        } else {
            0
        }
    });
    assert_eq!(
        sides(&decode_dense(&touching, &DenseCues::default(), &DENSE)),
        [Side::Left, Side::Right]
    );
    // A smaller hand held over the other's edge (29 % of its size, 39 % of its border on it).
    let occluded = dense_logits(80, 60, |x, y| {
        if inside(x, y, (26, 22, 46, 38)) {
            1
        } else if inside(x, y, right) {
            2
        } else {
            0
        }
    });
    let found = decode_dense(&occluded, &DenseCues::default(), &DENSE);
    assert_eq!(sides(&found), [Side::Left, Side::Right]);
}

#[test]
fn a_tracked_hand_behind_the_other_stays_however_little_of_it_shows() {
    let right = (40, 10, 70, 50); // 1200 cells, 0.45 m away
    // What shows of a left hand behind the right one: a strip along its left edge (12 % of its
    // size, more than half of the strip's border on it) and a patch embedded in it (a gap between
    // the fingers, 22 %).
    let strip = (34, 20, 40, 44);
    let gap = (50, 12, 62, 34);
    let logits = dense_logits(80, 60, |x, y| {
        if inside(x, y, strip) || inside(x, y, gap) {
            1
        } else if inside(x, y, right) {
            2
        } else {
            0
        }
    });
    let (w, h) = (80, 60);
    let depth_where = |behind: f32| -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if inside(x, y, strip) || inside(x, y, gap) {
                    0.45 + behind
                } else {
                    0.45
                }
            })
            .collect()
    };
    for (region, name) in [(strip, "strip"), (gap, "gap")] {
        let one = dense_logits(80, 60, |x, y| {
            if inside(x, y, region) {
                1
            } else if inside(x, y, right) {
                2
            } else {
                0
            }
        });
        // Without cues it is taken for a stray or confused patch, as before.
        assert_eq!(
            sides(&decode_dense(&one, &DenseCues::default(), &DENSE)),
            [Side::Right],
            "{name}"
        );
        let behind = depth_where(0.08);
        let tracked = DenseCues {
            depth: Some(&behind),
            tracked: [true, true],
        };
        assert_eq!(
            sides(&decode_dense(&one, &tracked, &DENSE)),
            [Side::Left, Side::Right],
            "{name}"
        );
        // On the same surface (a patch of the right hand read as left): dropped.
        let level = depth_where(0.005);
        let same_surface = DenseCues {
            depth: Some(&level),
            ..tracked
        };
        assert_eq!(
            sides(&decode_dense(&one, &same_surface, &DENSE)),
            [Side::Right],
            "{name}"
        );
        // Behind, but no left hand in the previous frame: a hand does not appear as a sliver.
        let untracked = DenseCues {
            tracked: [false, true],
            ..tracked
        };
        assert_eq!(
            sides(&decode_dense(&one, &untracked, &DENSE)),
            [Side::Right],
            "{name}"
        );
    }
    // Both pieces together: the larger (the gap) is the left hand's component.
    let behind = depth_where(0.08);
    let cues = DenseCues {
        depth: Some(&behind),
        tracked: [true, true],
    };
    let found = decode_dense(&logits, &cues, &DENSE);
    assert_eq!(sides(&found), [Side::Left, Side::Right]);
    assert_eq!(
        found[0].bbox,
        [50.0 / 80.0, 12.0 / 60.0, 62.0 / 80.0, 34.0 / 60.0]
    );
}

#[test]
fn a_confident_hand_scores_its_exact_softmax_even_with_logit_gaps_beyond_f32_range() {
    // Gaps of 30 (e^−30 is a normal f32), 95 and 300 (e^−95 would be subnormal and e^−300 is 0):
    // the score is the mean softmax probability of the side either way.
    for gap in [30.0f32, 95.0, 300.0] {
        let mut logits = dense_logits(20, 10, |x, _| if x < 10 { 2 } else { 0 });
        for v in &mut logits.data {
            *v = if *v == 4.0 { 0.0 } else { -gap };
        }
        // The background plane of the hand's half stays one gap below: p(right) = 1 / (1 + 2e^−gap).
        let found = decode_dense(&logits, &DenseCues::default(), &DENSE);
        assert_eq!(sides(&found), [Side::Right], "gap {gap}");
        let want = 1.0 / (1.0 + 2.0 * (-gap).exp());
        assert_eq!(found[0].score, want, "gap {gap}");
        assert_eq!(found[0].bbox, [0.0, 0.0, 0.5, 1.0]);
    }
}
