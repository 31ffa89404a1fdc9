//! The pose prior of initialisation (paper §4): a PCA of anatomical poses θ ∈ R^23 (mean,
//! components, variances), from a built-in corpus of plausible poses or a user's pose file.
//!
//! Coefficients are in radians along unit components (not whitened): pose = mean + Σ_i c_i·u_i;
//! divide by √variance_i for a Mahalanobis-style prior term.

use crate::anatomical::{
    ANATOMICAL_LIMITS, DIP_BEND, PIP_BEND, clamp_to_limits, long_finger_theta, theta_from,
};
use crate::pose::NUM_ANATOMICAL;
use nalgebra::{SMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};
use sharpy_rng::SplitMix64;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Number of poses in the built-in corpus.
pub const BUILTIN_CORPUS_SIZE: usize = 4000;
/// File-format tag written into saved priors.
const FORMAT: &str = "sharpy-pose-prior";

/// An anatomical pose θ.
pub type Pose = [f64; NUM_ANATOMICAL];

/// A prior could not be built, read or written.
#[derive(Debug, Error)]
pub enum PriorError {
    /// Fewer than two poses: no covariance.
    #[error("pose corpus: need at least 2 poses, got {got}")]
    TooFewPoses {
        /// Poses given.
        got: usize,
    },
    /// A corpus pose has a NaN/∞ value.
    #[error("pose corpus: pose {index} has a non-finite value")]
    NonFinitePose {
        /// Index of the pose.
        index: usize,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file is not valid JSON of the expected shape.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parse error (with line and column).
        source: serde_json::Error,
    },
    /// A field has the wrong length or a bad value.
    #[error("{}: field `{field}`: {problem}", path.display())]
    Field {
        /// The file.
        path: PathBuf,
        /// The field (`mean`, `components[3]`, …).
        field: String,
        /// What is wrong.
        #[source]
        problem: FieldProblem,
    },
}

/// What is wrong with one field of a prior or corpus file.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FieldProblem {
    /// The `format` tag is not this format's.
    #[error("expected \"{expected}\", got \"{got}\"")]
    Format {
        /// The tag expected.
        expected: &'static str,
        /// The tag found.
        got: String,
    },
    /// A pose vector of another length than θ's.
    #[error("expected {expected} values, got {got}")]
    Length {
        /// θ's length.
        expected: usize,
        /// The length found.
        got: usize,
    },
    /// A NaN or infinite value in a pose vector.
    #[error("value {index} is not finite")]
    NotFinite {
        /// Its index.
        index: usize,
    },
    /// Not one variance per component.
    #[error("{variances} values for {components} components")]
    VarianceCount {
        /// Variances given.
        variances: usize,
        /// Components given.
        components: usize,
    },
    /// A variance that is negative, NaN or infinite.
    #[error("not a finite value ≥ 0")]
    BadVariance,
}

/// A PCA of anatomical poses; components sorted by decreasing variance.
#[derive(Clone, Debug, PartialEq)]
pub struct PosePrior {
    /// Mean pose.
    pub mean: Pose,
    /// Unit principal directions (rows), by decreasing variance.
    pub components: Vec<Pose>,
    /// Variance along each component (rad²).
    pub variances: Vec<f64>,
}

/// The JSON layout of a saved prior.
#[derive(Serialize, Deserialize)]
struct PriorFile {
    format: String,
    mean: Vec<f64>,
    components: Vec<Vec<f64>>,
    variances: Vec<f64>,
}

impl PosePrior {
    /// PCA of a pose corpus (covariance eigen-decomposition; every component kept).
    pub fn from_corpus(poses: &[Pose]) -> Result<Self, PriorError> {
        if poses.len() < 2 {
            return Err(PriorError::TooFewPoses { got: poses.len() });
        }
        if let Some(index) = poses.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
            return Err(PriorError::NonFinitePose { index });
        }
        let n = poses.len() as f64;
        let mut mean = [0.0; NUM_ANATOMICAL];
        for p in poses {
            for (m, x) in mean.iter_mut().zip(p) {
                *m += x / n;
            }
        }
        // C = Σ (θ − μ)(θ − μ)ᵀ / (n − 1).
        let mut cov = SMatrix::<f64, NUM_ANATOMICAL, NUM_ANATOMICAL>::zeros();
        for p in poses {
            let d = SMatrix::<f64, NUM_ANATOMICAL, 1>::from_fn(|i, _| p[i] - mean[i]);
            cov += d * d.transpose();
        }
        cov /= n - 1.0;
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..NUM_ANATOMICAL).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let mut components = Vec::with_capacity(NUM_ANATOMICAL);
        let mut variances = Vec::with_capacity(NUM_ANATOMICAL);
        for &k in &order {
            let mut u: Pose = std::array::from_fn(|i| eig.eigenvectors[(i, k)]);
            // Deterministic sign: the largest entry positive.
            let big = u
                .iter()
                .copied()
                .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            if big < 0.0 {
                u.iter_mut().for_each(|x| *x = -*x);
            }
            components.push(u);
            variances.push(eig.eigenvalues[k].max(0.0));
        }
        Ok(Self {
            mean,
            components,
            variances,
        })
    }

    /// The prior of the built-in corpus ([`builtin_corpus`]).
    pub fn builtin() -> Self {
        let corpus = builtin_corpus(BUILTIN_CORPUS_SIZE, 0x5eed);
        // The built-in corpus is finite and large: from_corpus cannot fail on it.
        Self::from_corpus(&corpus).unwrap_or_else(|_| Self {
            mean: [0.0; NUM_ANATOMICAL],
            components: Vec::new(),
            variances: Vec::new(),
        })
    }

    /// Number of components.
    pub fn n_components(&self) -> usize {
        self.components.len()
    }

    /// Fraction of the total variance along each component.
    pub fn explained_variance_ratio(&self) -> Vec<f64> {
        let total: f64 = self.variances.iter().sum();
        self.variances
            .iter()
            .map(|v| if total > 0.0 { v / total } else { 0.0 })
            .collect()
    }

    /// pose = mean + Σ_i c_i·u_i over the coefficients given (fewer than n_components is fine,
    /// extra coefficients are ignored).
    pub fn to_pose(&self, coeffs: &[f64]) -> Pose {
        let mut p = self.mean;
        for (c, u) in coeffs.iter().zip(&self.components) {
            for (x, ui) in p.iter_mut().zip(u) {
                *x += c * ui;
            }
        }
        p
    }

    /// Coefficients of a pose on every component: c_i = u_i·(θ − mean).
    pub fn project(&self, pose: &Pose) -> Vec<f64> {
        self.components
            .iter()
            .map(|u| {
                u.iter()
                    .zip(pose)
                    .zip(&self.mean)
                    .map(|((ui, x), m)| ui * (x - m))
                    .sum()
            })
            .collect()
    }

    /// Writes the prior as JSON.
    pub fn save(&self, path: &Path) -> Result<(), PriorError> {
        let file = PriorFile {
            format: FORMAT.to_string(),
            mean: self.mean.to_vec(),
            components: self.components.iter().map(|u| u.to_vec()).collect(),
            variances: self.variances.clone(),
        };
        let text = serde_json::to_string_pretty(&file).map_err(|source| PriorError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        std::fs::write(path, text).map_err(|source| PriorError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a prior written by [`Self::save`], checking every field.
    pub fn load(path: &Path) -> Result<Self, PriorError> {
        let file: PriorFile = read_json(path)?;
        let field = |field: &str, problem: FieldProblem| PriorError::Field {
            path: path.to_path_buf(),
            field: field.to_string(),
            problem,
        };
        if file.format != FORMAT {
            return Err(field(
                "format",
                FieldProblem::Format {
                    expected: FORMAT,
                    got: file.format,
                },
            ));
        }
        let mean = to_pose(&file.mean).map_err(|p| field("mean", p))?;
        let components = file
            .components
            .iter()
            .enumerate()
            .map(|(i, u)| to_pose(u).map_err(|p| field(&format!("components[{i}]"), p)))
            .collect::<Result<Vec<_>, _>>()?;
        if file.variances.len() != components.len() {
            return Err(field(
                "variances",
                FieldProblem::VarianceCount {
                    variances: file.variances.len(),
                    components: components.len(),
                },
            ));
        }
        if let Some(i) = file.variances.iter().position(|v| !v.is_finite() || *v < 0.0) {
            return Err(field(&format!("variances[{i}]"), FieldProblem::BadVariance));
        }
        Ok(Self {
            mean,
            components,
            variances: file.variances,
        })
    }

    /// Reads a user's pose corpus: a JSON list of 23-vectors (θ order of
    /// [`crate::anatomical::ANATOMICAL_NAMES`]).
    pub fn load_corpus(path: &Path) -> Result<Vec<Pose>, PriorError> {
        let poses: Vec<Vec<f64>> = read_json(path)?;
        poses
            .iter()
            .enumerate()
            .map(|(i, p)| {
                to_pose(p).map_err(|problem| PriorError::Field {
                    path: path.to_path_buf(),
                    field: format!("[{i}]"),
                    problem,
                })
            })
            .collect()
    }
}

/// Reads and parses a JSON file.
fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, PriorError> {
    let text = std::fs::read_to_string(path).map_err(|source| PriorError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| PriorError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// A 23-vector of finite values, or what is wrong with it.
fn to_pose(v: &[f64]) -> Result<Pose, FieldProblem> {
    if v.len() != NUM_ANATOMICAL {
        return Err(FieldProblem::Length {
            expected: NUM_ANATOMICAL,
            got: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(FieldProblem::NotFinite { index });
    }
    Ok(std::array::from_fn(|i| v[i]))
}

/// A finger pose: MCP bend, MCP splay, PIP bend (DIP follows PIP).
type Finger = (f64, f64, f64);
/// A thumb pose: CMC bend, splay, twist; MCP bend, splay, twist; IP bend.
type Thumb = [f64; 7];

/// Builds θ from index, middle, ring, pinky and thumb poses, DIP = 2/3·PIP (the coupling of the
/// flexor tendons).
fn archetype(fingers: [Finger; 4], thumb: Thumb) -> Pose {
    theta_from(
        fingers.map(|(mcp, splay, pip)| [mcp, splay, pip, pip * 2.0 / 3.0]),
        thumb,
    )
}

/// The archetypal poses the corpus blends: flat, relaxed, fist, pinch, point, spread, grasps…
fn archetypes() -> Vec<Pose> {
    let curl = |m, p| (m, 0.0, p);
    let fist_thumb = [0.6, 0.3, 0.4, 0.8, 0.0, 0.1, 0.7];
    vec![
        // flat
        archetype([curl(0.0, 0.1); 4], [0.0; 7]),
        // relaxed
        archetype(
            [
                (0.3, -0.05, 0.4),
                (0.35, 0.0, 0.45),
                (0.4, 0.05, 0.5),
                (0.45, 0.1, 0.55),
            ],
            [0.2, 0.1, 0.1, 0.2, 0.0, 0.0, 0.2],
        ),
        // fist
        archetype([curl(1.4, 1.9); 4], fist_thumb),
        // tip pinch (thumb–index)
        archetype(
            [curl(0.7, 0.9), curl(0.3, 0.4), curl(0.25, 0.35), curl(0.2, 0.3)],
            [0.9, 0.4, 0.6, 0.4, 0.0, 0.2, 0.4],
        ),
        // point
        archetype(
            [curl(0.0, 0.1), curl(1.4, 1.9), curl(1.4, 1.9), curl(1.4, 1.9)],
            fist_thumb,
        ),
        // spread
        archetype(
            [
                (-0.1, -0.35, 0.1),
                (-0.1, -0.05, 0.1),
                (-0.1, 0.2, 0.1),
                (-0.1, 0.45, 0.1),
            ],
            [-0.4, -0.7, 0.0, -0.2, 0.0, 0.0, -0.2],
        ),
        // cylindrical grasp
        archetype([curl(0.8, 1.3); 4], [0.7, 0.5, 0.6, 0.3, 0.0, 0.2, 0.3]),
        // spherical grasp
        archetype(
            [
                (0.5, -0.2, 0.8),
                (0.5, 0.0, 0.8),
                (0.5, 0.15, 0.8),
                (0.5, 0.3, 0.8),
            ],
            [0.8, 0.6, 0.8, 0.2, 0.1, 0.2, 0.2],
        ),
        // hook
        archetype([curl(0.0, 1.6); 4], [0.1, 0.0, 0.0, 0.1, 0.0, 0.0, 0.1]),
        // OK sign
        archetype(
            [
                curl(0.8, 1.0),
                (0.1, -0.05, 0.2),
                (0.1, 0.05, 0.2),
                (0.1, 0.15, 0.2),
            ],
            [1.0, 0.5, 0.7, 0.4, 0.0, 0.2, 0.5],
        ),
        // thumbs up
        archetype([curl(1.4, 1.9); 4], [-0.3, -0.3, 0.0, -0.1, 0.0, 0.0, 0.0]),
        // peace (V)
        archetype(
            [(0.0, -0.3, 0.1), (0.0, 0.2, 0.1), curl(1.4, 1.9), curl(1.4, 1.9)],
            fist_thumb,
        ),
        // lateral (key) pinch
        archetype([curl(0.9, 1.4); 4], [0.3, 0.1, 0.2, 0.3, 0.0, 0.0, 0.4]),
    ]
}

/// A deterministic corpus of plausible poses: random blends of two archetypes plus Gaussian noise
/// (σ = 0.05 rad), DIP re-coupled to ≈ 2/3·PIP, clamped to the anatomical limits.
pub fn builtin_corpus(n: usize, seed: u64) -> Vec<Pose> {
    let arch = archetypes();
    let mut rng = SplitMix64(seed);
    (0..n)
        .map(|_| {
            let a = &arch[(rng.uniform() * arch.len() as f64) as usize % arch.len()];
            let b = &arch[(rng.uniform() * arch.len() as f64) as usize % arch.len()];
            let u = rng.uniform();
            let mut t: Pose = std::array::from_fn(|i| (1.0 - u) * a[i] + u * b[i] + 0.05 * rng.normal());
            for f in 0..4 {
                t[long_finger_theta(f, DIP_BEND)] =
                    t[long_finger_theta(f, PIP_BEND)] * 2.0 / 3.0 + 0.03 * rng.normal();
            }
            clamp_to_limits(&mut t);
            t
        })
        .collect()
}

/// Whether a pose lies within [`ANATOMICAL_LIMITS`].
pub fn within_limits(pose: &Pose) -> bool {
    pose.iter()
        .zip(ANATOMICAL_LIMITS)
        .all(|(x, (lo, hi))| (lo..=hi).contains(x))
}
