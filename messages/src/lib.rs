//! The typed messages that flow between sharpy's pipeline nodes, in pipeline order: `Frame`
//! (source) → `Hands` (detect) → `Labelled` (correspond) → `Matches` (match) → `HandStates`
//! (initialize, refine) → `Uncertainties` (uncertainty) → sinks.
//!
//! Absence is a message: a detector that finds no hand sends `Hands` with an empty list.
//! Units: metres and radians; camera frame x right, y down, z forward; depth in mm at the edge.

#![warn(missing_docs)]

pub mod frame;
pub mod hands;
pub mod quality;
pub mod results;
pub mod state;
pub mod wire;

pub use frame::{Frame, GroundTruth, HandTruth};
pub use hands::{
    BBox, Calibrated2d, DetectedHand, DetectorInfo, HandMatches, Hands, Labelled, LabelledHand, Landmarks2d,
    Match2d, Match3d, MatchFilters, Matches,
};
pub use quality::{FitQualities, HandFrameQuality};
pub use sharpy_core::Side;
pub use sharpy_core::counts::{NUM_ANATOMICAL, NUM_BETAS, NUM_KEYPOINTS, NUM_LABELS};
pub use sharpy_geometry::{Image, Intrinsics};
pub use state::{
    HandState, HandStates, HandUncertainty, PoseAndShape, SegmentUncertainty, TrackStatus, Uncertainties,
};
