//! The learned detector's inputs: the tracking crop around the previous frame's hands, the colour
//! crop resized to the network's input, and the RGB-D contract's depth plane of the same crop.
//!
//! training/crop.py and training/dataset.py are the same functions in the training recipe
//! (checked against their fixtures in `detection/tests/network_detector.rs`).

use super::decode::Roi;
use sharpy_geometry::Image;
use sharpy_geometry::depth::METRES_PER_MM;
use sharpy_messages::Hands;

/// The tracking crop for a network input of `input` = (W, H) px: the previous boxes' union grown
/// on each side by `margin` times the largest box's longer side, widened to the input's aspect
/// ratio and to at least the input's size, clipped to the frame; the full frame without previous
/// hands.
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
