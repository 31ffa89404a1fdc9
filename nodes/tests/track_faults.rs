//! `initialize` and `refine` on data they cannot fit. A fit that diverges: the hand is reported
//! lost (and the next frame starts it afresh), the run goes on, and the node's summary counts it.
//! Too few matches to fit (a sliver of a hand behind the other): the hand goes out `Lost` where it
//! was last estimated, or at its matches when it never was, not solved on the sliver nor left at
//! the camera's origin.

use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{
    BBox, DetectedHand, HandMatches, HandState, HandStates, LabelledHand, Match3d, Matches, PoseAndShape,
    TrackStatus,
};
use sharpy_nodes::track::refine::kind;
use sharpy_runtime::{BuildContext, FrameContext, Inputs, Node, NodeKind, Outputs, Packet, Params};
use std::sync::Arc;

fn start() -> HandStates {
    state([0.0, 0.0, 0.5], TrackStatus::Tracking)
}

/// A right hand estimated at `trans` with `status`, its keypoints there.
fn state(trans: [f64; 3], status: TrackStatus) -> HandStates {
    HandStates {
        frame: 0,
        hands: vec![HandState {
            side: Side::Right,
            status,
            pose: PoseAndShape {
                trans,
                ..PoseAndShape::default()
            },
            keypoints: [trans; 21],
            vertices: Vec::new(),
            energy: 0.0,
            iterations: 0,
            num_matches: 0,
        }],
    }
}

/// 60 C3d matches on the hand's surface, the first with a NaN target when `poisoned`.
fn matches(poisoned: bool) -> Matches {
    let mut m = patch(60, [0.0, 0.0, 0.5], 8);
    if poisoned {
        m.hands[0].c3d[0].point = [f32::NAN, 0.0, 0.5];
    }
    m
}

/// `n` C3d matches on a grid of `columns` columns, 2 mm apart, from `at`.
fn patch(n: u32, at: [f32; 3], columns: u32) -> Matches {
    let detection = DetectedHand {
        side: Side::Right,
        score: 1.0,
        bbox: BBox {
            x0: 0,
            y0: 0,
            x1: 8,
            y1: 8,
        },
        mask: Image::new(8, 8, 255),
        correspondence: Image::new(8, 8, [0.5; 3]),
        detector: None,
        landmarks: None,
    };
    let c3d = (0..n)
        .map(|i| Match3d {
            pixel: [i % 8, i / 8],
            point: [
                at[0] + 0.002 * (i % columns) as f32,
                at[1] + 0.002 * (i / columns) as f32,
                at[2],
            ],
            normal: [0.0, 0.0, -1.0],
            vertex: i * 20,
            label: (i % 16) as u8,
            distance: 0.001,
        })
        .collect();
    Matches {
        frame: 0,
        hands: vec![HandMatches {
            labelled: LabelledHand {
                detection,
                labels: Image::new(8, 8, 0),
                pixels_per_label: [4; sharpy_core::counts::NUM_LABELS],
            },
            c3d,
            c2d: Vec::new(),
            median_depth: at[2],
            filters: sharpy_tracking::matching::MatchConfig::default().filters(),
        }],
    }
}

#[test]
fn a_fit_that_goes_non_finite_reports_the_hand_lost_and_the_run_goes_on() {
    let k = kind();
    let mut node = build(&k);
    let mut run = |frame: u64, poisoned: bool| {
        let packets: Vec<Packet> = vec![Some(Arc::new(start())), Some(Arc::new(matches(poisoned))), None];
        process(
            &k,
            node.as_mut(),
            frame,
            packets,
            "a diverging fit is not an error of the run",
        )
    };
    let good = run(0, false);
    assert_eq!(good.hands.len(), 1);
    assert!(good.hands[0].pose.trans.iter().all(|v| v.is_finite()));
    let bad = run(1, true);
    assert_eq!(bad.hands.len(), 1, "the hand is still reported");
    assert_eq!(bad.hands[0].status, TrackStatus::Lost);
    assert!(bad.hands[0].keypoints.iter().flatten().all(|v| v.is_finite()));
    let summary = node.summary().expect("summary");
    assert!(summary.contains("1 fit(s) went NaN or infinite"), "{summary}");
    assert_eq!(node.warnings(), 1, "counted in stats.json");
}

/// A node of `kind` with default parameters.
fn build(kind: &NodeKind) -> Box<dyn Node> {
    let params = Params::resolve(&kind.params, Default::default()).expect("defaults");
    let ctx = BuildContext {
        node_id: kind.name.to_string(),
        out_dir: std::env::temp_dir(),
        base_dir: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")),
    };
    (kind.factory)(&ctx, &params).expect("build")
}

/// Frame `frame` through `node` with `packets` on its inputs, in their declared order; its states.
fn process(kind: &NodeKind, node: &mut dyn Node, frame: u64, packets: Vec<Packet>, why: &str) -> HandStates {
    let mut out = Outputs::for_specs(&kind.outputs);
    node.process(
        &FrameContext::new(frame, kind.name),
        &Inputs::from_parts(&kind.inputs, packets),
        &mut out,
    )
    .expect(why);
    out.get::<HandStates>("states").expect("states").clone()
}

/// One frame through a fresh node of `kind`: its states and summary.
fn run(kind: NodeKind, packets: Vec<Packet>) -> (HandStates, Option<String>) {
    let mut node = build(&kind);
    let states = process(
        &kind,
        node.as_mut(),
        1,
        packets,
        "too few matches is not an error of the run",
    );
    (states, node.summary())
}

fn mean(points: &[[f64; 3]]) -> [f64; 3] {
    std::array::from_fn(|k| points.iter().map(|p| p[k]).sum::<f64>() / points.len() as f64)
}

#[test]
fn a_lost_hand_with_too_few_matches_to_initialise_stays_where_it_was_last_estimated() {
    let kind = sharpy_nodes::track::initialize::kind();
    let last = state([0.05, -0.02, 0.52], TrackStatus::Lost);
    let (out, _) = run(
        kind,
        vec![
            Some(Arc::new(patch(20, [0.3, 0.1, 0.8], 5))),
            Some(Arc::new(last.clone())),
        ],
    );
    assert_eq!(out.hands.len(), 1);
    let h = &out.hands[0];
    assert_eq!(h.status, TrackStatus::Lost);
    assert_eq!(h.num_matches, 20);
    assert_eq!(
        h.pose.trans, last.hands[0].pose.trans,
        "the last estimate, not a solve on 20 matches"
    );
    assert_eq!(h.keypoints, last.hands[0].keypoints);
}

#[test]
fn a_new_hand_with_too_few_matches_is_placed_at_its_matches_not_at_the_camera() {
    let kind = sharpy_nodes::track::initialize::kind();
    let at = [0.1f32, -0.05, 0.6];
    let m = patch(20, at, 5);
    let points: Vec<[f64; 3]> = m.hands[0].c3d.iter().map(|m| m.point.map(f64::from)).collect();
    let (out, _) = run(kind, vec![Some(Arc::new(m)), None]);
    let h = &out.hands[0];
    assert_eq!(h.status, TrackStatus::Lost);
    let c = mean(&h.keypoints);
    let patch = mean(&points);
    let off = (0..3).map(|k| (c[k] - patch[k]).powi(2)).sum::<f64>().sqrt();
    assert!(off < 1e-6, "keypoints centred {off} m from the matches");
}

#[test]
fn refine_passes_a_tracked_hand_with_too_few_matches_on_lost_and_unfitted() {
    let kind = sharpy_nodes::track::refine::kind();
    let start = state([0.0, 0.0, 0.5], TrackStatus::Tracking);
    // 12 matches, fewer than the 30 a fit needs to be kept, at a place the hand is not.
    let (out, summary) = run(
        kind,
        vec![
            Some(Arc::new(start.clone())),
            Some(Arc::new(patch(12, [0.2, 0.2, 0.9], 5))),
            None,
        ],
    );
    let h = &out.hands[0];
    assert_eq!(h.status, TrackStatus::Lost);
    assert_eq!(h.num_matches, 12);
    assert_eq!(
        h.pose.trans, start.hands[0].pose.trans,
        "the start goes out as it came"
    );
    let summary = summary.expect("summary");
    assert!(summary.contains("1 lost"), "{summary}");
}
