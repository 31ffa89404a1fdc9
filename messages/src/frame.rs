//! What a source emits per frame: colour, depth, intrinsics, index and time, and the ground truth
//! when the source knows it (synthetic sequences, annotated recordings).

use crate::state::PoseAndShape;
use serde::Serialize;
use sharpy_core::Side;
use sharpy_core::counts::{NUM_KEYPOINTS, NUM_LABELS};
use sharpy_geometry::{Image, Intrinsics};

/// One RGB-D frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Frame index in the stream, from 0.
    pub index: u64,
    /// Capture time in nanoseconds (stream-relative or absolute, as the source has it).
    pub timestamp_ns: u64,
    /// Camera intrinsics of both images (depth registered to colour).
    pub intrinsics: Intrinsics,
    /// Colour image, RGB.
    pub color: Image<[u8; 3]>,
    /// Depth image in millimetres, registered to colour; 0 = no measurement.
    pub depth: Image<u16>,
    /// Ground truth, when known.
    pub ground_truth: Option<GroundTruth>,
}

/// What is known to be true about a frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct GroundTruth {
    /// The hands in the frame.
    pub hands: Vec<HandTruth>,
    /// Per pixel: 0 = no hand, k + 1 = `hands[k]` is the visible surface there.
    pub hand_index: Option<Image<u8>>,
    /// Per pixel: the correspondence-space colour c(v) of the visible hand surface (zero off hand).
    pub correspondence: Option<Image<[f32; 3]>>,
}

/// The true state of one hand.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HandTruth {
    /// Left or right.
    pub side: Side,
    /// Pose and shape parameters, when the source knows them (a synthetic world does; keypoint
    /// annotations of a recording do not).
    #[serde(flatten)]
    pub pose: Option<PoseAndShape>,
    /// The 21 keypoints (manopth order), metres, camera frame.
    pub keypoints: [[f64; 3]; NUM_KEYPOINTS],
    /// Per segment (20): fraction of its vertices visible in the depth image, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment_visible: Option<[f32; NUM_LABELS]>,
}
