//! The synthetic world: scripted and randomised RGB-D frames of a parametric hand with full ground
//! truth — the tracker's test bench and the detector's training data (`sharpy synth export`).
//!
//! Modules, in the order a frame is made: [`config`] (what defines a sequence), [`sequences`]
//! (scripted motions in the anatomical space), placement (where hands, props and forearms go),
//! [`generator`] (skinning, per-frame driver), [`scene`] (static background),
//! [`render`] (hands, ball, forearm; ground-truth images), [`depth_noise`] (sensor model),
//! [`rng`] (deterministic randomness), [`depth_camera`] (a second, depth-only camera); [`export`]
//! writes frames as training data.

#![warn(missing_docs)]

pub mod config;
pub mod depth_camera;
pub mod depth_noise;
pub mod export;
pub mod generator;
mod placement;
pub mod render;
pub mod rng;
pub mod scene;
pub mod sequences;

pub use config::{HandSet, PhotoError, Photos, SynthConfig, View, load_photos};
pub use generator::{Assets, Generator, SynthError};
pub use sequences::{SEQUENCE_NAMES, Sequence};
