//! The overlay sink writes one PNG per N-th frame: the ground-truth hand when no states are
//! connected, and the tracked mesh (segments coloured by uncertainty) when they are.

use sharpy_messages::{
    Frame, HandState, HandStates, HandUncertainty, SegmentUncertainty, TrackStatus, Uncertainties,
};
use sharpy_nodes::source::synthetic::{Generator, HandSet, Sequence, SynthConfig};
use sharpy_runtime::{BuildContext, FrameContext, Inputs, Node, Outputs, ParamValue, Params};
use std::sync::Arc;

fn frames(n: u64) -> Vec<Frame> {
    let mut g = Generator::new(SynthConfig {
        sequence: Sequence::Fist,
        frames: n as usize,
        hands: HandSet::Both,
        width: 160,
        height: 120,
        ..SynthConfig::default()
    })
    .expect("generator");
    (0..n).map(|i| g.frame(i).expect("frame")).collect()
}

fn build(dir: &std::path::Path, every: i64) -> (sharpy_runtime::NodeKind, Box<dyn Node>) {
    let kind = sharpy_nodes::registry()
        .get("overlay")
        .expect("registered")
        .clone();
    let mut given = std::collections::BTreeMap::new();
    given.insert("every".to_string(), ParamValue::Int(every));
    let params = Params::resolve(&kind.params, given).expect("params");
    let ctx = BuildContext {
        node_id: "overlay".into(),
        out_dir: dir.to_path_buf(),
        base_dir: dir.to_path_buf(),
    };
    let node = (kind.factory)(&ctx, &params).expect("build");
    (kind, node)
}

#[test]
fn writes_every_nth_frame_with_the_ground_truth_hand() {
    let dir = std::env::temp_dir().join(format!("sharpy-overlay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (kind, mut node) = build(&dir, 2);
    node.start().expect("start");
    let fs = frames(5);
    for f in &fs {
        let inputs = Inputs::from_parts(&kind.inputs, vec![Some(Arc::new(f.clone())), None, None]);
        node.process(
            &FrameContext::new(f.index, "overlay"),
            &inputs,
            &mut Outputs::for_specs(&[]),
        )
        .expect("process");
    }
    node.finish().expect("finish");
    for i in 0..5 {
        let p = dir.join("overlay").join(format!("{i:06}.png"));
        assert_eq!(p.exists(), i % 2 == 0, "{}", p.display());
    }
    let img = image::open(dir.join("overlay/000000.png"))
        .expect("png")
        .to_rgb8();
    assert_eq!(img.dimensions(), (160, 120));
    // The hand is drawn: pixels under the mask differ from the plain colour image.
    let f = &fs[0];
    let index = f
        .ground_truth
        .as_ref()
        .and_then(|g| g.hand_index.as_ref())
        .expect("index");
    let changed = index
        .pixels()
        .filter(|&(x, y, &k)| k > 0 && img.get_pixel(x, y).0 != *f.color.get(x, y).expect("px"))
        .count();
    let hand = index.data().iter().filter(|&&k| k > 0).count();
    assert!(changed * 2 > hand, "{changed} of {hand} hand pixels changed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn colours_uncertain_segments_of_tracked_hands() {
    let dir = std::env::temp_dir().join(format!("sharpy-overlay-states-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (kind, mut node) = build(&dir, 1);
    node.start().expect("start");
    let f = frames(1).remove(0);
    let gt = f.ground_truth.clone().expect("truth");
    let mut states = HandStates {
        frame: 0,
        hands: vec![],
    };
    let mut verdicts = Uncertainties {
        frame: 0,
        hands: vec![],
    };
    for t in &gt.hands {
        let model = sharpy_hand::builtin::builtin_hand(t.side);
        let skinner = sharpy_hand::Skinner::new(&model).expect("skinner");
        let pose = t.pose.clone().expect("synthetic truth has a pose");
        let params =
            sharpy_hand::ManoParams::from_slices(&pose.pose_axis_angle, &pose.betas, &pose.trans).expect("p");
        let mut out = skinner.output();
        skinner.forward(&params, &mut out);
        states.hands.push(HandState {
            side: t.side,
            status: TrackStatus::Tracking,
            pose,
            keypoints: t.keypoints,
            vertices: out.vertices.iter().map(|v| v.map(|c| c as f32)).collect(),
            energy: 0.0,
            iterations: 0,
            num_matches: 0,
        });
        // Everything error-prone: the whole hand must turn red.
        let seg = SegmentUncertainty {
            error_3d: true,
            ..SegmentUncertainty::default()
        };
        verdicts.hands.push(HandUncertainty {
            side: t.side,
            segments: [seg; 20],
            uncertain_params: [true; 23],
            uncertain_keypoints: [true; 21],
            wrong_observations: None,
        });
    }
    let inputs = Inputs::from_parts(
        &kind.inputs,
        vec![
            Some(Arc::new(f.clone())),
            Some(Arc::new(states)),
            Some(Arc::new(verdicts)),
        ],
    );
    node.process(
        &FrameContext::new(0, "overlay"),
        &inputs,
        &mut Outputs::for_specs(&[]),
    )
    .expect("process");
    let img = image::open(dir.join("overlay/000000.png"))
        .expect("png")
        .to_rgb8();
    let index = gt.hand_index.as_ref().expect("index");
    let (mut red, mut hand) = (0, 0);
    for (x, y, &k) in index.pixels() {
        if k > 0 {
            hand += 1;
            let p = img.get_pixel(x, y).0;
            red += (p[0] as i32 > p[1] as i32 + 40) as usize;
        }
    }
    assert!(red * 2 > hand, "{red} of {hand} hand pixels red");
    let _ = std::fs::remove_dir_all(&dir);
}
