//! The shipped folder graph on a real frame no one here made (the KeypointFusion fixture, MIT):
//! the one real hand is tracked, no false hand appears (the forearm and the pillar once drew
//! fits), its keypoints land on MediaPipe's own landmarks for the frame, its surface on the observed
//! one (not lost), and it is reported lost exactly when the quality report finds its surface off
//! the observed one (refine's surface test).

mod common;

use common::sharpy_ok;
use std::path::{Path, PathBuf};

const FIXTURE: &str = "tests/fixtures/keypointfusion";

/// Median 2D error and PCK@0.3 of the real-frame targets, in palm lengths.
const MAX_MEDIAN_PALM: f64 = 0.10;
const MIN_PCK: f64 = 0.95;
/// The real-frame target for the fit's depth residual (the KeypointFusion fit: 5.2 mm when
/// written).
const MAX_RESIDUAL_MM: f64 = 8.0;

fn out_dir() -> PathBuf {
    out_dir_named("real_frame")
}

fn out_dir_named(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("output folder");
    dir
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn point(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("a coordinate array")
        .iter()
        .map(|c| c.as_f64().expect("a number"))
        .collect()
}

#[test]
fn the_keypointfusion_hand_is_tracked_onto_mediapipes_landmarks() {
    let out = out_dir();
    track_fixture(&out, &[]);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let intr: Vec<f64> = std::fs::read_to_string(root.join(FIXTURE).join("cam_intrinsics.txt"))
        .expect("intrinsics")
        .split_whitespace()
        .map(|v| v.parse().expect("a number"))
        .collect();
    let reference = json(&root.join(FIXTURE).join("mediapipe_static.json"));
    let landmarks: Vec<Vec<f64>> = reference["frames"][0]["hands"][0]["landmarks_px"]
        .as_array()
        .expect("MediaPipe's hand")
        .iter()
        .map(point)
        .collect();
    let rows = std::fs::read_to_string(out.join("results.jsonl")).expect("results.jsonl");
    let row: serde_json::Value = serde_json::from_str(rows.lines().next().expect("a row")).expect("row");
    let hands = row["hands"].as_array().expect("hands");
    assert_eq!(hands.len(), 1, "one real hand, no false one: {hands:?}");
    let hand = &hands[0];
    // A right hand: MediaPipe labels it "Left", the mirror, on an unmirrored image.
    assert_eq!(hand["side"], "right");
    let palm = (landmarks[0][0] - landmarks[9][0]).hypot(landmarks[0][1] - landmarks[9][1]);
    let mut errors: Vec<f64> = hand["keypoints"]
        .as_array()
        .expect("keypoints")
        .iter()
        .map(point)
        .zip(&landmarks)
        .map(|(k, l)| {
            let (u, v) = (intr[0] * k[0] / k[2] + intr[2], intr[1] * k[1] / k[2] + intr[3]);
            (u - l[0]).hypot(v - l[1]) / palm
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let pck = errors.iter().filter(|&&e| e <= 0.3).count() as f64 / errors.len() as f64;
    assert!(
        median <= MAX_MEDIAN_PALM && pck >= MIN_PCK,
        "median {median:.3} palm lengths, PCK@0.3 {:.1} %",
        100.0 * pck
    );
    // The quality report judged the one hand, and refine's surface test (25 mm by default) agrees
    // with its depth residual.
    let quality = json(&out.join("quality.json"));
    assert_eq!(quality["right"]["fits"], 1, "{quality}");
    let rows = std::fs::read_to_string(out.join("quality.jsonl")).expect("quality.jsonl");
    let q: serde_json::Value = serde_json::from_str(rows.lines().next().expect("a row")).expect("row");
    let residual = q["hands"][0]["depth_residual_mm"]
        .as_f64()
        .expect("a depth residual");
    assert_eq!(
        hand["status"] == "lost",
        residual > 25.0,
        "{hand} with a depth residual of {residual:.1} mm"
    );
    // The fingers curl round the box, away from the camera, which the landmarks alone leave open:
    // the free space of a track's first fit puts them behind the surface measured around them
    // (without it they came out 5 cm in front, and the fit was lost at a 50 mm residual); stage 2
    // pairs each point with the nearest visible vertex, since most of the network's F puts it on
    // the far side of the hand (9.3 mm with those pairs).
    assert!(
        hand["status"] != "lost" && residual <= MAX_RESIDUAL_MM,
        "{} at a depth residual of {residual:.1} mm",
        hand["status"]
    );
}

/// Runs `examples/track_folder.ron` on the fixture into `out` with `--set` values `sets`.
fn track_fixture(out: &Path, sets: &[&str]) {
    let (out, source) = (out.to_string_lossy(), format!("source.path={FIXTURE}"));
    let mut args = vec![
        "run",
        "examples/track_folder.ron",
        "--quiet",
        "--out",
        &out,
        "--set",
        &source,
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    sharpy_ok(&args);
}

#[test]
fn the_quality_report_takes_refines_measure_of_the_fit_as_its_own_render_would_give_it() {
    // With its surface test on, refine measures each fit and the quality sink takes that; with
    // the test off, the sink renders the same fit itself. Only the status may differ.
    let (with, without) = (out_dir_named("quality_from_refine"), out_dir_named("quality_own"));
    track_fixture(&with, &[]);
    track_fixture(&without, &["refine.lost_max_surface=0"]);
    let row = |dir: &Path| -> serde_json::Value {
        let rows = std::fs::read_to_string(dir.join("quality.jsonl")).expect("quality.jsonl");
        let mut v: serde_json::Value =
            serde_json::from_str(rows.lines().next().expect("a row")).expect("row");
        v["hands"][0]["status"] = serde_json::Value::Null;
        v
    };
    let measured = row(&with);
    assert!(measured["hands"][0]["depth_residual_mm"].is_f64(), "{measured}");
    assert_eq!(measured, row(&without));
}
