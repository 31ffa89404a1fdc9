//! The `initialize` node (paper §4, "Initialization"): per matched hand, the previous frame's
//! estimate when the hand is still tracked, otherwise Procrustes + the PCA pose prior.
//!
//! A hand with a previous state of the same side whose status is not `Lost` starts from that
//! state (status `Tracking`). Otherwise (first frame, new hand, lost) it is initialised from its
//! matches (status `Initialized`), with the previous β when there is one (the shape outlives a
//! loss). With fewer than `min_matches` matches the hand is passed on as `Lost` at the
//! last estimate when there is one (else the prior's mean pose at the matches' centroid), and
//! `refine` does not fit it.
//!
//! A hand that comes with landmarks (a landmark model's, `mediapipe_hands`) and the `frame` wired
//! takes its rigid start from its palm landmarks instead — the wrist, the thumb's CMC and the four
//! MCPs, back-projected through the depth (the median of a 5 × 5 window), at least four of them
//! with confidence above one half — and is initialised even with fewer than `min_matches`
//! matches (the PCA-space fit then runs only with enough of them): a landmark model trained on
//! real images places a real hand better than correspondences that are not.

use crate::model::{load_models, model_param};
use sharpy_geometry::depth::{METRES_PER_MM, window_median};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{HandParams, NUM_ANATOMICAL, NUM_BETAS, PerSide, PosePrior, Side};
use sharpy_messages::{DetectedHand, Frame, HandState, HandStates, Match3d, Matches, TrackStatus};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::energy::{EnergyError, HandContext, Workspace};
use sharpy_tracking::init::{
    InitConfig, PALM_KEYPOINTS, initialize, initialize_from, rigid_start_from_keypoints,
};
use sharpy_tracking::track_state::{hand_params_of, hand_state_of};

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const MATCHES: Port<Matches> = Port::new("matches");
const PREVIOUS: Port<HandStates> = Port::new("previous");
const STATES: Port<HandStates> = Port::new("states");

/// Registers `initialize`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The solvers initialisation takes (Adam is refine's, from a good start).
const INIT_SOLVERS: &[&str] = &[
    sharpy_tracking::solver::SolverKind::Lm.name(),
    sharpy_tracking::solver::SolverKind::Lbfgs.name(),
];

sharpy_runtime::node_config! {
    /// The `initialize` node's parameters; their defaults are the tracking crate's `InitConfig`.
    pub struct InitializeConfig {
        /// fewer 3D matches than this: no initialisation, the hand is passed on as lost
        min_matches: usize = 50 => count(3, 1_000_000, "matches"),
        /// PCA pose components optimised during initialisation
        pca_components: usize = InitConfig::default().pca_components => count(1, NUM_ANATOMICAL as i64, ""),
        /// solver iterations in PCA space (0: rigid only, pose = prior mean)
        pca_iterations: usize = InitConfig::default().pca_iterations => count(0, 1000, "iterations"),
        /// weight of the Mahalanobis prior Σ c²/σ² on the PCA coefficients
        pca_prior: f64 = InitConfig::default().pca_prior => float(0.0, 1e6, ""),
        /// optimiser of the PCA-space fit (the reference code uses L-BFGS)
        solver: String = InitConfig::default().solver.name().to_string() => choice(INIT_SOLVERS),
        /// ω3d of E3d during initialisation
        w_3d: f64 = InitConfig::default().energy.w3d => float(0.0, 1e6, ""),
    }
}

/// The `initialize` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "initialize",
        "Start point of each hand's fit: the previous estimate while tracked, else Procrustes + PCA pose prior",
        build,
    )
    .input(MATCHES.required("C3d and C2d per hand"))
    .input(PREVIOUS.optional(
        "refine's states of the previous frame (wire with delay: 1)",
    ))
    .input(FRAME.optional(
        "the frame, whose depth places hands that come with landmarks",
    ))
    .output(STATES.output(
        "per matched hand: start point, status Tracking / Initialized / Lost",
    ))
    .param(model_param())
    .params(InitializeConfig::specs())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let models = load_models(ctx, p.str("model")?)?;
    let hands = PerSide::try_from_fn(|s| {
        HandContext::new(&models[s]).map_err(|e| BuildError::param_error("model", e))
    })?;
    let c = InitializeConfig::from_params(p)?;
    let mut cfg = InitConfig {
        pca_components: c.pca_components,
        pca_iterations: c.pca_iterations,
        pca_prior: c.pca_prior,
        ..InitConfig::default()
    };
    cfg.energy.w3d = c.w_3d;
    cfg.solver = sharpy_tracking::solver::SolverKind::from_name(&c.solver)
        .ok_or_else(|| BuildError::param("solver", format!("unknown solver {:?}", c.solver)))?;
    Ok(Box::new(Initialize {
        hands,
        prior: PosePrior::builtin(),
        cfg,
        min_matches: c.min_matches,
        ws: Workspace::default(),
    }))
}

struct Initialize {
    hands: PerSide<HandContext>,
    prior: PosePrior,
    cfg: InitConfig,
    min_matches: usize,
    ws: Workspace,
}

impl Node for Initialize {
    fn process(
        &mut self,
        _: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let matches = inputs.require(MATCHES)?;
        let previous = inputs.get(PREVIOUS)?;
        let frame = inputs.get(FRAME)?;
        let mut out = HandStates {
            frame: matches.frame,
            hands: Vec::with_capacity(matches.hands.len()),
        };
        for hm in &matches.hands {
            let side = hm.labelled.detection.side;
            let prev = previous.and_then(|s| s.hands.iter().find(|h| h.side == side));
            if let Some(prev) = prev.filter(|h| h.status != TrackStatus::Lost) {
                out.hands.push(HandState {
                    status: TrackStatus::Tracking,
                    num_matches: hm.c3d.len() as u32,
                    ..prev.clone()
                });
                continue;
            }
            let hand = &self.hands[side];
            let betas = prev.map_or([0.0; NUM_BETAS], |h| hand_params_of(h).betas);
            let start = HandParams {
                betas,
                theta: self.prior.to_pose(&[]),
                ..HandParams::default()
            };
            let observed = frame
                .map(|f| palm_landmarks_3d(&hm.labelled.detection, f))
                .unwrap_or_default();
            let from_landmarks = (observed.len() >= MIN_PALM_LANDMARKS)
                .then(|| {
                    let c3d: &[Match3d] = if hm.c3d.len() >= self.min_matches {
                        &hm.c3d
                    } else {
                        &[]
                    };
                    rigid_start_from_keypoints(hand, &self.prior, &observed, &betas, &mut self.ws)
                        .and_then(|rigid| {
                            initialize_from(hand, &self.prior, c3d, rigid, &self.cfg, &mut self.ws)
                        })
                        .ok()
                })
                .flatten();
            let init = match from_landmarks {
                Some(r) => Some(r),
                None if hm.c3d.len() < self.min_matches => None,
                // Degenerate matches (collinear points, non-finite values) are a lost hand, not
                // a failed graph.
                None => initialize(hand, &self.prior, &hm.c3d, &betas, &self.cfg, &mut self.ws).ok(),
            };
            let mut st = match init {
                Some(r) => {
                    let mut st = hand_state_of(hand, &r.params, TrackStatus::Initialized, side)
                        .map_err(|e| NodeError::with_context(format_args!("{side:?} hand"), e))?;
                    st.energy = r.energy;
                    st.iterations = r.iterations as u32;
                    st
                }
                None => lost_state(hand, prev, &start, &hm.c3d, side)
                    .map_err(|e| NodeError::with_context(format_args!("{side:?} hand"), e))?,
            };
            st.num_matches = hm.c3d.len() as u32;
            out.hands.push(st);
        }
        outputs.put(STATES, out)?;
        Ok(Flow::Continue)
    }
}

/// A hand that cannot be initialised this frame, passed on `Lost`: its last estimate is still the
/// best guess of where it is; without one, `start` (the prior's mean pose) moved to the matches'
/// centroid, not left at the camera's origin half a metre away.
fn lost_state(
    hand: &HandContext,
    prev: Option<&HandState>,
    start: &HandParams,
    c3d: &[Match3d],
    side: Side,
) -> Result<HandState, EnergyError> {
    if let Some(p) = prev {
        return Ok(HandState {
            status: TrackStatus::Lost,
            ..p.clone()
        });
    }
    let at_origin = hand_state_of(hand, start, TrackStatus::Lost, side)?;
    let Some(c) = centroid(c3d.iter().map(|m| m.point.map(f64::from))) else {
        return Ok(at_origin);
    };
    let k = centroid(at_origin.keypoints.iter().copied()).unwrap_or(c);
    let moved = HandParams {
        trans: std::array::from_fn(|i| start.trans[i] + c[i] - k[i]),
        ..*start
    };
    hand_state_of(hand, &moved, TrackStatus::Lost, side)
}

/// Fewest palm landmarks with depth that place a hand (three fix a rotation; one more for the
/// noise of a back-projected skin point).
const MIN_PALM_LANDMARKS: usize = 4;

/// The detection's palm landmarks with confidence above one half, back-projected through the
/// frame's depth (the median of a 5 × 5 window): `(keypoint, point in m)`; empty without
/// landmarks.
fn palm_landmarks_3d(det: &DetectedHand, frame: &Frame) -> Vec<(usize, [f64; 3])> {
    let Some(l) = &det.landmarks else {
        return Vec::new();
    };
    let k = &frame.intrinsics;
    PALM_KEYPOINTS
        .iter()
        .filter(|&&j| l.confidence[j] > 0.5)
        .filter_map(|&j| {
            let [x, y] = l.points[j];
            let z = f64::from(window_median(&frame.depth, x, y, 2)?) * METRES_PER_MM;
            Some((j, [(x as f64 - k.cx) * z / k.fx, (y as f64 - k.cy) * z / k.fy, z]))
        })
        .collect()
}

/// The mean of finite points; `None` without any.
fn centroid(points: impl Iterator<Item = [f64; 3]>) -> Option<[f64; 3]> {
    let (mut sum, mut n) = ([0.0; 3], 0usize);
    for p in points.filter(|p| p.iter().all(|v| v.is_finite())) {
        (0..3).for_each(|k| sum[k] += p[k]);
        n += 1;
    }
    (n > 0).then(|| sum.map(|v| v / n as f64))
}
