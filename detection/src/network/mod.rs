//! The learned detector: an ONNX model run with tract finds each hand — box, left/right, mask M —
//! and regresses its correspondence image F from the colour image (paper §3.1).
//!
//! The model and its inference need the `network` feature (tract); the input crops ([`roi_for`],
//! [`crop_resize`], [`depth_plane`]), the [`decode`]-ing and the [`SideMemory`] do not. The
//! `network` node of `sharpy-nodes` runs a `NetworkTracker`; the parameters named here are its.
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

#[cfg(feature = "network")]
use crate::calibration::CalibrationError;

pub mod decode;
#[cfg(feature = "network")]
mod detector;
mod input;
#[cfg(feature = "network")]
pub mod model;
pub mod sides;

#[cfg(feature = "network")]
pub use detector::{CalibrationSource, NetworkDetector, NetworkTracker, detector_info};
pub use input::{DEPTH_PLANE_CLIP, DEPTH_PLANE_SCALE_M, crop_resize, depth_plane, roi_for, sample_depth_m};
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

/// The shipped detector (`models/detector.onnx`, `dense` layout, RGB-D, input
/// [`DEFAULT_INPUT_SIZE`]; its model card is `models/detector.md`), embedded in the binary.
/// `None` in a build without one, the `embedded-models` feature off (then `model` must name a
/// file).
#[cfg(all(feature = "network", feature = "embedded-models"))]
pub const SHIPPED_MODEL: Option<&[u8]> = Some(include_bytes!("../../../models/detector.onnx"));
/// `None` in a build without one, the `embedded-models` feature off (then `model` must name a
/// file).
#[cfg(all(feature = "network", not(feature = "embedded-models")))]
pub const SHIPPED_MODEL: Option<&[u8]> = None;

/// How errors name the shipped model.
pub const SHIPPED_MODEL_NAME: &str = "the shipped detector (models/detector.onnx)";

/// The shipped model's calibration (`models/detector.calibration.json`, written by
/// `examples/calibrate_detector.ron`), embedded beside it.
#[cfg(feature = "network")]
pub const SHIPPED_CALIBRATION: Option<&str> = Some(include_str!("../../../models/detector.calibration.json"));

/// Why the learned detector cannot be set up or cannot run on a frame.
#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    /// An input size that is not `WIDTHxHEIGHT`.
    #[error("{text:?} is not WIDTHxHEIGHT (for example {DEFAULT_INPUT_SIZE})")]
    NotASize {
        /// The text given.
        text: String,
    },
    /// An input size outside 8..=4096 px.
    #[error("{text:?}: width and height must lie in 8..=4096")]
    SizeOutOfRange {
        /// The text given.
        text: String,
    },
    /// The model cannot be loaded or run.
    #[cfg(feature = "network")]
    #[error(transparent)]
    Model(#[from] model::ModelError),
    /// The calibration cannot be used with the model.
    #[cfg(feature = "network")]
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// An RGB-D model was given a frame whose depth is not registered to its colour.
    #[error(
        "the RGB-D detector needs depth registered to colour, but depth is {depth_width}x{depth_height} and colour {color_width}x{color_height}"
    )]
    DepthNotRegistered {
        /// Depth image width (px).
        depth_width: u32,
        /// Depth image height (px).
        depth_height: u32,
        /// Colour image width (px).
        color_width: u32,
        /// Colour image height (px).
        color_height: u32,
    },
}

/// Parses `WIDTHxHEIGHT` (each 8..=4096).
pub fn parse_input_size(s: &str) -> Result<(usize, usize), NetworkError> {
    let bad = || NetworkError::NotASize { text: s.to_string() };
    let (w, h) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if !(8..=4096).contains(&w) || !(8..=4096).contains(&h) {
        return Err(NetworkError::SizeOutOfRange { text: s.to_string() });
    }
    Ok((w, h))
}
