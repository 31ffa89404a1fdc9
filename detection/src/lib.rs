//! sharpy's detectors as plain libraries (usable without the runtime): per frame, the hands with
//! box, side, mask M and correspondence image F (paper §3.1) that the tracking stages start from.
//!
//! - [`network`]: the learned detector, an ONNX model run with tract (the `network` feature): its
//!   model contract, the input crops, the decoding of its outputs and the side memory;
//! - [`oracle`]: detections read from a synthetic frame's ground truth, spoilt on demand the way a
//!   network errs, with [`occlusion`]'s mistakes that follow what is hidden;
//! - [`mediapipe`]: MediaPipe Hands' landmarks (`sharpy-landmarks`) as detections with a depth mask
//!   (the `network` feature);
//! - [`calibration`]: a learned detector's calibration for the uncertainty test.

#![warn(missing_docs)]

pub mod calibration;
#[cfg(feature = "network")]
pub mod mediapipe;
pub mod network;
pub mod occlusion;
pub mod oracle;
