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
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::sync::Arc;
use std::time::Instant;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const HANDS: Port<Hands> = Port::new("hands");

/// MediaPipe's landmark minus the built-in hand's keypoint, per keypoint, in palm lengths (wrist to
/// middle MCP) along the wrist → middle-MCP axis and across it towards the index side: the median
/// over the 243 frames of the synthetic tour (seed 0) where MediaPipe found the hand
/// (`examples/RESULTS_real.md`). Fingertips sit short of ours, the thumb's base nearer the index.
const MODEL_KEYPOINT_OFFSETS: [[f32; 2]; NUM_KEYPOINTS] = [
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
        min_detection: f32 = TrackerConfig::default().min_detection => float(0.0, 1.0, ""),
        /// hand presence score a hand's landmarks must exceed to be reported and tracked
        min_presence: f32 = TrackerConfig::default().min_presence => float(0.0, 1.0, ""),
        /// track hands from the previous frame's landmarks (palm detection only while fewer than max_hands are tracked); false = detect on every frame (still images)
        track: bool = TrackerConfig::default().track => flag(),
        /// a tracked hand keeps its side unless the landmark model reads the other side for several frames in a row
        keep_sides: bool = true => flag(),
        /// the box: the landmarks' bounds grown by this fraction of their larger side on every side
        box_margin: f64 = 0.15 => float(0.0, 2.0, ""),
        /// the mask: box pixels whose depth lies within this of the landmarks' median depth
        mask_depth: f64 = 0.06 => float(0.0, 1.0, "m"),
        /// move each landmark by MediaPipe's measured offset from the built-in hand's keypoint (median over the synthetic tour, in the hand's own axes): the landmarks then stand for the model's keypoints, not MediaPipe's definitions
        model_keypoints: bool = false => flag(),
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
    .input(FRAME.required("colour frames (depth for the mask)"))
    .output(HANDS.output("one detection per hand found, with landmarks, left first; empty when none"))
    .params(MediapipeConfig::specs())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = MediapipeConfig::from_params(p)?;
    // (parameter, its file in models/mediapipe/ for a build without the embedded models)
    let read = |(param, file): (&'static str, &str),
                path: &str,
                shipped: (&'static str, Option<&'static [u8]>)| {
        if path.trim().is_empty() {
            let Some(bytes) = shipped.1 else {
                return Err(BuildError::param(
                    param,
                    format!(
                        "node \"{}\": this build embeds no MediaPipe models (built without the `embedded-models` feature): pass the model by path, `--set {}.{param}=models/mediapipe/{file}`",
                        ctx.node_id, ctx.node_id
                    ),
                ));
            };
            return Ok((shipped.0.to_string(), std::borrow::Cow::Borrowed(bytes)));
        }
        let path = ctx.resolve_path(path);
        read_model_file(&path)
            .map(|b| (path.display().to_string(), std::borrow::Cow::Owned(b)))
            .map_err(|m| BuildError::param(param, format!("node \"{}\": {m}", ctx.node_id)))
    };
    let palm = read(
        ("palm_model", "palm_detection_full.tflite"),
        &c.palm_model,
        (
            "the shipped palm_detection_full",
            sharpy_landmarks::SHIPPED_PALM_MODEL,
        ),
    )?;
    let landmark = read(
        ("landmark_model", "hand_landmark_full.tflite"),
        &c.landmark_model,
        (
            "the shipped hand_landmark_full",
            sharpy_landmarks::SHIPPED_LANDMARK_MODEL,
        ),
    )?;
    let config = TrackerConfig {
        max_hands: c.max_hands,
        min_detection: c.min_detection,
        min_presence: c.min_presence,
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
        model_keypoints: c.model_keypoints,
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
    /// `model_keypoints`: landmarks moved onto the built-in hand's keypoints.
    model_keypoints: bool,
    frames: u64,
    detections: u64,
    palm_frames: u64,
    seconds: f64,
}

impl Node for MediapipeNode {
    fn process(
        &mut self,
        _: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let t = Instant::now();
        let found = self
            .tracker
            .process(&frame.color)
            .map_err(NodeError::from_error)?;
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
            if self.model_keypoints
                && let Some(l) = &mut h.landmarks
            {
                to_model_keypoints(&mut l.points);
            }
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
    fn the_shipped_models_load_or_a_build_without_them_says_what_to_set() {
        let ctx = BuildContext {
            node_id: "mediapipe".into(),
            out_dir: std::env::temp_dir(),
            base_dir: std::path::PathBuf::from("."),
        };
        let p = Params::resolve(&kind().params, Default::default()).expect("defaults");
        match (sharpy_landmarks::SHIPPED_PALM_MODEL, (kind().factory)(&ctx, &p)) {
            (Some(_), Ok(_)) => {}
            (Some(_), Err(e)) => panic!("the shipped models do not load: {e}"),
            (None, Ok(_)) => panic!("built without the models, yet it built"),
            (None, Err(e)) => {
                let text = e.to_string();
                assert!(
                    text.contains("embeds no MediaPipe models")
                        && text.contains("--set mediapipe.palm_model="),
                    "{text}"
                );
            }
        }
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
