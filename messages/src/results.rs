//! A row of the results file (the `jsonl` sink's output, one JSON object per frame and line): the
//! one type that writes it, `sharpy eval` and the metrics read back, and scripts rely on.
//!
//! A row: `{"frame", "timestamp_ns", "hands": [...], "ground_truth": {"hands": [...]} | null}`.
//! Each hand: `side`, `status` (estimates only), `keypoints` (21 × 3, m, camera frame, manopth
//! order), `pose_axis_angle` (48), `pose_anatomical` (23), `global_rot` (3), `betas` (10),
//! `trans` (3), `energy`, `iterations`, `num_matches`, and with an uncertainty verdict
//! `segments` (20 × {unobserved, error_2d, error_3d, visible_ratio, error_2d_ratio,
//! error_3d_ratio}), `uncertain_params` (23), `uncertain_keypoints` (21) and, where the frame had
//! ground truth, `wrong_observations` (20, the evaluation's observation truth). Ground-truth hands
//! have the same pose fields (empty when the source does not know them) and `segment_visible`.
//! Absent optional fields are left out; a non-finite energy is written as absent.

use crate::{
    Frame, HandState, HandStates, HandTruth, HandUncertainty, NUM_KEYPOINTS, PoseAndShape,
    SegmentUncertainty, Side, TrackStatus, Uncertainties,
};
use serde::{Deserialize, Serialize};

/// One line of a results file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Frame index.
    pub frame: u64,
    /// Frame time, ns (absent in hand-written rows: 0).
    #[serde(default)]
    pub timestamp_ns: u64,
    /// The tracker's estimates (empty when no hand was tracked).
    pub hands: Vec<HandRow>,
    /// What the source knew to be true, if anything.
    pub ground_truth: Option<GroundTruthRow>,
}

/// The ground truth of a row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct GroundTruthRow {
    /// The true hands.
    pub hands: Vec<HandRow>,
}

/// One hand of a row, estimated or true.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandRow {
    /// Left or right.
    pub side: Side,
    /// How the estimate came about (estimates only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<TrackStatus>,
    /// 21 keypoints, m, camera frame, manopth order.
    pub keypoints: Vec<[f64; 3]>,
    /// MANO axis-angle pose (48; empty when unknown).
    #[serde(default)]
    pub pose_axis_angle: Vec<f64>,
    /// Anatomical pose (23; empty when unknown).
    #[serde(default)]
    pub pose_anatomical: Vec<f64>,
    /// Global rotation, axis-angle, rad.
    #[serde(default)]
    pub global_rot: [f64; 3],
    /// Shape β (10; empty when unknown).
    #[serde(default)]
    pub betas: Vec<f64>,
    /// Translation, m.
    #[serde(default)]
    pub trans: [f64; 3],
    /// Final energy of the fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub energy: Option<f64>,
    /// Solver iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<u32>,
    /// 3D correspondences used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub num_matches: Option<u32>,
    /// Per-segment uncertainty (20), when the uncertainty stage ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<SegmentUncertainty>>,
    /// Per anatomical parameter: uncertain (23).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertain_params: Option<Vec<bool>>,
    /// Per keypoint: uncertain (21).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertain_keypoints: Option<Vec<bool>>,
    /// Per segment (20), where the frame had ground truth: the detector's observations of it are
    /// mostly wrong (the observation truth of the uncertainty evaluation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrong_observations: Option<Vec<bool>>,
    /// Ground truth only: visible fraction per segment (20), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment_visible: Option<Vec<f32>>,
}

impl HandRow {
    /// A hand's row; the pose fields stay empty (zero for the rotation and translation) when the
    /// pose is unknown.
    fn from_pose(side: Side, pose: Option<&PoseAndShape>, keypoints: &[[f64; 3]; NUM_KEYPOINTS]) -> Self {
        HandRow {
            side,
            status: None,
            keypoints: keypoints.to_vec(),
            pose_axis_angle: pose.map(|p| p.pose_axis_angle.to_vec()).unwrap_or_default(),
            pose_anatomical: pose.map(|p| p.pose_anatomical.to_vec()).unwrap_or_default(),
            global_rot: pose.map(|p| p.global_rot).unwrap_or_default(),
            betas: pose.map(|p| p.betas.to_vec()).unwrap_or_default(),
            trans: pose.map(|p| p.trans).unwrap_or_default(),
            energy: None,
            iterations: None,
            num_matches: None,
            segments: None,
            uncertain_params: None,
            uncertain_keypoints: None,
            wrong_observations: None,
            segment_visible: None,
        }
    }

    /// An estimated hand with its uncertainty verdict, if any.
    pub fn from_state(s: &HandState, unc: Option<&HandUncertainty>) -> Self {
        HandRow {
            status: Some(s.status),
            energy: s.energy.is_finite().then_some(s.energy),
            iterations: Some(s.iterations),
            num_matches: Some(s.num_matches),
            segments: unc.map(|u| u.segments.to_vec()),
            uncertain_params: unc.map(|u| u.uncertain_params.to_vec()),
            uncertain_keypoints: unc.map(|u| u.uncertain_keypoints.to_vec()),
            wrong_observations: unc.and_then(|u| u.wrong_observations.map(|w| w.to_vec())),
            ..Self::from_pose(s.side, Some(&s.pose), &s.keypoints)
        }
    }

    /// A true hand.
    pub fn from_truth(t: &HandTruth) -> Self {
        HandRow {
            segment_visible: t.segment_visible.map(|v| v.to_vec()),
            ..Self::from_pose(t.side, t.pose.as_ref(), &t.keypoints)
        }
    }

    /// The keypoints as a fixed array; `None` unless there are exactly 21.
    pub fn keypoints21(&self) -> Option<[[f64; 3]; NUM_KEYPOINTS]> {
        self.keypoints.as_slice().try_into().ok()
    }
}

impl Row {
    /// The row of one frame: estimates matched to uncertainty verdicts by side.
    pub fn new(frame: &Frame, states: Option<&HandStates>, uncertainty: Option<&Uncertainties>) -> Self {
        let hands = states
            .map(|s| {
                s.hands
                    .iter()
                    .map(|h| {
                        let unc = uncertainty.and_then(|u| u.hands.iter().find(|x| x.side == h.side));
                        HandRow::from_state(h, unc)
                    })
                    .collect()
            })
            .unwrap_or_default();
        Row {
            frame: frame.index,
            timestamp_ns: frame.timestamp_ns,
            hands,
            ground_truth: frame.ground_truth.as_ref().map(|gt| GroundTruthRow {
                hands: gt.hands.iter().map(HandRow::from_truth).collect(),
            }),
        }
    }
}
