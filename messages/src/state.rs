//! The tracker's estimate of each hand (pose, shape, keypoints, mesh, status) and the uncertainty
//! stage's verdict on each of its segments, parameters and keypoints.

use serde::{Deserialize, Serialize};
use sharpy_core::Side;
use sharpy_core::counts::{NUM_ANATOMICAL, NUM_BETAS, NUM_FULL_POSE, NUM_KEYPOINTS, NUM_LABELS};

/// Pose and shape of a hand in both parameterisations.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PoseAndShape {
    /// MANO axis-angle pose: global rotation (3) + 15 joints (45), flat hand mean.
    #[serde(serialize_with = "serialize_slice")]
    pub pose_axis_angle: [f64; NUM_FULL_POSE],
    /// The paper's 23 anatomical joint angles (rad).
    pub pose_anatomical: [f64; NUM_ANATOMICAL],
    /// Global rotation, axis-angle (rad), about joint 0.
    pub global_rot: [f64; 3],
    /// Translation (m), camera frame.
    pub trans: [f64; 3],
    /// Shape coefficients β (10).
    pub betas: [f64; NUM_BETAS],
}

impl Default for PoseAndShape {
    /// The flat hand of mean shape at the camera's origin.
    fn default() -> Self {
        PoseAndShape {
            pose_axis_angle: [0.0; NUM_FULL_POSE],
            pose_anatomical: [0.0; NUM_ANATOMICAL],
            global_rot: [0.0; 3],
            trans: [0.0; 3],
            betas: [0.0; NUM_BETAS],
        }
    }
}

/// Writes a fixed-size array longer than serde's built-in 32 as a plain sequence.
fn serialize_slice<S: serde::Serializer>(values: &[f64; NUM_FULL_POSE], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(values)
}

/// How a hand's estimate came about this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackStatus {
    /// (Re-)initialised this frame: Procrustes + pose prior.
    Initialized,
    /// Refined from the previous frame's estimate.
    Tracking,
    /// The fit failed its checks; the next frame re-initialises.
    Lost,
}

/// The estimate of one hand for one frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HandState {
    /// Left or right.
    pub side: Side,
    /// How the estimate came about.
    pub status: TrackStatus,
    /// Pose and shape.
    #[serde(flatten)]
    pub pose: PoseAndShape,
    /// The 21 keypoints (manopth order), metres, camera frame.
    pub keypoints: [[f64; 3]; NUM_KEYPOINTS],
    /// Posed mesh vertices (m, camera frame), for sinks that draw the hand.
    #[serde(skip)]
    pub vertices: Vec<[f32; 3]>,
    /// Final energy of the fit.
    pub energy: f64,
    /// Solver iterations used.
    pub iterations: u32,
    /// 3D correspondences used.
    pub num_matches: u32,
}

/// The estimates of all hands of a frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct HandStates {
    /// Frame index.
    pub frame: u64,
    /// One per tracked hand.
    pub hands: Vec<HandState>,
}

/// The uncertainty verdict on one segment (paper section 5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct SegmentUncertainty {
    /// Too few of its vertices were matched (ratio < τ_v).
    pub unobserved: bool,
    /// Its pixels disagree with the rendered correspondences (2D).
    pub error_2d: bool,
    /// Its matched vertices are far from their data points in depth (3D).
    pub error_3d: bool,
    /// Matched vertices / segment vertices.
    pub visible_ratio: f32,
    /// Fraction of its pixels whose correspondence error exceeds ε_2d.
    pub error_2d_ratio: f32,
    /// Fraction of its matched vertices whose depth error exceeds ε_3d.
    pub error_3d_ratio: f32,
}

impl SegmentUncertainty {
    /// Whether any flag is set.
    pub fn uncertain(&self) -> bool {
        self.unobserved || self.error_2d || self.error_3d
    }
}

/// The uncertainty verdict on one hand.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HandUncertainty {
    /// Left or right.
    pub side: Side,
    /// Per segment (label order).
    pub segments: [SegmentUncertainty; NUM_LABELS],
    /// Per anatomical parameter.
    pub uncertain_params: [bool; NUM_ANATOMICAL],
    /// Per keypoint (manopth order).
    pub uncertain_keypoints: [bool; NUM_KEYPOINTS],
    /// Evaluation only, where the frame has ground truth: per segment (20), whether the detector's
    /// observations of it are wrong (more than half of the pixels it labels with the segment
    /// show, in the truth, another segment or no hand).
    pub wrong_observations: Option<[bool; NUM_LABELS]>,
}

/// The uncertainty verdicts of a frame, one per tracked hand.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Uncertainties {
    /// Frame index.
    pub frame: u64,
    /// Same order as `HandStates`.
    pub hands: Vec<HandUncertainty>,
}
