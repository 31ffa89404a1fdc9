//! The `refine` node (paper §4): per hand, minimise ω3d·λ·E3d + ω2d·E2d + Ereg over Ω from the
//! initialise stage's start, decide whether tracking is lost, and keep the sequence's shape.
//!
//! Hands are fitted independently, in the order of `matches`. The temporal term pulls towards the
//! start point when it is the previous frame's estimate (status `Tracking`); β is pulled towards the
//! sequence's running estimate with a weight that grows with confident frames (`track_state`).

use crate::model::{load_models, model_param};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{PerSide, Side};
use sharpy_messages::{Frame, HandStates, Matches, TrackStatus};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, InputSpec, Inputs, Node, NodeError, NodeKind, OutputSpec,
    Outputs, ParamSpec, Params,
};
use sharpy_tracking::energy::{
    EnergyConfig, FrameData, HandContext, LambdaFormula, Reference, Robust, TemporalWeights, Workspace,
};
use sharpy_tracking::fit::{FitConfig, FitError, FitInput, LostConfig, fit};
use sharpy_tracking::solver::{Settings, SolverKind};
use sharpy_tracking::track_state::{ShapePolicy, Tracks, hand_params_of, hand_state_of};
use std::time::Duration;

/// Registers `refine`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

fn float(name: &'static str, default: f64, max: f64, unit: &'static str, doc: &'static str) -> ParamSpec {
    ParamSpec::float(name, default, 0.0, max, unit, doc)
}

/// The `refine` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "refine",
        "Fits pose and shape per hand (ω3d·λ·E3d + ω2d·E2d + Ereg; LM, Adam or L-BFGS) and flags lost tracks",
        build,
    )
    .input(InputSpec::required::<HandStates>("init", "start points from initialize"))
    .input(InputSpec::required::<Matches>("matches", "C3d, C2d and the predicted mask per hand"))
    .input(InputSpec::optional::<Frame>("frame", "the frame (intrinsics for E2d and λ; without it E2d is off)"))
    .output(OutputSpec::of::<HandStates>("states", "per hand: pose, shape, keypoints, mesh, status"))
    .param(model_param())
    .param(float("w_3d", 7.5, 1e6, "", "ω3d, weight of E3d"))
    .param(float("w_2d", 0.01, 1e6, "", "ω2d, weight of E2d (0 switches E2d off)"))
    .param(ParamSpec::choice(
        "lambda",
        "exp_1_minus_j",
        &["exp_1_minus_j", "exp_j_plus_1", "one"],
        "λ from the Jaccard index J: exp(1 − J) (reference code), exp(J + 1) (paper) or 1",
    ))
    .param(float("point_to_plane", 0.5, 1.0, "", "E3d mix: 0 point-to-point only, 1 point-to-plane only"))
    .param(ParamSpec::choice(
        "robust",
        "huber",
        &["huber", "geman_mcclure", "none"],
        "robust loss on each 3D match",
    ))
    .param(ParamSpec::float(
        "robust_scale",
        0.01,
        1e-6,
        1.0,
        "m",
        "scale of the robust loss (Huber δ, Geman–McClure σ)",
    ))
    .param(float("t_3d", 0.1, 10.0, "m", "after stage 1 drop pairs with |z_p − z_v| above this (0: one stage)"))
    .param(ParamSpec::choice("solver", "lm", &["lm", "adam", "lbfgs"], "optimiser"))
    .param(ParamSpec::int(
        "max_iterations",
        0,
        0,
        100_000,
        "iterations",
        "iterations per stage (two stages); 0 = solver default (LM 20/10, Adam 100/25, L-BFGS 25/10 first/later)",
    ))
    .param(ParamSpec::int(
        "max_c2d",
        2000,
        0,
        10_000_000,
        "pixels",
        "at most this many C2d pixels enter E2d (a regular subsample; 0 = all)",
    ))
    .param(float("lr", 0.01, 10.0, "", "Adam learning rate"))
    .param(float(
        "budget_ms",
        0.0,
        1e6,
        "ms",
        "wall-clock budget per hand (0 = none; a budget makes results timing-dependent)",
    ))
    .param(ParamSpec::bool("temporal", true, "temporal smoothness term (false: ablation)"))
    .param(ParamSpec::bool("e2d", true, "the 2D correspondence term E2d (false: ablation)"))
    .param(float("shape_prior", 0.01, 1e6, "", "weight of ‖β‖²"))
    .param(float("limits", 10.0, 1e9, "1/rad²", "weight of the quadratic penalty outside the anatomical limits"))
    .param(float("w_temporal_trans", 1e-4, 1e6, "1/m²", "temporal weight on t"))
    .param(float("w_temporal_rot", 1e-4, 1e6, "1/rad²", "temporal weight on R (axis-angle)"))
    .param(float("w_temporal_pose", 1e-3, 1e6, "1/rad²", "temporal weight on θ"))
    .param(float("w_temporal_shape", 0.01, 1e6, "", "weight on ‖β − β_seq‖², times the confident frames so far"))
    .param(ParamSpec::int(
        "min_segment_matches",
        5,
        0,
        1_000_000,
        "matches",
        "θ of a joint whose segments have fewer matches keeps its start value",
    ))
    .param(ParamSpec::int(
        "shape_min_matches",
        200,
        0,
        1_000_000,
        "matches",
        "β is optimised (and folded into the sequence's estimate) only with at least this many matches",
    ))
    .param(float("shape_max_confidence", 50.0, 1e9, "frames", "cap on the confidence multiplier of the β term"))
    .param(ParamSpec::int(
        "lost_min_matches",
        30,
        0,
        1_000_000,
        "matches",
        "lost when fewer 3D matches survive the t_3d filter",
    ))
    .param(float("lost_max_rms", 0.02, 10.0, "m", "lost when the RMS 3D residual exceeds this"))
    .param(float("lost_min_inlier_ratio", 0.3, 1.0, "", "lost when the t_3d filter keeps less than this fraction"))
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let models = load_models(ctx, p.str("model")?)?;
    let hands = PerSide::try_from_fn(|s| {
        HandContext::new(&models[s]).map_err(|e| BuildError::param("model", e.to_string()))
    })?;
    let lambda = LambdaFormula::parse(p.str("lambda")?)
        .ok_or_else(|| BuildError::param("lambda", "unknown formula"))?;
    let robust = Robust::parse(p.str("robust")?, p.f64("robust_scale")?)
        .ok_or_else(|| BuildError::param("robust", "unknown loss"))?;
    let solver =
        SolverKind::parse(p.str("solver")?).ok_or_else(|| BuildError::param("solver", "unknown solver"))?;
    let temporal = p.bool("temporal")?;
    let energy = EnergyConfig {
        w3d: p.f64("w_3d")?,
        w2d: p.f64("w_2d")?,
        lambda,
        point_to_plane: p.f64("point_to_plane")?,
        robust,
        shape_prior: p.f64("shape_prior")?,
        limits: p.f64("limits")?,
        temporal: TemporalWeights {
            trans: p.f64("w_temporal_trans")?,
            rot: p.f64("w_temporal_rot")?,
            pose: p.f64("w_temporal_pose")?,
            shape: p.f64("w_temporal_shape")?,
        },
        e2d: p.bool("e2d")?,
    };
    let budget_ms = p.f64("budget_ms")?;
    let cfg = FitConfig {
        energy,
        solver,
        settings: Settings {
            adam_lr: p.f64("lr")?,
            ..Settings::default()
        },
        max_iterations: p.usize("max_iterations")?,
        max_c2d: p.usize("max_c2d")?,
        t_3d: p.f64("t_3d")?,
        min_segment_matches: p.usize("min_segment_matches")?,
        budget: (budget_ms > 0.0).then(|| Duration::from_secs_f64(budget_ms / 1e3)),
        lost: LostConfig {
            min_matches: p.usize("lost_min_matches")?,
            max_rms: p.f64("lost_max_rms")?,
            min_inlier_ratio: p.f64("lost_min_inlier_ratio")?,
            ..LostConfig::default()
        },
        ..FitConfig::default()
    };
    Ok(Box::new(Refine {
        hands,
        cfg,
        temporal,
        shape: ShapePolicy {
            min_matches: p.usize("shape_min_matches")?,
            max_confidence: p.f64("shape_max_confidence")?,
        },
        tracks: Tracks::default(),
        ws: Workspace::default(),
        stats: Stats::default(),
    }))
}

#[derive(Default)]
struct Stats {
    fits: u64,
    iterations: u64,
    lost: u64,
    rms: f64,
}

struct Refine {
    hands: PerSide<HandContext>,
    cfg: FitConfig,
    temporal: bool,
    shape: ShapePolicy,
    tracks: Tracks,
    ws: Workspace,
    stats: Stats,
}

impl Node for Refine {
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let init = inputs.require::<HandStates>("init")?;
        let matches = inputs.require::<Matches>("matches")?;
        let frame = inputs.get::<Frame>("frame")?;
        let mut out = HandStates {
            frame: matches.frame,
            hands: Vec::with_capacity(matches.hands.len()),
        };
        let mut seen = PerSide::new(false, false);
        for hm in &matches.hands {
            let side = hm.labelled.detection.side;
            let Some(start) = init.hands.iter().find(|h| h.side == side) else {
                continue;
            };
            seen[side] = true;
            let track = &mut self.tracks[side];
            if start.status == TrackStatus::Lost {
                track.frames_tracked = 0;
                out.hands.push(start.clone());
                continue;
            }
            let hand = &self.hands[side];
            let mut x0 = hand_params_of(start);
            let update_shape = hm.c3d.len() >= self.shape.min_matches;
            if !update_shape && track.shape.frames > 0 {
                x0.betas = track.shape.betas;
            }
            let reference = Reference {
                previous: (self.temporal && start.status == TrackStatus::Tracking).then_some(x0),
                shape: if self.temporal {
                    track.shape.reference(&self.shape)
                } else {
                    None
                },
            };
            let input = FitInput {
                data: FrameData {
                    c3d: &hm.c3d,
                    active: &[],
                    c2d: &hm.c2d,
                    intrinsics: frame.map(|f| &f.intrinsics),
                    mask: Some((&hm.labelled.detection.mask, hm.labelled.detection.bbox)),
                },
                start: x0,
                reference,
                first_frame: start.status == TrackStatus::Initialized,
            };
            let cfg = FitConfig {
                update_shape,
                ..self.cfg
            };
            let err = |e: FitError| NodeError::new(format!("frame {}: {side:?} hand: {e}", ctx.frame));
            let r = fit(hand, &input, &cfg, &mut self.ws).map_err(err)?;
            let status = if r.lost.is_some() {
                TrackStatus::Lost
            } else {
                start.status
            };
            if r.lost.is_some() {
                track.frames_tracked = 0;
                self.stats.lost += 1;
            } else {
                track.frames_tracked += 1;
                if update_shape {
                    track.shape.update(&r.params.betas);
                }
            }
            self.stats.fits += 1;
            self.stats.iterations += r.iterations as u64;
            self.stats.rms += r.rms.min(1.0);
            let mut st = hand_state_of(hand, &r.params, status, side).map_err(|e| err(e.into()))?;
            st.energy = r.energy;
            st.iterations = r.iterations as u32;
            st.num_matches = r.num_matches as u32;
            out.hands.push(st);
        }
        for side in [Side::Left, Side::Right] {
            if !seen[side] {
                self.tracks[side].frames_tracked = 0;
            }
        }
        outputs.put("states", out)?;
        Ok(Flow::Continue)
    }

    fn summary(&self) -> Option<String> {
        let s = &self.stats;
        (s.fits > 0).then(|| {
            format!(
                "{} fits: {:.1} iterations each, RMS 3D residual {:.1} mm, {} lost",
                s.fits,
                s.iterations as f64 / s.fits as f64,
                1e3 * s.rms / s.fits as f64,
                s.lost
            )
        })
    }
}
