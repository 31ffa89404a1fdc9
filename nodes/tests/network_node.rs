//! The `network` node on the tiny ONNX fixtures of `detection/tests/fixtures` (made by
//! `tools/make_detector_fixtures.py`): it runs with its feedback input, refuses bad models and
//! parameters naming them, finds and checks a calibration beside its model, and searches the whole
//! frame for a hand outside its tracking crop. The detector's algorithms:
//! `detection/tests/network_detector.rs`.

use sharpy_detection::network::SHIPPED_MODEL;
use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{BBox, DetectedHand, Frame, Hands};
use sharpy_nodes::detect::network::kind as network_kind;
use sharpy_runtime::{BuildContext, Flow, FrameContext, Inputs, Outputs, ParamValue, Params};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

#[path = "../../detection/tests/painted_common/mod.rs"]
mod painted_common;
use painted_common::{bbox, close, filled, fixture, painted};

fn params(values: &[(&str, ParamValue)]) -> Result<Params, (String, String)> {
    let given: BTreeMap<String, ParamValue> =
        values.iter().map(|(n, v)| (n.to_string(), v.clone())).collect();
    Params::resolve(&network_kind().params, given)
}

fn ctx() -> BuildContext {
    BuildContext {
        node_id: "detect".into(),
        out_dir: std::env::temp_dir(),
        base_dir: PathBuf::from("."),
    }
}

fn build_error(values: &[(&str, ParamValue)]) -> String {
    let p = params(values).expect("params");
    match (network_kind().factory)(&ctx(), &p) {
        Ok(_) => panic!("built"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn node_runs_with_feedback_and_refuses_bad_models() {
    let kind = network_kind();
    let model = fixture("detector_dense.onnx").display().to_string();
    let p = params(&[
        ("model", ParamValue::Str(model)),
        ("input_size", ParamValue::Str("80x60".into())),
        ("roi_margin", ParamValue::Float(0.4)),
    ])
    .expect("params");
    let mut node = (kind.factory)(&ctx(), &p).expect("build");
    let hand = bbox(100, 100, 150, 160);
    let frame = green_hand(hand);
    let mut previous: Option<Arc<Hands>> = None;
    for f in 0..3u64 {
        let fr = Frame {
            index: f,
            ..frame.clone()
        };
        let packets = vec![
            Some(Arc::new(fr) as Arc<dyn std::any::Any + Send + Sync>),
            previous.clone().map(|h| h as _),
        ];
        let ins = Inputs::from_parts(&kind.inputs, packets);
        let mut outs = Outputs::for_specs(&kind.outputs);
        let flow = node
            .process(&FrameContext::new(f, "detect"), &ins, &mut outs)
            .expect("process");
        assert_eq!(flow, Flow::Continue);
        let hands = outs.get::<Hands>("hands").expect("hands").clone();
        assert_eq!(hands.frame, f);
        assert_eq!(hands.hands.len(), 1);
        assert_eq!(hands.hands[0].side, Side::Right);
        assert!(
            close(hands.hands[0].bbox, hand, 4),
            "frame {f}: {:?}",
            hands.hands[0].bbox
        );
        previous = Some(Arc::new(hands));
    }
    let summary = node.summary().unwrap_or_default();
    assert!(summary.contains("2 on the ROI crop"), "{summary}");

    // `model: ""` is the shipped model; a build without one says how to pass a model.
    let p = params(&[]).expect("params");
    match (SHIPPED_MODEL, (network_kind().factory)(&ctx(), &p)) {
        (Some(_), Ok(_)) => {}
        (Some(_), Err(e)) => panic!("the shipped model does not load: {e}"),
        (None, Ok(_)) => panic!("built without a model"),
        (None, Err(e)) => {
            let none = e.to_string();
            assert!(
                none.contains("this build ships no detector model") && none.contains("--set detect.model="),
                "{none}"
            );
        }
    }
    let bad = build_error(&[(
        "model",
        ParamValue::Str(fixture("detector_bad_logits.onnx").display().to_string()),
    )]);
    assert!(
        bad.contains("`logits`") && bad.contains("[1, 3, Ho, Wo]"),
        "{bad}"
    );
    let missing = build_error(&[("model", ParamValue::Str("/nonexistent/detector.onnx".into()))]);
    assert!(missing.contains("/nonexistent/detector.onnx"), "{missing}");
    let size = build_error(&[
        (
            "model",
            ParamValue::Str(fixture("detector_dense.onnx").display().to_string()),
        ),
        ("input_size", ParamValue::Str("big".into())),
    ]);
    assert!(size.contains("input_size"), "{size}");
}

/// Frame 0: a green hand painted on grey at `hand`, no depth.
fn green_hand(hand: BBox) -> Frame {
    Frame {
        index: 0,
        timestamp_ns: 0,
        intrinsics: sharpy_geometry::Intrinsics::default_vga(),
        color: painted(&[(hand, [0, 255, 0])]),
        depth: Image::new(320, 240, 0),
        ground_truth: None,
    }
}

/// One frame of a painted hand through a network node built from `values`: its detections.
fn detect_once(values: &[(&str, ParamValue)]) -> Result<Vec<DetectedHand>, String> {
    let kind = network_kind();
    let p = params(values).map_err(|(n, m)| format!("{n}: {m}"))?;
    let mut node = (kind.factory)(&ctx(), &p).map_err(|e| e.to_string())?;
    let hand = bbox(100, 100, 150, 160);
    let frame = green_hand(hand);
    let packets = vec![
        Some(Arc::new(frame) as Arc<dyn std::any::Any + Send + Sync>),
        None,
    ];
    let ins = Inputs::from_parts(&kind.inputs, packets);
    let mut outs = Outputs::for_specs(&kind.outputs);
    let fc = FrameContext::new(0, "detect");
    node.process(&fc, &ins, &mut outs).map_err(|e| e.to_string())?;
    Ok(outs.get::<Hands>("hands").expect("hands").hands.clone())
}

#[test]
fn a_calibration_beside_the_model_is_used_and_one_of_another_model_refused() {
    let dir = std::env::temp_dir().join(format!("sharpy-calibration-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let model = dir.join("m.onnx");
    std::fs::copy(fixture("detector_dense.onnx"), &model).expect("copy");
    let with = |calibration: &str| {
        detect_once(&[
            ("model", ParamValue::Str(model.display().to_string())),
            ("input_size", ParamValue::Str("80x60".into())),
            ("calibration", ParamValue::Str(calibration.into())),
        ])
    };
    // No file beside the model: uncalibrated, but the detections name their model.
    let hands = with("").expect("uncalibrated");
    let info = hands[0].detector.clone().expect("detector info");
    assert_eq!(info.calibration, None);
    assert_eq!(
        info.model_crc32,
        crc32fast::hash(&std::fs::read(&model).expect("read"))
    );
    let write = |crc: u32| {
        let json = format!(
            r#"{{"model": "m.onnx", "model_crc32": {crc}, "eps_2d": 0.3, "measurement": {{"frames": 1, "segments": 1, "pixels": 1, "tau_2d": 0.4, "coverage": 0.95, "min_pixels": 30, "pixel_l1_p50_p90_p99": [0.1, 0.2, 0.3]}}}}"#
        );
        std::fs::write(dir.join("m.calibration.json"), json).expect("write");
    };
    write(info.model_crc32);
    let hands = with("").expect("calibrated");
    let calibration = hands[0].detector.as_ref().and_then(|d| d.calibration);
    assert_eq!(calibration.map(|c| (c.eps_2d, c.tau_2d)), Some((0.3, 0.4)));
    // `none` ignores it.
    assert_eq!(
        with("none").expect("none")[0]
            .detector
            .as_ref()
            .and_then(|d| d.calibration),
        None
    );
    // A calibration of another model stops the build, naming both.
    write(info.model_crc32 ^ 1);
    let err = with("").unwrap_err();
    assert!(
        err.contains("m.calibration.json") && err.contains("another model") && err.contains("m.onnx"),
        "{err}"
    );
    // An explicit file that does not exist is an error, not "uncalibrated".
    let err = with("/nonexistent/m.calibration.json").unwrap_err();
    assert!(err.contains("/nonexistent/m.calibration.json"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The hands the node reports over `frames` frames of one painted image in which a left hand
/// waits outside the crop of a tracked right hand, with search_every = `every`.
fn hands_beside_a_tracked_one(every: i64, frames: u64) -> Vec<Vec<Side>> {
    let kind = network_kind();
    let model = fixture("detector_dense.onnx").display().to_string();
    let p = params(&[
        ("model", ParamValue::Str(model)),
        ("input_size", ParamValue::Str("80x60".into())),
        ("search_every", ParamValue::Int(every)),
    ])
    .expect("params");
    let mut node = (kind.factory)(&ctx(), &p).expect("build");
    let right = bbox(200, 140, 250, 200);
    let left = bbox(20, 20, 70, 80);
    let frame = Frame {
        index: 0,
        timestamp_ns: 0,
        intrinsics: sharpy_geometry::Intrinsics::default_vga(),
        color: painted(&[(left, [255, 0, 0]), (right, [0, 255, 0])]),
        depth: Image::new(320, 240, 0),
        ground_truth: None,
    };
    // The right hand alone was tracked a frame ago (the left one entering, or lost).
    let mut previous = Arc::new(Hands {
        frame: 0,
        hands: vec![filled(Side::Right, right)],
    });
    let mut seen = Vec::new();
    for f in 1..=frames {
        let packets = vec![
            Some(Arc::new(Frame {
                index: f,
                ..frame.clone()
            }) as Arc<dyn std::any::Any + Send + Sync>),
            Some(previous.clone() as _),
        ];
        let mut outs = Outputs::for_specs(&kind.outputs);
        node.process(
            &FrameContext::new(f, "detect"),
            &Inputs::from_parts(&kind.inputs, packets),
            &mut outs,
        )
        .expect("process");
        let hands = outs.get::<Hands>("hands").expect("hands").clone();
        seen.push(hands.hands.iter().map(|h| h.side).collect());
        previous = Arc::new(hands);
    }
    seen
}

#[test]
fn a_hand_outside_the_tracking_crop_is_found_by_the_whole_frame_search() {
    let right = vec![Side::Right];
    let both = vec![Side::Left, Side::Right];
    // Searching every 3rd frame: the crop around the right hand misses the left one until then;
    // from there on the crop holds both.
    let seen = hands_beside_a_tracked_one(3, 5);
    assert_eq!(
        seen,
        vec![right.clone(), right.clone(), both.clone(), both.clone(), both],
        "{seen:?}"
    );
    // Without the search the left hand is never seen.
    let seen = hands_beside_a_tracked_one(0, 5);
    assert!(seen.iter().all(|s| *s == right), "{seen:?}");
}
