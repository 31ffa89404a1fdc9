//! The `refine` node on data that makes a fit diverge: the hand is reported lost (and the next
//! frame starts it afresh), the run goes on, and the node's summary counts it.

use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{
    BBox, DetectedHand, HandMatches, HandState, HandStates, LabelledHand, Match3d, Matches, PoseAndShape,
    TrackStatus,
};
use sharpy_nodes::track::refine::kind;
use sharpy_runtime::{BuildContext, FrameContext, Inputs, Outputs, Packet, Params};
use std::sync::Arc;

fn start() -> HandStates {
    HandStates {
        frame: 0,
        hands: vec![HandState {
            side: Side::Right,
            status: TrackStatus::Tracking,
            pose: PoseAndShape {
                trans: [0.0, 0.0, 0.5],
                ..PoseAndShape::default()
            },
            keypoints: [[0.0, 0.0, 0.5]; 21],
            vertices: Vec::new(),
            energy: 0.0,
            iterations: 0,
            num_matches: 0,
        }],
    }
}

/// 60 C3d matches on the hand's surface, the first with a NaN target when `poisoned`.
fn matches(poisoned: bool) -> Matches {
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
    };
    let c3d = (0..60u32)
        .map(|i| Match3d {
            pixel: [i % 8, i / 8],
            point: if poisoned && i == 0 {
                [f32::NAN, 0.0, 0.5]
            } else {
                [0.002 * (i % 8) as f32, 0.002 * (i / 8) as f32, 0.5]
            },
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
            median_depth: 0.5,
        }],
    }
}

#[test]
fn a_fit_that_goes_non_finite_reports_the_hand_lost_and_the_run_goes_on() {
    let k = kind();
    let params = Params::resolve(&k.params, Default::default()).expect("defaults");
    let ctx = BuildContext {
        node_id: "refine".into(),
        out_dir: std::env::temp_dir(),
        base_dir: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")),
    };
    let mut node = (k.factory)(&ctx, &params).expect("build");
    let mut run = |frame: u64, poisoned: bool| {
        let packets: Vec<Packet> = vec![Some(Arc::new(start())), Some(Arc::new(matches(poisoned))), None];
        let mut out = Outputs::for_specs(&k.outputs);
        node.process(
            &FrameContext::new(frame, "refine"),
            &Inputs::from_parts(&k.inputs, packets),
            &mut out,
        )
        .expect("a diverging fit is not an error of the run");
        out.get::<HandStates>("states").expect("states").clone()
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
