//! The landmarks of the pure-Rust MediaPipe Hands against MediaPipe's own Python solution
//! (0.10.14, `tools/mediapipe_reference.py --mode static`) on committed frames: a real
//! third-person photograph (KeypointFusion, MIT) and two synthetic renders of ours.

use sharpy_core::Side;
use sharpy_geometry::Image;
use sharpy_landmarks::{HandLandmarks, HandTracker, TrackerConfig};
use std::path::{Path, PathBuf};

/// Largest median landmark distance to MediaPipe's, in pixels: the two run the same models, so
/// what remains is float rounding and the warp's interpolation (OpenCV's fixed-point bilinear).
const TOLERANCE_PX: f64 = 0.5;

fn shipped_landmark_model() -> &'static [u8] {
    sharpy_landmarks::SHIPPED_LANDMARK_MODEL.expect("the tests run with the embedded models")
}

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn load_rgb(path: &Path) -> Image<[u8; 3]> {
    let rgb = image::open(path).expect("fixture image").to_rgb8();
    let (w, h) = rgb.dimensions();
    Image::from_vec(w, h, rgb.pixels().map(|p| p.0).collect()).expect("image size")
}

/// MediaPipe's hands of one frame: its label and its 21 landmarks (pixels).
fn reference(json: &Path, image: &str) -> Vec<(String, Vec<[f64; 2]>)> {
    let text = std::fs::read_to_string(json).expect("reference JSON");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let frame = v["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .find(|f| f["image"] == image)
        .expect("the frame is in the reference");
    frame["hands"]
        .as_array()
        .expect("hands")
        .iter()
        .map(|h| {
            let points = h["landmarks_px"]
                .as_array()
                .expect("landmarks")
                .iter()
                .map(|p| [p[0].as_f64().expect("x"), p[1].as_f64().expect("y")])
                .collect();
            (h["label"].as_str().expect("label").to_string(), points)
        })
        .collect()
}

fn median_distance(ours: &HandLandmarks, theirs: &[[f64; 2]]) -> f64 {
    let mut d: Vec<f64> = ours
        .points
        .iter()
        .zip(theirs)
        .map(|(a, b)| ((a[0] as f64 - b[0]).powi(2) + (a[1] as f64 - b[1]).powi(2)).sqrt())
        .collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Runs the still-image tracker on `image` and holds each hand against MediaPipe's.
fn check_frame(image: &Path, json: &Path) -> Vec<HandLandmarks> {
    let mut tracker = HandTracker::shipped(TrackerConfig {
        track: false,
        ..TrackerConfig::default()
    })
    .expect("the shipped models load");
    let ours = tracker.process(&load_rgb(image)).expect("inference");
    let name = image.file_name().and_then(|n| n.to_str()).expect("file name");
    let theirs = reference(json, name);
    assert_eq!(
        ours.len(),
        theirs.len(),
        "{name}: hands found, ours vs MediaPipe's"
    );
    for (label, points) in &theirs {
        let hand = ours
            .iter()
            .min_by(|a, b| median_distance(a, points).total_cmp(&median_distance(b, points)))
            .expect("a hand");
        let d = median_distance(hand, points);
        assert!(
            d <= TOLERANCE_PX,
            "{name}: median landmark distance {d:.3} px > {TOLERANCE_PX}"
        );
        // MediaPipe names the side of a mirrored image; ours is the side in the camera's image.
        let side = if label == "Left" { Side::Right } else { Side::Left };
        assert_eq!(hand.side, side, "{name}: MediaPipe says {label}");
    }
    ours
}

#[test]
fn the_real_photograph_gives_mediapipes_landmarks() {
    let hands = check_frame(
        &fixture("../tests/fixtures/keypointfusion/rgb/000000.png"),
        &fixture("../tests/fixtures/keypointfusion/mediapipe_static.json"),
    );
    // The person's right hand, holding the box (its thumb on the box's near face).
    assert_eq!(hands.len(), 1);
    assert_eq!(hands[0].side, Side::Right);
}

#[test]
fn synthetic_renders_give_mediapipes_landmarks() {
    for name in ["synthetic_right.png", "synthetic_left.png"] {
        check_frame(
            &fixture(&format!("tests/fixtures/{name}")),
            &fixture("tests/fixtures/mediapipe_static.json"),
        );
    }
}

#[test]
fn a_file_that_is_not_a_model_is_refused_with_its_name() {
    let garbage = b"TFL3 but not really a flatbuffer";
    let err = HandTracker::new(
        ("palm.tflite", garbage),
        ("hand.tflite", garbage),
        TrackerConfig::default(),
    )
    .expect_err("refused");
    assert!(err.to_string().contains("palm.tflite"), "{err}");
    // The landmark model given as the palm model: the wrong tensors, named.
    let err = HandTracker::new(
        ("hand_as_palm.tflite", shipped_landmark_model()),
        ("hand.tflite", shipped_landmark_model()),
        TrackerConfig::default(),
    )
    .expect_err("refused");
    assert!(
        err.to_string().contains("hand_as_palm.tflite") && err.to_string().contains("192"),
        "{err}"
    );
}

#[test]
fn tracking_skips_palm_detection_while_every_hand_is_tracked() {
    let image = load_rgb(&fixture("../tests/fixtures/keypointfusion/rgb/000000.png"));
    let mut tracker = HandTracker::shipped(TrackerConfig {
        max_hands: 1,
        ..TrackerConfig::default()
    })
    .expect("loads");
    let first = tracker.process(&image).expect("inference");
    assert!(tracker.ran_palm_detection());
    let second = tracker.process(&image).expect("inference");
    assert!(
        !tracker.ran_palm_detection(),
        "one hand tracked of at most one: no palm detection"
    );
    assert_eq!((first.len(), second.len()), (1, 1));
    // The same image: the tracked region finds the same hand within a few pixels.
    let wrist = |h: &HandLandmarks| h.points[0];
    let (a, b) = (wrist(&first[0]), wrist(&second[0]));
    assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 5.0, "{a:?} vs {b:?}");
}
