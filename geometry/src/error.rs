//! The one error type of the geometry crate.
//! Every fallible call in camera, depth and raster returns it, naming the offending field or size.

use thiserror::Error;

/// Errors of the geometry crate. Each variant names what was wrong so that a node can forward it
/// with the frame and node name attached.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// An intrinsics field is out of range (non-finite, non-positive focal length, zero size).
    #[error("invalid camera intrinsics: {field} = {value} ({reason})")]
    InvalidIntrinsics {
        /// Field name (`fx`, `fy`, `cx`, `cy`, `width`, `height`).
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A buffer's length does not match `width × height`.
    #[error("image data has {got} elements, expected {width}×{height} = {expected}")]
    ImageDataLength {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
        /// `width × height`.
        expected: usize,
        /// Length of the data given.
        got: usize,
    },
    /// Two images (or an image and the intrinsics) that must have the same size do not.
    #[error("{what}: size {got_w}×{got_h}, expected {expected_w}×{expected_h}")]
    SizeMismatch {
        /// Which input had the wrong size.
        what: &'static str,
        /// Expected width in pixels.
        expected_w: u32,
        /// Expected height in pixels.
        expected_h: u32,
        /// Actual width in pixels.
        got_w: u32,
        /// Actual height in pixels.
        got_h: u32,
    },
    /// An attribute array is shorter than the mesh it is interpolated over.
    #[error("{what}: {got} values given, the mesh needs {expected}")]
    AttributeCount {
        /// Which attribute (vertex or triangle attribute).
        what: &'static str,
        /// Number needed (vertex or triangle count of the rendered mesh).
        expected: usize,
        /// Number given.
        got: usize,
    },
    /// The image is too large for the rasterizer's fixed-point coverage test.
    #[error("image {width}×{height} too large for the rasterizer (max {max} per side)")]
    ImageTooLarge {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Largest supported side in pixels.
        max: u32,
    },
    /// A numeric parameter is out of range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
}
