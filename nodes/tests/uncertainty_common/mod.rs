//! Shared by the uncertainty and clinical node tests: build a node from the registry, feed it
//! ports by name, and a "perfect tracker" (the ground-truth pose skinned on the built-in hand)
//! behind the real oracle → correspond → match nodes.

#![allow(dead_code)]

use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{HandParams, Side, Skinner};
use sharpy_messages::{Frame, HandState, HandStates, HandTruth, Matches, TrackStatus};
use sharpy_runtime::{
    BuildContext, FrameContext, Inputs, Node, NodeKind, Outputs, Packet, ParamValue, Params,
};
use std::any::Any;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// A node of `kind` built with `params` (others default), writing to `dir`.
pub fn node(kind: &str, params: &[(&str, ParamValue)], dir: &Path) -> (NodeKind, Box<dyn Node>) {
    let kind = sharpy_nodes::registry().get(kind).expect("registered").clone();
    let given: BTreeMap<String, ParamValue> =
        params.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    let params = Params::resolve(&kind.params, given).expect("params");
    let ctx = BuildContext {
        node_id: kind.name.into(),
        out_dir: dir.to_path_buf(),
        base_dir: dir.to_path_buf(),
    };
    let node = (kind.factory)(&ctx, &params).expect("build");
    (kind, node)
}

/// A packet from a message.
pub fn pk<T: Any + Send + Sync>(v: T) -> Packet {
    Some(Arc::new(v))
}

/// Runs one frame of a node with inputs given by port name (missing ports get "nothing").
pub fn step(kind: &NodeKind, node: &mut dyn Node, frame: u64, given: Vec<(&str, Packet)>) -> Outputs {
    let mut given: BTreeMap<&str, Packet> = given.into_iter().collect();
    let packets = kind
        .inputs
        .iter()
        .map(|s| given.remove(s.name).flatten())
        .collect();
    let inputs = Inputs::from_parts(&kind.inputs, packets);
    let mut out = Outputs::for_specs(&kind.outputs);
    node.process(&FrameContext::new(frame, kind.name), &inputs, &mut out)
        .expect("process");
    out
}

/// The ground truth of a hand as a fitted state: its pose skinned on the built-in hand.
pub fn truth_state(truth: &HandTruth) -> HandState {
    let skinner = Skinner::new(&builtin_hand(truth.side)).expect("skinner");
    let p = truth.pose.as_ref().expect("synthetic truth has a pose");
    let params = HandParams {
        rot: p.global_rot,
        trans: p.trans,
        theta: p.pose_anatomical,
        betas: p.betas,
    };
    let mut out = skinner.output();
    skinner.forward_hand(&params, &mut out).expect("skin");
    HandState {
        side: truth.side,
        status: TrackStatus::Tracking,
        pose: p.clone(),
        keypoints: out.keypoints,
        vertices: out.vertices.iter().map(|v| v.map(|x| x as f32)).collect(),
        energy: 0.0,
        iterations: 0,
        num_matches: 0,
    }
}

/// Truth states of a frame.
pub fn truth_states(frame: &Frame) -> HandStates {
    HandStates {
        frame: frame.index,
        hands: frame
            .ground_truth
            .as_ref()
            .map(|gt| gt.hands.iter().map(truth_state).collect())
            .unwrap_or_default(),
    }
}

/// The front of the pipeline: oracle (with the given corruption parameters) → correspond → match.
pub struct Front {
    oracle: (NodeKind, Box<dyn Node>),
    correspond: (NodeKind, Box<dyn Node>),
    matcher: (NodeKind, Box<dyn Node>),
}

impl Front {
    /// The three nodes, oracle parameters as given.
    pub fn new(oracle: &[(&str, ParamValue)], dir: &Path) -> Self {
        Self::with_match(oracle, &[], dir)
    }

    /// The three nodes, oracle and match parameters as given.
    pub fn with_match(oracle: &[(&str, ParamValue)], matching: &[(&str, ParamValue)], dir: &Path) -> Self {
        Front {
            oracle: node("oracle", oracle, dir),
            correspond: node("correspond", &[], dir),
            matcher: node("match", matching, dir),
        }
    }

    /// Matches of a frame.
    pub fn matches(&mut self, frame: &Arc<Frame>) -> Option<Arc<Matches>> {
        let i = frame.index;
        let fp: Packet = Some(frame.clone());
        let (k, n) = &mut self.oracle;
        let hands = step(k, n.as_mut(), i, vec![("frame", fp.clone())]).packets_of("hands");
        let (k, n) = &mut self.correspond;
        let labelled = step(k, n.as_mut(), i, vec![("hands", hands)]).packets_of("labelled");
        let (k, n) = &mut self.matcher;
        let m = step(k, n.as_mut(), i, vec![("labelled", labelled), ("frame", fp)]).packets_of("matches");
        m.and_then(|p| p.downcast::<Matches>().ok())
    }
}

/// Reads an output back as a packet.
pub trait PacketsOf {
    /// The packet set on output `name`.
    fn packets_of(&self, name: &str) -> Packet;
}

impl PacketsOf for Outputs {
    fn packets_of(&self, name: &str) -> Packet {
        macro_rules! try_type {
            ($($t:ty),*) => {$(
                if let Some(v) = self.get::<$t>(name) {
                    return Some(Arc::new(v.clone()));
                }
            )*};
        }
        try_type!(
            sharpy_messages::Hands,
            sharpy_messages::Labelled,
            Matches,
            sharpy_messages::Uncertainties
        );
        None
    }
}

/// Side helper for tests.
pub fn right() -> Side {
    Side::Right
}
