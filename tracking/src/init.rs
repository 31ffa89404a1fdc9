//! The initialise stage (paper §4, "Initialization"): on the first frame or after tracking is lost,
//! Procrustes for R and t from the matched pairs, then the pose from the PCA prior.
//!
//! 1. Rigid: Kabsch (no scale) from the matched vertices of the flat rest-pose model (θ = 0, the
//!    current β) to their data points. Palm-region pairs are used when there are enough of them
//!    (the palm is rigid whatever the fingers do) and they fix a rotation, otherwise all; two
//!    trimming rounds refit on the best 80 % to shed mismatches. The model's rotation pivots
//!    about the wrist J_0, so t_model = t + R·J_0 − J_0.
//! 2. Pose: LM over z = (R, t, c ∈ R^k) with θ = μ + Σ_j c_j·u_j (the prior's first k components)
//!    on ω3d·E3d + limits + w_pca·Σ c_j²/σ_j² (a Mahalanobis prior that keeps the pose plausible);
//!    β is held. The reference code runs 25 L-BFGS iterations here; LM (default) needs far fewer.

use crate::energy::{Energy, EnergyConfig, EnergyError, FrameData, HandContext, Reference, Workspace};
use crate::fit::FitError;
use crate::procrustes::{Rigid, kabsch};
use crate::solver::{self, Budget, Derivatives, Eval, Objective, Settings, SolverKind};
use sharpy_core::vec3::{norm, sub};
use sharpy_hand::pose::PARAM_THETA;
use sharpy_hand::rotation::log_rotation;
use sharpy_hand::segments::label_segment;
use sharpy_hand::{HandParams, NUM_ANATOMICAL, NUM_BETAS, NUM_PARAMS, PosePrior};
use sharpy_messages::Match3d;

/// Settings of the initialisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitConfig {
    /// PCA components optimised (the prior's first k).
    pub pca_components: usize,
    /// LM iterations in PCA space (0: rigid only, pose = prior mean).
    pub pca_iterations: usize,
    /// Weight of the Mahalanobis prior Σ c_j²/σ_j².
    pub pca_prior: f64,
    /// Minimum palm-region pairs for a palm-only Procrustes.
    pub min_palm_pairs: usize,
    /// Optimiser of the PCA-space fit (LM by default; the reference code uses L-BFGS).
    pub solver: SolverKind,
    /// The energy's weights (E2d and the temporal term are not used here).
    pub energy: EnergyConfig,
}

impl Default for InitConfig {
    fn default() -> Self {
        Self {
            pca_components: 10,
            pca_iterations: 10,
            pca_prior: 0.01,
            min_palm_pairs: 20,
            solver: SolverKind::Lm,
            energy: EnergyConfig {
                e2d: false,
                ..EnergyConfig::default()
            },
        }
    }
}

/// The initial estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct InitResult {
    /// Ω after Procrustes and the PCA-space fit.
    pub params: HandParams,
    /// E3d-based energy at `params` (0 when the PCA stage is off).
    pub energy: f64,
    /// PCA-stage iterations.
    pub iterations: usize,
    /// RMS residual of the final Procrustes pairs (m).
    pub rigid_rms: f64,
}

/// Rigid (R, t) of the model from the matches (step 1 of the module doc), as Ω with θ = 0.
pub fn rigid_start(
    ctx: &HandContext,
    c3d: &[Match3d],
    betas: &[f64; NUM_BETAS],
    min_palm_pairs: usize,
    ws: &mut Workspace,
) -> Result<(HandParams, f64), FitError> {
    let mut p = HandParams {
        betas: *betas,
        ..HandParams::default()
    };
    ctx.skinner
        .forward_hand(&p, &mut ws.skin)
        .map_err(EnergyError::from)?;
    let rest = &ws.skin.vertices;
    let valid: Vec<&Match3d> = c3d.iter().filter(|m| (m.vertex as usize) < rest.len()).collect();
    let palm: Vec<&Match3d> = valid
        .iter()
        .copied()
        .filter(|m| {
            ctx.labels
                .get(m.vertex as usize)
                .is_some_and(|&l| label_segment(l) == 0)
        })
        .collect();
    // The palm alone fixes the rigid pose best; a palm with few matches, or with matches that
    // fix no rotation (all on one vertex or a line: a coarse correspondence map, a palm seen
    // edge-on), leaves it to all the pairs.
    let palm_fit = (palm.len() >= min_palm_pairs).then(|| trimmed_procrustes(rest, &palm));
    let (rigid, rms) = match palm_fit {
        Some(Err(FitError::Procrustes(_))) | None => trimmed_procrustes(rest, &valid)?,
        Some(r) => r?,
    };
    // Ω's rotation pivots about J_0: R·(v − J_0) + J_0 + t_Ω = R·v + t  ⇒  t_Ω = t + R·J_0 − J_0.
    let j0 = ws.skin.joints[0];
    let rj0 = rigid.apply(j0);
    p.rot = log_rotation(&rigid.rotation);
    p.trans = std::array::from_fn(|k| rj0[k] - j0[k]);
    Ok((p, rms))
}

/// Procrustes of the rest-pose vertices of `pairs` onto their points, refitted twice on the best
/// 80 %; the rigid motion and the RMS residual of the pairs it kept.
fn trimmed_procrustes(rest: &[[f64; 3]], pairs: &[&Match3d]) -> Result<(Rigid, f64), FitError> {
    let from: Vec<[f64; 3]> = pairs.iter().map(|m| rest[m.vertex as usize]).collect();
    let to: Vec<[f64; 3]> = pairs.iter().map(|m| m.point.map(f64::from)).collect();
    let mut w = vec![1.0; from.len()];
    let mut rigid = kabsch(&from, &to, Some(&w))?;
    let residuals = |r: &Rigid| -> Vec<f64> {
        from.iter()
            .zip(&to)
            .map(|(a, b)| {
                let q = r.apply(*a);
                (0..3).map(|k| (q[k] - b[k]).powi(2)).sum::<f64>()
            })
            .collect()
    };
    // Trimmed refits: keep the best 80 % (ties by index order, so deterministic).
    for _ in 0..2 {
        let res = residuals(&rigid);
        let mut order: Vec<usize> = (0..res.len()).collect();
        order.sort_by(|&a, &b| res[a].total_cmp(&res[b]).then(a.cmp(&b)));
        let keep = ((res.len() * 4) / 5).max(3);
        w.iter_mut().for_each(|x| *x = 0.0);
        order.iter().take(keep).for_each(|&i| w[i] = 1.0);
        rigid = kabsch(&from, &to, Some(&w))?;
    }
    let res = residuals(&rigid);
    let used: Vec<f64> = res
        .iter()
        .zip(&w)
        .filter(|(_, w)| **w > 0.0)
        .map(|(r, _)| *r)
        .collect();
    let rms = (used.iter().sum::<f64>() / used.len().max(1) as f64).sqrt();
    Ok((rigid, rms))
}

/// E over z = (R, t, c): θ from the PCA prior, β fixed (step 2 of the module doc).
struct PcaObjective<'e, 'w> {
    energy: Energy<'e>,
    ws: &'w mut Workspace,
    prior: &'e PosePrior,
    k: usize,
    betas: [f64; NUM_BETAS],
    weight: f64,
}

impl PcaObjective<'_, '_> {
    fn params(&self, z: &[f64]) -> HandParams {
        HandParams {
            rot: [z[0], z[1], z[2]],
            trans: [z[3], z[4], z[5]],
            theta: self.prior.to_pose(&z[6..]),
            betas: self.betas,
        }
    }
}

impl Objective for PcaObjective<'_, '_> {
    type Error = FitError;

    fn dim(&self) -> usize {
        6 + self.k
    }

    fn evaluate(&mut self, z: &[f64], want: Derivatives) -> Result<Eval, FitError> {
        let p = self.params(z);
        let ev = self.energy.evaluate(&p, want, self.ws)?;
        let n = self.dim();
        // ∂Ω/∂z = P: identity on (R, t), ∂θ_i/∂c_j = u_j[i] on the pose block.
        let col = |j: usize, omega: usize| -> f64 {
            if j < 6 {
                (omega == j) as u8 as f64
            } else if (PARAM_THETA..PARAM_THETA + NUM_ANATOMICAL).contains(&omega) {
                self.prior.components[j - 6][omega - PARAM_THETA]
            } else {
                0.0
            }
        };
        // The Mahalanobis prior w·Σ c_j²/σ_j².
        let inv_var = |j: usize| 1.0 / self.prior.variances[j].max(1e-6);
        let mut energy = ev.energy;
        for j in 0..self.k {
            energy += self.weight * z[6 + j] * z[6 + j] * inv_var(j);
        }
        let (mut gradient, mut hessian) = (Vec::new(), Vec::new());
        if want != Derivatives::None {
            let p_mat: Vec<f64> = (0..NUM_PARAMS)
                .flat_map(|o| (0..n).map(move |j| (o, j)))
                .map(|(o, j)| col(j, o))
                .collect();
            gradient = (0..n)
                .map(|j| (0..NUM_PARAMS).map(|o| p_mat[o * n + j] * ev.gradient[o]).sum())
                .collect();
            for j in 0..self.k {
                gradient[6 + j] += 2.0 * self.weight * z[6 + j] * inv_var(j);
            }
            if want == Derivatives::GaussNewton {
                // H_z = Pᵀ·H·P.
                let mut hp = vec![0.0; NUM_PARAMS * n];
                for o in 0..NUM_PARAMS {
                    for q in 0..NUM_PARAMS {
                        let h = ev.hessian[o * NUM_PARAMS + q];
                        if h != 0.0 {
                            for j in 0..n {
                                hp[o * n + j] += h * p_mat[q * n + j];
                            }
                        }
                    }
                }
                hessian = vec![0.0; n * n];
                for a in 0..n {
                    for b in 0..n {
                        hessian[a * n + b] = (0..NUM_PARAMS).map(|o| p_mat[o * n + a] * hp[o * n + b]).sum();
                    }
                }
                for j in 0..self.k {
                    hessian[(6 + j) * n + 6 + j] += 2.0 * self.weight * inv_var(j);
                }
            }
        }
        Ok(Eval {
            energy,
            gradient,
            hessian,
        })
    }
}

/// Initialises one hand from its matches (module doc), starting from shape `betas`.
pub fn initialize(
    ctx: &HandContext,
    prior: &PosePrior,
    c3d: &[Match3d],
    betas: &[f64; NUM_BETAS],
    cfg: &InitConfig,
    ws: &mut Workspace,
) -> Result<InitResult, FitError> {
    let rigid = rigid_start(ctx, c3d, betas, cfg.min_palm_pairs, ws)?;
    initialize_from(ctx, prior, c3d, rigid, cfg, ws)
}

/// The keypoints whose observed 3D positions fix a hand's rigid pose: the wrist, the thumb's CMC
/// and the four finger MCPs (they move least with the fingers' pose).
pub const PALM_KEYPOINTS: [usize; 6] = [0, 1, 5, 9, 13, 17];

/// Rigid (R, t) of the model (θ = the prior's mean, shape `betas`) from observed 3D positions of
/// some of its keypoints, `(keypoint, point)` (a landmark model's landmarks back-projected through
/// the depth), by Procrustes of the model's keypoints onto them; with its RMS residual (m).
pub fn rigid_start_from_keypoints(
    ctx: &HandContext,
    prior: &PosePrior,
    observed: &[(usize, [f64; 3])],
    betas: &[f64; NUM_BETAS],
    ws: &mut Workspace,
) -> Result<(HandParams, f64), FitError> {
    let mut p = HandParams {
        betas: *betas,
        theta: prior.to_pose(&[]),
        ..HandParams::default()
    };
    ctx.skinner
        .forward_hand(&p, &mut ws.skin)
        .map_err(EnergyError::from)?;
    let (from, to): (Vec<[f64; 3]>, Vec<[f64; 3]>) = observed
        .iter()
        .filter(|(k, q)| *k < ws.skin.keypoints.len() && q.iter().all(|v| v.is_finite()))
        .map(|(k, q)| (ws.skin.keypoints[*k], *q))
        .unzip();
    let rigid = kabsch(&from, &to, None)?;
    let rms = (from
        .iter()
        .zip(&to)
        .map(|(a, b)| norm(sub(rigid.apply(*a), *b)).powi(2))
        .sum::<f64>()
        / from.len().max(1) as f64)
        .sqrt();
    // Ω's rotation pivots about J_0 (as in `rigid_start`).
    let j0 = ws.skin.joints[0];
    let rj0 = rigid.apply(j0);
    p.rot = log_rotation(&rigid.rotation);
    p.trans = std::array::from_fn(|k| rj0[k] - j0[k]);
    Ok((p, rms))
}

/// Initialises one hand from a given rigid start `(Ω with θ = 0 or the prior's mean, its RMS)`:
/// the PCA-space fit to `c3d` (none when `c3d` is empty or the stage is off).
pub fn initialize_from(
    ctx: &HandContext,
    prior: &PosePrior,
    c3d: &[Match3d],
    (rigid, rigid_rms): (HandParams, f64),
    cfg: &InitConfig,
    ws: &mut Workspace,
) -> Result<InitResult, FitError> {
    let betas = &rigid.betas;
    let k = cfg.pca_components.min(prior.n_components());
    let mut z: Vec<f64> = rigid.rot.iter().chain(&rigid.trans).copied().collect();
    z.resize(6 + k, 0.0);
    let base = HandParams {
        theta: prior.to_pose(&[]),
        ..rigid
    };
    if cfg.pca_iterations == 0 || c3d.is_empty() {
        return Ok(InitResult {
            params: base,
            energy: 0.0,
            iterations: 0,
            rigid_rms,
        });
    }
    let active = vec![true; c3d.len()];
    let energy_cfg = EnergyConfig {
        e2d: false,
        shape_prior: 0.0,
        ..cfg.energy
    };
    let reference = Reference::default();
    let energy = Energy {
        ctx,
        cfg: &energy_cfg,
        data: FrameData {
            c3d,
            active: &active,
            c2d: &[],
            intrinsics: None,
            mask: None,
            landmarks: None,
        },
        reference: &reference,
        lambda: 1.0,
    };
    let mut obj = PcaObjective {
        energy,
        ws,
        prior,
        k,
        betas: *betas,
        weight: cfg.pca_prior,
    };
    let report = solver::solve(
        cfg.solver,
        &mut obj,
        &z,
        Budget::iterations(cfg.pca_iterations),
        &Settings::default(),
    )?;
    Ok(InitResult {
        params: obj.params(&report.x),
        energy: report.energy,
        iterations: report.iterations,
        rigid_rms,
    })
}
