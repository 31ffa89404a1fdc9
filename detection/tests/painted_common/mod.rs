//! Painted scenes and detections for the detector's tests and the `network` node's
//! (`nodes/tests/network_node.rs` includes this file with `#[path]`): the tiny ONNX fixtures,
//! images of coloured rectangles, and hands that fill a box.
#![allow(dead_code)]

use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{BBox, DetectedHand};
use std::path::{Path, PathBuf};

/// A fixture of the detector crate's tests (from either crate: `../detection` is this one too).
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../detection/tests/fixtures")
        .join(name)
}

/// A grey 320×240 image with filled axis-aligned rectangles of pure colours.
pub fn painted(rects: &[(BBox, [u8; 3])]) -> Image<[u8; 3]> {
    Image::from_fn(320, 240, |x, y| {
        rects
            .iter()
            .find(|(b, _)| b.contains(x, y))
            .map_or([50, 50, 50], |r| r.1)
    })
}

/// Whether each edge of `a` lies within `tol` pixels of `b`'s.
pub fn close(a: BBox, b: BBox, tol: u32) -> bool {
    a.x0.abs_diff(b.x0) <= tol
        && a.y0.abs_diff(b.y0) <= tol
        && a.x1.abs_diff(b.x1) <= tol
        && a.y1.abs_diff(b.y1) <= tol
}

/// A detection of `side` whose mask fills `b` (F = 0.5 everywhere).
pub fn filled(side: Side, b: BBox) -> DetectedHand {
    DetectedHand {
        side,
        score: 0.9,
        bbox: b,
        mask: Image::new(b.width(), b.height(), 255),
        correspondence: Image::new(b.width(), b.height(), [0.5; 3]),
        detector: None,
        landmarks: None,
    }
}

/// A box from its corners.
pub fn bbox(x0: u32, y0: u32, x1: u32, y1: u32) -> BBox {
    BBox { x0, y0, x1, y1 }
}
