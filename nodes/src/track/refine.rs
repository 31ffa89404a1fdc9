//! The `refine` node (paper §4): per hand, minimise ω3d·λ·E3d + ω2d·E2d + Ereg over Ω from the
//! initialise stage's start, decide whether tracking is lost, and keep the sequence's shape.
//!
//! Hands are fitted independently (a frame's left and right hand on two threads at once while a
//! pool worker idles, each with its own workspace; `parallel_hands`), their states go out in the
//! order of `matches`. Every fit of a frame starts from the tracks as the previous frame left
//! them (two detections of one side, never expected, both see the same shape estimate). The
//! temporal term pulls towards the start point when it is the previous frame's estimate (status
//! `Tracking`); β is pulled towards the sequence's running estimate with a weight that grows with
//! confident frames (`track_state`).
//!
//! Where the detection carries 2D landmarks (an image keypoint detector), E adds their
//! reprojection term w_kp·E_kp (and, switched on, the free-space term), and their median
//! reprojection error decides whether the fit is lost instead of the 3D residual and inlier tests
//! (`sharpy_tracking::fit` module doc). Whatever those say, a fit whose rendered surface misses
//! the observed depth over the hand mask (`lost_max_surface`) is lost: that test needs no
//! correspondence, which on real frames can be wrong where the fit is right.

use crate::model::{load_models, model_param};
use sharpy_core::join::join;
use sharpy_geometry::depth::{METRES_PER_MM, window_quantile};
use sharpy_geometry::{Image, RasterOptions, Rasterizer};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::NUM_KEYPOINTS;
use sharpy_hand::pose::PoseError;
use sharpy_hand::{PerSide, Side};
use sharpy_messages::{
    BBox, FitQualities, Frame, HandFrameQuality, HandMatches, HandState, HandStates, Landmarks2d, Matches,
    TrackStatus,
};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::energy::{
    EnergyConfig, EnergyError, FrameData, HandContext, LambdaFormula, LandmarkTargets, Reference, Robust,
    TemporalWeights, Workspace,
};
use sharpy_tracking::fit::{FitConfig, FitError, FitInput, FitResult, LostConfig, Pairing, fit};
use sharpy_tracking::quality::{MaskInImage, hand_frame_quality};
use sharpy_tracking::solver::{Settings, SolverKind};
use sharpy_tracking::track_state::{ShapePolicy, Tracks, hand_params_of, hand_state_of};
use std::time::Duration;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const INIT: Port<HandStates> = Port::new("init");
const MATCHES: Port<Matches> = Port::new("matches");
const STATES: Port<HandStates> = Port::new("states");
const SURFACE: Port<FitQualities> = Port::new("surface");

/// The depth at which E_kp counts pixels: the hand's observed median depth, or where no pixel of
/// it was measured (landmarks without matches), the start point's wrist depth.
fn landmark_depth(hm: &HandMatches, start: &HandState) -> f64 {
    if hm.median_depth > 0.0 {
        f64::from(hm.median_depth)
    } else {
        start.keypoints[0][2]
    }
}

/// Per landmark, the nearest surface measured around it (m; 0 = none): the 10th percentile of the
/// 5 × 5 window's depths, so that one stray pixel does not count as the surface.
fn nearest_surfaces(points: &Landmarks2d, depth: &Image<u16>) -> [f32; NUM_KEYPOINTS] {
    std::array::from_fn(|j| {
        let [x, y] = points.points[j];
        window_quantile(depth, x, y, 2, 0.1).map_or(0.0, |mm| f32::from(mm) * METRES_PER_MM as f32)
    })
}

/// How well the fit explains the frame: `vertices` rendered alone, compared with the observed
/// depth over the hand `mask` (a crop at `bbox`); `None` where it cannot be rendered.
fn surface_quality(
    raster: &mut Rasterizer,
    vertices: &[[f32; 3]],
    faces: &[[u32; 3]],
    frame: &Frame,
    mask: &Image<u8>,
    bbox: BBox,
) -> Option<HandFrameQuality> {
    let fit = raster.render(vertices, faces, &frame.intrinsics).ok()?;
    let mask = MaskInImage {
        mask,
        origin: [bbox.x0, bbox.y0],
    };
    Some(hand_frame_quality(fit, &frame.depth, Some(mask)))
}

/// Registers `refine`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

sharpy_runtime::node_config! {
    /// The `refine` node's parameters; their defaults are the tracking crate's configurations.
    pub struct RefineConfig {
        /// ω3d, weight of E3d
        w_3d: f64 = EnergyConfig::default().w3d => float(0.0, 1e6, ""),
        /// ω2d, weight of E2d (0 switches E2d off)
        w_2d: f64 = EnergyConfig::default().w2d => float(0.0, 1e6, ""),
        /// λ from the Jaccard index J: exp(1 − J) (reference code), exp(J + 1) (paper) or 1
        lambda: LambdaFormula = EnergyConfig::default().lambda => choice_of(),
        /// E3d mix: 0 point-to-point only, 1 point-to-plane only
        point_to_plane: f64 = EnergyConfig::default().point_to_plane => float(0.0, 1.0, ""),
        /// robust loss on each 3D match
        robust: String = EnergyConfig::default().robust.name().to_string() => choice(Robust::NAMES),
        /// scale of the robust loss (Huber δ, Geman–McClure σ)
        robust_scale: f64 = EnergyConfig::default().robust.scale().unwrap_or(0.01) => float(1e-6, 1.0, "m"),
        /// weight of the 2D landmark term (per m² of reprojection error at the hand's observed depth); 0 = off
        w_kp: f64 = EnergyConfig::default().w_kp => float(0.0, 1e9, "1/m²"),
        /// Geman–McClure σ of the 2D landmark term (reprojection error at the hand's observed depth)
        kp_scale: f64 = EnergyConfig::default().robust_kp.scale().unwrap_or(0.01) => float(1e-6, 1.0, "m"),
        /// weight of the free-space term: a keypoint is kept behind the nearest surface measured around its landmark (per m² in front of it); 0 = off
        w_free_space: f64 = EnergyConfig::default().w_free_space => float(0.0, 1e9, "1/m²"),
        /// free-space weight of a fit that starts a track (initialised, with landmarks and a frame: no previous frame carries its fingers' depth); used, with that fit's shape kept, when above w_free_space (else that fit takes w_free_space)
        w_free_space_start: f64 = 10_000.0 => float(0.0, 1e9, "1/m²"),
        /// after stage 1 drop pairs with |z_p − z_v| above this (0: one stage)
        t_3d: f64 = FitConfig::default().t_3d => float(0.0, 10.0, "m"),
        /// how stage 2 pairs each matched point with a vertex: by F, as the match stage did (paper §3.2), or the nearest camera-facing vertex of the stage-1 fit (ICP: for a detector whose F does not hold on the frames, as on real images)
        pairing: Pairing = FitConfig::default().pairing => choice_of(),
        /// optimiser
        solver: SolverKind = FitConfig::default().solver => choice_of(),
        /// iterations per stage (two stages); 0 = solver default (LM 20/10, Adam 100/25, L-BFGS 25/10 first/later)
        max_iterations: usize = FitConfig::default().max_iterations => count(0, 100_000, "iterations"),
        /// at most this many C2d pixels enter E2d (a regular subsample; 0 = all)
        max_c2d: usize = FitConfig::default().max_c2d => count(0, 10_000_000, "pixels"),
        /// Adam learning rate
        lr: f64 = Settings::default().adam_lr => float(0.0, 10.0, ""),
        /// wall-clock budget per hand (0 = none; a budget makes results timing-dependent)
        budget_ms: f64 = FitConfig::default().budget.map_or(0.0, |b| b.as_secs_f64() * 1e3) => float(0.0, 1e6, "ms"),
        /// temporal smoothness term (false: ablation)
        temporal: bool = true => flag(),
        /// the 2D correspondence term E2d (false: ablation)
        e2d: bool = EnergyConfig::default().e2d => flag(),
        /// weight of ‖β‖²
        shape_prior: f64 = EnergyConfig::default().shape_prior => float(0.0, 1e6, ""),
        /// weight of the quadratic penalty outside the anatomical limits
        limits: f64 = EnergyConfig::default().limits => float(0.0, 1e9, "1/rad²"),
        /// temporal weight on t
        w_temporal_trans: f64 = TemporalWeights::default().trans => float(0.0, 1e6, "1/m²"),
        /// temporal weight on R (axis-angle)
        w_temporal_rot: f64 = TemporalWeights::default().rot => float(0.0, 1e6, "1/rad²"),
        /// temporal weight on θ
        w_temporal_pose: f64 = TemporalWeights::default().pose => float(0.0, 1e6, "1/rad²"),
        /// weight on ‖β − β_seq‖², times the confident frames so far
        w_temporal_shape: f64 = TemporalWeights::default().shape => float(0.0, 1e6, ""),
        /// θ of a joint whose segments have fewer matches keeps its start value
        min_segment_matches: usize = FitConfig::default().min_segment_matches => count(0, 1_000_000, "matches"),
        /// β is optimised (and folded into the sequence's estimate) only with at least this many matches
        shape_min_matches: usize = ShapePolicy::default().min_matches => count(0, 1_000_000, "matches"),
        /// cap on the confidence multiplier of the β term
        shape_max_confidence: f64 = ShapePolicy::default().max_confidence => float(0.0, 1e9, "frames"),
        /// lost when the median 3D residual of the matches exceeds this, with landmarks too (0 = off)
        lost_max_median: f64 = LostConfig::default().max_median => float(0.0, 10.0, "m"),
        /// lost when the fitted surface misses the observed one: the median |z_fit − z_observed| over the hand mask's pixels the rendered fit covers (the quality report's depth residual) exceeds this; needs no correspondence (0 = off)
        lost_max_surface: f64 = 0.025 => float(0.0, 10.0, "m"),
        /// lost when fewer 3D matches survive the t_3d filter
        lost_min_matches: usize = LostConfig::default().min_matches => count(0, 1_000_000, "matches"),
        /// lost when the RMS 3D residual exceeds this
        lost_max_rms: f64 = LostConfig::default().max_rms => float(0.0, 10.0, "m"),
        /// lost when the t_3d filter keeps less than this fraction
        lost_min_inlier_ratio: f64 = LostConfig::default().min_inlier_ratio => float(0.0, 1.0, ""),
        /// with 2D landmarks: lost when the median reprojection error of the confident ones exceeds this fraction of their palm length (wrist to middle MCP), kept when below, instead of the RMS and inlier tests; 0 = those tests decide
        lost_max_kp_palm: f64 = LostConfig::default().max_kp_palm => float(0.0, 100.0, ""),
        /// fit a frame's left and right hand on two threads at once while a pool worker is idle (the results are the same either way)
        parallel_hands: bool = true => flag(),
    }
}

/// The `refine` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "refine",
        "Fits pose and shape per hand (ω3d·λ·E3d + ω2d·E2d + Ereg; LM, Adam or L-BFGS) and flags lost tracks",
        build,
    )
    .input(INIT.required(
        "start points from initialize",
    ))
    .input(MATCHES.required(
        "C3d, C2d and the predicted mask per hand",
    ))
    .input(FRAME.optional(
        "the frame (intrinsics for E2d and λ; without it E2d is off)",
    ))
    .output(STATES.output(
        "per hand: pose, shape, keypoints, mesh, status",
    ))
    .output(SURFACE.output(
        "per side, the fit's depth residual and silhouette agreement its surface test measured (none with the test off), for the quality sink",
    ))
    .param(model_param())
    .params(RefineConfig::specs())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let models = load_models(ctx, p.str("model")?)?;
    let hands = PerSide::try_from_fn(|s| {
        HandContext::new(&models[s]).map_err(|e| BuildError::param_error("model", e))
    })?;
    let c = RefineConfig::from_params(p)?;
    let lambda = c.lambda;
    let robust = Robust::parse(&c.robust, c.robust_scale)
        .ok_or_else(|| BuildError::param("robust", format!("unknown loss {:?}", c.robust)))?;
    let solver = c.solver;
    let energy = EnergyConfig {
        w3d: c.w_3d,
        w2d: c.w_2d,
        lambda,
        point_to_plane: c.point_to_plane,
        robust,
        shape_prior: c.shape_prior,
        limits: c.limits,
        temporal: TemporalWeights {
            trans: c.w_temporal_trans,
            rot: c.w_temporal_rot,
            pose: c.w_temporal_pose,
            shape: c.w_temporal_shape,
        },
        e2d: c.e2d,
        w_kp: c.w_kp,
        robust_kp: Robust::GemanMcClure(c.kp_scale),
        w_free_space: c.w_free_space,
    };
    let cfg = FitConfig {
        energy,
        solver,
        settings: Settings {
            adam_lr: c.lr,
            ..Settings::default()
        },
        max_iterations: c.max_iterations,
        max_c2d: c.max_c2d,
        t_3d: c.t_3d,
        pairing: c.pairing,
        min_segment_matches: c.min_segment_matches,
        budget: (c.budget_ms > 0.0).then(|| Duration::from_secs_f64(c.budget_ms / 1e3)),
        lost: LostConfig {
            min_matches: c.lost_min_matches,
            max_rms: c.lost_max_rms,
            max_median: c.lost_max_median,
            min_inlier_ratio: c.lost_min_inlier_ratio,
            max_kp_palm: c.lost_max_kp_palm,
            ..LostConfig::default()
        },
        ..FitConfig::default()
    };
    Ok(Box::new(Refine {
        hands,
        cfg,
        temporal: c.temporal,
        shape: ShapePolicy {
            min_matches: c.shape_min_matches,
            max_confidence: c.shape_max_confidence,
        },
        tracks: Tracks::default(),
        ws: PerSide::default(),
        reserved_for: None,
        parallel_hands: c.parallel_hands,
        max_surface: c.lost_max_surface,
        w_free_space_start: c.w_free_space_start,
        raster: Rasterizer::new(RasterOptions::default()),
        stats: Stats::default(),
    }))
}

#[derive(Default)]
struct Stats {
    fits: u64,
    iterations: u64,
    lost: u64,
    /// Fits with 3D matches, and the sum of their RMS 3D residuals (m, each capped at 1 m).
    rms_fits: u64,
    rms: f64,
    /// Fits whose energy or parameters went NaN or infinite (reported lost).
    non_finite: u64,
    /// Fits the surface test reported lost (their other tests passed).
    surface_misses: u64,
    /// Fits with confident 2D landmarks, and the sum of their median reprojection errors (px,
    /// each capped at 1000 so that one keypoint behind the camera does not swamp the mean).
    kp_fits: u64,
    kp_error: f64,
}

struct Refine {
    hands: PerSide<HandContext>,
    cfg: FitConfig,
    temporal: bool,
    shape: ShapePolicy,
    tracks: Tracks,
    /// One workspace per side, so that the two fits of a frame can run at once.
    ws: PerSide<Workspace>,
    /// The frame size both workspaces were sized for ([`Refine::reserve`]).
    reserved_for: Option<(u32, u32)>,
    parallel_hands: bool,
    /// `lost_max_surface` (m; 0 = off).
    max_surface: f64,
    /// The free-space weight of a fit that starts a track.
    w_free_space_start: f64,
    /// Renders a fit for the surface test.
    raster: Rasterizer,
    stats: Stats,
}

/// One hand's fit of this frame, prepared in the order of `matches` (the track is read here and
/// updated only after every fit of the frame has run).
struct Job<'a> {
    side: Side,
    status: TrackStatus,
    input: FitInput<'a>,
    cfg: FitConfig,
}

/// What becomes of one hand of `matches` this frame.
enum Step<'a> {
    /// A start already judged lost goes out as it is.
    Keep(HandState),
    /// Too few matches to fit: the start goes out lost, unfitted.
    TooFew(HandState),
    /// A fit.
    Fit(Job<'a>),
}

impl Refine {
    /// Sizes both sides' workspaces for the frame's size, once per size: the buffers a fit needs
    /// are allocated at the first frame, not when a side first appears (a hand entering late, a
    /// side the detector flips), so that memory stays flat over a run.
    fn reserve(&mut self, frame: &Frame) -> Result<(), NodeError> {
        let size = (frame.intrinsics.width, frame.intrinsics.height);
        if self.reserved_for == Some(size) {
            return Ok(());
        }
        for side in [Side::Left, Side::Right] {
            self.ws[side]
                .reserve(&self.hands[side], size.0, size.1)
                .map_err(|e| NodeError::with_context(format_args!("{side:?} hand"), e))?;
        }
        self.reserved_for = Some(size);
        Ok(())
    }

    /// The steps of one frame: per hand of `matches` with a start point, its fit or its lost state.
    fn plan<'a>(
        &self,
        init: &'a HandStates,
        matches: &'a Matches,
        frame: Option<&'a Frame>,
    ) -> Vec<Step<'a>> {
        let mut steps = Vec::with_capacity(matches.hands.len());
        for hm in &matches.hands {
            let side = hm.labelled.detection.side;
            let Some(start) = init.hands.iter().find(|h| h.side == side) else {
                continue;
            };
            if start.status == TrackStatus::Lost {
                steps.push(Step::Keep(start.clone()));
                continue;
            }
            if hm.c3d.len() < self.cfg.lost.min_matches {
                // A fit this would judge lost anyway, and a pose solved on a sliver of a hand
                // goes anywhere (27 matches took one half a metre off): report the start instead.
                steps.push(Step::TooFew(HandState {
                    status: TrackStatus::Lost,
                    num_matches: hm.c3d.len() as u32,
                    ..start.clone()
                }));
                continue;
            }
            let track = &self.tracks[side];
            let mut x0 = hand_params_of(start);
            // A fit that starts a track has no previous frame to carry its fingers' depth, which
            // the landmarks leave open (a finger curled away or towards the camera projects the
            // same): it takes the start's free-space weight, and with it keeps its shape (the
            // free space's push moved β, and the shape memory then kept it for the track).
            let starts_with_free_space = start.status != TrackStatus::Tracking
                && self.w_free_space_start > self.cfg.energy.w_free_space
                && hm.labelled.detection.landmarks.is_some()
                && frame.is_some();
            let w_free_space = if starts_with_free_space {
                self.w_free_space_start
            } else {
                self.cfg.energy.w_free_space
            };
            let update_shape = hm.c3d.len() >= self.shape.min_matches && !starts_with_free_space;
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
            steps.push(Step::Fit(Job {
                side,
                status: start.status,
                input: FitInput {
                    data: FrameData {
                        c3d: &hm.c3d,
                        active: &[],
                        c2d: &hm.c2d,
                        intrinsics: frame.map(|f| &f.intrinsics),
                        mask: Some((&hm.labelled.detection.mask, hm.labelled.detection.bbox)),
                        landmarks: hm
                            .labelled
                            .detection
                            .landmarks
                            .as_ref()
                            .map(|points| LandmarkTargets {
                                points,
                                depth: landmark_depth(hm, start),
                                // Only E_fs reads them.
                                nearest: match frame {
                                    Some(f) if w_free_space > 0.0 => nearest_surfaces(points, &f.depth),
                                    _ => [0.0; NUM_KEYPOINTS],
                                },
                            }),
                    },
                    start: x0,
                    reference,
                    first_frame: start.status == TrackStatus::Initialized,
                },
                cfg: FitConfig {
                    update_shape,
                    energy: EnergyConfig {
                        w_free_space,
                        ..self.cfg.energy
                    },
                    ..self.cfg
                },
            }));
        }
        steps
    }
}

/// Runs the fits of `steps` (each side on its own workspace); with `parallel`, a frame's left and
/// right fit run on two threads. A fit reads nothing the other writes, so the results are the
/// same either way, bit for bit.
fn run_fits(
    steps: &[Step<'_>],
    hands: &PerSide<HandContext>,
    ws: &mut PerSide<Workspace>,
    parallel: bool,
) -> Vec<Option<Result<FitResult, FitError>>> {
    let jobs: Vec<(usize, &Job<'_>)> = steps
        .iter()
        .enumerate()
        .filter_map(|(i, s)| match s {
            Step::Fit(j) => Some((i, j)),
            Step::Keep(_) | Step::TooFew(_) => None,
        })
        .collect();
    let mut results: Vec<Option<Result<FitResult, FitError>>> = steps.iter().map(|_| None).collect();
    let one = |j: &Job<'_>, ws: &mut Workspace| fit(&hands[j.side], &j.input, &j.cfg, ws);
    match jobs.as_slice() {
        [(a, ja), (b, jb)] if ja.side != jb.side => {
            let PerSide { left, right } = ws;
            let (wa, wb) = if ja.side == Side::Left {
                (left, right)
            } else {
                (right, left)
            };
            let (ra, rb) = join(parallel, || one(ja, wa), || one(jb, wb));
            results[*a] = Some(ra);
            results[*b] = Some(rb);
        }
        _ => {
            for &(i, j) in &jobs {
                results[i] = Some(one(j, &mut ws[j.side]));
            }
        }
    }
    results
}

impl Node for Refine {
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let init = inputs.require(INIT)?;
        let matches = inputs.require(MATCHES)?;
        let frame = inputs.get(FRAME)?;
        if let Some(f) = frame.filter(|f| !f.color.is_empty()) {
            self.reserve(f)?;
        }
        let steps = self.plan(init, matches, frame);
        // A second thread only while a pool worker idles: otherwise it would take a core from another node.
        let parallel = self.parallel_hands && ctx.idle_workers() > 0;
        let results = run_fits(&steps, &self.hands, &mut self.ws, parallel);
        let mut out = HandStates {
            frame: matches.frame,
            hands: Vec::with_capacity(steps.len()),
        };
        let mut surface = FitQualities {
            frame: matches.frame,
            hands: PerSide::default(),
        };
        let mut seen = PerSide::new(false, false);
        for (step, result) in steps.into_iter().zip(results) {
            let (job, result) = match (step, result) {
                (Step::Keep(state), _) => {
                    seen[state.side] = true;
                    self.tracks[state.side].frames_tracked = 0;
                    out.hands.push(state);
                    continue;
                }
                (Step::TooFew(state), _) => {
                    seen[state.side] = true;
                    self.tracks[state.side].frames_tracked = 0;
                    self.stats.lost += 1;
                    out.hands.push(state);
                    continue;
                }
                (Step::Fit(job), Some(result)) => (job, result),
                (Step::Fit(_), None) => continue,
            };
            let side = job.side;
            seen[side] = true;
            let err = |e: FitError| NodeError::with_context(format_args!("{side:?} hand"), e);
            let r = match result {
                Ok(r) => r,
                Err(
                    FitError::Energy(EnergyError::NonFinite) | FitError::Pose(PoseError::NonFinite { .. }),
                ) => {
                    // The fit diverged on this frame's data: the hand is lost (at its start point,
                    // which is finite) and the next frame initialises it afresh.
                    self.tracks[side].frames_tracked = 0;
                    self.stats.lost += 1;
                    self.stats.non_finite += 1;
                    let st = hand_state_of(&self.hands[side], &job.input.start, TrackStatus::Lost, side)
                        .map_err(|e| err(e.into()))?;
                    out.hands.push(st);
                    continue;
                }
                Err(e) => return Err(err(e)),
            };
            let hand = &self.hands[side];
            let mut st = hand_state_of(hand, &r.params, job.status, side).map_err(|e| err(e.into()))?;
            // Measured for lost fits too: the quality sink reports every fit.
            let quality = frame
                .zip(job.input.data.mask)
                .filter(|_| self.max_surface > 0.0)
                .and_then(|(f, (mask, bbox))| {
                    surface_quality(&mut self.raster, &st.vertices, &hand.faces, f, mask, bbox)
                });
            surface.hands[side] = quality;
            let surface_miss = r.lost.is_none()
                && quality
                    .and_then(|q| q.depth_residual_mm)
                    .is_some_and(|mm| mm > 1e3 * self.max_surface);
            let lost = r.lost.is_some() || surface_miss;
            if surface_miss {
                self.stats.surface_misses += 1;
            }
            let track = &mut self.tracks[side];
            if lost {
                st.status = TrackStatus::Lost;
                track.frames_tracked = 0;
                self.stats.lost += 1;
            } else {
                track.frames_tracked += 1;
                if job.cfg.update_shape {
                    track.shape.update(&r.params.betas);
                }
            }
            self.stats.fits += 1;
            self.stats.iterations += r.iterations as u64;
            if r.rms.is_finite() {
                self.stats.rms_fits += 1;
                self.stats.rms += r.rms.min(1.0);
            }
            if let Some(e) = r.kp_error {
                self.stats.kp_fits += 1;
                self.stats.kp_error += e.min(1000.0);
            }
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
        outputs.put(STATES, out)?;
        outputs.put(SURFACE, surface)?;
        Ok(Flow::Continue)
    }

    fn warnings(&self) -> u64 {
        self.stats.non_finite
    }

    fn summary(&self) -> Option<String> {
        let s = &self.stats;
        (s.fits > 0 || s.lost > 0).then(|| {
            let non_finite = match s.non_finite {
                0 => String::new(),
                n => format!("\nwarning: {n} fit(s) went NaN or infinite: those hands were reported lost"),
            };
            let landmarks = match s.kp_fits {
                0 => String::new(),
                n => format!(
                    ", landmark error {:.1} px (mean of each fit's median, {n} fits)",
                    s.kp_error / n as f64
                ),
            };
            let residual = match s.rms_fits {
                0 => "no 3D matches".to_string(),
                n => format!("RMS 3D residual {:.1} mm", 1e3 * s.rms / n as f64),
            };
            let surface = match s.surface_misses {
                0 => String::new(),
                n => format!(" ({n} of them by the surface test)"),
            };
            format!(
                "{} fits: {:.1} iterations each, {residual}{landmarks}, {} lost{surface}{non_finite}",
                s.fits,
                s.iterations as f64 / s.fits.max(1) as f64,
                s.lost
            )
        })
    }
}
