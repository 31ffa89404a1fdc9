//! The typed messages that flow between sharpy's pipeline nodes, in pipeline order: `Frame`
//! (source) → `Hands` (detect) → `Labelled` (correspond) → `Matches` (match) → `HandStates`
//! (initialize, refine) → `Uncertainties` (uncertainty) → sinks.
//!
//! Absence is a message: a detector that finds no hand sends `Hands` with an empty list.
//! Units: metres and radians; camera frame x right, y down, z forward; depth in mm at the edge.

#![warn(missing_docs)]

pub mod frame;
pub mod hands;
pub mod state;

pub use frame::{Frame, GroundTruth, HandTruth};
pub use hands::{BBox, DetectedHand, HandMatches, Hands, Labelled, LabelledHand, Match2d, Match3d, Matches};
pub use sharpy_geometry::{Image, Intrinsics};
pub use sharpy_hand::Side;
pub use state::{
    HandPose, HandState, HandStates, HandUncertainty, SegmentUncertainty, TrackStatus, Uncertainties,
};

use sharpy_runtime::Message;

macro_rules! message {
    ($($t:ty => $name:literal),* $(,)?) => {
        $(impl Message for $t {
            const NAME: &'static str = $name;
        })*
    };
}

message! {
    Frame => "Frame",
    Hands => "Hands",
    Labelled => "Labelled",
    Matches => "Matches",
    HandStates => "HandStates",
    Uncertainties => "Uncertainties",
}

/// Number of hand segments (5 palm regions + 15 finger segments).
pub const NUM_SEGMENTS: usize = 20;
/// Number of anatomical pose parameters.
pub const NUM_ANATOMICAL: usize = 23;
