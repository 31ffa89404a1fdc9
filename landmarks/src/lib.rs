//! MediaPipe Hands in pure Rust: Google's palm detector and hand landmark model, trained on real
//! images, run through tract; 21 landmarks per hand for the detector stage and the fit.
//!
//! The sequence is MediaPipe's own (its CPU graphs, re-implemented): the palm detector on the
//! whole image letterboxed to 192 × 192, SSD anchors and weighted NMS ([`palm`]); per palm a
//! region turned upright from the wrist to the middle finger ([`rect`]); the landmark model on
//! that region at 224 × 224 ([`landmark`]); and, frame to frame, the next region from the
//! landmarks, with palm detection only while fewer than `max_hands` hands are tracked
//! ([`tracker`]).
//!
//! The models are MediaPipe's `palm_detection_full` and `hand_landmark_full` (Apache-2.0) from the
//! `mediapipe` 0.10.14 wheel, with their float16 weights stored as float32 and PRELU written as
//! RELU, SUB, MUL and ADD so that tract-tflite runs them (`tools/mediapipe_models.py`; sources
//! and checksums in `models/mediapipe/SOURCES.md`). Both are embedded in the binary.

pub mod depthwise;
pub mod landmark;
pub mod model;
pub mod palm;
pub mod rect;
pub mod tracker;

pub use landmark::HandLandmarks;
pub use rect::RotatedRect;
pub use tracker::{HandTracker, TrackerConfig};

/// MediaPipe's palm detection model (full), converted for tract; `None` in a build without the
/// `embedded-models` feature.
#[cfg(feature = "embedded-models")]
pub const SHIPPED_PALM_MODEL: Option<&[u8]> = Some(include_bytes!(
    "../../models/mediapipe/palm_detection_full.tflite"
));
/// MediaPipe's hand landmark model (full), converted for tract; `None` in a build without the
/// `embedded-models` feature.
#[cfg(feature = "embedded-models")]
pub const SHIPPED_LANDMARK_MODEL: Option<&[u8]> =
    Some(include_bytes!("../../models/mediapipe/hand_landmark_full.tflite"));
/// MediaPipe's palm detection model (full), converted for tract; `None` in a build without the
/// `embedded-models` feature.
#[cfg(not(feature = "embedded-models"))]
pub const SHIPPED_PALM_MODEL: Option<&[u8]> = None;
/// MediaPipe's hand landmark model (full), converted for tract; `None` in a build without the
/// `embedded-models` feature.
#[cfg(not(feature = "embedded-models"))]
pub const SHIPPED_LANDMARK_MODEL: Option<&[u8]> = None;

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum LandmarksError {
    /// A model file is not a usable model of the stage it is given to.
    #[error("model {model}: {reason}")]
    Model {
        /// The model's name (its file, or the shipped model).
        model: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Inference failed.
    #[error("model {model}: inference failed: {reason}")]
    Inference {
        /// The model's name.
        model: String,
        /// tract's error.
        reason: String,
    },
    /// The inference threads could not be started.
    #[error("{0}")]
    Threads(String),
    /// The shipped models were asked for in a build that embeds none.
    #[error(
        "this build embeds no MediaPipe models (built without the `embedded-models` feature): pass the files of models/mediapipe/ by path"
    )]
    NotEmbedded,
}
