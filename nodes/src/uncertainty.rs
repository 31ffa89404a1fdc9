//! The `uncertainty` stage (paper §5): after `refine`, judges each fitted hand segment by segment
//! (unobserved, error-prone in 2D or 3D) and maps the verdicts to its parameters and keypoints.
//!
//! Per hand it renders the fitted mesh's correspondence image F_v over the detection box (the
//! 2D test compares it with the predicted F), and takes the depth errors of C3d against the fitted
//! vertices (3D test). The math lives in `sharpy_tracking::uncertainty`. When frames carry ground
//! truth, the node also scores its flags against it and prints the table as its run summary (and
//! writes it as JSON to `eval_file`), so every synthetic run measures the test itself.
//!
//! The unobserved and 3D tests count *distinct* matched vertices, so they need C3d at the image's
//! resolution: the fit's C3d is subsampled (`match.stride`, grown by its `max_points` cap with the
//! hand's size in the image), and on a coarse grid a segment of N visible vertices covered by fewer
//! than N grid pixels reads as less visible than it is. The node therefore matches the labelled
//! pixels again on a grid of `c3d_stride` (default 1: every pixel), with the same
//! segment-constrained search and the filters the match stage applied (t_d, t_n, max_distance:
//! they come with each hand's matches, paper §3.2); `c3d_stride = 0` reuses the fit's C3d as given.
//!
//! A matched vertex counts as seen only when nothing observed stands in front of it
//! (`occlusion_margin`, see `sharpy_tracking::uncertainty::occluded_vertices`): without that test
//! the vertices just behind an occluder's edge, picked by the visible sliver's pixels, make a
//! mostly hidden segment read visible. What each choice measured: `examples/RESULTS_clinical.md`,
//! "Why the node re-matches and tests occlusion".

use sharpy_geometry::{RasterOptions, Rasterizer};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{CorrespondenceSpace, PerSide};
use sharpy_messages::{Frame, HandMatches, HandStates, Matches, Uncertainties};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::matching::{MatchConfig, MatchMode, Matcher};
use sharpy_tracking::uncertainty::eval::wrong_observations;
use sharpy_tracking::uncertainty::eval::{TruthCriteria, UncertaintyEval};
use sharpy_tracking::uncertainty::{
    Eps2dUnits, SegmentModel, UncertaintyConfig, judge_hand, render_correspondence, unobserved_hand,
};
use std::path::PathBuf;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const MATCHES: Port<Matches> = Port::new("matches");
const STATES: Port<HandStates> = Port::new("states");
const UNCERTAINTY: Port<Uncertainties> = Port::new("uncertainty");

sharpy_runtime::node_config! {
    /// The `uncertainty` node's parameters; their defaults are the tracking crate's
    /// `UncertaintyConfig`, `MatchConfig` and `TruthCriteria`.
    pub struct UncertaintyNodeConfig {
        /// unobserved below this matched-vertex fraction
        tau_v: f64 = UncertaintyConfig::default().tau_v => float(0.0, 1.0, ""),
        /// L1 correspondence error (3 channels summed) above which a pixel is error-prone, in eps_2d_units
        eps_2d: f64 = UncertaintyConfig::default().eps_2d => float(0.0, 765.0, ""),
        /// a detection of a calibrated learned model is judged with the model's own ε_2d (its calibration) instead of eps_2d
        eps_2d_from_detector: bool = true => flag(),
        /// unit: F in [0,1]^3; byte: 8-bit colours as the reference code (threshold / 255)
        eps_2d_units: Eps2dUnits = UncertaintyConfig::default().eps_2d_units => choice_of(),
        /// error-prone (2D) at this fraction of bad pixels
        tau_2d: f64 = UncertaintyConfig::default().tau_2d => float(0.0, 1.0, ""),
        /// mean |z| error above which a matched vertex is error-prone
        eps_3d: f64 = UncertaintyConfig::default().eps_3d => float(0.0, 10.0, "m"),
        /// error-prone (3D) above this fraction of bad matched vertices
        tau_3d: f64 = UncertaintyConfig::default().tau_3d => float(0.0, 1.0, ""),
        /// unobserved test: a matched vertex with observed depth nearer than it by more than this is hidden, not seen (0 = count every matched vertex, the paper's test)
        occlusion_margin: f64 = UncertaintyConfig::default().occlusion_margin => float(0.0, 1.0, "m"),
        /// grid step of the pixels matched again for the unobserved and 3D tests (1 = every labelled pixel); 0 = reuse the fit's (subsampled) C3d
        c3d_stride: usize = 1 => count(0, 64, "px"),
        /// evaluation: a segment whose keypoint is off by more is truly unreliable
        truth_keypoint_error: f64 = TruthCriteria::default().keypoint_error => float(0.0, 1.0, "m"),
        /// evaluation vs ground truth, written to the output folder when truth exists (empty = none)
        eval_file: String = "uncertainty_eval.json".to_string() => text(),
    }
}

/// Registers the `uncertainty` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `uncertainty` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "uncertainty",
        "Per segment: unobserved / error-prone (2D, 3D) → uncertain parameters and keypoints (paper §5)",
        build,
    )
    .input(STATES.required("fitted hands (from refine)"))
    .input(MATCHES.required("the correspondences they were fitted to"))
    .input(FRAME.required("the frame: intrinsics, and ground truth for the evaluation"))
    .output(UNCERTAINTY.output("verdicts, one per fitted hand"))
    .params(UncertaintyNodeConfig::specs())
    .param(crate::model::model_param())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = UncertaintyNodeConfig::from_params(p)?;
    let units = c.eps_2d_units;
    let cfg = UncertaintyConfig {
        tau_v: c.tau_v,
        eps_2d: c.eps_2d,
        eps_2d_units: units,
        tau_2d: c.tau_2d,
        eps_3d: c.eps_3d,
        tau_3d: c.tau_3d,
        occlusion_margin: c.occlusion_margin,
    };
    let models = crate::model::load_models(ctx, p.str("model")?)?;
    let segments = PerSide::try_from_fn(|s| {
        SegmentModel::new(&models[s]).map_err(|e| BuildError::param_error("model", e))
    })?;
    let spaces = PerSide::try_from_fn(|s| {
        CorrespondenceSpace::new(&models[s]).map_err(|e| BuildError::param_error("model", e))
    })?;
    let stride = c.c3d_stride as u32;
    let rematch = if stride == 0 {
        None
    } else {
        let matcher = |m| {
            let space = CorrespondenceSpace::new(m).map_err(|e| BuildError::param_error("model", e))?;
            Matcher::new(&space, MatchMode::Segment).map_err(|e| BuildError::param_error("model", e))
        };
        Some(Rematch {
            matchers: PerSide::try_from_fn(|s| matcher(&models[s]))?,
            // t_d, t_n and max_distance come with each hand's matches: the ones its C3d passed.
            cfg: MatchConfig {
                stride,
                max_points: 0,
                ..MatchConfig::default()
            },
        })
    };
    let eval_file = c.eval_file.as_str();
    Ok(Box::new(UncertaintyNode {
        spaces,
        cfg,
        eps_2d_from_detector: c.eps_2d_from_detector,
        calibrated: None,
        segments,
        rematch,
        raster: Rasterizer::new(RasterOptions::default()),
        eval: UncertaintyEval::new(TruthCriteria {
            keypoint_error: c.truth_keypoint_error,
            visible: cfg.tau_v,
        }),
        eval_path: (!eval_file.is_empty()).then(|| ctx.out_path(eval_file)),
    }))
}

/// Matching at the image's resolution for the unobserved and 3D tests: per side (left, right).
struct Rematch {
    matchers: PerSide<Matcher>,
    cfg: MatchConfig,
}

/// The node: per-side model tables, a reusable rasterizer and the running evaluation.
struct UncertaintyNode {
    /// Per side: decodes the true labels of the observation truth.
    spaces: PerSide<CorrespondenceSpace>,
    cfg: UncertaintyConfig,
    /// `eps_2d_from_detector`.
    eps_2d_from_detector: bool,
    /// The detector's calibrated ε_2d last used and the hands judged with it, for the summary.
    calibrated: Option<(f64, u64)>,
    segments: PerSide<SegmentModel>,
    rematch: Option<Rematch>,
    raster: Rasterizer,
    eval: UncertaintyEval,
    eval_path: Option<PathBuf>,
}

impl Node for UncertaintyNode {
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let (Some(states), Some(frame)) = (inputs.get(STATES)?, inputs.get(FRAME)?) else {
            // Nothing fitted this frame: an explicit empty verdict (absence is a message).
            outputs.put(
                UNCERTAINTY,
                Uncertainties {
                    frame: ctx.frame,
                    hands: Vec::new(),
                },
            )?;
            return Ok(Flow::Continue);
        };
        let matches = inputs.get(MATCHES)?;
        let mut hands = Vec::with_capacity(states.hands.len());
        for state in &states.hands {
            let model = &self.segments[state.side];
            let hm = matches.and_then(|m| m.hands.iter().find(|h| h.labelled.detection.side == state.side));
            let verdict = match hm {
                // A hand kept without correspondences this frame is wholly unobserved.
                None => unobserved_hand(state.side),
                Some(hm) => {
                    let err = |e: sharpy_tracking::uncertainty::UncertaintyError| {
                        NodeError::with_context(format_args!("{} hand", state.side.name()), e)
                    };
                    let full: HandMatches;
                    let hm = match &self.rematch {
                        None => hm,
                        Some(r) => {
                            let m = &r.matchers[state.side];
                            let cfg = MatchConfig {
                                t_depth: hm.filters.t_depth,
                                t_normal: hm.filters.t_normal,
                                max_distance: hm.filters.max_distance,
                                ..r.cfg
                            };
                            full = m
                                .match_hand(&hm.labelled, &frame.depth, &frame.intrinsics, &cfg)
                                .map_err(|e| {
                                    NodeError::with_context(
                                        format_args!(
                                            "frame {}, {} hand, re-matching",
                                            ctx.frame,
                                            state.side.name()
                                        ),
                                        e,
                                    )
                                })?
                                .0;
                            &full
                        }
                    };
                    let rendered = render_correspondence(
                        &mut self.raster,
                        model,
                        &state.vertices,
                        &frame.intrinsics,
                        &hm.labelled.detection.bbox,
                    )
                    .map_err(err)?;
                    let calibrated = hm
                        .labelled
                        .detection
                        .detector
                        .as_ref()
                        .and_then(|d| d.calibration);
                    let cfg = match calibrated {
                        Some(c) if self.eps_2d_from_detector => {
                            if c.tau_2d != self.cfg.tau_2d {
                                return Err(NodeError::new(format!(
                                    "the detector's calibration chose eps_2d {:.4} for tau_2d {}, but this node's tau_2d is {}; recalibrate with examples/calibrate_detector.ron --set calibration.tau_2d={}, or set eps_2d_from_detector: false",
                                    c.eps_2d, c.tau_2d, self.cfg.tau_2d, self.cfg.tau_2d
                                )));
                            }
                            let n = self.calibrated.map_or(0, |(_, n)| n);
                            self.calibrated = Some((c.eps_2d, n + 1));
                            UncertaintyConfig {
                                eps_2d: c.eps_2d,
                                eps_2d_units: Eps2dUnits::Unit,
                                ..self.cfg
                            }
                        }
                        _ => self.cfg,
                    };
                    judge_hand(
                        &cfg,
                        model,
                        state.side,
                        hm,
                        &state.vertices,
                        Some(&rendered),
                        Some((&frame.depth, &frame.intrinsics)),
                    )
                    .map_err(err)?
                }
            };
            let mut verdict = verdict;
            if let Some(gt) = &frame.ground_truth
                && let Some(k) = gt.hands.iter().position(|h| h.side == state.side)
            {
                if let (Some(hm), Some(index), Some(truth_f)) = (hm, &gt.hand_index, &gt.correspondence) {
                    verdict.wrong_observations = Some(wrong_observations(
                        &hm.labelled.labels,
                        &hm.labelled.detection.bbox,
                        index,
                        (k + 1) as u8,
                        truth_f,
                        &self.spaces[state.side],
                    ));
                }
                self.eval.add(&verdict, &state.keypoints, &gt.hands[k]);
            }
            hands.push(verdict);
        }
        outputs.put(
            UNCERTAINTY,
            Uncertainties {
                frame: ctx.frame,
                hands,
            },
        )?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        let Some(path) = &self.eval_path else {
            return Ok(());
        };
        if self.eval.hand_frames == 0 {
            return Ok(());
        }
        let json = serde_json::to_string_pretty(&self.eval)
            .map_err(|e| NodeError::with_context("uncertainty evaluation", e))?;
        std::fs::write(path, json)
            .map_err(|e| NodeError::with_context(format_args!("writing {}", path.display()), e))
    }

    fn summary(&self) -> Option<String> {
        let calibrated = self
            .calibrated
            .map(|(eps, n)| format!("{n} hands judged with the detector's calibrated eps_2d {eps:.4}"));
        let eval = (self.eval.hand_frames > 0).then(|| self.eval.table());
        match (calibrated, eval) {
            (Some(c), Some(e)) => Some(format!("{c}\n{e}")),
            (c, e) => c.or(e),
        }
    }
}
