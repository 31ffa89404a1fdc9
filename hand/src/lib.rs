//! The parametric hand of sharpy: a MANO-format model, its built-in procedural hand, skinning
//! with exact Jacobians, the anatomical 23-DoF pose, the correspondence space and the pose prior.

pub mod model;

pub use model::{HandModel, NUM_BETAS, NUM_JOINTS, NUM_KEYPOINTS, PARENTS, Side};
