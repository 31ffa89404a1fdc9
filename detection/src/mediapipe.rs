//! MediaPipe Hands' hands as detections: per hand its 21 landmarks, side, box and a mask from the
//! depth, cut at the wrist — the `mediapipe_hands` node's output, which the network can refine.
//!
//! The landmarks come from `sharpy-landmarks` (MediaPipe's palm detector and landmark model run
//! through tract). A detection gives no correspondence image: F is NaN, which `correspond` labels
//! invalid, so a graph without the network fits the landmarks alone.

use sharpy_geometry::Image;
use sharpy_geometry::depth::window_median;
use sharpy_landmarks::HandLandmarks;
use sharpy_messages::{BBox, DetectedHand, DetectorInfo, Landmarks2d, NUM_KEYPOINTS};

/// MediaPipe's landmark minus the built-in hand's keypoint, per keypoint, in palm lengths (wrist to
/// middle MCP) along the wrist → middle-MCP axis and across it towards the index side: the median
/// over the 243 frames of the synthetic tour (seed 0) where MediaPipe found the hand
/// (`examples/RESULTS_real.md`). Fingertips sit short of ours, the thumb's base nearer the index.
pub const MODEL_KEYPOINT_OFFSETS: [[f32; 2]; NUM_KEYPOINTS] = [
    [0.041, -0.006],
    [0.044, 0.104],
    [-0.046, -0.021],
    [-0.069, -0.015],
    [-0.105, -0.014],
    [0.022, 0.016],
    [0.004, 0.022],
    [-0.019, 0.021],
    [-0.053, 0.015],
    [0.023, 0.005],
    [-0.008, 0.008],
    [-0.045, 0.005],
    [-0.081, 0.009],
    [0.029, -0.021],
    [-0.008, -0.004],
    [-0.047, 0.007],
    [-0.092, 0.031],
    [0.032, -0.014],
    [-0.008, -0.007],
    [-0.032, 0.000],
    [-0.054, 0.018],
];

/// Moves MediaPipe's landmarks onto the built-in hand's keypoint definitions: each by minus its
/// [`MODEL_KEYPOINT_OFFSETS`], in the axes of the landmarks' own palm (wrist → middle MCP, and
/// across it towards the index MCP's side of the little MCP). A degenerate palm leaves them.
pub fn to_model_keypoints(points: &mut [[f32; 2]; NUM_KEYPOINTS]) {
    const WRIST: usize = 0;
    const INDEX_MCP: usize = 5;
    const MIDDLE_MCP: usize = 9;
    const LITTLE_MCP: usize = 17;
    let axis = [
        points[MIDDLE_MCP][0] - points[WRIST][0],
        points[MIDDLE_MCP][1] - points[WRIST][1],
    ];
    let palm = axis[0].hypot(axis[1]);
    if !(palm.is_finite() && palm > 0.0) {
        return;
    }
    let ex = [axis[0] / palm, axis[1] / palm];
    let mut ey = [-ex[1], ex[0]];
    let span = [
        points[INDEX_MCP][0] - points[LITTLE_MCP][0],
        points[INDEX_MCP][1] - points[LITTLE_MCP][1],
    ];
    if span[0] * ey[0] + span[1] * ey[1] < 0.0 {
        ey = [-ey[0], -ey[1]];
    }
    for (p, [along, across]) in points.iter_mut().zip(MODEL_KEYPOINT_OFFSETS) {
        for c in 0..2 {
            p[c] -= palm * (along * ex[c] + across * ey[c]);
        }
    }
}

/// Half-width of the window whose median depth stands for a landmark (5 × 5 pixels).
const DEPTH_WINDOW: u32 = 2;

/// Two hands read as one side: the less confident reading is the other hand (a person has one of
/// each; the side memory then settles who is who over frames).
pub fn one_hand_per_side(hands: &mut [DetectedHand]) {
    if let [a, b] = hands
        && a.side == b.side
    {
        let weaker = if a.score < b.score { a } else { b };
        weaker.side = weaker.side.other();
        weaker.score = 1.0 - weaker.score;
    }
}

/// One hand's detection: its landmarks (confidence: the hand's presence score), its side (the
/// camera's, not MediaPipe's mirrored label) and score, the landmarks' bounds grown by `margin`
/// times their larger side as its box, and as its mask the box's pixels within `mask_depth_mm` of
/// the landmarks' median depth on the fingers' side of the wrist (beyond it is the forearm).
/// `None` when the box is empty in the frame.
pub fn to_detected(
    hand: &HandLandmarks,
    depth: &Image<u16>,
    margin: f32,
    mask_depth_mm: f32,
) -> Option<DetectedHand> {
    let (w, h) = depth.size();
    let [x0, y0, x1, y1] = hand.bounds(margin);
    let clip = |v: f32, max: u32| (v.max(0.0) as u32).min(max);
    let bbox = BBox {
        x0: clip(x0.floor(), w),
        y0: clip(y0.floor(), h),
        x1: clip(x1.ceil(), w),
        y1: clip(y1.ceil(), h),
    };
    if bbox.width() == 0 || bbox.height() == 0 {
        return None;
    }
    let mut points = [[0.0f32; 2]; NUM_KEYPOINTS];
    for (p, q) in points.iter_mut().zip(&hand.points) {
        *p = [q[0], q[1]];
    }
    let landmarks = Landmarks2d {
        points,
        confidence: [hand.presence; NUM_KEYPOINTS],
    };
    let reference = landmark_depth_mm(hand, depth);
    let mut mask = Image::new(bbox.width(), bbox.height(), 0u8);
    if let Some(z) = reference {
        for y in bbox.y0..bbox.y1 {
            for x in bbox.x0..bbox.x1 {
                let d = depth.get(x, y).copied().unwrap_or(0);
                if d > 0
                    && (d as f32 - z).abs() <= mask_depth_mm
                    && landmarks.on_hand_side(x as f32 + 0.5, y as f32 + 0.5)
                {
                    mask.set(x - bbox.x0, y - bbox.y0, 255);
                }
            }
        }
    }
    Some(DetectedHand {
        side: hand.side,
        score: hand.side_score,
        bbox,
        correspondence: Image::new(bbox.width(), bbox.height(), [f32::NAN; 3]),
        mask,
        detector: None,
        landmarks: Some(landmarks),
    })
}

/// The median over the landmarks of each one's 5 × 5 median depth (mm); `None` when no landmark
/// lands on a measured pixel.
fn landmark_depth_mm(hand: &HandLandmarks, depth: &Image<u16>) -> Option<f32> {
    let mut per_landmark: Vec<u16> = hand
        .points
        .iter()
        .filter_map(|p| window_median(depth, p[0], p[1], DEPTH_WINDOW))
        .collect();
    if per_landmark.is_empty() {
        return None;
    }
    let mid = per_landmark.len() / 2;
    Some(*per_landmark.select_nth_unstable(mid).1 as f32)
}

/// The identity that MediaPipe's detections carry: the landmark model `name`, by the CRC-32 of its
/// `bytes`; uncalibrated (its detections have no F to calibrate).
pub fn detector_info(name: &str, bytes: &[u8]) -> DetectorInfo {
    DetectorInfo {
        model: name.to_string(),
        model_crc32: crc32fast::hash(bytes),
        calibration: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat hand: wrist at the origin, middle MCP 100 px up the image (−y), index on +x.
    fn flat_hand() -> [[f32; 2]; NUM_KEYPOINTS] {
        std::array::from_fn(|j| {
            if j == 0 {
                return [0.0, 0.0];
            }
            let finger = (j - 1) / 4;
            let k = ((j - 1) % 4) as f32;
            let across = 30.0 - 20.0 * finger as f32;
            [across, -100.0 - 30.0 * k]
        })
    }

    #[test]
    fn model_keypoint_offsets_turn_and_scale_with_the_palm() {
        let base = flat_hand();
        let mut moved = base;
        to_model_keypoints(&mut moved);
        // The same hand turned a quarter and twice as large gets the offsets turned and doubled.
        let turn = |p: [f32; 2], s: f32| [-s * p[1], s * p[0]];
        let mut big: [[f32; 2]; NUM_KEYPOINTS] = std::array::from_fn(|j| turn(base[j], 2.0));
        to_model_keypoints(&mut big);
        for j in 0..NUM_KEYPOINTS {
            let expect = turn(moved[j], 2.0);
            assert!(
                (big[j][0] - expect[0]).abs() < 1e-3 && (big[j][1] - expect[1]).abs() < 1e-3,
                "{j}"
            );
        }
        // A mirrored hand (a left one) mirrors its across offsets with it.
        let flip = |p: [f32; 2]| [-p[0], p[1]];
        let mut mirrored: [[f32; 2]; NUM_KEYPOINTS] = std::array::from_fn(|j| flip(base[j]));
        to_model_keypoints(&mut mirrored);
        for j in 0..NUM_KEYPOINTS {
            let expect = flip(moved[j]);
            assert!(
                (mirrored[j][0] - expect[0]).abs() < 1e-3 && (mirrored[j][1] - expect[1]).abs() < 1e-3,
                "{j}"
            );
        }
        // The thumb's base moves back by its table entry along the palm axis (wrist → middle MCP).
        let palm = (base[9][0] - base[0][0]).hypot(base[9][1] - base[0][1]);
        let ex = [base[9][0] / palm, base[9][1] / palm];
        let d = [moved[1][0] - base[1][0], moved[1][1] - base[1][1]];
        let along = d[0] * ex[0] + d[1] * ex[1];
        assert!(
            (along + MODEL_KEYPOINT_OFFSETS[1][0] * palm).abs() < 1e-3,
            "{along}"
        );
        // A palm of no length leaves the landmarks alone.
        let mut point = [[5.0f32, 5.0]; NUM_KEYPOINTS];
        to_model_keypoints(&mut point);
        assert_eq!(point, [[5.0f32, 5.0]; NUM_KEYPOINTS]);
    }
    use sharpy_hand::Side;

    #[test]
    fn two_hands_read_as_one_side_become_one_of_each() {
        let hand = |side, score| DetectedHand {
            side,
            score,
            bbox: BBox::default(),
            mask: Image::new(0, 0, 0),
            correspondence: Image::new(0, 0, [0.0; 3]),
            detector: None,
            landmarks: None,
        };
        let mut hands = vec![hand(Side::Right, 0.97), hand(Side::Right, 0.52)];
        one_hand_per_side(&mut hands);
        assert_eq!((hands[0].side, hands[1].side), (Side::Right, Side::Left));
        assert!((hands[1].score - 0.48).abs() < 1e-6);
    }
}
