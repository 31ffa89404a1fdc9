//! sharpy's tracking stages as plain libraries (usable without the runtime): segment labels d(F),
//! segment-constrained matching, initialisation (Procrustes + PCA prior) and the model fit.

#![warn(missing_docs)]

pub mod clinical;
pub mod closest;
pub mod energy;
pub mod fit;
pub mod init;
pub mod labels;
pub mod matching;
pub mod metrics;
pub mod procrustes;
pub mod quality;
pub mod solver;
mod stats;
pub mod track_state;
pub mod uncertainty;
