//! One frame's model fit for one hand (the refine stage, paper §4): a two-stage schedule with the
//! t_3d filter between the stages, λ from the Jaccard index, the solver, and the tracking-lost check.
//!
//! Schedule: stage 1 minimises E over all of C3d for up to `max_iterations`, without E2d unless
//! `e2d_in_first_stage` (a coarse, cheap alignment: E2d only helps near the solution, where the
//! rendered and predicted silhouettes overlap); then pairs with |z_p − z_v| > t_3d on the current
//! model are dropped (the paper's third filter, §3.2; with [`Pairing::Closest`] each point is
//! first paired again with the nearest camera-facing vertex of that model) and λ is recomputed;
//! stage 2 runs the full energy for up to `max_iterations` again (LM stops much earlier once E
//! stops falling). E2d uses
//! at most `max_c2d` pixels of C2d (a regular subsample, deterministic). Anytime: each stage returns the best point it
//! evaluated; an optional wall-clock budget ends the fit early (off by default: it breaks
//! bit-determinism). Parameters whose joints have too few matches are frozen at their start value
//! ("joints without correspondences keep their previous value"); a usable 2D landmark of a
//! keypoint counts as enough for every joint that moves it, when E_kp takes part.
//!
//! Lost: with 2D landmarks (and intrinsics), their median reprojection error decides instead of
//! the RMS and inlier tests, as a fraction of the landmarks' palm length: the 3D matches of a
//! learned detector can be poor (a misread finger) where the image landmarks still place the hand.

use crate::closest::closest_front_vertices;
use crate::energy::keypoints2d;
use crate::energy::{
    Energy, EnergyConfig, EnergyError, Evaluation, FrameData, HandContext, Reference, Terms, Workspace,
};
use crate::procrustes::ProcrustesError;
use crate::solver::{self, Budget, Derivatives, DimensionMismatch, Objective, Settings, SolverKind, Stop};
use sharpy_geometry::Intrinsics;
use sharpy_hand::anatomical::ANATOMICAL_JOINT;
use sharpy_hand::pose::{PARAM_BETA, PARAM_THETA, PoseError};
use sharpy_hand::segments::{FINGER_JOINTS, label_joint};
use sharpy_hand::skinning::{KEYPOINT_SOURCES, KeypointSource};
use sharpy_hand::{HandParams, NUM_ANATOMICAL, NUM_JOINTS, NUM_PARAMS, PARENTS};
use sharpy_messages::{Landmarks2d, Match2d};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why a fit could not be computed (as opposed to a fit that is judged lost). Each variant keeps
/// the error of the stage that raised it.
#[derive(Debug, Error, PartialEq)]
pub enum FitError {
    /// Evaluating the energy failed (the hand model, rendering for E2d, a non-finite energy).
    #[error(transparent)]
    Energy(#[from] EnergyError),
    /// A point the solver produced is not a valid Ω (wrong size, not finite).
    #[error(transparent)]
    Pose(#[from] PoseError),
    /// A solver got a start point of the wrong size.
    #[error(transparent)]
    Dimension(#[from] DimensionMismatch),
    /// The rigid initialisation failed.
    #[error(transparent)]
    Procrustes(#[from] ProcrustesError),
}

/// When a fit is declared lost (the next frame re-initialises).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LostConfig {
    /// Fewer active 3D matches than this after the t_3d filter.
    pub min_matches: usize,
    /// Root-mean-square point-to-point distance of the active matches above this (m).
    pub max_rms: f64,
    /// Median point-to-point distance of the active matches above this (m): the inliers' say,
    /// which a tail of wrong matches cannot sway; with 2D landmarks it still decides beside
    /// them (a fit may follow landmarks that are wrong); 0 = off.
    pub max_median: f64,
    /// Fraction of C3d kept by the t_3d filter below this.
    pub min_inlier_ratio: f64,
    /// Any |β_k| above this (a degenerate shape).
    pub max_beta: f64,
    /// With 2D landmarks: lost when their median reprojection error exceeds this fraction of the
    /// landmarks' palm length (wrist to middle MCP, pixels), kept when below, whatever the RMS and
    /// inlier tests say; 0 leaves the decision to those tests.
    pub max_kp_palm: f64,
    /// Landmarks with a confidence above this enter that median.
    pub kp_min_confidence: f64,
}

impl Default for LostConfig {
    fn default() -> Self {
        Self {
            min_matches: 30,
            max_rms: 0.02,
            max_median: 0.0,
            min_inlier_ratio: 0.3,
            max_beta: 5.0,
            max_kp_palm: 0.25,
            kp_min_confidence: 0.5,
        }
    }
}

/// Why a fit was declared lost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LostReason {
    /// Too few active matches.
    TooFewMatches(usize),
    /// The mean residual is too high (RMS, m).
    HighResidual(f64),
    /// The median residual is too high (m).
    HighMedianResidual(f64),
    /// The t_3d filter dropped too many matches (kept fraction).
    FewInliers(f64),
    /// The keypoints miss the 2D landmarks (median reprojection error, pixels).
    HighReprojection(f64),
    /// Non-finite values, the hand behind the camera, or an extreme shape.
    Degenerate,
}

/// How the second stage pairs each observed point of C3d with a model vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Pairing {
    /// The vertex the match stage found by F, in both stages (paper §3.2).
    #[default]
    Predicted,
    /// The nearest camera-facing vertex of the stage-1 fit (ICP): for a detector whose F does not
    /// hold on the frames it sees ([`crate::closest`]).
    Closest,
}

sharpy_core::choice_names!(Pairing {
    Predicted => "predicted",
    Closest => "closest",
});

/// Settings of a fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// The energy's weights.
    pub energy: EnergyConfig,
    /// Which optimiser.
    pub solver: SolverKind,
    /// Its tolerances.
    pub settings: Settings,
    /// Iterations per stage; 0 = the solver's default for the first/later frames.
    pub max_iterations: usize,
    /// At most this many C2d pixels enter E2d (every k-th pixel; 0 = all).
    pub max_c2d: usize,
    /// The t_3d filter between the stages (m); 0 disables it (one stage).
    pub t_3d: f64,
    /// How stage 2 pairs each C3d point with a vertex (with one stage, the predicted pairs hold).
    pub pairing: Pairing,
    /// A θ parameter is frozen when its joint's subtree has fewer matches than this.
    pub min_segment_matches: usize,
    /// Whether β is optimised this frame (the shape estimator decides).
    pub update_shape: bool,
    /// Whether stage 1 includes E2d (default: stage 2 only).
    pub e2d_in_first_stage: bool,
    /// Optional wall-clock budget for the whole fit.
    pub budget: Option<Duration>,
    /// The tracking-lost thresholds.
    pub lost: LostConfig,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            energy: EnergyConfig::default(),
            solver: SolverKind::Lm,
            settings: Settings::default(),
            max_iterations: 0,
            max_c2d: 2000,
            t_3d: 0.1,
            pairing: Pairing::Predicted,
            min_segment_matches: 5,
            update_shape: true,
            e2d_in_first_stage: false,
            budget: None,
            lost: LostConfig::default(),
        }
    }
}

/// The observations and start of one fit.
#[derive(Clone, Copy, Debug)]
pub struct FitInput<'a> {
    /// Observations (its `active` is ignored: the fit manages the t_3d filter itself).
    pub data: FrameData<'a>,
    /// Start point (the initialise stage's output).
    pub start: HandParams,
    /// Temporal and shape references.
    pub reference: Reference,
    /// Whether this is the hand's first frame (selects the solver's first-frame iterations).
    pub first_frame: bool,
}

/// The outcome of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    /// The best Ω found.
    pub params: HandParams,
    /// E at `params` (stage 2's energy).
    pub energy: f64,
    /// Its terms.
    pub terms: Terms,
    /// Solver iterations over both stages.
    pub iterations: usize,
    /// Energy evaluations over both stages.
    pub evaluations: usize,
    /// Active 3D matches after the t_3d filter.
    pub num_matches: usize,
    /// RMS point-to-point distance of the active matches at `params` (m).
    pub rms: f64,
    /// Jaccard index at the start of stage 2 (when a mask was given).
    pub jaccard: Option<f64>,
    /// Median reprojection error of the keypoints at `params` against the landmarks with a
    /// confidence above `lost.kp_min_confidence` (pixels; a keypoint behind the camera counts as
    /// infinite); `None` without landmarks, intrinsics or such landmarks.
    pub kp_error: Option<f64>,
    /// λ of stage 2.
    pub lambda: f64,
    /// How the last stage stopped.
    pub stop: Stop,
    /// Set when the fit fails its checks.
    pub lost: Option<LostReason>,
}

/// E over Ω with some parameters frozen: their gradient is zeroed and their Hessian row/column
/// replaced by the identity, so every solver leaves them where they start.
pub(crate) struct OmegaObjective<'e, 'w> {
    pub energy: Energy<'e>,
    pub ws: &'w mut Workspace,
    pub free: [bool; NUM_PARAMS],
    /// The lowest-energy point evaluated so far with its terms (ties keep the earlier point, as
    /// the solvers' own best point does), so the fit need not evaluate it again.
    pub best: Option<(Vec<f64>, Evaluation)>,
}

impl Objective for OmegaObjective<'_, '_> {
    type Error = FitError;

    fn dim(&self) -> usize {
        NUM_PARAMS
    }

    fn evaluate(&mut self, x: &[f64], want: Derivatives) -> Result<solver::Eval, FitError> {
        let p = HandParams::from_vector(x)?;
        let ev: Evaluation = self.energy.evaluate(&p, want, self.ws)?;
        if self.best.as_ref().is_none_or(|(_, b)| ev.energy < b.energy) {
            // The best point keeps E and its terms; its derivatives go to the solver.
            let at = Evaluation {
                gradient: [0.0; NUM_PARAMS],
                hessian: Vec::new(),
                ..ev
            };
            match &mut self.best {
                Some((bx, b)) => {
                    bx.copy_from_slice(x);
                    *b = at;
                }
                None => self.best = Some((x.to_vec(), at)),
            }
        }
        let mut gradient = Vec::new();
        let mut hessian = ev.hessian;
        if want != Derivatives::None {
            gradient = ev.gradient.to_vec();
            for (i, free) in self.free.iter().enumerate() {
                if !free {
                    gradient[i] = 0.0;
                    if !hessian.is_empty() {
                        for k in 0..NUM_PARAMS {
                            hessian[i * NUM_PARAMS + k] = 0.0;
                            hessian[k * NUM_PARAMS + i] = 0.0;
                        }
                        hessian[i * NUM_PARAMS + i] = 1.0;
                    }
                }
            }
        }
        Ok(solver::Eval {
            energy: ev.energy,
            gradient,
            hessian,
        })
    }
}

/// Which parameters may move: R, t always; θ_i when the subtree of its joint has at least
/// `min` active matches (by the matched vertex's segment); β when `update_shape`.
pub fn free_parameters(
    ctx: &HandContext,
    data: &FrameData<'_>,
    min: usize,
    update_shape: bool,
) -> [bool; NUM_PARAMS] {
    let mut count = [0usize; NUM_JOINTS];
    for (m, _) in data.c3d.iter().zip(data.active).filter(|(_, a)| **a) {
        let Some(j) = ctx.labels.get(m.vertex as usize).and_then(|&l| label_joint(l)) else {
            continue;
        };
        // A match on a segment constrains its joint and every joint above it.
        for k in joint_and_ancestors(j as i32) {
            count[k] += 1;
        }
    }
    let mut free = [true; NUM_PARAMS];
    for i in 0..NUM_ANATOMICAL {
        free[PARAM_THETA + i] = count[ANATOMICAL_JOINT[i]] >= min;
    }
    for f in free.iter_mut().skip(PARAM_BETA) {
        *f = update_shape;
    }
    free
}

/// Joint `k` and every joint above it up to the wrist (none for k < 0), along [`PARENTS`].
fn joint_and_ancestors(k: i32) -> impl Iterator<Item = usize> {
    std::iter::successors((k >= 0).then_some(k as usize), |&j| {
        usize::try_from(PARENTS[j]).ok()
    })
}

/// Marks the θ parameters that a usable 2D landmark constrains: those of every joint that moves
/// its keypoint (a joint keypoint moves with its strict ancestors, a fingertip with its finger's
/// distal joint and the joints above).
pub fn landmark_free_theta(landmarks: &Landmarks2d, free: &mut [bool; NUM_PARAMS]) {
    let mut moved = [false; NUM_JOINTS];
    for (j, src) in KEYPOINT_SOURCES.iter().enumerate() {
        if keypoints2d::usable(landmarks, j).is_none() {
            continue;
        }
        // The wrist (joint 0) carries no θ: marking it too changes nothing.
        let first = match *src {
            KeypointSource::Joint(k) => PARENTS[k],
            KeypointSource::Tip(f) => FINGER_JOINTS.get(f).map_or(-1, |js| js[2] as i32),
        };
        for k in joint_and_ancestors(first) {
            moved[k] = true;
        }
    }
    for i in 0..NUM_ANATOMICAL {
        if moved[ANATOMICAL_JOINT[i]] {
            free[PARAM_THETA + i] = true;
        }
    }
}

/// Median reprojection error (pixels) of the posed keypoints against the landmarks with a
/// confidence above `min_confidence`, and the landmarks' palm length (wrist to middle MCP,
/// pixels); `None` without such landmarks.
fn keypoint_error(
    keypoints: &[[f64; 3]],
    landmarks: &Landmarks2d,
    intr: &Intrinsics,
    min_confidence: f64,
) -> Option<(f64, f64)> {
    let mut errors: Vec<f64> = keypoints
        .iter()
        .enumerate()
        .filter_map(|(j, &k)| {
            let (l, c) = keypoints2d::usable(landmarks, j)?;
            // A keypoint behind the camera misses its landmark by any measure.
            (c > min_confidence).then(|| keypoints2d::reprojection_px(k, l, intr).unwrap_or(f64::INFINITY))
        })
        .collect();
    if errors.is_empty() {
        return None;
    }
    errors.sort_by(f64::total_cmp);
    let n = errors.len();
    let median = if n % 2 == 1 {
        errors[n / 2]
    } else {
        0.5 * (errors[n / 2 - 1] + errors[n / 2])
    };
    Some((median, landmarks.palm_length()))
}

/// The t_3d filter (§3.2): keeps pairs with |z_p − z_v| ≤ t_3d on the posed model in `ws.skin`.
fn filter_depth(data: &FrameData<'_>, vertices: &[[f64; 3]], t_3d: f64) -> Vec<bool> {
    data.c3d
        .iter()
        .map(|m| {
            vertices
                .get(m.vertex as usize)
                .is_some_and(|v| (m.point[2] as f64 - v[2]).abs() <= t_3d)
        })
        .collect()
}

/// The squared point-to-point distances of the active pairs on the posed model.
fn active_distances_sq<'a>(
    data: &'a FrameData<'_>,
    active: &'a [bool],
    vertices: &'a [[f64; 3]],
) -> impl Iterator<Item = f64> + 'a {
    data.c3d
        .iter()
        .zip(active)
        .filter(|(_, a)| **a)
        .filter_map(|(m, _)| {
            let v = vertices.get(m.vertex as usize)?;
            Some((0..3).map(|k| (v[k] - m.point[k] as f64).powi(2)).sum::<f64>())
        })
}

/// RMS point-to-point distance of the active pairs on the posed model.
fn rms(data: &FrameData<'_>, active: &[bool], vertices: &[[f64; 3]]) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for d2 in active_distances_sq(data, active, vertices) {
        s += d2;
        n += 1;
    }
    if n == 0 {
        f64::INFINITY
    } else {
        (s / n as f64).sqrt()
    }
}

/// The median point-to-point distance (m) of the active matches; `None` without any.
fn median_distance(data: &FrameData<'_>, active: &[bool], vertices: &[[f64; 3]]) -> Option<f64> {
    let mut d: Vec<f64> = active_distances_sq(data, active, vertices)
        .map(f64::sqrt)
        .collect();
    crate::stats::quantile(&mut d, 0.5)
}

/// λ at x: the formula applied to the Jaccard index; 1 without a mask or intrinsics.
fn stage_lambda(e: &Energy<'_>, x: &HandParams, ws: &mut Workspace) -> Result<(f64, Option<f64>), FitError> {
    let j = e.jaccard(x, ws)?;
    Ok((j.map_or(1.0, |j| e.cfg.lambda.lambda(j)), j))
}

/// Fits Ω to one hand's observations (module doc for the schedule).
pub fn fit(
    ctx: &HandContext,
    input: &FitInput<'_>,
    cfg: &FitConfig,
    ws: &mut Workspace,
) -> Result<FitResult, FitError> {
    let started = Instant::now();
    let deadline = cfg.budget.map(|b| started + b);
    let (first, later) = cfg.solver.default_iterations();
    let total = match cfg.max_iterations {
        0 if input.first_frame => first,
        0 => later,
        n => n,
    };
    let two_stages = cfg.t_3d > 0.0;
    let all = vec![true; input.data.c3d.len()];
    let c2d = input.data.c2d;
    let stride = if cfg.max_c2d > 0 {
        c2d.len().div_ceil(cfg.max_c2d).max(1)
    } else {
        1
    };
    let sub: Vec<Match2d> = if stride > 1 {
        c2d.iter().step_by(stride).copied().collect()
    } else {
        Vec::new()
    };
    let mut data = FrameData {
        active: &all,
        c2d: if stride > 1 { &sub } else { c2d },
        ..input.data
    };
    let mut x = input.start;
    let (mut iterations, mut evaluations) = (0, 0);

    // Stage 1: all of C3d.
    fn energy<'a>(
        ctx: &'a HandContext,
        cfg: &'a EnergyConfig,
        input: &'a FitInput<'a>,
        data: FrameData<'a>,
        lambda: f64,
    ) -> Energy<'a> {
        Energy {
            ctx,
            cfg,
            data,
            reference: &input.reference,
            lambda,
        }
    }
    let full = &cfg.energy;
    let coarse = &EnergyConfig {
        e2d: cfg.energy.e2d && (cfg.e2d_in_first_stage || !two_stages),
        ..cfg.energy
    };
    let (lambda1, mut jaccard) = stage_lambda(&energy(ctx, full, input, data, 1.0), &x, ws)?;
    let mut lambda = lambda1;
    let mut free = free_parameters(ctx, &data, cfg.min_segment_matches, cfg.update_shape);
    if let Some((targets, _)) = energy(ctx, full, input, data, 1.0).kp_data() {
        landmark_free_theta(targets.points, &mut free);
    }
    // A stage's solve, with the best point the objective evaluated (and its terms).
    let run = |e: Energy<'_>, x: &HandParams, iters: usize, ws: &mut Workspace| {
        let mut obj = OmegaObjective {
            energy: e,
            ws,
            free,
            best: None,
        };
        let budget = Budget {
            max_iterations: iters,
            deadline,
        };
        let report = solver::solve(cfg.solver, &mut obj, &x.to_vector(), budget, &cfg.settings)?;
        Ok::<_, FitError>((report, obj.best))
    };
    let (mut report, mut evaluated) = run(energy(ctx, coarse, input, data, lambda), &x, total, ws)?;
    // With two stages, stage 1's energy is not the final one (no E2d, other λ and C3d).
    if two_stages {
        evaluated = None;
    }
    iterations += report.iterations;
    evaluations += report.evaluations;
    x = HandParams::from_vector(&report.x)?;

    // Stage 2: the t_3d filter on the current model, λ again, the remaining iterations.
    let (filtered, closest);
    if two_stages {
        match cfg.pairing {
            Pairing::Predicted => ctx
                .skinner
                .forward_hand_without_normals(&x, &mut ws.skin)
                .map_err(EnergyError::from)?,
            Pairing::Closest => {
                // Facing the camera needs the posed normals.
                ctx.skinner
                    .forward_hand(&x, &mut ws.skin)
                    .map_err(EnergyError::from)?;
                closest = closest_front_vertices(data.c3d, &ws.skin.vertices, &ws.skin.normals);
                data.c3d = &closest;
            }
        }
        filtered = filter_depth(&data, &ws.skin.vertices, cfg.t_3d);
        data.active = &filtered;
        // λ at the same x: the model is already posed.
        let j2 = energy(ctx, full, input, data, 1.0).jaccard_of_posed(ws)?;
        (lambda, jaccard) = (j2.map_or(1.0, |j| full.lambda.lambda(j)), j2);
        if report.stop != Stop::Deadline {
            (report, evaluated) = run(energy(ctx, full, input, data, lambda), &x, total, ws)?;
            iterations += report.iterations;
            evaluations += report.evaluations;
            x = HandParams::from_vector(&report.x)?;
        }
    }

    // The final state: terms at the best point, and the lost checks.
    // The last stage evaluated its best point already (the same energy at the same x gives the
    // same terms, bit for bit); only the posed model is needed again, for the checks below.
    let final_ev = match evaluated {
        Some((at, ev)) if at == report.x => {
            ctx.skinner
                .forward_hand_without_normals(&x, &mut ws.skin)
                .map_err(EnergyError::from)?;
            ev
        }
        _ => energy(ctx, full, input, data, lambda).evaluate(&x, Derivatives::None, ws)?,
    };
    let kept = data.active.iter().filter(|a| **a).count();
    let residual = rms(&data, data.active, &ws.skin.vertices);
    let median_residual = median_distance(&data, data.active, &ws.skin.vertices);
    let wrist_z = ws.skin.joints[0][2];
    let kp = match (input.data.landmarks, input.data.intrinsics) {
        (Some(t), Some(intr)) => {
            keypoint_error(&ws.skin.keypoints, t.points, intr, cfg.lost.kp_min_confidence)
        }
        _ => None,
    };
    // The landmarks judge only with a palm length to scale by (a finite, non-zero one).
    let kp_limit = kp
        .map(|(median, palm)| (median, cfg.lost.max_kp_palm * palm))
        .filter(|&(_, limit)| cfg.lost.max_kp_palm > 0.0 && limit.is_finite() && limit > 0.0);
    let lost = if wrist_z.is_nan() || wrist_z <= 0.0 || x.betas.iter().any(|b| b.abs() > cfg.lost.max_beta) {
        Some(LostReason::Degenerate)
    } else if kept < cfg.lost.min_matches {
        Some(LostReason::TooFewMatches(kept))
    } else if cfg.lost.max_median > 0.0 && median_residual.is_some_and(|m| m > cfg.lost.max_median) {
        median_residual.map(LostReason::HighMedianResidual)
    } else if let Some((median, limit)) = kp_limit {
        // NaN (never expected) counts as a miss.
        (median.is_nan() || median > limit).then_some(LostReason::HighReprojection(median))
    } else if (kept as f64) < cfg.lost.min_inlier_ratio * input.data.c3d.len() as f64 {
        Some(LostReason::FewInliers(
            kept as f64 / input.data.c3d.len().max(1) as f64,
        ))
    } else if residual > cfg.lost.max_rms {
        Some(LostReason::HighResidual(residual))
    } else {
        None
    };
    Ok(FitResult {
        params: x,
        energy: final_ev.energy,
        terms: final_ev.terms,
        iterations,
        evaluations,
        num_matches: kept,
        rms: residual,
        jaccard,
        kp_error: kp.map(|(median, _)| median),
        lambda,
        stop: report.stop,
        lost,
    })
}
