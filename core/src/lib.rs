//! sharpy's shared vocabulary, used by the hand model, the messages and the tracker alike: which
//! hand ([`Side`]), one value per hand ([`PerSide`]) and the sizes of the hand's data
//! ([`counts`]). It depends on nothing of sharpy's.

#![warn(missing_docs)]

pub mod counts;
pub mod side;

pub use side::{PerSide, Side};
