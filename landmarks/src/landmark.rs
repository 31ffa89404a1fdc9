//! The hand landmark model's decoding: 21 landmarks in the crop back to image pixels, the hand's
//! presence and side, and the region the landmarks give for the next frame (MediaPipe's
//! `hand_landmark_cpu` and `hand_landmark_landmarks_to_roi` graphs).

use crate::rect::{RotatedRect, normalize_radians, rotation_up};
use sharpy_core::Side;
use sharpy_core::counts::NUM_KEYPOINTS;

/// Side of the landmark model's square input, pixels.
pub const LANDMARK_INPUT: usize = 224;
/// MediaPipe's depth normalisation of the landmarks' relative z.
const Z_NORMALIZE: f32 = 0.4;
/// The landmarks the next region is fitted to: the wrist, the thumb's base joints and each
/// finger's MCP and PIP (the fingertips move too fast to bound a region).
const REGION_LANDMARKS: [usize; 12] = [0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18];
/// Landmarks whose directions from the wrist set the region's rotation: index, middle, ring MCP.
const INDEX_MCP: usize = 5;
const MIDDLE_MCP: usize = 9;
const RING_MCP: usize = 13;
/// The next region around the landmarks: shifted a tenth of its size towards the fingers,
/// squared and doubled.
const LANDMARKS_TO_HAND: (f32, f32) = (2.0, -0.1);

/// One hand's landmarks as the model found them in a crop.
#[derive(Clone, Debug, PartialEq)]
pub struct HandLandmarks {
    /// The 21 landmarks in our keypoint order (wrist; thumb CMC, MCP, IP, tip; index MCP … tip;
    /// middle; ring; little): x, y in image pixels, z the depth relative to the wrist in pixels
    /// of the same scale (negative towards the camera).
    pub points: [[f32; 3]; NUM_KEYPOINTS],
    /// Hand presence score in [0, 1].
    pub presence: f32,
    /// Which hand it is, for an image as a camera sees it (not mirrored).
    pub side: Side,
    /// Confidence in `side`, in [0.5, 1].
    pub side_score: f32,
    /// The region the model was run on.
    pub region: RotatedRect,
}

/// Decodes the model's outputs for a crop of `region`: `screen` (63 values, x, y, z per landmark
/// in input pixels), `presence` (one probability) and `handedness` (one probability, of the hand
/// MediaPipe calls "Left" in a mirrored image: the right hand in a camera's image).
pub fn decode_landmarks(
    screen: &[f32],
    presence: f32,
    handedness: f32,
    region: &RotatedRect,
) -> Option<HandLandmarks> {
    if screen.len() < 3 * NUM_KEYPOINTS || !presence.is_finite() || !handedness.is_finite() {
        return None;
    }
    let size = LANDMARK_INPUT as f32;
    let mut points = [[0.0f32; 3]; NUM_KEYPOINTS];
    for (j, p) in points.iter_mut().enumerate() {
        let raw = &screen[3 * j..3 * j + 3];
        let [x, y] = region.to_image(raw[0] / size, raw[1] / size);
        *p = [x, y, raw[2] / size / Z_NORMALIZE * region.width];
    }
    if !points.iter().flatten().all(|v| v.is_finite()) {
        return None;
    }
    let (side, side_score) = if handedness > 0.5 {
        (Side::Right, handedness)
    } else {
        (Side::Left, 1.0 - handedness)
    };
    Some(HandLandmarks {
        points,
        presence,
        side,
        side_score,
        region: *region,
    })
}

/// The region the hand will be in on the next frame, from its landmarks (MediaPipe's
/// `HandLandmarksToRectCalculator` and the transformation after it): upright from the wrist
/// towards the middle of the index, middle and ring MCPs, bounding the palm's landmarks in that
/// rotated frame, shifted towards the fingers, squared and doubled.
pub fn landmarks_to_region(points: &[[f32; 3]; NUM_KEYPOINTS]) -> RotatedRect {
    let xy = |j: usize| [points[j][0], points[j][1]];
    let (index, ring, middle) = (xy(INDEX_MCP), xy(RING_MCP), xy(MIDDLE_MCP));
    let towards = [
        ((index[0] + ring[0]) / 2.0 + middle[0]) / 2.0,
        ((index[1] + ring[1]) / 2.0 + middle[1]) / 2.0,
    ];
    let rotation = rotation_up(xy(0), towards);
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for &j in &REGION_LANDMARKS {
        let p = xy(j);
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let (sin, cos) = normalize_radians(-rotation).sin_cos();
    let mut plo = [f32::INFINITY; 2];
    let mut phi = [f32::NEG_INFINITY; 2];
    for &j in &REGION_LANDMARKS {
        let (x, y) = (points[j][0] - centre[0], points[j][1] - centre[1]);
        let p = [x * cos - y * sin, x * sin + y * cos];
        plo = [plo[0].min(p[0]), plo[1].min(p[1])];
        phi = [phi[0].max(p[0]), phi[1].max(p[1])];
    }
    let pc = [(plo[0] + phi[0]) / 2.0, (plo[1] + phi[1]) / 2.0];
    let (sin, cos) = rotation.sin_cos();
    let rect = RotatedRect {
        cx: pc[0] * cos - pc[1] * sin + centre[0],
        cy: pc[0] * sin + pc[1] * cos + centre[1],
        width: phi[0] - plo[0],
        height: phi[1] - plo[1],
        rotation,
    };
    let (scale, shift_y) = LANDMARKS_TO_HAND;
    rect.transformed(scale, 0.0, shift_y)
}

impl HandLandmarks {
    /// The landmarks' axis-aligned bounds grown by `margin` times the larger side (fingers have a
    /// thickness the joints do not): (x0, y0, x1, y1), pixels.
    pub fn bounds(&self, margin: f32) -> [f32; 4] {
        let mut b = [f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY];
        for p in &self.points {
            b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
        }
        let pad = margin * (b[2] - b[0]).max(b[3] - b[1]);
        [b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An upright hand: wrist at the bottom, fingers up, spread along x.
    fn upright() -> [[f32; 3]; NUM_KEYPOINTS] {
        let mut p = [[0.0f32; 3]; NUM_KEYPOINTS];
        p[0] = [100.0, 200.0, 0.0];
        for finger in 0..5 {
            for joint in 0..4 {
                let x = 60.0 + 20.0 * finger as f32;
                p[1 + 4 * finger + joint] = [x, 160.0 - 25.0 * joint as f32, 0.0];
            }
        }
        p
    }

    #[test]
    fn an_upright_hand_gives_an_upright_square_region_above_the_wrist() {
        let r = landmarks_to_region(&upright());
        assert!(r.rotation.abs() < 1e-6, "{r:?}");
        assert_eq!(r.width, r.height);
        // The palm's landmarks span rows 110..200 and columns 60..140: the longer side, 90, doubled;
        // the centre, row 155, moves a tenth of the height (9) towards the fingers.
        assert!((r.width - 180.0).abs() < 1e-4, "{r:?}");
        assert!(
            (r.cy - 146.0).abs() < 1e-4 && (r.cx - 100.0).abs() < 1e-4,
            "{r:?}"
        );
    }

    #[test]
    fn decoding_maps_the_crop_back_to_the_image() {
        let region = RotatedRect {
            cx: 300.0,
            cy: 200.0,
            width: 112.0,
            height: 112.0,
            rotation: 0.0,
        };
        let mut screen = vec![0.0; 63];
        screen[0..3].copy_from_slice(&[112.0, 224.0, 0.0]);
        let hand = decode_landmarks(&screen, 0.9, 0.8, &region).expect("decodes");
        // The crop's bottom centre: 56 px below the region's centre.
        assert_eq!(&hand.points[0][..2], &[300.0, 256.0]);
        assert_eq!(hand.side, Side::Right);
        assert!((hand.side_score - 0.8).abs() < 1e-6);
        assert!(decode_landmarks(&screen[..10], 0.9, 0.8, &region).is_none());
    }
}
