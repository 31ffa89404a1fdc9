//! The parametric hand of sharpy: a MANO-format model, its built-in procedural hand, skinning
//! with exact Jacobians, the anatomical 23-DoF pose, the correspondence space and the pose prior.

#![warn(missing_docs)]

pub mod anatomical;
pub mod builtin;
pub mod correspondence;
pub mod error;
pub mod export;
pub mod jacobian;
pub mod model;
pub mod npy;
pub mod npz;
pub mod pose;
pub mod prior;
pub mod rotation;
pub mod segments;
pub mod skinning;

pub use anatomical::{ANATOMICAL_LIMITS, ANATOMICAL_NAMES, AnatomicalAxes};
pub use correspondence::CorrespondenceSpace;
pub use error::ModelError;
pub use jacobian::{JacobianOutput, PointJacobian};
pub use model::{HandModel, NUM_BETAS, NUM_JOINTS, NUM_KEYPOINTS, PARENTS};
pub use pose::{HandParams, HandPose, ManoInput, ManoParams, NUM_ANATOMICAL, NUM_PARAMS};
pub use prior::PosePrior;
pub use sharpy_core::{PerSide, Side};
pub use skinning::{SkinOutput, Skinner};
