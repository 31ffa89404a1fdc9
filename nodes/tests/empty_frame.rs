//! A frame without pixels (what the zenoh subscriber delivers for one that was lost) passes every
//! stage and sink that reads frames: no error, no panic, no hand made up.

use sharpy_messages::{Frame, HandStates, Hands, Labelled, Matches, Uncertainties};
use sharpy_runtime::{BuildContext, FrameContext, Inputs, Outputs, Packet, Params, PortType};
use std::collections::BTreeMap;
use std::sync::Arc;

fn empty_frame() -> Frame {
    Frame {
        index: 0,
        timestamp_ns: 0,
        intrinsics: Default::default(),
        color: sharpy_messages::Image::new(0, 0, [0; 3]),
        depth: sharpy_messages::Image::new(0, 0, 0),
        ground_truth: None,
    }
}

/// An empty message of the port's type.
fn empty(ty: PortType) -> Packet {
    let p: Arc<dyn std::any::Any + Send + Sync> = if ty == PortType::of::<Frame>() {
        Arc::new(empty_frame())
    } else if ty == PortType::of::<Hands>() {
        Arc::new(Hands::default())
    } else if ty == PortType::of::<Labelled>() {
        Arc::new(Labelled::default())
    } else if ty == PortType::of::<Matches>() {
        Arc::new(Matches::default())
    } else if ty == PortType::of::<HandStates>() {
        Arc::new(HandStates::default())
    } else if ty == PortType::of::<Uncertainties>() {
        Arc::new(Uncertainties::default())
    } else {
        return None;
    };
    Some(p)
}

#[test]
fn every_node_that_reads_frames_takes_a_frame_without_pixels() {
    let registry = sharpy_nodes::registry();
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("empty_frame");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).expect("out dir");
    let mut tried = Vec::new();
    for kind in registry.kinds() {
        let reads_frames = kind.inputs.iter().any(|i| i.ty == PortType::of::<Frame>());
        // The live view and the bridge need a peer; the calibration sink needs ground truth.
        if !reads_frames || ["foxglove_live", "zenoh_publish", "detector_calibration"].contains(&kind.name) {
            continue;
        }
        let ctx = BuildContext {
            node_id: kind.name.into(),
            out_dir: out.join(kind.name),
            base_dir: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."),
        };
        std::fs::create_dir_all(&ctx.out_dir).expect("node dir");
        let params = Params::resolve(&kind.params, BTreeMap::new()).expect("defaults");
        let mut node = match (kind.factory)(&ctx, &params) {
            Ok(n) => n,
            // Kinds that need a file or a choice to be built at all are not under test here.
            Err(_) => continue,
        };
        node.start()
            .unwrap_or_else(|e| panic!("{}: start: {e}", kind.name));
        let packets = kind.inputs.iter().map(|i| empty(i.ty)).collect();
        let inputs = Inputs::from_parts(&kind.inputs, packets);
        let mut outputs = Outputs::for_specs(&kind.outputs);
        node.process(&FrameContext::new(0, kind.name), &inputs, &mut outputs)
            .unwrap_or_else(|e| panic!("{}: {e}", kind.name));
        if let Some(h) = outputs.get::<Hands>("hands") {
            assert!(
                h.hands.is_empty(),
                "{}: hands found in a frame without pixels",
                kind.name
            );
        }
        node.finish()
            .unwrap_or_else(|e| panic!("{}: finish: {e}", kind.name));
        tried.push(kind.name);
    }
    let mut must = vec![
        "oracle",
        "match",
        "refine",
        "uncertainty",
        "jsonl",
        "overlay",
        "metrics",
        "mcap_writer",
    ];
    if registry.get("network").is_some_and(|k| !k.inputs.is_empty()) {
        must.push("network");
    }
    for must in must {
        assert!(tried.contains(&must), "{must} not tried: {tried:?}");
    }
}
