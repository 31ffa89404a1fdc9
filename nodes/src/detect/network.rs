//! The `network` node: the learned detector (`sharpy_detection::network`, an ONNX model run with
//! tract) gives box, side, mask M and F per hand, on the crop around the previous frame's hands.
//!
//! The node's parameters, ports and summary live here; the model contract, the tracking crop, the
//! decoding and the side memory are documented where they are implemented,
//! `sharpy_detection::network`.

use sharpy_detection::network::decode::{DEFAULT_MIN_RELATIVE_SIZE, DecodeConfig, GuidedSides};
use sharpy_detection::network::model::{NetworkModel, read_model_file};
use sharpy_detection::network::{
    CalibrationSource, DEFAULT_INPUT_SIZE, DEFAULT_ROI_MARGIN, DEFAULT_SEARCH_EVERY, NetworkDetector,
    NetworkTracker, SHIPPED_MODEL, SHIPPED_MODEL_NAME, detector_info, parse_input_size,
};
use sharpy_messages::{DetectorInfo, Hands};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::sync::Arc;
use std::time::Instant;

use super::{FRAME, HANDS};

// The node's own ports beside the detectors' FRAME and HANDS.
const LANDMARKS: Port<Hands> = Port::new("landmarks");
const PREVIOUS: Port<Hands> = Port::new("previous");

sharpy_runtime::node_config! {
    /// The `network` node's parameters.
    pub struct NetworkConfig {
        /// ONNX detector model (README, 'The learned detector'); empty = the model shipped in the binary, when there is one
        model: String = String::new() => path(),
        /// the model's calibration (from the detector_calibration sink); empty = NAME.calibration.json beside NAME.onnx when it exists (the shipped model: its shipped calibration); none = uncalibrated
        calibration: String = String::new() => path(),
        /// network input WIDTHxHEIGHT in px; the model's input shape is fixed to it
        input_size: String = DEFAULT_INPUT_SIZE.to_string() => text(),
        /// minimum class probability of a detection
        score_threshold: f32 = DecodeConfig::default().score_threshold => float(0.0, 1.0, ""),
        /// yolact layout: boxes of one side overlapping more than this IoU are suppressed
        nms_iou: f32 = DecodeConfig::default().nms_iou => float(0.0, 1.0, ""),
        /// at most this many hands per frame (highest scores)
        max_hands: usize = DecodeConfig::default().max_hands => count(1, 16, ""),
        /// dense layout: a hand with fewer pixels than this fraction of the other side's hand is a stray patch, not a second hand
        min_relative_size: f64 = DEFAULT_MIN_RELATIVE_SIZE => float(0.0, 1.0, ""),
        /// a tracked hand keeps its side and stays one hand unless the network reads the other side for several frames in a row (a hand does not change chirality; its back looks like the other hand's palm)
        keep_sides: bool = true => flag(),
        /// hands guided by landmarks: `fused` takes the network's side where it reads one clearly (three quarters of the box's hand probability on one side), the landmarks' elsewhere; `landmarks` always the landmarks'
        guided_sides: GuidedSides = DecodeConfig::default().guided_sides => choice_of(),
        /// margin around the previous frame's boxes for the tracking crop, as a fraction of the largest box's longer side
        roi_margin: f64 = DEFAULT_ROI_MARGIN => float(0.0, 10.0, ""),
        /// while the tracking crop holds fewer than max_hands hands, the whole frame is searched as well every this many frames, for a hand the crop cannot see (one entering the view, one lost outside the crop); 0 = never
        search_every: usize = DEFAULT_SEARCH_EVERY => count(0, 1_000_000, "frames"),
        /// threads of the network's inference (tract's matrix-multiply pool; results do not depend on it); more pays for large models only
        threads: usize = 1 => count(1, 64, ""),
    }
}

/// The `network` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "network",
        "Learned detector: an ONNX model (dense or yolact layout, run with tract) gives box, side, mask and F per hand; crops to the previous hands' ROI",
        build,
    )
    .input(FRAME.required("colour frames"))
    .input(PREVIOUS.optional("this node's previous output (wire with delay: 1) for the ROI crop"))
    .input(LANDMARKS.optional(
        "hands a landmark model found (mediapipe_hands): when wired, the node crops to them, gives each its mask and F, cut at the wrist, and keeps their sides and landmarks",
    ))
    .output(HANDS.output("one detection per hand found, left first; empty when none"))
    .params(NetworkConfig::specs())
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = NetworkConfig::from_params(p)?;
    let path = c.model.as_str();
    let (width, height) =
        parse_input_size(&c.input_size).map_err(|e| BuildError::param_error("input_size", e))?;
    let shipped = path.trim().is_empty();
    if shipped && SHIPPED_MODEL.is_none() {
        return Err(BuildError::param(
            "model",
            format!(
                "node \"{}\": this build ships no detector model; pass an ONNX model that follows the contract in README.md, 'The learned detector', with `model: \"path/to/detector.onnx\"` in the graph or `--set {}.model=PATH`",
                ctx.node_id, ctx.node_id
            ),
        ));
    }
    let cfg = DecodeConfig {
        score_threshold: c.score_threshold,
        nms_iou: c.nms_iou,
        max_hands: c.max_hands,
        min_relative_size: c.min_relative_size as f32,
        guided_sides: c.guided_sides,
    };
    let refuse = |param: &'static str, e: &dyn std::fmt::Display| {
        BuildError::param(param, format!("node \"{}\": {e}", ctx.node_id))
    };
    let model_path = ctx.resolve_path(path);
    let (name, bytes) = match SHIPPED_MODEL {
        Some(bytes) if shipped => (SHIPPED_MODEL_NAME.to_string(), std::borrow::Cow::Borrowed(bytes)),
        _ => {
            let bytes = read_model_file(&model_path).map_err(|e| refuse("model", &e))?;
            (model_path.display().to_string(), std::borrow::Cow::Owned(bytes))
        }
    };
    let calibration = match c.calibration.trim() {
        "none" => CalibrationSource::None,
        "" if shipped => CalibrationSource::Shipped,
        "" => CalibrationSource::Beside(model_path.clone()),
        file => CalibrationSource::File(ctx.resolve_path(file)),
    };
    let info = detector_info(&calibration, &name, &bytes).map_err(|e| refuse("calibration", &e))?;
    let model = NetworkModel::from_bytes(&name, &bytes, width, height)
        .map_err(|e| refuse("model", &e))?
        .with_threads(c.threads)
        .map_err(|e| refuse("threads", &e))?;
    let detector = NetworkDetector::new(model, cfg, c.roi_margin as f32);
    Ok(Box::new(NetworkNode {
        tracker: NetworkTracker::new(detector, c.keep_sides, c.search_every as u64),
        info: Arc::new(info),
        frames: 0,
        detections: 0,
        roi_frames: 0,
        seconds: 0.0,
    }))
}

struct NetworkNode {
    /// The detector with its tracking crop, whole-frame search and side memory.
    tracker: NetworkTracker,
    /// The model and its calibration, shared by every detection.
    info: Arc<DetectorInfo>,
    frames: u64,
    detections: u64,
    roi_frames: u64,
    seconds: f64,
}

impl Node for NetworkNode {
    fn process(
        &mut self,
        _: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let previous = inputs.get(PREVIOUS)?;
        let t = Instant::now();
        // Hands a landmark model found are taken as they are: their sides and crops come with them.
        let (mut hands, cropped) = match inputs.get(LANDMARKS)? {
            Some(guides) => {
                let (hands, roi) = self
                    .tracker
                    .detector()
                    .detect_guided(&frame.color, &frame.depth, guides)
                    .map_err(NodeError::from_error)?;
                (hands, roi.is_crop_of(frame.color.width(), frame.color.height()))
            }
            None => self
                .tracker
                .detect(&frame.color, &frame.depth, previous)
                .map_err(NodeError::from_error)?,
        };
        for h in &mut hands {
            h.detector = Some(self.info.clone());
        }
        self.seconds += t.elapsed().as_secs_f64();
        self.frames += 1;
        self.detections += hands.len() as u64;
        if cropped {
            self.roi_frames += 1;
        }
        outputs.put(
            HANDS,
            Hands {
                frame: frame.index,
                hands,
            },
        )?;
        Ok(Flow::Continue)
    }

    fn warnings(&self) -> u64 {
        self.tracker.detector().non_finite_frames()
    }

    fn summary(&self) -> Option<String> {
        let ms = if self.frames > 0 {
            1e3 * self.seconds / self.frames as f64
        } else {
            0.0
        };
        let calibration = match self.info.calibration {
            Some(c) => format!("calibrated: eps_2d {:.4}", c.eps_2d),
            None => "uncalibrated".to_string(),
        };
        let non_finite = match self.tracker.detector().non_finite_frames() {
            0 => String::new(),
            n => format!(
                "\nwarning: {n} frame(s) with NaN or infinite model outputs: no hands reported in them"
            ),
        };
        Some(format!(
            "{} detections in {} frames ({} on the ROI crop, {} whole-frame searches beside it), {ms:.1} ms per frame; {calibration}{non_finite}",
            self.detections,
            self.frames,
            self.roi_frames,
            self.tracker.searches()
        ))
    }
}
