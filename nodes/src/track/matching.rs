//! The `match` node: segment-constrained nearest neighbours in correspondence space, back-projected
//! from depth and filtered by t_d and t_n (paper §3.2) — C3d and C2d for `initialize` and `refine`.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::PerSide;
use sharpy_messages::{Frame, Labelled, Matches};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::matching::{MatchConfig, MatchMode, MatchStats, Matcher};

use super::correspond::load_spaces;
use crate::model::model_param;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const LABELLED: Port<Labelled> = Port::new("labelled");
const MATCHES: Port<Matches> = Port::new("matches");

/// Registers `match`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

sharpy_runtime::node_config! {
    /// The `match` node's parameters; their defaults are the tracking crate's `MatchConfig`.
    pub struct MatchNodeConfig {
        /// segment: search only the pixel's segment (paper); unconstrained: all vertices (baseline)
        mode: MatchMode = MatchConfig::default().mode => choice_of(),
        /// drop pixels farther than this from the hand's median depth
        t_d: f32 = MatchConfig::default().t_depth => float(0.0, 10.0, "m"),
        /// drop pixels whose depth normal has |n_z| below this
        t_n: f32 = MatchConfig::default().t_normal => float(0.0, 1.0, ""),
        /// drop matches farther than this in correspondence space; 0 = no limit
        max_distance: f32 = MatchConfig::default().max_distance => float(0.0, 2.0, ""),
        /// grid step of the C3d pixels (anchored at the frame origin)
        stride: usize = MatchConfig::default().stride as usize => count(1, 64, "px"),
        /// cap on C3d candidates per hand: the stride grows until they fit; 0 = no cap
        max_points: usize = MatchConfig::default().max_points => count(0, 1_000_000, ""),
        /// grid step of the C2d pixels
        c2d_stride: usize = MatchConfig::default().c2d_stride as usize => count(1, 64, "px"),
    }
}

/// The `match` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "match",
        "Nearest vertex in correspondence space per labelled pixel (same segment only, or unconstrained), back-projected, filtered by t_d and t_n",
        build,
    )
    .input(LABELLED.required("labelled hands from `correspond`"))
    .input(FRAME.required("the frame: depth (mm) and intrinsics"))
    .output(MATCHES.output("per hand: C3d (point, normal, vertex), C2d, median depth"))
    .params(MatchNodeConfig::specs())
    .param(model_param())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = MatchNodeConfig::from_params(p)?;
    let mode = c.mode;
    let cfg = MatchConfig {
        mode,
        t_depth: c.t_d,
        t_normal: c.t_n,
        max_distance: c.max_distance,
        stride: c.stride as u32,
        max_points: c.max_points,
        c2d_stride: c.c2d_stride as u32,
    };
    let spaces = load_spaces(ctx, p)?;
    let matchers = PerSide::try_from_fn(|s| {
        Matcher::new(&spaces[s], mode).map_err(|e| BuildError::param_error("model", e))
    })?;
    Ok(Box::new(Match {
        matchers,
        cfg,
        totals: MatchStats::default(),
        hands: 0,
    }))
}

struct Match {
    matchers: PerSide<Matcher>,
    cfg: MatchConfig,
    totals: MatchStats,
    hands: u64,
}

impl Node for Match {
    fn process(
        &mut self,
        _: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let mut out = Matches {
            frame: frame.index,
            hands: Vec::new(),
        };
        if let Some(labelled) = inputs.get(LABELLED)? {
            for hand in &labelled.hands {
                let m = &self.matchers[hand.detection.side];
                let (hm, st) = m
                    .match_hand(hand, &frame.depth, &frame.intrinsics, &self.cfg)
                    .map_err(NodeError::from_error)?;
                self.totals.add(&st);
                self.hands += 1;
                out.hands.push(hm);
            }
        }
        outputs.put(MATCHES, out)?;
        Ok(Flow::Continue)
    }

    fn summary(&self) -> Option<String> {
        let t = &self.totals;
        let per = |n: u32| n as f64 / self.hands.max(1) as f64;
        (self.hands > 0).then(|| {
            format!(
                "{} hands: |C3d| {:.0} per hand (stride ≤ {}); dropped per hand: t_d {:.0}, t_n {:.0}, no depth {:.0}, max_distance {:.0}",
                self.hands,
                per(t.matched),
                t.stride,
                per(t.depth_gate),
                per(t.normal_gate),
                per(t.no_depth),
                per(t.too_far)
            )
        })
    }
}
