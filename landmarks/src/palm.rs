//! The palm detector's decoding: SSD anchors, boxes and palm keypoints from the raw tensors,
//! weighted non-maximum suppression, and the hand region a palm gives (MediaPipe's
//! `palm_detection_cpu` and `palm_detection_detection_to_roi` graphs).

use crate::rect::{RotatedRect, box_iou, rotation_up};

/// Side of the palm model's square input, pixels.
pub const PALM_INPUT: usize = 192;
/// Values per anchor in the regressor output: box (4) and 7 keypoints (x, y).
pub const PALM_COORDS: usize = 18;
/// Palm keypoints per detection.
pub const PALM_KEYPOINTS: usize = 7;
/// The palm keypoint at the wrist's centre.
const WRIST: usize = 0;
/// The palm keypoint at the middle finger's MCP joint.
const MIDDLE_MCP: usize = 2;
/// Raw scores are clipped to ± this before the sigmoid.
const SCORE_CLIP: f32 = 100.0;
/// Two palms whose boxes overlap by more than this IoU are one palm (weighted NMS).
const NMS_IOU: f32 = 0.3;
/// The hand region around a palm: the palm box shifted half its size towards the fingers,
/// squared and grown 2.6 times.
const PALM_TO_HAND: (f32, f32) = (2.6, -0.5);

/// One SSD anchor: centre in the unit square of the input (fixed size 1 × 1, as the palm model is
/// configured).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    /// Centre x in [0, 1].
    pub x: f32,
    /// Centre y in [0, 1].
    pub y: f32,
}

/// The palm model's 2016 anchors (MediaPipe's `SsdAnchorsCalculator` with 4 layers of strides
/// 8, 16, 16, 16, scales 0.1484375–0.75, aspect ratio 1 plus one interpolated anchor per scale,
/// fixed anchor size): two anchors per cell of the 24 × 24 grid, six per cell of the 12 × 12 one.
pub fn palm_anchors() -> Vec<Anchor> {
    const STRIDES: [usize; 4] = [8, 16, 16, 16];
    let mut anchors = Vec::with_capacity(2016);
    let mut layer = 0;
    while layer < STRIDES.len() {
        // Layers that share a stride share a grid: their anchors interleave per cell.
        let mut last = layer;
        while last < STRIDES.len() && STRIDES[last] == STRIDES[layer] {
            last += 1;
        }
        // Each layer contributes its aspect-ratio-1 anchor and its interpolated one; with a fixed
        // anchor size both are 1 × 1, so only their count matters.
        let per_cell = 2 * (last - layer);
        let grid = PALM_INPUT.div_ceil(STRIDES[layer]);
        for y in 0..grid {
            for x in 0..grid {
                for _ in 0..per_cell {
                    anchors.push(Anchor {
                        x: (x as f32 + 0.5) / grid as f32,
                        y: (y as f32 + 0.5) / grid as f32,
                    });
                }
            }
        }
        layer = last;
    }
    anchors
}

/// A palm found by the detector, in the unit square of the region it was run on.
#[derive(Clone, Debug, PartialEq)]
pub struct Palm {
    /// Detection score in (0, 1).
    pub score: f32,
    /// Box (x0, y0, x1, y1) in the unit square.
    pub bbox: [f32; 4],
    /// The 7 palm keypoints (wrist centre, the MCPs, the thumb's base) in the unit square.
    pub keypoints: [[f32; 2]; PALM_KEYPOINTS],
}

/// Decodes every anchor scoring at least `min_score` (MediaPipe's `TensorsToDetectionsCalculator`
/// with `reverse_output_order`: boxes as x, y, w, h, offsets in input pixels from the anchor).
/// `regressors` holds `anchors.len() × 18` values, `scores` one logit per anchor.
pub fn decode_palms(regressors: &[f32], scores: &[f32], anchors: &[Anchor], min_score: f32) -> Vec<Palm> {
    let scale = PALM_INPUT as f32;
    let mut palms = Vec::new();
    for (k, anchor) in anchors.iter().enumerate() {
        let (Some(raw), Some(&logit)) = (
            regressors.get(k * PALM_COORDS..(k + 1) * PALM_COORDS),
            scores.get(k),
        ) else {
            break;
        };
        let score = 1.0 / (1.0 + (-logit.clamp(-SCORE_CLIP, SCORE_CLIP)).exp());
        if score.is_nan() || score < min_score {
            continue;
        }
        let (cx, cy) = (raw[0] / scale + anchor.x, raw[1] / scale + anchor.y);
        let (w, h) = (raw[2] / scale, raw[3] / scale);
        let mut keypoints = [[0.0; 2]; PALM_KEYPOINTS];
        for (j, kp) in keypoints.iter_mut().enumerate() {
            *kp = [
                raw[4 + 2 * j] / scale + anchor.x,
                raw[5 + 2 * j] / scale + anchor.y,
            ];
        }
        let palm = Palm {
            score,
            bbox: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
            keypoints,
        };
        if palm
            .bbox
            .iter()
            .chain(palm.keypoints.iter().flatten())
            .all(|v| v.is_finite())
            && w > 0.0
            && h > 0.0
        {
            palms.push(palm);
        }
    }
    palms
}

/// Weighted non-maximum suppression (MediaPipe's `WEIGHTED` algorithm): the best remaining palm
/// and every palm overlapping it by more than the IoU threshold become one palm, its box and
/// keypoints their score-weighted mean, its score the best one's. Ties in score keep the order
/// of the input (deterministic).
pub fn weighted_nms(mut palms: Vec<Palm>) -> Vec<Palm> {
    palms.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept = Vec::new();
    while let Some(best) = palms.first().cloned() {
        let (cluster, rest): (Vec<Palm>, Vec<Palm>) = palms
            .into_iter()
            .partition(|p| box_iou(best.bbox, p.bbox) > NMS_IOU);
        let total: f32 = cluster.iter().map(|p| p.score).sum();
        let mut merged = Palm {
            score: best.score,
            bbox: [0.0; 4],
            keypoints: [[0.0; 2]; PALM_KEYPOINTS],
        };
        for p in &cluster {
            let w = p.score / total;
            for (m, v) in merged.bbox.iter_mut().zip(p.bbox) {
                *m += w * v;
            }
            for (m, v) in merged.keypoints.iter_mut().zip(p.keypoints) {
                m[0] += w * v[0];
                m[1] += w * v[1];
            }
        }
        // A cluster always holds its best palm (IoU 1 with itself) unless the box is degenerate.
        kept.push(if cluster.is_empty() { best } else { merged });
        palms = rest;
    }
    kept
}

/// The hand region a palm gives, in image pixels, for a palm decoded in the unit square of
/// `region` (MediaPipe's `palm_detection_detection_to_roi`): the box's centre and size turned
/// so that wrist → middle MCP points up, shifted towards the fingers, squared and grown.
pub fn palm_to_hand_region(palm: &Palm, region: &RotatedRect) -> RotatedRect {
    let to_image = |p: [f32; 2]| region.to_image(p[0], p[1]);
    let [x0, y0, x1, y1] = palm.bbox;
    let centre = to_image([(x0 + x1) / 2.0, (y0 + y1) / 2.0]);
    let rect = RotatedRect {
        cx: centre[0],
        cy: centre[1],
        width: (x1 - x0) * region.width,
        height: (y1 - y0) * region.height,
        rotation: rotation_up(
            to_image(palm.keypoints[WRIST]),
            to_image(palm.keypoints[MIDDLE_MCP]),
        ),
    };
    let (scale, shift_y) = PALM_TO_HAND;
    rect.transformed(scale, 0.0, shift_y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palm_model_has_2016_anchors_on_two_grids() {
        let anchors = palm_anchors();
        assert_eq!(anchors.len(), 2016);
        // The first grid: 24 × 24 cells, two anchors each.
        assert_eq!(anchors[0], anchors[1]);
        assert!((anchors[0].x - 0.5 / 24.0).abs() < 1e-7);
        assert!((anchors[1151].x - 23.5 / 24.0).abs() < 1e-7);
        // The second: 12 × 12 cells, six anchors each.
        assert!((anchors[1152].x - 0.5 / 12.0).abs() < 1e-7);
        assert_eq!(anchors[1152], anchors[1157]);
        assert!((anchors[1158].x - 1.5 / 12.0).abs() < 1e-7);
    }

    fn palm(score: f32, x0: f32) -> Palm {
        Palm {
            score,
            bbox: [x0, 0.0, x0 + 0.2, 0.2],
            keypoints: [[x0, 0.1]; PALM_KEYPOINTS],
        }
    }

    #[test]
    fn weighted_nms_merges_overlapping_palms_by_score() {
        let kept = weighted_nms(vec![palm(0.6, 0.02), palm(0.9, 0.0), palm(0.8, 0.5)]);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0].score, 0.9);
        // Weighted mean of x0 = 0 (0.9) and 0.02 (0.6).
        assert!(
            (kept[0].bbox[0] - 0.6 * 0.02 / 1.5).abs() < 1e-6,
            "{:?}",
            kept[0].bbox
        );
        assert_eq!(kept[1].bbox[0], 0.5);
    }

    #[test]
    fn decoding_keeps_only_palms_above_the_score() {
        let anchors = palm_anchors();
        let mut regressors = vec![0.0; anchors.len() * PALM_COORDS];
        regressors[2..4].copy_from_slice(&[38.4, 38.4]);
        let mut scores = vec![-10.0; anchors.len()];
        scores[0] = 3.0;
        let palms = decode_palms(&regressors, &scores, &anchors, 0.5);
        assert_eq!(palms.len(), 1);
        let c = 0.5 / 24.0;
        assert!((palms[0].bbox[0] - (c - 0.1)).abs() < 1e-6 && (palms[0].bbox[2] - (c + 0.1)).abs() < 1e-6);
    }
}
