//! The `mediapipe_hands` detector: MediaPipe Hands (a palm detector and a landmark model trained
//! on real images, run through tract by `sharpy-landmarks`) gives each hand's side, box and 21
//! landmarks; the `network` node can take them to crop and to gate its dense F.
//!
//! Per hand the node emits the landmarks (confidence: the hand's presence score), the side (the
//! camera's, not MediaPipe's mirrored label; two hands read as one side: the less confident one
//! is the other hand, and with `keep_sides` the side memory keeps a tracked hand's side), the
//! landmarks' bounds grown by `box_margin` as its box, and a mask from the depth: the box's
//! pixels within `mask_depth` of the landmarks' median depth, on the fingers' side of the wrist
//! (beyond the wrist is the forearm). It gives no correspondence image: F is NaN, which
//! `correspond` labels invalid, so a graph without the `network` fits the landmarks alone.

use crate::detect::network::SideMemory;
use crate::detect::network::model::read_model_file;
use sharpy_geometry::Image;
use sharpy_geometry::depth::window_median;
use sharpy_landmarks::{HandLandmarks, HandTracker, LandmarksError, TrackerConfig};
use sharpy_messages::{BBox, DetectedHand, DetectorInfo, Frame, Hands, Landmarks2d, NUM_KEYPOINTS};
use sharpy_runtime::config::decimal;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, InputSpec, Inputs, Node, NodeError, NodeKind, OutputSpec,
    Outputs, Params,
};
use std::sync::Arc;
use std::time::Instant;

/// Half-width of the window whose median depth stands for a landmark (5 × 5 pixels).
const DEPTH_WINDOW: u32 = 2;

sharpy_runtime::node_config! {
    /// The `mediapipe_hands` node's parameters.
    pub struct MediapipeConfig {
        /// palm detection model (MediaPipe's palm_detection_full, converted by tools/mediapipe_models.py); empty = the model shipped in the binary
        palm_model: String = String::new() => path(),
        /// hand landmark model (MediaPipe's hand_landmark_full or _lite, converted likewise); empty = the shipped hand_landmark_full
        landmark_model: String = String::new() => path(),
        /// at most this many hands per frame
        max_hands: usize = TrackerConfig::default().max_hands => count(1, 16, ""),
        /// lowest palm detection score that starts a hand
        min_detection: f64 = decimal(TrackerConfig::default().min_detection) => float(0.0, 1.0, ""),
        /// hand presence score a hand's landmarks must exceed to be reported and tracked
        min_presence: f64 = decimal(TrackerConfig::default().min_presence) => float(0.0, 1.0, ""),
        /// track hands from the previous frame's landmarks (palm detection only while fewer than max_hands are tracked); false = detect on every frame (still images)
        track: bool = TrackerConfig::default().track => flag(),
        /// a tracked hand keeps its side unless the landmark model reads the other side for several frames in a row
        keep_sides: bool = true => flag(),
        /// the box: the landmarks' bounds grown by this fraction of their larger side on every side
        box_margin: f64 = 0.15 => float(0.0, 2.0, ""),
        /// the mask: box pixels whose depth lies within this of the landmarks' median depth
        mask_depth: f64 = 0.06 => float(0.0, 1.0, "m"),
        /// threads of the models' inference (tract's matrix-multiply pool; results do not depend on it)
        threads: usize = 1 => count(1, 64, ""),
    }
}

/// The `mediapipe_hands` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "mediapipe_hands",
        "MediaPipe Hands (palm detection, 21 landmarks, tracking; models trained on real images, run with tract): side, box, landmarks and a depth mask cut at the wrist per hand",
        build,
    )
    .input(InputSpec::required::<Frame>("frame", "colour frames (depth for the mask)"))
    .output(OutputSpec::of::<Hands>("hands", "one detection per hand found, with landmarks, left first; empty when none"))
    .params(MediapipeConfig::specs())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = MediapipeConfig::from_params(p)?;
    let read = |param: &'static str, path: &str, shipped: (&'static str, &'static [u8])| {
        if path.trim().is_empty() {
            return Ok((shipped.0.to_string(), std::borrow::Cow::Borrowed(shipped.1)));
        }
        let path = ctx.resolve_path(path);
        read_model_file(&path)
            .map(|b| (path.display().to_string(), std::borrow::Cow::Owned(b)))
            .map_err(|m| BuildError::param(param, format!("node \"{}\": {m}", ctx.node_id)))
    };
    let palm = read(
        "palm_model",
        &c.palm_model,
        (
            "the shipped palm_detection_full",
            sharpy_landmarks::SHIPPED_PALM_MODEL,
        ),
    )?;
    let landmark = read(
        "landmark_model",
        &c.landmark_model,
        (
            "the shipped hand_landmark_full",
            sharpy_landmarks::SHIPPED_LANDMARK_MODEL,
        ),
    )?;
    let config = TrackerConfig {
        max_hands: c.max_hands,
        min_detection: c.min_detection as f32,
        min_presence: c.min_presence as f32,
        track: c.track,
    };
    let refuse = |param: &'static str, e: LandmarksError| {
        BuildError::param(param, format!("node \"{}\": {e}", ctx.node_id))
    };
    let tracker = HandTracker::new((&palm.0, &palm.1), (&landmark.0, &landmark.1), config)
        .map_err(|e| {
            let param = match &e {
                LandmarksError::Model { model, .. } if *model == palm.0 => "palm_model",
                _ => "landmark_model",
            };
            refuse(param, e)
        })?
        .with_threads(c.threads)
        .map_err(|e| refuse("threads", e))?;
    let info = DetectorInfo {
        model: landmark.0.clone(),
        model_crc32: crc32fast::hash(&landmark.1),
        calibration: None,
    };
    Ok(Box::new(MediapipeNode {
        tracker,
        info: Arc::new(info),
        sides: c.keep_sides.then(SideMemory::new),
        box_margin: c.box_margin as f32,
        mask_depth_mm: (c.mask_depth * 1000.0) as f32,
        frames: 0,
        detections: 0,
        palm_frames: 0,
        seconds: 0.0,
    }))
}

struct MediapipeNode {
    tracker: HandTracker,
    info: Arc<DetectorInfo>,
    sides: Option<SideMemory>,
    box_margin: f32,
    mask_depth_mm: f32,
    frames: u64,
    detections: u64,
    palm_frames: u64,
    seconds: f64,
}

impl Node for MediapipeNode {
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let frame = inputs.require::<Frame>("frame")?;
        let t = Instant::now();
        let found = self
            .tracker
            .process(&frame.color)
            .map_err(|e| NodeError::new(format!("frame {}: {e}", ctx.frame)))?;
        let mut hands: Vec<DetectedHand> = found
            .iter()
            .filter_map(|h| to_detected(h, &frame.depth, self.box_margin, self.mask_depth_mm))
            .collect();
        one_hand_per_side(&mut hands);
        if let Some(sides) = &mut self.sides {
            sides.apply(&mut hands);
        }
        hands.sort_by_key(|h| h.side);
        for h in &mut hands {
            h.detector = Some(self.info.clone());
        }
        self.seconds += t.elapsed().as_secs_f64();
        self.frames += 1;
        self.detections += hands.len() as u64;
        self.palm_frames += u64::from(self.tracker.ran_palm_detection());
        outputs.put(
            "hands",
            Hands {
                frame: frame.index,
                hands,
            },
        )?;
        Ok(Flow::Continue)
    }

    fn summary(&self) -> Option<String> {
        let ms = if self.frames > 0 {
            1e3 * self.seconds / self.frames as f64
        } else {
            0.0
        };
        Some(format!(
            "{} hands in {} frames (palm detection on {}), {ms:.1} ms per frame",
            self.detections, self.frames, self.palm_frames
        ))
    }
}

/// Two hands read as one side: the less confident reading is the other hand (a person has one of
/// each; the side memory then settles who is who over frames).
fn one_hand_per_side(hands: &mut [DetectedHand]) {
    if let [a, b] = hands
        && a.side == b.side
    {
        let weaker = if a.score < b.score { a } else { b };
        weaker.side = weaker.side.other();
        weaker.score = 1.0 - weaker.score;
    }
}

/// One hand's detection: landmarks, side, box, and the depth mask cut at the wrist.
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

#[cfg(test)]
mod tests {
    use super::*;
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
