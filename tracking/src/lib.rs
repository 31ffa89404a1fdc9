//! sharpy's tracking stages as plain libraries (usable without the runtime): segment labels d(F),
//! segment-constrained matching, initialisation (Procrustes + PCA prior) and the model fit.

pub mod clinical;
pub mod labels;
pub mod matching;
pub mod metrics;
pub mod uncertainty;
