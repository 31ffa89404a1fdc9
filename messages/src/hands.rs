//! Per-hand detections and what the correspondence and matching stages make of them: box, side,
//! mask and correspondence image F; per-pixel segment labels; the 3D and 2D correspondences.

use serde::Serialize;
use sharpy_core::Side;
use sharpy_core::counts::{NUM_KEYPOINTS, NUM_LABELS};
use sharpy_geometry::Image;
use std::sync::Arc;

/// An axis-aligned pixel box: columns `x0..x1`, rows `y0..y1` (end exclusive).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
pub struct BBox {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl BBox {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }
    /// Whether pixel (x, y) of the full image lies inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
    /// The share of this box's area that lies inside `other` (0 for an empty box).
    pub fn share_inside(&self, other: &BBox) -> f32 {
        let w = self.x1.min(other.x1).saturating_sub(self.x0.max(other.x0)) as f32;
        let h = self.y1.min(other.y1).saturating_sub(self.y0.max(other.y0)) as f32;
        let area = (self.width() * self.height()) as f32;
        if area > 0.0 { w * h / area } else { 0.0 }
    }
    /// Grown by `pad` pixels on every side, clipped to a `width × height` image.
    pub fn padded(&self, pad: u32, width: u32, height: u32) -> BBox {
        BBox {
            x0: self.x0.saturating_sub(pad),
            y0: self.y0.saturating_sub(pad),
            x1: self.x1.saturating_add(pad).min(width),
            y1: self.y1.saturating_add(pad).min(height),
        }
    }
}

/// The hands a detector found in a frame; an empty list means "no hands" (never a skipped frame).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Hands {
    /// Frame index these detections belong to.
    pub frame: u64,
    /// At most one hand per side is typical; order is by side (left first).
    pub hands: Vec<DetectedHand>,
}

/// One detected hand. Images are crops of the frame at `bbox`.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectedHand {
    /// Left or right.
    pub side: Side,
    /// Detector confidence in [0, 1].
    pub score: f32,
    /// Box in the full frame; `mask` and `correspondence` cover exactly this box.
    pub bbox: BBox,
    /// Hand mask M (255 = hand, 0 = not).
    pub mask: Image<u8>,
    /// Predicted correspondence image F in [0, 1]^3 (meaningful where the mask is set).
    pub correspondence: Image<[f32; 3]>,
    /// The learned model that made this detection and its calibration; `None` for detectors
    /// without one (the oracle).
    pub detector: Option<Arc<DetectorInfo>>,
    /// The hand's 21 landmarks, from a landmark model (`mediapipe_hands`); `None` for detectors
    /// that give none.
    pub landmarks: Option<Landmarks2d>,
}

/// A hand's 21 landmarks in the image, in our keypoint order (wrist; thumb CMC, MCP, IP, tip;
/// index, middle, ring, little finger MCP, PIP, DIP, tip), as a landmark model finds them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Landmarks2d {
    /// Per keypoint: column, row in full-frame pixels.
    pub points: [[f32; 2]; NUM_KEYPOINTS],
    /// Per keypoint: the model's confidence in [0, 1] (the hand's presence score for a model
    /// that gives none per landmark).
    pub confidence: [f32; NUM_KEYPOINTS],
}

impl Landmarks2d {
    /// The wrist and the middle finger's MCP, whose line is the hand's axis.
    const WRIST: usize = 0;
    const MIDDLE_MCP: usize = 9;

    /// Whether image point (x, y) lies on the fingers' side of the wrist: beyond the line through
    /// the wrist square to the wrist → middle MCP direction lies the forearm, not the hand.
    pub fn on_hand_side(&self, x: f32, y: f32) -> bool {
        let (w, m) = (self.points[Self::WRIST], self.points[Self::MIDDLE_MCP]);
        (x - w[0]) * (m[0] - w[0]) + (y - w[1]) * (m[1] - w[1]) >= 0.0
    }

    /// The wrist-to-middle-MCP distance in pixels: the palm length, the scale of 2D errors.
    pub fn palm_length(&self) -> f64 {
        let [w, m] = [Self::WRIST, Self::MIDDLE_MCP].map(|j| self.points[j].map(f64::from));
        (w[0] - m[0]).hypot(w[1] - m[1])
    }
}

/// A learned detector's identity and calibration, shared by all of its detections.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectorInfo {
    /// How the model is named (its file, or the shipped model).
    pub model: String,
    /// CRC-32 of the model file's bytes: which model a calibration belongs to.
    pub model_crc32: u32,
    /// The 2D test's threshold calibrated for this model, when it comes with a calibration.
    pub calibration: Option<Calibrated2d>,
}

/// What a detector's calibration says about the uncertainty's 2D test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibrated2d {
    /// ε_2d: L1 correspondence error in [0, 1]^3 units above which this model's pixel counts as
    /// error-prone.
    pub eps_2d: f64,
    /// The τ_2d it was chosen for (the test must use the same).
    pub tau_2d: f64,
}

/// The correspondence stage's output for a frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Labelled {
    /// Frame index.
    pub frame: u64,
    /// Per detected hand, same order as `Hands`.
    pub hands: Vec<LabelledHand>,
}

/// Segment labels d(F) for one hand.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledHand {
    /// The detection the labels come from.
    pub detection: DetectedHand,
    /// Per pixel of the box: segment label 0..20, or [`LabelledHand::INVALID`].
    pub labels: Image<u8>,
    /// Pixels per label (the sizes of the sets S2d).
    pub pixels_per_label: [u32; NUM_LABELS],
}

impl LabelledHand {
    /// Label of a pixel outside the mask or with an unusable correspondence.
    pub const INVALID: u8 = u8::MAX;
}

/// The matching stage's output for a frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Matches {
    /// Frame index.
    pub frame: u64,
    /// Per detected hand.
    pub hands: Vec<HandMatches>,
}

/// Correspondences of one hand.
#[derive(Clone, Debug, PartialEq)]
pub struct HandMatches {
    /// The labelled detection they come from (mask for the Jaccard index, F for E2d).
    pub labelled: LabelledHand,
    /// 3D correspondences C3d after the filters t_d and t_n.
    pub c3d: Vec<Match3d>,
    /// 2D correspondences C2d: pixels with a valid label.
    pub c2d: Vec<Match2d>,
    /// Median depth of the hand's pixels (m), the reference of the t_d filter.
    pub median_depth: f32,
    /// The filters C3d passed, so that a later stage matching the hand's pixels again (the
    /// uncertainty's) applies the same ones.
    pub filters: MatchFilters,
}

/// The matching stage's filters of a pixel (paper §3.2): by its depth, and by how far its
/// correspondence lies from the matched vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchFilters {
    /// t_d (m): a pixel whose depth differs from the hand's median depth by more is dropped.
    pub t_depth: f32,
    /// t_n: a pixel whose unit depth normal has |n_z| below this is dropped.
    pub t_normal: f32,
    /// A match farther than this in correspondence space is dropped; 0 = no limit.
    pub max_distance: f32,
}

/// A data point matched to a model vertex.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Match3d {
    /// Pixel in the full frame.
    pub pixel: [u32; 2],
    /// Back-projected point (m, camera frame).
    pub point: [f32; 3],
    /// Depth normal at the point (unit, towards the camera).
    pub normal: [f32; 3],
    /// Matched model vertex.
    pub vertex: u32,
    /// Segment label of the pixel.
    pub label: u8,
    /// Distance in correspondence space between the pixel's F and the vertex's c(v).
    pub distance: f32,
}

/// A pixel with a predicted correspondence, for the 2D term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Match2d {
    /// Pixel in the full frame.
    pub pixel: [u32; 2],
    /// Predicted correspondence F at the pixel.
    pub target: [f32; 3],
    /// Segment label of the pixel.
    pub label: u8,
}
