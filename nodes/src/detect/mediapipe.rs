//! The `mediapipe_hands` node: MediaPipe Hands (a palm detector and a landmark model trained on
//! real images, run through tract by `sharpy-landmarks`) gives each hand's side, box and 21
//! landmarks; the `network` node can take them to crop and to gate its dense F.
//!
//! Per hand the node emits the landmarks (confidence: the hand's presence score), the side (the
//! camera's, not MediaPipe's mirrored label; two hands read as one side: the less confident one
//! is the other hand, and with `keep_sides` the side memory keeps a tracked hand's side), the
//! landmarks' bounds grown by `box_margin` as its box, and a mask from the depth: the box's
//! pixels within `mask_depth` of the landmarks' median depth, on the fingers' side of the wrist
//! (beyond the wrist is the forearm). It gives no correspondence image: F is NaN, which
//! `correspond` labels invalid, so a graph without the `network` fits the landmarks alone. The
//! detections are made by `sharpy_detection::mediapipe`.

use sharpy_detection::mediapipe::{detector_info, one_hand_per_side, to_detected, to_model_keypoints};
use sharpy_detection::network::SideMemory;
use sharpy_detection::network::model::read_model_file;
use sharpy_landmarks::{HandTracker, LandmarksError, TrackerConfig};
use sharpy_messages::{DetectedHand, DetectorInfo, Hands};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params,
};
use std::sync::Arc;
use std::time::Instant;

use super::{FRAME, HANDS};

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
    let info = detector_info(&landmark.0, &landmark.1);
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
            HANDS,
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
