//! The front half on frames of the real synthetic source (oracle → correspond → match), and the
//! metrics sink against `sharpy eval` on the `jsonl` sink's output of the same run.

use sharpy_graph::Registry;
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{ManoParams, Side, Skinner};
use sharpy_messages::{Frame, HandState, HandStates, Hands, Labelled, Matches, PoseAndShape, TrackStatus};
use sharpy_runtime::{
    BuildContext, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, OutputSpec, Outputs, ParamValue,
    Params, RunOptions,
};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

fn build(reg: &Registry, kind: &str, params: &[(&str, ParamValue)], out: &Path) -> (Box<dyn Node>, NodeKind) {
    let k = reg.get(kind).unwrap_or_else(|| panic!("kind {kind}")).clone();
    let given: BTreeMap<String, ParamValue> =
        params.iter().map(|(n, v)| (n.to_string(), v.clone())).collect();
    let p = Params::resolve(&k.params, given).expect("params");
    let ctx = BuildContext {
        node_id: kind.to_string(),
        out_dir: out.to_path_buf(),
        base_dir: out.to_path_buf(),
    };
    ((k.factory)(&ctx, &p).expect("build"), k)
}

fn step(node: &mut Box<dyn Node>, k: &NodeKind, frame: u64, inputs: Vec<sharpy_runtime::Packet>) -> Outputs {
    let ins = Inputs::from_parts(&k.inputs, inputs);
    let mut outs = Outputs::for_specs(&k.outputs);
    let ctx = FrameContext::new(frame, k.name);
    assert_eq!(
        node.process(&ctx, &ins, &mut outs).expect("process"),
        Flow::Continue
    );
    outs
}

fn arc<T: Send + Sync + 'static>(x: T) -> sharpy_runtime::Packet {
    Some(Arc::new(x))
}

fn posed_vertices(skinner: &Skinner, pose: &PoseAndShape) -> Vec<[f64; 3]> {
    let p = ManoParams::from_slices(&pose.pose_axis_angle, &pose.betas, &pose.trans).expect("truth pose");
    let mut out = skinner.output();
    skinner.forward(&p, &mut out);
    out.vertices
}

#[test]
fn synthetic_frames_give_good_matches_within_budget() {
    let reg = sharpy_nodes::registry();
    let dir = std::env::temp_dir().join("sharpy-track-front");
    std::fs::create_dir_all(&dir).expect("dir");
    let (mut src, ks) = build(
        &reg,
        "synthetic",
        &[
            ("frames", ParamValue::Int(40)),
            ("sequence", ParamValue::Str("tour".into())),
        ],
        &dir,
    );
    let (mut oracle, ko) = build(&reg, "oracle", &[], &dir);
    let (mut corr, kc) = build(&reg, "correspond", &[], &dir);
    let (mut seg, km) = build(&reg, "match", &[], &dir);
    let (mut unc, _) = build(
        &reg,
        "match",
        &[("mode", ParamValue::Str("unconstrained".into()))],
        &dir,
    );
    let skinner = Skinner::new(&builtin_hand(Side::Right)).expect("skinner");
    for i in 0..40u64 {
        let outs = step(&mut src, &ks, i, vec![]);
        if i % 8 != 0 {
            continue;
        }
        let frame: Frame = outs.get::<Frame>("frame").expect("frame").clone();
        let hands = step(&mut oracle, &ko, i, vec![arc(frame.clone())])
            .get::<Hands>("hands")
            .expect("hands")
            .clone();
        assert_eq!(hands.hands.len(), 1, "frame {i}: one right hand");
        let lab = step(&mut corr, &kc, i, vec![arc(hands)])
            .get::<Labelled>("labelled")
            .expect("labelled")
            .clone();
        let truth = &frame.ground_truth.as_ref().expect("truth").hands[0];
        let verts = posed_vertices(&skinner, truth.pose.as_ref().expect("synthetic truth has a pose"));
        for (name, node) in [("segment", &mut seg), ("unconstrained", &mut unc)] {
            let m = step(node, &km, i, vec![arc(lab.clone()), arc(frame.clone())]);
            let hm = &m.get::<Matches>("matches").expect("matches").hands[0];
            let mut d: Vec<f64> = hm
                .c3d
                .iter()
                .map(|c| {
                    let v = verts[c.vertex as usize];
                    1000.0
                        * (0..3)
                            .map(|a| (c.point[a] as f64 - v[a]).powi(2))
                            .sum::<f64>()
                            .sqrt()
                })
                .collect();
            d.sort_by(|a, b| a.total_cmp(b));
            let med = d[d.len() / 2];
            println!(
                "frame {i} {name}: |C3d| {} |C2d| {}, vertex–point median {med:.2} mm",
                hm.c3d.len(),
                hm.c2d.len()
            );
            assert!((500..=3000).contains(&hm.c3d.len()), "|C3d| {}", hm.c3d.len());
            assert!(med < 6.0, "median {med}");
        }
    }
}

/// A stand-in tracker: the truth moved by a known offset, statuses scripted.
struct FakeTrack;

impl Node for FakeTrack {
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let frame = inputs.require::<Frame>("frame")?;
        let gt = frame.ground_truth.as_ref().ok_or("no truth")?;
        if ctx.frame == 2 {
            outputs.put(
                "states",
                HandStates {
                    frame: frame.index,
                    hands: vec![],
                },
            )?;
            return Ok(Flow::Continue);
        }
        let hands = gt
            .hands
            .iter()
            .map(|t| {
                let mut kp = t.keypoints;
                for (k, p) in kp.iter_mut().enumerate() {
                    p[k % 3] += 0.001 * (k as f64 + ctx.frame as f64) / 3.0;
                }
                let mut pose = t.pose.clone().expect("synthetic truth has a pose");
                pose.betas[0] += 0.3 / (1.0 + ctx.frame as f64);
                HandState {
                    side: t.side,
                    status: if ctx.frame == 0 || ctx.frame == 5 {
                        TrackStatus::Initialized
                    } else {
                        TrackStatus::Tracking
                    },
                    pose,
                    keypoints: kp,
                    vertices: vec![],
                    energy: 1.0,
                    iterations: 3,
                    num_matches: 100,
                }
            })
            .collect();
        outputs.put(
            "states",
            HandStates {
                frame: frame.index,
                hands,
            },
        )?;
        Ok(Flow::Continue)
    }
}

#[test]
fn eval_of_the_jsonl_equals_the_metrics_sink() {
    let mut reg = sharpy_nodes::registry();
    reg.register(
        NodeKind::new("fake_track", "truth plus offsets", |_, _| Ok(Box::new(FakeTrack)))
            .input(sharpy_runtime::InputSpec::required::<Frame>("frame", "frames"))
            .output(OutputSpec::of::<HandStates>("states", "states")),
    )
    .expect("a new kind name");
    let text = r#"(
        threads: 2,
        nodes: [
            (id: "src", kind: "synthetic", params: {"frames": 12, "side": "both", "width": 320, "height": 240}),
            (id: "track", kind: "fake_track"),
            (id: "jsonl", kind: "jsonl"),
            (id: "metrics", kind: "metrics"),
        ],
        edges: [
            (from: "src.frame", to: "track.frame"),
            (from: "src.frame", to: "jsonl.frame"),
            (from: "track.states", to: "jsonl.states"),
            (from: "src.frame", to: "metrics.frame"),
            (from: "track.states", to: "metrics.states"),
        ],
    )"#;
    let path = Path::new("eval_test.ron");
    let g = sharpy_graph::parse_graph(text, path).expect("graph");
    let checked = sharpy_graph::check(&g, path, &reg, &[]).expect("check");
    let out = std::env::temp_dir().join("sharpy-track-eval");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).expect("out");
    let report = sharpy_runtime::run(checked.instantiate(&out).expect("build"), RunOptions::default());
    assert!(report.first_error().is_none(), "{:?}", report.first_error());
    let table = &report
        .summaries
        .iter()
        .find(|(id, _)| id == "metrics")
        .expect("metrics summary")
        .1;
    println!("{table}");
    let sink: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).expect("metrics.json"))
            .expect("json");
    let eval = sharpy_tracking::metrics::evaluate_file(&out.join("results.jsonl"), "builtin").expect("eval");
    assert_eq!(serde_json::to_value(&eval).expect("json"), sink);
    assert_eq!(&eval.table(), table);
    assert_eq!(eval.frames, 12);
    assert!(
        eval.sides.iter().all(|s| s.missed == 1),
        "frame 2 has no estimate"
    );
    assert!(eval.all.mepe_mm.is_some_and(|m| m > 1.0 && m < 20.0));
}
