//! JSONL results round trip: rows written by the sink's writer read back equal, with the
//! uncertainty and ground truth fields; a broken line errors with its number.

mod common;

use common::*;
use sharpy_hand::Side;
use sharpy_io::{JsonlWriter, Row, read_rows};
use sharpy_messages::{
    Frame, GroundTruth, HandState, HandStates, HandTruth, HandUncertainty, PoseAndShape, SegmentUncertainty,
    TrackStatus, Uncertainties,
};

fn pose(k: f64) -> PoseAndShape {
    PoseAndShape {
        pose_axis_angle: std::array::from_fn(|i| k * i as f64 * 0.01),
        pose_anatomical: std::array::from_fn(|i| -k * i as f64 * 0.02),
        global_rot: [0.1 * k, 0.2, 1.0 / 3.0],
        trans: [0.01, -0.02, 0.5 + k],
        betas: std::array::from_fn(|i| i as f64 / 7.0),
    }
}

fn frame(i: u64) -> Frame {
    Frame {
        index: i,
        timestamp_ns: i * PERIOD_NS,
        intrinsics: intrinsics(),
        color: color(i),
        depth: depth(i),
        ground_truth: (i != 1).then(|| GroundTruth {
            hands: vec![HandTruth {
                side: Side::Left,
                pose: Some(pose(0.5)),
                keypoints: std::array::from_fn(|j| [j as f64 * 0.001, 0.1, 0.6]),
                segment_visible: Some([0.25; 20]),
            }],
            ..GroundTruth::default()
        }),
    }
}

fn states(i: u64) -> HandStates {
    HandStates {
        frame: i,
        hands: vec![HandState {
            side: Side::Left,
            status: if i == 0 {
                TrackStatus::Initialized
            } else {
                TrackStatus::Tracking
            },
            pose: pose(1.0),
            keypoints: std::array::from_fn(|j| [0.1 + j as f64 * 1e-3, std::f64::consts::PI, 0.7]),
            vertices: vec![[0.0; 3]; 5],
            energy: if i == 2 { f64::NAN } else { 12.5 },
            iterations: 7,
            num_matches: 321,
        }],
    }
}

fn uncertainty(i: u64) -> Uncertainties {
    let mut segments = [SegmentUncertainty::default(); 20];
    segments[5] = SegmentUncertainty {
        unobserved: true,
        error_2d: false,
        error_3d: true,
        visible_ratio: 0.05,
        error_2d_ratio: 0.1,
        error_3d_ratio: 0.6,
    };
    Uncertainties {
        frame: i,
        hands: vec![HandUncertainty {
            side: Side::Left,
            segments,
            uncertain_params: std::array::from_fn(|p| p % 5 == 0),
            uncertain_keypoints: [false; 21],
            wrong_observations: None,
        }],
    }
}

#[test]
fn rows_round_trip() {
    let dir = scratch("jsonl");
    let path = dir.join("results.jsonl");
    let mut w = JsonlWriter::create(&path).expect("create");
    let mut written = Vec::new();
    for i in 0..3 {
        let (f, s, u) = (frame(i), states(i), uncertainty(i));
        let row = if i == 1 {
            Row::new(&f, None, None)
        } else {
            Row::new(&f, Some(&s), Some(&u))
        };
        w.write(&row).expect("write");
        written.push(row);
    }
    // Flushed per row: readable before the writer is dropped.
    let rows = read_rows(&path).expect("read");
    assert_eq!(rows, written);
    assert!(rows[1].hands.is_empty() && rows[1].ground_truth.is_none());
    let h = &rows[0].hands[0];
    assert_eq!(h.status, Some(TrackStatus::Initialized));
    assert_eq!(h.keypoints.len(), 21);
    assert_eq!(h.pose_axis_angle.len(), 48);
    assert_eq!(h.pose_anatomical.len(), 23);
    assert_eq!(h.segments.as_ref().expect("segments").len(), 20);
    assert_eq!(h.uncertain_params.as_ref().expect("params").len(), 23);
    assert_eq!(rows[2].hands[0].energy, None, "NaN energy is written as absent");
    let gt = rows[0].ground_truth.as_ref().expect("gt");
    assert_eq!(gt.hands[0].segment_visible.as_deref(), Some(&[0.25f32; 20][..]));
    assert!(gt.hands[0].status.is_none());

    // The line format: field names a script can rely on.
    let text = std::fs::read_to_string(&path).expect("text");
    let first: serde_json::Value = serde_json::from_str(text.lines().next().expect("line")).expect("json");
    for key in ["frame", "timestamp_ns", "hands", "ground_truth"] {
        assert!(first.get(key).is_some(), "{key}");
    }
    assert_eq!(first["hands"][0]["status"], "initialized");
    assert_eq!(first["hands"][0]["side"], "left");
    assert_eq!(
        first["hands"][0]["segments"][5]["error_3d_ratio"]
            .as_f64()
            .map(|x| x as f32),
        Some(0.6)
    );
}

#[test]
fn a_broken_line_is_named() {
    let dir = scratch("jsonl-bad");
    let path = dir.join("bad.jsonl");
    let good = serde_json::to_string(&Row::new(&frame(0), None, None)).expect("json");
    std::fs::write(&path, format!("{good}\n\n{{\"frame\": 1, \"hands\": 3}}\n")).expect("write");
    let msg = read_rows(&path).expect_err("bad line").to_string();
    assert!(msg.contains("bad.jsonl") && msg.contains("line 3"), "{msg}");
}
