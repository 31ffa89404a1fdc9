//! sharpy's shared vocabulary, used by the hand model, the messages and the tracker alike: which
//! hand ([`Side`]), one value per hand ([`PerSide`]), the sizes of the hand's data ([`counts`]),
//! the fingers and their order ([`Finger`]), the names of a parameter's choices ([`choice_names!`]), the keypoints' skeleton and names ([`keypoints`]), the small vector algebra on `[f64; 3]` ([`vec3`])
//! and two jobs run at once or in turn ([`join`]). It depends on nothing of sharpy's.

#![warn(missing_docs)]

pub mod choice;
pub mod counts;
pub mod finger;
pub mod join;
pub mod keypoints;
pub mod side;
pub mod vec3;

pub use finger::Finger;
pub use side::{PerSide, Side};
