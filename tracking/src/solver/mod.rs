//! The refine stage's optimisers over one energy: Levenberg–Marquardt on the Gauss–Newton normal
//! equations (default), and Adam and L-BFGS with the paper's settings, all "anytime".
//!
//! Anytime (DESIGN.md): each solver keeps the best point it has evaluated and returns it when it
//! converges, runs out of iterations, or passes an optional deadline (a deadline makes the result
//! depend on timing, so it is off by default). Everything is single-threaded and deterministic.

pub mod adam;
pub mod lbfgs;
pub mod lm;

use std::time::Instant;

/// A function to minimise: E(x), with ∇E and the Gauss–Newton Hessian on request.
pub trait Objective {
    /// What can go wrong evaluating it; it ends the solve and is passed on as it is.
    type Error;
    /// Number of variables.
    fn dim(&self) -> usize;
    /// E at x and what `want` asks for.
    fn evaluate(&mut self, x: &[f64], want: Derivatives) -> Result<Eval, Self::Error>;
}

/// What [`Objective::evaluate`] computes besides E.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Derivatives {
    /// E only.
    None,
    /// E and ∇E.
    Gradient,
    /// E, ∇E and the Gauss–Newton Hessian.
    GaussNewton,
}

/// A start point whose size is not the objective's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("solver: start point has {got} values, the objective {expected}")]
pub struct DimensionMismatch {
    /// The objective's dimension.
    pub expected: usize,
    /// Values given.
    pub got: usize,
}

/// One evaluation of an [`Objective`].
#[derive(Clone, Debug, PartialEq)]
pub struct Eval {
    /// E(x).
    pub energy: f64,
    /// ∇E(x) (empty when not requested).
    pub gradient: Vec<f64>,
    /// Gauss–Newton Hessian, row-major dim×dim (empty when not requested).
    pub hessian: Vec<f64>,
}

/// Which optimiser.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    /// Levenberg–Marquardt with exact Jacobians (default).
    Lm,
    /// Adam (the paper's refinement: lr 0.01, stop at summed change ≤ 1e-3).
    Adam,
    /// L-BFGS with a backtracking line search (the reference code's initialiser).
    Lbfgs,
}

impl SolverKind {
    /// Iterations per fit stage when the caller asks for the solver's default: (first frame,
    /// later frames). LM converges in a few steps; Adam's two stages add up to the paper's
    /// 200 / 50; L-BFGS runs the reference initialiser's 25 on the first frame, 10 later.
    pub fn default_iterations(self) -> (usize, usize) {
        match self {
            Self::Lm => (20, 10),
            Self::Adam => (100, 25),
            Self::Lbfgs => (25, 10),
        }
    }
}

sharpy_core::choice_names!(SolverKind {
    Lm => "lm",
    Adam => "adam",
    Lbfgs => "lbfgs",
});

/// When to stop early.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Optional wall-clock deadline.
    pub deadline: Option<Instant>,
}

impl Budget {
    /// An iteration limit only.
    pub fn iterations(max_iterations: usize) -> Self {
        Self {
            max_iterations,
            deadline: None,
        }
    }

    /// Whether the deadline has passed.
    pub fn expired(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

/// Tolerances and step sizes of the three solvers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// LM initial damping μ: dimensionless, it multiplies each variable's own curvature diag(H)
    /// (Marquardt's scaling), so 1e-4 starts at nearly the Gauss–Newton step.
    pub lm_damping: f64,
    /// LM/L-BFGS: stop when the step's largest component is below this.
    pub step_tolerance: f64,
    /// LM/L-BFGS: stop when E decreases by less than this fraction of itself (1e-3, for both: E
    /// holds the sensor noise's residuals, so a step that gains less moves the keypoints by
    /// microns).
    pub relative_decrease: f64,
    /// Adam learning rate (paper: 0.01).
    pub adam_lr: f64,
    /// Adam: stop when Σ|Δx| ≤ this (paper: 1e-3).
    pub adam_change: f64,
    /// L-BFGS history length.
    pub lbfgs_history: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            lm_damping: 1e-4,
            step_tolerance: 1e-7,
            relative_decrease: 1e-3,
            adam_lr: 0.01,
            adam_change: 1e-3,
            lbfgs_history: 10,
        }
    }
}

/// Why a solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// A tolerance was met.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// The deadline passed.
    Deadline,
    /// No further decrease could be found (LM damping or line search exhausted).
    Stalled,
}

/// The outcome of a solve: the best point evaluated and how it ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The best x found.
    pub x: Vec<f64>,
    /// E at `x`.
    pub energy: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Why it stopped.
    pub stop: Stop,
}

/// Minimises `obj` from `x0` with the chosen solver.
pub fn solve<E: From<DimensionMismatch>>(
    kind: SolverKind,
    obj: &mut dyn Objective<Error = E>,
    x0: &[f64],
    budget: Budget,
    settings: &Settings,
) -> Result<Report, E> {
    if x0.len() != obj.dim() {
        return Err(DimensionMismatch {
            expected: obj.dim(),
            got: x0.len(),
        }
        .into());
    }
    match kind {
        SolverKind::Lm => lm::minimize(obj, x0, budget, settings),
        SolverKind::Adam => adam::minimize(obj, x0, budget, settings),
        SolverKind::Lbfgs => lbfgs::minimize(obj, x0, budget, settings),
    }
}

/// The best point seen so far (the "anytime" answer).
#[derive(Clone, Debug)]
pub(crate) struct Best {
    pub x: Vec<f64>,
    pub energy: f64,
}

impl Best {
    pub fn new(x: &[f64], energy: f64) -> Self {
        Self {
            x: x.to_vec(),
            energy,
        }
    }
    /// Keeps (x, e) if it is better (strictly; ties keep the earlier point).
    pub fn offer(&mut self, x: &[f64], e: f64) {
        if e < self.energy {
            self.energy = e;
            self.x.copy_from_slice(x);
        }
    }
    pub fn report(self, iterations: usize, evaluations: usize, stop: Stop) -> Report {
        Report {
            x: self.x,
            energy: self.energy,
            iterations,
            evaluations,
            stop,
        }
    }
}
