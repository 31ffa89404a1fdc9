//! The refine stage's energy (paper §4): E(Ω) = ω3d·λ·E3d + ω2d·E2d + Ereg over Ω = (R, t, θ, β),
//! evaluated with its gradient and Gauss–Newton Hessian, so LM, Adam and L-BFGS minimise one function.
//! Where an image detector gave 2D landmarks, E adds w_kp·E_kp and the free-space term w_fs·E_fs
//! (`keypoints2d`, not in the paper).
//!
//! Formulation. Every term is a sum of (robustly weighted) squared residuals r(Ω); the evaluation
//! returns E, ∇E = 2·Jᵀr and H = 2·JᵀJ (the Gauss–Newton Hessian; exact for the quadratic priors).
//! LM solves with H, Adam and L-BFGS use ∇E of the same E. The model Jacobian J_v comes from
//! `sharpy_hand::jacobian`, which holds the pose-corrective blend shapes constant (their derivative
//! is taken as zero), so ∇E is exact up to that term.

pub mod data2d;
pub mod data3d;
pub mod keypoints2d;
pub mod normal;
pub mod regularizers;

use crate::solver::Derivatives;
use normal::NormalEquations;
use sharpy_geometry::{Image, Intrinsics, Rasterizer};
use sharpy_hand::jacobian::JacobianOutput;
use sharpy_hand::{
    CorrespondenceSpace, HandModel, HandParams, NUM_BETAS, NUM_KEYPOINTS, NUM_PARAMS, SkinOutput, Skinner,
};
use sharpy_messages::{BBox, Landmarks2d, Match2d, Match3d};

/// How λ is computed from the Jaccard index J of the predicted and the rendered mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LambdaFormula {
    /// λ = exp(J + 1), as the paper writes it (§4).
    ExpJPlus1,
    /// λ = exp(1 − J), as the paper's reference code computes it (default).
    Exp1MinusJ,
    /// λ = 1 (ablation: no mask weighting).
    One,
}

impl LambdaFormula {
    /// λ for a Jaccard index J ∈ [0, 1].
    pub fn lambda(self, j: f64) -> f64 {
        match self {
            Self::ExpJPlus1 => (j + 1.0).exp(),
            Self::Exp1MinusJ => (1.0 - j).exp(),
            Self::One => 1.0,
        }
    }
}

sharpy_core::choice_names!(LambdaFormula {
    Exp1MinusJ => "exp_1_minus_j",
    ExpJPlus1 => "exp_j_plus_1",
    One => "one",
});

/// Robust loss ρ(s) applied to a squared residual s (metres²): each 3D match's, each landmark's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Robust {
    /// ρ(s) = s (plain least squares).
    None,
    /// Huber with threshold δ (m): ρ(s) = s for √s ≤ δ, 2δ√s − δ² beyond.
    Huber(f64),
    /// Geman–McClure with scale σ (m): ρ(s) = σ²·s / (s + σ²).
    GemanMcClure(f64),
}

impl Robust {
    /// The names [`Self::parse`] reads (the default first).
    pub const NAMES: &'static [&'static str] = &["huber", "geman_mcclure", "none"];

    /// The loss's name (what [`Self::parse`] reads).
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Huber(_) => "huber",
            Self::GemanMcClure(_) => "geman_mcclure",
        }
    }

    /// The loss's scale (m); `None` for plain least squares.
    pub fn scale(self) -> Option<f64> {
        match self {
            Self::None => None,
            Self::Huber(c) | Self::GemanMcClure(c) => Some(c),
        }
    }

    /// Parses `none`, `huber` or `geman_mcclure` with the scale `c` (m).
    pub fn parse(s: &str, c: f64) -> Option<Self> {
        match s {
            "none" => Some(Self::None),
            "huber" => Some(Self::Huber(c)),
            "geman_mcclure" => Some(Self::GemanMcClure(c)),
            _ => None,
        }
    }

    /// ρ(s).
    pub fn rho(self, s: f64) -> f64 {
        match self {
            Self::None => s,
            Self::Huber(d) if s > d * d => 2.0 * d * s.sqrt() - d * d,
            Self::Huber(_) => s,
            Self::GemanMcClure(c) => c * c * s / (s + c * c),
        }
    }

    /// ρ'(s): the IRLS weight, so that ∇ρ(s) = ρ'(s)·∇s exactly.
    pub fn weight(self, s: f64) -> f64 {
        match self {
            Self::None => 1.0,
            Self::Huber(d) if s > d * d => d / s.sqrt(),
            Self::Huber(_) => 1.0,
            Self::GemanMcClure(c) => {
                let c2 = c * c;
                c2 * c2 / ((s + c2) * (s + c2))
            }
        }
    }
}

/// Weights of the temporal term Σ w·‖x − x_prev‖² per parameter group (DESIGN.md reference).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemporalWeights {
    /// Translation (per m²), reference 1e-4.
    pub trans: f64,
    /// Global rotation (per rad²), reference 1e-4.
    pub rot: f64,
    /// Anatomical pose θ (per rad²), reference 1e-3.
    pub pose: f64,
    /// Shape β against the sequence's accumulated estimate, reference 0.01 (scaled by confidence).
    pub shape: f64,
}

impl Default for TemporalWeights {
    fn default() -> Self {
        Self {
            trans: 1e-4,
            rot: 1e-4,
            pose: 1e-3,
            shape: 0.01,
        }
    }
}

/// The weights and switches of the energy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyConfig {
    /// ω3d (reference 7.5).
    pub w3d: f64,
    /// ω2d (reference 0.01).
    pub w2d: f64,
    /// λ from the Jaccard index.
    pub lambda: LambdaFormula,
    /// Mix of E3d: 0 = point-to-point only, 1 = point-to-plane only.
    pub point_to_plane: f64,
    /// Robust loss on each 3D match. Default Geman–McClure with σ = 7 mm: a learned detector's
    /// wrong correspondences (a misread finger, a hand read as the other one) are pulled on with a
    /// bounded force instead of Huber's constant one (tracking figures in examples/RESULTS_tracking.md).
    pub robust: Robust,
    /// Shape prior weight on ‖β‖² (reference 0.01).
    pub shape_prior: f64,
    /// Weight of the quadratic penalty outside the anatomical limits (per rad²).
    pub limits: f64,
    /// Temporal weights (used only where a reference is given).
    pub temporal: TemporalWeights,
    /// Whether E2d is evaluated (false: the "no E2d" ablation).
    pub e2d: bool,
    /// w_kp, weight of the 2D landmark term E_kp (per m² of reprojection error at the observed
    /// hand's depth); 0 switches it off. It takes part only where a frame brings landmarks. The
    /// default was measured on real frames against MediaPipe's own pipeline
    /// (`examples/RESULTS_real.md`): weaker leaves the dense term's misreadings in place, ten
    /// times stronger overrides the depth.
    pub w_kp: f64,
    /// Robust loss on each landmark's squared residual (m²). Default Geman–McClure with σ = 3 cm:
    /// a landmark detector's gross misses (a finger swapped, a hand's keypoints on the other hand)
    /// pull with a bounded force, while a start a few centimetres off is still pulled in (1 cm
    /// left a third of the real fits off by a quarter palm length). E_fs shares it.
    pub robust_kp: Robust,
    /// w_fs, weight of the free-space term E_fs (per m² of a keypoint's depth in front of the
    /// nearest surface measured around its landmark); 0 switches it off. It takes part only with
    /// E_kp. Off by default: on real frames it brings the fitted surface onto the observed one,
    /// but the shape absorbs part of the push (the two hands' bone lengths drift apart) and the
    /// keypoints jitter more (`examples/RESULTS_real.md`).
    pub w_free_space: f64,
}

impl Default for EnergyConfig {
    fn default() -> Self {
        Self {
            w3d: 7.5,
            w2d: 0.01,
            lambda: LambdaFormula::Exp1MinusJ,
            point_to_plane: 0.5,
            robust: Robust::GemanMcClure(0.007),
            shape_prior: 0.01,
            limits: 10.0,
            temporal: TemporalWeights::default(),
            e2d: true,
            w_kp: 1000.0,
            robust_kp: Robust::GemanMcClure(0.03),
            w_free_space: 0.0,
        }
    }
}

/// What the regularisers pull towards: the previous frame's estimate (temporal term) and the
/// sequence's accumulated shape.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Reference {
    /// Previous frame's Ω, when the hand was tracked there (R, t and θ temporal terms).
    pub previous: Option<HandParams>,
    /// Accumulated shape estimate and its weight multiplier (β temporal term).
    pub shape: Option<([f64; NUM_BETAS], f64)>,
}

/// A hand model prepared for fitting: skinner, triangles, per-vertex correspondence colours c(v).
#[derive(Clone, Debug)]
pub struct HandContext {
    /// Fast skinning with exact Jacobians.
    pub skinner: Skinner,
    /// Triangles of the mesh.
    pub faces: Vec<[u32; 3]>,
    /// c(v) per vertex, the attribute rendered for E2d.
    pub colors: Vec<[f64; 3]>,
    /// Segment label d(c(v)) per vertex.
    pub labels: Vec<u8>,
}

impl HandContext {
    /// Prepares a model; fails if its arrays do not fit or its correspondence space is degenerate.
    pub fn new(model: &HandModel) -> Result<Self, EnergyError> {
        let skinner = Skinner::new(model)?;
        let space = CorrespondenceSpace::new(model)?;
        Ok(Self {
            skinner,
            faces: model.faces.clone(),
            colors: space.colors().iter().map(|c| c.map(f64::from)).collect(),
            labels: space.vertex_labels().to_vec(),
        })
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.colors.len()
    }
}

/// One frame's observations of one hand.
#[derive(Clone, Copy, Debug)]
pub struct FrameData<'a> {
    /// 3D correspondences C3d.
    pub c3d: &'a [Match3d],
    /// Which of `c3d` take part (the t_3d filter of the second stage turns some off).
    pub active: &'a [bool],
    /// 2D correspondences C2d (pixels with a predicted F).
    pub c2d: &'a [Match2d],
    /// Camera intrinsics (needed for E2d and the Jaccard index).
    pub intrinsics: Option<&'a Intrinsics>,
    /// Predicted hand mask M (a crop at the box), for the Jaccard index.
    pub mask: Option<(&'a Image<u8>, BBox)>,
    /// 2D landmarks of the 21 keypoints from an image detector (E_kp; needs the intrinsics).
    pub landmarks: Option<LandmarkTargets<'a>>,
}

/// An image detector's 2D landmarks as E_kp's targets, with the depth that turns pixels into
/// metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandmarkTargets<'a> {
    /// The 21 landmarks and their confidences.
    pub points: &'a Landmarks2d,
    /// Depth (m) at which a pixel of reprojection error counts as depth/f metres: the observed
    /// hand's (median depth of its pixels). It is fixed for the frame: a scale that followed each
    /// keypoint's own depth would let E_kp shrink by moving the hand towards the camera.
    pub depth: f64,
    /// Per landmark, the nearest surface the camera measured around it (m; 0 = none there): what
    /// E_fs keeps the keypoint behind.
    pub nearest: [f32; NUM_KEYPOINTS],
}

/// What can go wrong evaluating E: the hand model's own errors, kept as they are.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum EnergyError {
    /// The model's arrays do not fit together.
    #[error(transparent)]
    Skin(#[from] sharpy_hand::skinning::SkinError),
    /// The model's geometry allows no correspondence space.
    #[error(transparent)]
    Correspondence(#[from] sharpy_hand::correspondence::CorrespondenceError),
    /// A joint's anatomical axes could not be built.
    #[error(transparent)]
    Anatomical(#[from] sharpy_hand::anatomical::AnatomicalError),
    /// The model's Jacobians could not be computed.
    #[error(transparent)]
    Jacobian(#[from] sharpy_hand::jacobian::JacobianError),
    /// Rendering the model for E2d failed (bad intrinsics).
    #[error(transparent)]
    Render(#[from] sharpy_geometry::GeometryError),
    /// The energy became NaN or infinite.
    #[error("the energy is not finite")]
    NonFinite,
}

/// The parts of E at one Ω (each already weighted as it enters E).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Terms {
    /// ω3d·λ·E3d.
    pub e3d: f64,
    /// ω2d·E2d.
    pub e2d: f64,
    /// Shape prior + anatomical limits + temporal term.
    pub reg: f64,
    /// Active 3D matches.
    pub n3d: usize,
    /// C2d pixels covered by the rendered model (the ones with an E2d residual).
    pub n2d: usize,
    /// w_kp·E_kp (0 without landmarks).
    pub ekp: f64,
    /// Landmarks with an E_kp residual (usable, keypoint in front of the camera).
    pub nkp: usize,
    /// w_fs·E_fs (0 without landmarks).
    pub efs: f64,
    /// Keypoints in front of the nearest surface around their landmark (an E_fs residual).
    pub nfs: usize,
}

/// E with (optionally) its gradient and Gauss–Newton Hessian.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// E(Ω).
    pub energy: f64,
    /// The weighted terms.
    pub terms: Terms,
    /// ∇E (zeros when not requested).
    pub gradient: [f64; NUM_PARAMS],
    /// 2·JᵀJ (row-major 39×39; empty when not requested).
    pub hessian: Vec<f64>,
}

/// Reusable buffers of an evaluation (no allocation once sizes settle).
#[derive(Debug, Default)]
pub struct Workspace {
    pub(crate) skin: SkinOutput,
    pub(crate) jac: JacobianOutput,
    pub(crate) raster: Rasterizer,
    pub(crate) verts32: Vec<[f32; 3]>,
    /// Vertex → row in `jac.vertex_jac` (u32::MAX: none).
    pub(crate) slot: Vec<u32>,
    pub(crate) ids: Vec<u32>,
    /// Per row of `jac.vertex_jac`: the θ columns that vertex moves with (`normal::theta_mask`).
    pub(crate) vertex_mask: Vec<u64>,
    /// Per row of `jac.vertex_jac`: ∂E/∂v of the data terms (∇E = Σ_v J_vᵀ·∂E/∂v, folded into
    /// the gradient once per vertex by [`fold_vertex_gradient`] rather than once per term and
    /// triangle).
    pub(crate) vertex_grad: Vec<[f64; 3]>,
    /// Scratch: a triangle's nine vertex-Jacobian rows gathered into one group's columns (E2d).
    pub(crate) gathered: Vec<[f64; NUM_PARAMS]>,
    pub(crate) per_vertex: data3d::PerVertex,
    pub(crate) coverage: Vec<data2d::Covered>,
    pub(crate) per_triangle: data2d::PerTriangle,
    pub(crate) normal: NormalEquations,
}

impl Workspace {
    /// Allocates now what the first fits of `ctx`'s hand in `width × height` frames would: the
    /// render buffers, the forward pass and a Jacobian row per vertex, the per-vertex and
    /// per-triangle sums. A fit node calls it at start for every side it may fit, so that its
    /// memory does not step up when a side first appears late in a run. What grows with the data
    /// (the normal equations' rows, the lists of matched pixels) still grows to its largest.
    pub fn reserve(&mut self, ctx: &HandContext, width: u32, height: u32) -> Result<(), EnergyError> {
        self.raster.reserve(width, height)?;
        let rest = HandParams::default();
        ctx.skinner
            .forward_with_jacobian(&rest, &mut self.skin, &mut self.jac)?;
        let (v, f) = (ctx.skinner.num_vertices(), ctx.faces.len());
        self.verts32.reserve_exact(v);
        self.slot.reserve_exact(v);
        self.ids.reserve_exact(v);
        self.vertex_mask.reserve_exact(v);
        self.vertex_grad.reserve_exact(v);
        self.per_vertex.reset(v);
        self.per_triangle.reset(f);
        Ok(())
    }
}

/// The energy of one hand in one frame at one stage (λ fixed for the stage).
#[derive(Clone, Copy, Debug)]
pub struct Energy<'a> {
    /// The model.
    pub ctx: &'a HandContext,
    /// Weights and switches.
    pub cfg: &'a EnergyConfig,
    /// Observations.
    pub data: FrameData<'a>,
    /// Temporal and shape references.
    pub reference: &'a Reference,
    /// λ of this stage (from the Jaccard index at the stage's start).
    pub lambda: f64,
}

impl Energy<'_> {
    /// Whether E2d takes part (switched on, intrinsics known, pixels given).
    pub fn uses_e2d(&self) -> bool {
        self.cfg.e2d && self.cfg.w2d > 0.0 && self.data.intrinsics.is_some() && !self.data.c2d.is_empty()
    }

    /// The landmarks and intrinsics of E_kp when it takes part (weight above 0, both given, a
    /// positive finite depth scale).
    pub fn kp_data(&self) -> Option<(LandmarkTargets<'_>, &Intrinsics)> {
        let usable = |t: &LandmarkTargets<'_>| t.depth.is_finite() && t.depth > 0.0;
        if self.cfg.w_kp > 0.0 {
            self.data.landmarks.filter(usable).zip(self.data.intrinsics)
        } else {
            None
        }
    }

    /// E(Ω) and the requested derivatives (module doc: E = Σ ρ(r²), ∇E = 2Jᵀr, H = 2JᵀJ).
    pub fn evaluate(
        &self,
        x: &HandParams,
        want: Derivatives,
        ws: &mut Workspace,
    ) -> Result<Evaluation, EnergyError> {
        let e2d = self.uses_e2d();
        let kp = self.kp_data();
        let derivs = want != Derivatives::None;
        self.pose(x, derivs, e2d, kp.is_some(), ws)?;
        let mut ev = Evaluation {
            energy: 0.0,
            terms: Terms::default(),
            gradient: [0.0; NUM_PARAMS],
            hessian: Vec::new(),
        };
        ws.normal.reset(want == Derivatives::GaussNewton);
        reset_vertex_gradient(ws);
        // ω3d·λ·E3d over the active C3d (§4, point-to-point + point-to-plane).
        let w3 = self.cfg.w3d * self.lambda;
        let (e3, n3) = data3d::accumulate(self, w3, derivs, ws);
        ev.terms.e3d = w3 * e3;
        ev.terms.n3d = n3;
        // ω2d·E2d over the C2d pixels the rendered model covers (§4).
        if let (true, Some(intr)) = (e2d, self.data.intrinsics) {
            let (e2, n2) = data2d::accumulate_covered(self, intr, self.cfg.w2d, derivs, ws);
            ev.terms.e2d = self.cfg.w2d * e2;
            ev.terms.n2d = n2;
        }
        if derivs {
            fold_vertex_gradient(ws);
        }
        // w_kp·E_kp over the usable landmarks (its gradient goes straight into ∇E: keypoint rows
        // are not vertex rows). Without landmarks nothing here runs, so E is what it was before.
        if let Some((landmarks, intr)) = kp {
            let (ek, nk) = keypoints2d::accumulate(self, landmarks, intr, self.cfg.w_kp, derivs, ws);
            ev.terms.ekp = self.cfg.w_kp * ek;
            ev.terms.nkp = nk;
            if self.cfg.w_free_space > 0.0 {
                let (ef, nf) =
                    keypoints2d::accumulate_free_space(self, landmarks, self.cfg.w_free_space, derivs, ws);
                ev.terms.efs = self.cfg.w_free_space * ef;
                ev.terms.nfs = nf;
            }
        }
        if derivs {
            ev.gradient = ws.normal.gradient;
        }
        // Ereg: shape prior, anatomical limits, temporal smoothness.
        ev.terms.reg = regularizers::accumulate(
            self.cfg,
            self.reference,
            x,
            derivs,
            &mut ev.gradient,
            &mut ws.normal,
        );
        ev.energy = ev.terms.e3d + ev.terms.e2d + ev.terms.reg;
        if kp.is_some() {
            ev.energy += ev.terms.ekp + ev.terms.efs;
        }
        if want == Derivatives::GaussNewton {
            ev.hessian = ws.normal.hessian();
        }
        if !ev.energy.is_finite() {
            return Err(EnergyError::NonFinite);
        }
        Ok(ev)
    }

    /// Poses the model at Ω; for E2d renders it and finds the covered C2d pixels; with
    /// derivatives, also the Jacobians of the vertices the terms use (matched vertices and the
    /// corners of covered triangles) and, for E_kp (`kp`), of the keypoints.
    fn pose(
        &self,
        x: &HandParams,
        derivs: bool,
        e2d: bool,
        kp: bool,
        ws: &mut Workspace,
    ) -> Result<(), EnergyError> {
        let s = &self.ctx.skinner;
        let n = s.num_vertices();
        // One forward pass (no model normals: the terms use the observed ones); with derivatives
        // it also keeps the per-pose chain quantities, so the Jacobians below need no second pass.
        let chain = if derivs {
            Some(s.forward_for_jacobians(x, &mut ws.skin, false)?)
        } else {
            s.forward_hand_without_normals(x, &mut ws.skin)?;
            None
        };
        if let (true, Some(intr)) = (e2d, self.data.intrinsics) {
            data2d::render(self, intr, ws)?;
            data2d::coverage(self, ws);
        }
        let Some(chain) = chain else {
            return Ok(());
        };
        ws.slot.clear();
        ws.slot.resize(n, u32::MAX);
        ws.ids.clear();
        let need = |v: usize, ws: &mut Workspace| {
            if v < n && ws.slot[v] == u32::MAX {
                ws.slot[v] = ws.ids.len() as u32;
                ws.ids.push(v as u32);
            }
        };
        for (m, _) in self.data.c3d.iter().zip(self.data.active).filter(|(_, a)| **a) {
            need(m.vertex as usize, ws);
        }
        if e2d {
            for k in 0..ws.coverage.len() {
                if let Some(tri) = self.ctx.faces.get(ws.coverage[k].triangle as usize) {
                    tri.iter().for_each(|&v| need(v as usize, ws));
                }
            }
        }
        s.vertex_jacobians(&chain, &ws.ids, &ws.skin, &mut ws.jac)?;
        if kp {
            s.keypoint_jacobians(&chain, &ws.skin, &mut ws.jac);
        }
        ws.vertex_mask.clear();
        ws.vertex_mask
            .extend(ws.jac.vertex_jac.iter().map(|j| normal::theta_mask(j)));
        Ok(())
    }
}

/// Zeroes ∂E/∂v for every vertex with a Jacobian row (`ws.vertex_grad`, indexed like
/// `ws.jac.vertex_jac`).
pub(crate) fn reset_vertex_gradient(ws: &mut Workspace) {
    ws.vertex_grad.clear();
    ws.vertex_grad.resize(ws.jac.vertex_jac.len(), [0.0; 3]);
}

/// ∇E += Σ_v J_vᵀ·∂E/∂v over the vertices the data terms touched (chain rule through the posed
/// vertices: one 39-wide row per vertex and axis).
pub(crate) fn fold_vertex_gradient(ws: &mut Workspace) {
    for (dv, jv) in ws.vertex_grad.iter().zip(&ws.jac.vertex_jac) {
        for (&d, jrow) in dv.iter().zip(jv) {
            if d != 0.0 {
                for (dst, j) in ws.normal.gradient.iter_mut().zip(jrow) {
                    *dst += d * j;
                }
            }
        }
    }
}
