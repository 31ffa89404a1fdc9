//! The `network` detector: a learned ONNX model run with tract finds each hand — box, left/right,
//! mask M — and regresses its correspondence image F from the colour image (paper §3.1).
//!
//! # The model contract
//!
//! - **Inputs**: an RGB model has one tensor, `image`, `[1, 3, H, W]` f32: RGB planes scaled to
//!   [0, 1] (`value / 255`), **no mean/std normalisation** (a model trained with ImageNet
//!   statistics must fold them into its first layer). An RGB-D model has a second one, `depth`,
//!   `[1, 1, H, W]` f32, the [`depth_plane`]: the registered depth of the same crop sampled at the
//!   nearest pixel, in metres relative to its median, (z − z̃) / 0.25 m clipped to [−4, 4], 0 where
//!   the sensor measured nothing. The node tells the two apart by the inputs' names. `W×H` is the
//!   node's `input_size`; the model may declare symbolic or fixed dimensions (fixed ones must equal
//!   `input_size`). The shapes are fixed before tract optimises the model, once, at build time.
//! - **Outputs**, layout chosen from the names (every dimension known once the input is fixed,
//!   all f32, extra outputs ignored):
//!   - `dense` (when an output is named `logits`): `logits` `[1, 3, Ho, Wo]` — background, left,
//!     right — and `correspondence` `[1, 3, Hc, Wc]` in [0, 1]. Both cover the whole input (any
//!     resolution; sampled bilinearly). Per side, the largest 4-connected component of pixels
//!     whose argmax is that side is the hand; its score is the mean softmax probability of the side
//!     over the component, its box the component's bounds.
//!   - `yolact` (when an output is named `loc`): `loc` `[1, P, 4]` (SSD offsets dx, dy, dw, dh),
//!     `conf` `[1, P, 3]` (logits of background, left, right), `mask_coeff` `[1, P, K]`, `proto`
//!     `[1, Hp, Wp, K]`, `priors` `[P, 4]` (cx, cy, w, h normalised to [0, 1]) and
//!     `correspondence` `[1, 3, Hc, Wc]`. Boxes decode with variances (0.1, 0.2):
//!     cx = pcx + dx·0.1·pw, cy = pcy + dy·0.1·ph, w = pw·e^(0.2·dw), h = ph·e^(0.2·dh), clipped
//!     to [0, 1]; softmax over `conf`; per class a score threshold (`score_threshold`, strict) and
//!     greedy NMS (suppress IoU > `nms_iou`); the `max_hands` best overall. Mask =
//!     sigmoid(proto · coeff) on the prototype grid, zero at cells whose centre lies outside the box.
//! - In both layouts the mask is sampled bilinearly at each frame pixel of the box and thresholded
//!   at 0.5; F is the correspondence map sampled there (clamped to [0, 1]), zero off the mask.
//!   Hands are listed left first.
//!
//! A model that breaks the contract is refused at build time with the tensor and the expected
//! shape named.
//!
//! # Tracking crop
//!
//! With the optional `previous` input wired from this node's own `hands` output (`delay: 1`),
//! a frame that follows one with hands is fed as the union of the previous boxes grown by
//! `roi_margin` times the largest box's longer side, widened to the input's aspect ratio, never
//! smaller than the input itself, clipped to the frame and resized to `input_size`; the first frame
//! and any frame after one without hands use the full frame. Outputs are mapped back to
//! full-frame coordinates. A margin relative to the hand keeps the hand's size in the network's
//! input the same at any distance and frame size (the network sees the hand at the scale it was
//! trained on, whatever the camera), and the floor at the input's size keeps the crop from being
//! magnified beyond anything the recipe trains on. The crop sees only where hands were: while it
//! holds fewer than `max_hands` hands, every `search_every` frames the node also runs the network
//! on the whole frame and adds the hands of a side the crop did not find that lie outside its
//! hands' boxes (a hand entering the view, or lost outside the crop), one extra pass per
//! `search_every` frames.
//!
//! # Sides
//!
//! With `keep_sides` (the default) the decoded hands pass through the node's [`SideMemory`]: a
//! tracked hand keeps its side and stays one hand until the network reads the other side for
//! long enough to outweigh what it read before.
//!
//! tract runs on `threads` threads (its own matrix-multiply pool; outputs are bit-identical for any
//! count). The default is 1: on 2 cores the pipeline's second worker runs refine beside the
//! network, and the recipe's small model gains nothing from the pool (`benches/network.rs`;
//! figures in training/README.md); a large model, such as a real Yolact export, does.
//!
//! # The shipped model
//!
//! `model: ""` (the default) means the model shipped in the binary, [`SHIPPED_MODEL`]
//! (`models/detector.onnx`, trained by `training/`, with its model card `models/detector.md`).
//! Without one, `model` must name a file.

use crate::detect::calibration::Calibration;
use sharpy_geometry::Image;
use sharpy_geometry::depth::METRES_PER_MM;
use sharpy_hand::Side;
use sharpy_messages::{BBox, Calibrated2d, DetectedHand, DetectorInfo, Frame, Hands};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::time::Instant;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const HANDS: Port<Hands> = Port::new("hands");
const LANDMARKS: Port<Hands> = Port::new("landmarks");
const PREVIOUS: Port<Hands> = Port::new("previous");

pub mod decode;
pub mod model;
pub mod sides;

use decode::{DecodeConfig, GuidedSides, Roi};
use model::{NetworkModel, RawOutputs};
pub use sides::SideMemory;

/// Default network input size, `WIDTHxHEIGHT`: the input of the training recipe's model (its
/// exported shape is fixed to it).
pub const DEFAULT_INPUT_SIZE: &str = "160x120";

/// Default margin of the tracking crop, as a fraction of the largest previous box's longer side:
/// the hand then fills about 70 % of the crop's width, inside the range of the recipe's
/// hand-centred crops (measured in training/README.md, "The tracking crop").
pub const DEFAULT_ROI_MARGIN: f64 = 0.2;

/// Default of `search_every`: half a second at 30 frames/s, one more network pass per 15 frames
/// while a hand is missing.
pub const DEFAULT_SEARCH_EVERY: usize = 15;

/// A hand the whole-frame search finds is a new one only if less than this share of its box lies
/// inside a box the crop already found (else it is that hand, or a patch of it, seen smaller).
const SEARCH_MAX_SHARE_INSIDE: f32 = 0.2;

/// The shipped detector (`models/detector.onnx`, `dense` layout, RGB-D, input
/// [`DEFAULT_INPUT_SIZE`]; its model card is `models/detector.md`), embedded in the binary.
/// `None` in a build without one, the `embedded-models` feature off (then `model` must name a
/// file).
#[cfg(feature = "embedded-models")]
pub const SHIPPED_MODEL: Option<&[u8]> = Some(include_bytes!("../../../../models/detector.onnx"));
/// `None` in a build without one, the `embedded-models` feature off (then `model` must name a
/// file).
#[cfg(not(feature = "embedded-models"))]
pub const SHIPPED_MODEL: Option<&[u8]> = None;

/// How errors name the shipped model.
pub const SHIPPED_MODEL_NAME: &str = "the shipped detector (models/detector.onnx)";

/// The shipped model's calibration (`models/detector.calibration.json`, written by
/// `examples/calibrate_detector.ron`), embedded beside it.
pub const SHIPPED_CALIBRATION: Option<&str> =
    Some(include_str!("../../../../models/detector.calibration.json"));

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
        min_relative_size: f64 = decode::DEFAULT_MIN_RELATIVE_SIZE => float(0.0, 1.0, ""),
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

/// Parses `WIDTHxHEIGHT` (each 8..=4096).
pub fn parse_input_size(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("{s:?} is not WIDTHxHEIGHT (for example {DEFAULT_INPUT_SIZE})");
    let (w, h) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if !(8..=4096).contains(&w) || !(8..=4096).contains(&h) {
        return Err(format!("{s:?}: width and height must lie in 8..=4096"));
    }
    Ok((w, h))
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = NetworkConfig::from_params(p)?;
    let path = c.model.as_str();
    let (width, height) = parse_input_size(&c.input_size).map_err(|m| BuildError::param("input_size", m))?;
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
    let model_path = ctx.resolve_path(path);
    let (name, bytes) = match SHIPPED_MODEL {
        Some(bytes) if shipped => (SHIPPED_MODEL_NAME.to_string(), std::borrow::Cow::Borrowed(bytes)),
        _ => {
            let bytes = model::read_model_file(&model_path)
                .map_err(|m| BuildError::param("model", format!("node \"{}\": {m}", ctx.node_id)))?;
            (model_path.display().to_string(), std::borrow::Cow::Owned(bytes))
        }
    };
    let info = detector_info(ctx, &c.calibration, shipped, &model_path, &name, &bytes)
        .map_err(|m| BuildError::param("calibration", format!("node \"{}\": {m}", ctx.node_id)))?;
    let model = NetworkModel::from_bytes(&name, &bytes, width, height)
        .map_err(|m| BuildError::param("model", format!("node \"{}\": {m}", ctx.node_id)))?
        .with_threads(c.threads)
        .map_err(|m| BuildError::param("threads", format!("node \"{}\": {m}", ctx.node_id)))?;
    Ok(Box::new(NetworkNode {
        detector: NetworkDetector::new(model, cfg, c.roi_margin as f32),
        info: std::sync::Arc::new(info),
        sides: c.keep_sides.then(SideMemory::new),
        search_every: c.search_every as u64,
        since_full_frame: 0,
        searches: 0,
        frames: 0,
        detections: 0,
        roi_frames: 0,
        seconds: 0.0,
    }))
}

/// The model's identity and its calibration: `calibration` as the parameter gives it (module
/// docs of [`Calibration`]), checked against the model's bytes.
fn detector_info(
    ctx: &BuildContext,
    calibration: &str,
    shipped: bool,
    model_path: &std::path::Path,
    name: &str,
    bytes: &[u8],
) -> Result<DetectorInfo, String> {
    let crc = crc32fast::hash(bytes);
    let calibration = calibration.trim();
    let found = match calibration {
        "none" => None,
        "" if shipped => SHIPPED_CALIBRATION
            .map(|text| {
                Calibration::parse("models/detector.calibration.json", text)
                    .map(|c| ("the shipped calibration".to_string(), c))
            })
            .transpose()?,
        "" => {
            let beside = Calibration::beside(model_path);
            beside
                .is_file()
                .then(|| Calibration::load(&beside).map(|c| (beside.display().to_string(), c)))
                .transpose()?
        }
        path => {
            let path = ctx.resolve_path(path);
            Some((path.display().to_string(), Calibration::load(&path)?))
        }
    };
    if let Some((file, c)) = &found {
        c.check_model(file, name, crc)?;
    }
    Ok(DetectorInfo {
        model: name.to_string(),
        model_crc32: crc,
        calibration: found.map(|(_, c)| Calibrated2d {
            eps_2d: c.eps_2d,
            tau_2d: c.measurement.tau_2d,
        }),
    })
}

/// The detector without the runtime: model, decoding settings and the ROI rule.
#[derive(Debug)]
pub struct NetworkDetector {
    model: NetworkModel,
    cfg: DecodeConfig,
    roi_margin: f32,
    /// Frames whose model outputs held NaN or ±∞ (reported with no hands).
    non_finite: std::sync::atomic::AtomicU64,
}

impl NetworkDetector {
    /// A detector from a loaded model.
    pub fn new(model: NetworkModel, cfg: DecodeConfig, roi_margin: f32) -> Self {
        NetworkDetector {
            model,
            cfg,
            roi_margin,
            non_finite: Default::default(),
        }
    }

    /// Frames so far whose model outputs were not all finite: [`Self::detect`] found no hands in
    /// them rather than decode NaN into masks and correspondences.
    pub fn non_finite_frames(&self) -> u64 {
        self.non_finite.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The same detector running inference on `threads` threads ([`NetworkModel::with_threads`]).
    pub fn with_threads(mut self, threads: usize) -> Result<Self, String> {
        self.model = self.model.with_threads(threads)?;
        Ok(self)
    }

    /// At most this many hands per frame.
    pub fn max_hands(&self) -> usize {
        self.cfg.max_hands
    }

    /// Threads inference runs on.
    pub fn threads(&self) -> usize {
        self.model.threads()
    }

    /// Loads `path` for `width × height` input (see [`NetworkModel::load`]).
    pub fn load(
        path: &std::path::Path,
        width: usize,
        height: usize,
        cfg: DecodeConfig,
        roi_margin: f32,
    ) -> Result<Self, String> {
        Ok(Self::new(
            NetworkModel::load(path, width, height)?,
            cfg,
            roi_margin,
        ))
    }

    /// The shipped model ([`SHIPPED_MODEL`]) at [`DEFAULT_INPUT_SIZE`]; `None` when this build has
    /// none.
    pub fn shipped(cfg: DecodeConfig, roi_margin: f32) -> Option<Result<Self, String>> {
        let bytes = SHIPPED_MODEL?;
        let load = || {
            let (w, h) = parse_input_size(DEFAULT_INPUT_SIZE)?;
            Ok(Self::new(
                NetworkModel::from_bytes(SHIPPED_MODEL_NAME, bytes, w, h)?,
                cfg,
                roi_margin,
            ))
        };
        Some(load())
    }

    /// The region fed to the network: the full frame without previous hands, else their boxes'
    /// union grown by `roi_margin` of the largest box's longer side, widened to the input's
    /// aspect ratio and to at least the input's size, clipped to the frame.
    pub fn roi(&self, frame_width: u32, frame_height: u32, previous: Option<&Hands>) -> Roi {
        let (iw, ih) = self.model.input_size();
        roi_for(
            frame_width,
            frame_height,
            previous,
            self.roi_margin,
            (iw as u32, ih as u32),
        )
    }

    /// Whether the model takes depth (the RGB-D contract).
    pub fn takes_depth(&self) -> bool {
        self.model.takes_depth()
    }

    /// Detects the hands in `color` (with its registered `depth` in mm, which only an RGB-D model
    /// reads), cropping to the ROI of `previous`. Returns the hands (full-frame coordinates, left
    /// first) and the region that was used.
    pub fn detect(
        &self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        previous: Option<&Hands>,
    ) -> Result<(Vec<DetectedHand>, Roi), String> {
        let (fw, fh) = color.size();
        let roi = self.roi(fw, fh, previous);
        let Some(out) = self.infer(color, depth, &roi)? else {
            return Ok((Vec::new(), roi));
        };
        let (instances, corr) = match &out {
            RawOutputs::Dense {
                logits,
                correspondence,
            } => {
                // Depth and the previous frame's sides tell a hand behind the other from a patch.
                let z = (depth.size() == color.size())
                    .then(|| sample_depth_m(depth, &roi, logits.width, logits.height));
                let had = |side| previous.is_some_and(|p| p.hands.iter().any(|h| h.side == side));
                let cues = decode::DenseCues {
                    depth: z.as_deref(),
                    tracked: [had(Side::Left), had(Side::Right)],
                };
                (decode::decode_dense(logits, &cues, &self.cfg), correspondence)
            }
            RawOutputs::Yolact { raw, correspondence } => {
                (decode::decode_yolact(raw, &self.cfg), correspondence)
            }
        };
        let hands: Vec<DetectedHand> = instances
            .iter()
            .filter_map(|i| decode::to_detected(i, corr, &roi, fw, fh))
            .collect();
        Ok((hands, roi))
    }

    /// The model's outputs on `roi` of the frame; `None` when they are not all finite (counted:
    /// no hand is better than a NaN hand).
    fn infer(
        &self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        roi: &Roi,
    ) -> Result<Option<RawOutputs>, String> {
        let (fw, fh) = color.size();
        let (iw, ih) = self.model.input_size();
        let input = crop_resize(color, roi, iw, ih);
        let plane = if self.model.takes_depth() {
            if depth.size() != color.size() {
                return Err(format!(
                    "the RGB-D detector needs depth registered to colour, but depth is {}x{} and colour {fw}x{fh}",
                    depth.width(),
                    depth.height()
                ));
            }
            Some(depth_plane(depth, roi, iw, ih))
        } else {
            None
        };
        let out = self.model.run(&input, plane.as_deref())?;
        if !out.is_finite() {
            self.non_finite.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return Ok(None);
        }
        Ok(Some(out))
    }

    /// The hands `guides` found (a landmark model's, with side, box and landmarks), given their
    /// mask and F by the network: it runs on the crop around the guides' boxes; each hand's mask
    /// is the network's probability of "hand" inside its box ([`decode::decode_guided`]; the
    /// yolact layout: the instance overlapping the box most), cut at the wrist (beyond it lies
    /// the forearm); side, score and landmarks stay the guide's. A guide the network gives no
    /// pixel passes on as it came.
    pub fn detect_guided(
        &self,
        color: &Image<[u8; 3]>,
        depth: &Image<u16>,
        guides: &Hands,
    ) -> Result<(Vec<DetectedHand>, Roi), String> {
        let (fw, fh) = color.size();
        let roi = self.roi(fw, fh, Some(guides));
        if guides.hands.is_empty() {
            return Ok((Vec::new(), roi));
        }
        let Some(out) = self.infer(color, depth, &roi)? else {
            return Ok((guides.hands.clone(), roi));
        };
        let unit = |b: &BBox| {
            [
                (b.x0 as f32 - roi.x0) / roi.width,
                (b.y0 as f32 - roi.y0) / roi.height,
                (b.x1 as f32 - roi.x0) / roi.width,
                (b.y1 as f32 - roi.y0) / roi.height,
            ]
        };
        let mut gs: Vec<decode::Guide> = guides
            .hands
            .iter()
            .map(|h| decode::Guide {
                side: h.side,
                score: h.score,
                bbox: unit(&h.bbox),
            })
            .collect();
        let (instances, corr): (Vec<Option<decode::Instance>>, _) = match &out {
            RawOutputs::Dense {
                logits,
                correspondence,
            } => {
                if self.cfg.guided_sides == GuidedSides::Fused {
                    let shares = decode::left_shares(logits, &gs);
                    decode::fuse_sides(&mut gs, &shares);
                }
                (
                    decode::decode_guided(logits, &gs).into_iter().map(Some).collect(),
                    correspondence,
                )
            }
            RawOutputs::Yolact { raw, correspondence } => {
                let found = decode::decode_yolact(raw, &self.cfg);
                let per_guide = gs
                    .iter()
                    .map(|g| {
                        found
                            .iter()
                            .map(|i| (decode::iou(&i.bbox, &g.bbox), i))
                            .filter(|(o, _)| *o > 0.0)
                            .max_by(|a, b| a.0.total_cmp(&b.0))
                            .map(|(_, i)| decode::Instance {
                                side: g.side,
                                score: g.score,
                                bbox: g.bbox,
                                mask: i.mask.clone(),
                            })
                    })
                    .collect();
                (per_guide, correspondence)
            }
        };
        let hands = guides
            .hands
            .iter()
            .zip(&instances)
            .map(|(guide, inst)| {
                let Some(mut hand) = inst
                    .as_ref()
                    .and_then(|i| decode::to_detected(i, corr, &roi, fw, fh))
                else {
                    return guide.clone();
                };
                if let Some(l) = &guide.landmarks {
                    cut_at_wrist(&mut hand, l);
                }
                hand.landmarks = guide.landmarks;
                hand
            })
            .collect();
        Ok((hands, roi))
    }
}

/// Clears the mask and F of `hand` beyond its wrist (the forearm's side of the wrist line).
fn cut_at_wrist(hand: &mut DetectedHand, landmarks: &sharpy_messages::Landmarks2d) {
    let b = hand.bbox;
    for y in 0..b.height() {
        for x in 0..b.width() {
            let (fx, fy) = ((b.x0 + x) as f32 + 0.5, (b.y0 + y) as f32 + 0.5);
            if !landmarks.on_hand_side(fx, fy) {
                hand.mask.set(x, y, 0);
                hand.correspondence.set(x, y, [0.0; 3]);
            }
        }
    }
}

/// The ROI rule of [`NetworkDetector::roi`] for a network input of `input` = (W, H) px: the
/// previous boxes' union grown on each side by `margin` times the largest box's longer side.
pub fn roi_for(
    frame_width: u32,
    frame_height: u32,
    previous: Option<&Hands>,
    margin: f32,
    input: (u32, u32),
) -> Roi {
    let full = Roi {
        x0: 0.0,
        y0: 0.0,
        width: frame_width as f32,
        height: frame_height as f32,
    };
    let Some(prev) = previous.filter(|h| !h.hands.is_empty()) else {
        return full;
    };
    let mut b = prev.hands[0].bbox;
    for h in &prev.hands[1..] {
        b.x0 = b.x0.min(h.bbox.x0);
        b.y0 = b.y0.min(h.bbox.y0);
        b.x1 = b.x1.max(h.bbox.x1);
        b.y1 = b.y1.max(h.bbox.y1);
    }
    let hand = prev
        .hands
        .iter()
        .map(|h| h.bbox.width().max(h.bbox.height()))
        .max()
        .unwrap_or(0);
    let pad = (margin.max(0.0) * hand as f32).round().min(u32::MAX as f32) as u32;
    let b = b.padded(pad, frame_width, frame_height);
    let (mut w, mut h) = (b.width() as f32, b.height() as f32);
    if w <= 0.0 || h <= 0.0 || input.0 == 0 || input.1 == 0 {
        return full;
    }
    let aspect = input.0 as f32 / input.1 as f32;
    if w / h < aspect {
        w = h * aspect;
    } else {
        h = w / aspect;
    }
    // A crop smaller than the input would be magnified, which the recipe's crops never are.
    if w < input.0 as f32 {
        (w, h) = (input.0 as f32, input.1 as f32);
    }
    let (w, h) = (
        w.min(frame_width as f32).ceil(),
        h.min(frame_height as f32).ceil(),
    );
    let place = |lo: u32, hi: u32, size: f32, max: u32| {
        let c = (lo + hi) as f32 / 2.0;
        (c - size / 2.0).floor().clamp(0.0, (max as f32 - size).max(0.0))
    };
    Roi {
        x0: place(b.x0, b.x1, w, frame_width),
        y0: place(b.y0, b.y1, h, frame_height),
        width: w.min(frame_width as f32),
        height: h.min(frame_height as f32),
    }
}

/// The `roi` of `color` resized bilinearly to `width × height`, as [3, H, W] planes in [0, 1].
pub fn crop_resize(color: &Image<[u8; 3]>, roi: &Roi, width: usize, height: usize) -> Vec<f32> {
    let (fw, fh) = color.size();
    let mut out = vec![0f32; 3 * width * height];
    if fw == 0 || fh == 0 {
        return out;
    }
    let px = |x: u32, y: u32| color.get(x, y).copied().unwrap_or([0; 3]);
    for j in 0..height {
        let sy = (roi.y0 + (j as f32 + 0.5) * roi.height / height as f32 - 0.5).clamp(0.0, (fh - 1) as f32);
        // sy, sx ≥ 0: truncation is the floor (no libm call).
        let y0 = sy as u32;
        let ay = sy - y0 as f32;
        let y1 = (y0 + 1).min(fh - 1);
        for i in 0..width {
            let sx = (roi.x0 + (i as f32 + 0.5) * roi.width / width as f32 - 0.5).clamp(0.0, (fw - 1) as f32);
            let x0 = sx as u32;
            let ax = sx - x0 as f32;
            let x1 = (x0 + 1).min(fw - 1);
            let (a, b, c, d) = (px(x0, y0), px(x1, y0), px(x0, y1), px(x1, y1));
            for k in 0..3 {
                let top = a[k] as f32 * (1.0 - ax) + b[k] as f32 * ax;
                let bottom = c[k] as f32 * (1.0 - ax) + d[k] as f32 * ax;
                out[(k * height + j) * width + i] = (top * (1.0 - ay) + bottom * ay) / 255.0;
            }
        }
    }
    out
}

/// Scale of the RGB-D contract's depth plane: one unit is this many metres.
pub const DEPTH_PLANE_SCALE_M: f32 = 0.25;
/// The depth plane is clipped to ± this.
pub const DEPTH_PLANE_CLIP: f32 = 4.0;

/// The RGB-D contract's `depth` input: `depth` (mm, 0 = no measurement) over `roi`, sampled at
/// the nearest pixel ([`sample_depth_m`]) to `width × height`, as (z − z̃) /
/// [`DEPTH_PLANE_SCALE_M`] clipped to ±[`DEPTH_PLANE_CLIP`], z in metres, z̃ the upper median
/// (element n / 2 of the n sorted values) of the measured samples; 0 where nothing was measured.
/// Relative depth keeps the input independent of how far away the scene is.
/// training/dataset.py's `depth_plane` is the same function.
pub fn depth_plane(depth: &Image<u16>, roi: &Roi, width: usize, height: usize) -> Vec<f32> {
    let mut out = sample_depth_m(depth, roi, width, height);
    let mut measured: Vec<f32> = out.iter().copied().filter(|&z| z > 0.0).collect();
    if measured.is_empty() {
        return out;
    }
    let mid = measured.len() / 2;
    let median = *measured.select_nth_unstable_by(mid, f32::total_cmp).1;
    for v in out.iter_mut().filter(|v| **v > 0.0) {
        *v = ((*v - median) / DEPTH_PLANE_SCALE_M).clamp(-DEPTH_PLANE_CLIP, DEPTH_PLANE_CLIP);
    }
    out
}

/// `depth` (mm, 0 = no measurement) over `roi` at `width × height` cells, in metres (0 where
/// nothing was measured), row-major: each cell takes the frame pixel at the floor of its centre's
/// position, clamped to the frame (nearest neighbour: depth is never blended across an edge).
pub fn sample_depth_m(depth: &Image<u16>, roi: &Roi, width: usize, height: usize) -> Vec<f32> {
    let (fw, fh) = depth.size();
    let mut out = vec![0f32; width * height];
    if fw == 0 || fh == 0 {
        return out;
    }
    let (sx, sy) = (roi.width as f64 / width as f64, roi.height as f64 / height as f64);
    let xs: Vec<u32> = (0..width)
        .map(|i| (((i as f64 + 0.5) * sx + roi.x0 as f64).floor().max(0.0) as u32).min(fw - 1))
        .collect();
    for j in 0..height {
        let y = (((j as f64 + 0.5) * sy + roi.y0 as f64).floor().max(0.0) as u32).min(fh - 1);
        for (i, &x) in xs.iter().enumerate() {
            let mm = depth.get(x, y).copied().unwrap_or(0);
            out[j * width + i] = f32::from(mm) * METRES_PER_MM as f32;
        }
    }
    out
}

struct NetworkNode {
    detector: NetworkDetector,
    /// The model and its calibration, shared by every detection.
    info: std::sync::Arc<DetectorInfo>,
    /// `keep_sides`: the side belief of the hands of the previous frame.
    sides: Option<SideMemory>,
    /// `search_every` (0 = never).
    search_every: u64,
    /// Frames since the network last saw the whole frame.
    since_full_frame: u64,
    /// Whole-frame searches run beside the crop.
    searches: u64,
    frames: u64,
    detections: u64,
    roi_frames: u64,
    seconds: f64,
}

impl NetworkNode {
    /// The hands of `frame` the node finds on its own: on the crop around `previous`, with a
    /// whole-frame search now and then, their sides kept by the side memory. Also whether the
    /// network saw a crop rather than the whole frame.
    fn detect_tracked(
        &mut self,
        _: &FrameContext,
        frame: &Frame,
        previous: Option<&Hands>,
    ) -> Result<(Vec<DetectedHand>, bool), NodeError> {
        let detect = |previous: Option<&Hands>| {
            self.detector
                .detect(&frame.color, &frame.depth, previous)
                .map_err(NodeError::from)
        };
        let (mut hands, roi) = detect(previous)?;
        let cropped = is_crop(&roi, frame);
        self.since_full_frame = if cropped { self.since_full_frame + 1 } else { 0 };
        // The crop only sees where hands were: a hand entering the view, or lost outside the
        // crop, is found by looking at the whole frame now and then.
        if self.search_every > 0
            && self.since_full_frame >= self.search_every
            && hands.len() < self.detector.max_hands()
        {
            self.since_full_frame = 0;
            self.searches += 1;
            let (found, _) = detect(None)?;
            let new: Vec<DetectedHand> = found
                .into_iter()
                .filter(|f| {
                    hands
                        .iter()
                        .all(|h| h.side != f.side && f.bbox.share_inside(&h.bbox) < SEARCH_MAX_SHARE_INSIDE)
                })
                .collect();
            hands.extend(new);
            hands.sort_by_key(|h| h.side);
            hands.truncate(self.detector.max_hands());
        }
        if let Some(sides) = &mut self.sides {
            sides.apply(&mut hands);
        }
        Ok((hands, cropped))
    }
}

/// Whether the network saw `roi`, a part of the frame, rather than all of it.
fn is_crop(roi: &Roi, frame: &Frame) -> bool {
    roi.width < frame.color.width() as f32 || roi.height < frame.color.height() as f32
}

impl Node for NetworkNode {
    fn process(
        &mut self,
        ctx: &FrameContext,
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
                    .detector
                    .detect_guided(&frame.color, &frame.depth, guides)
                    .map_err(NodeError::from)?;
                (hands, is_crop(&roi, frame))
            }
            None => self.detect_tracked(ctx, frame, previous)?,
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
            "hands",
            Hands {
                frame: frame.index,
                hands,
            },
        )?;
        Ok(Flow::Continue)
    }

    fn warnings(&self) -> u64 {
        self.detector.non_finite_frames()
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
        let non_finite = match self.detector.non_finite_frames() {
            0 => String::new(),
            n => format!(
                "\nwarning: {n} frame(s) with NaN or infinite model outputs: no hands reported in them"
            ),
        };
        Some(format!(
            "{} detections in {} frames ({} on the ROI crop, {} whole-frame searches beside it), {ms:.1} ms per frame; {calibration}{non_finite}",
            self.detections, self.frames, self.roi_frames, self.searches
        ))
    }
}
