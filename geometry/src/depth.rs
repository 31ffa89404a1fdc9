//! Depth images to camera-frame points and per-pixel normals.
//! Used by `match` (back-projected pixels, the t_n normal filter) and by the synthetic source.

use glam::Vec3;

use crate::camera::Intrinsics;
use crate::error::GeometryError;
use crate::image::Image;

/// Metres per unit of the u16 depth images cameras and sharpy store: millimetres.
pub const METRES_PER_MM: f64 = 1e-3;

/// A depth in metres as the u16 millimetres depth images hold: rounded half up; 0 (missing) for
/// what is not positive, not a number, or beyond 65.535 m.
pub fn metres_to_mm(z: f32) -> u16 {
    // `as` saturates (and maps NaN and negatives to 0); the range check drops overflow.
    let mm = z * 1000.0 + 0.5;
    if mm < f32::from(u16::MAX) + 0.5 {
        mm as u16
    } else {
        0
    }
}

/// A depth sample type: how a pixel value converts to metres along the optical axis.
pub trait DepthValue: Copy {
    /// Depth in metres, or `None` for a missing measurement.
    fn metres(self) -> Option<f32>;
}

/// Millimetres, as cameras and PNG files store depth; 0 is missing.
impl DepthValue for u16 {
    fn metres(self) -> Option<f32> {
        (self != 0).then_some(f32::from(self) * METRES_PER_MM as f32)
    }
}

/// Metres, sharpy's internal depth; 0, negative and non-finite values are missing.
impl DepthValue for f32 {
    fn metres(self) -> Option<f32> {
        (self.is_finite() && self > 0.0).then_some(self)
    }
}

/// The median of the measured depths (mm) in the (2·`half` + 1)² window around pixel (x, y)
/// (a landmark's depth robust to a pixel off the hand's edge); `None` when none is measured.
pub fn window_median(depth: &Image<u16>, x: f32, y: f32, half: u32) -> Option<u16> {
    window_quantile(depth, x, y, half, 0.5)
}

/// The measured depth (mm) at rank ⌊q·n⌋ of the n measured ones in the (2·`half` + 1)² window
/// around pixel (x, y): q = 0.5 is the median, a small q the nearest surface there but for a
/// stray pixel; `None` when none is measured (or x, y or q is not finite).
pub fn window_quantile(depth: &Image<u16>, x: f32, y: f32, half: u32, q: f64) -> Option<u16> {
    if !(x.is_finite() && y.is_finite() && q.is_finite()) {
        return None;
    }
    let (cx, cy, r) = (x.floor() as i64, y.floor() as i64, half as i64);
    let mut values = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
    for py in (cy - r).max(0)..=cy + r {
        for px in (cx - r).max(0)..=cx + r {
            match depth.get(px.min(u32::MAX as i64) as u32, py.min(u32::MAX as i64) as u32) {
                Some(&d) if d > 0 => values.push(d),
                _ => {}
            }
        }
    }
    if values.is_empty() {
        return None;
    }
    let k = ((q.clamp(0.0, 1.0) * values.len() as f64) as usize).min(values.len() - 1);
    Some(*values.select_nth_unstable(k).1)
}

/// One valid back-projected pixel: its column, row and camera-frame point (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelPoint {
    /// Column.
    pub u: u32,
    /// Row.
    pub v: u32,
    /// Camera-frame point, metres.
    pub point: [f32; 3],
}

/// Back-projects a depth image to a point image: pixel (u, v) with depth z becomes
/// `((u − cx)·z/fx, (v − cy)·z/fy, z)`; missing pixels become `[NaN; 3]`.
///
/// Errors if the intrinsics are invalid or their size differs from the depth image's.
pub fn backproject<D: DepthValue>(
    depth: &Image<D>,
    intr: &Intrinsics,
) -> Result<Image<[f32; 3]>, GeometryError> {
    check(depth, intr)?;
    let (fx, fy) = (1.0 / intr.fx as f32, 1.0 / intr.fy as f32);
    let (cx, cy) = (intr.cx as f32, intr.cy as f32);
    Ok(Image::from_fn(
        depth.width(),
        depth.height(),
        |u, v| match depth.get(u, v).and_then(|d| d.metres()) {
            Some(z) => [(u as f32 - cx) * z * fx, (v as f32 - cy) * z * fy, z],
            None => [f32::NAN; 3],
        },
    ))
}

/// Back-projects only the valid pixels of a depth image, row-major, as a point list.
pub fn backproject_points<D: DepthValue>(
    depth: &Image<D>,
    intr: &Intrinsics,
) -> Result<Vec<PixelPoint>, GeometryError> {
    check(depth, intr)?;
    let (fx, fy) = (1.0 / intr.fx as f32, 1.0 / intr.fy as f32);
    let (cx, cy) = (intr.cx as f32, intr.cy as f32);
    Ok(depth
        .pixels()
        .filter_map(|(u, v, d)| {
            let z = d.metres()?;
            Some(PixelPoint {
                u,
                v,
                point: [(u as f32 - cx) * z * fx, (v as f32 - cy) * z * fy, z],
            })
        })
        .collect())
}

/// Per-pixel unit normals of a point image, as the reference code computes them:
/// `n = (P(u+1,v) − P(u−1,v)) × (P(u,v+1) − P(u,v−1))`, flipped to face the camera (n·P ≤ 0).
///
/// The normal is `[0; 3]` where a 4-neighbour is missing (non-finite), on the image border, at
/// the pixel itself missing, or where the cross product vanishes.
pub fn normals_from_points(points: &Image<[f32; 3]>) -> Image<[f32; 3]> {
    let (w, h) = points.size();
    let at = |u: u32, v: u32| {
        points
            .get(u, v)
            .map(|p| Vec3::from_array(*p))
            .filter(|p| p.is_finite())
    };
    Image::from_fn(w, h, |u, v| {
        if u == 0 || v == 0 || u + 1 >= w || v + 1 >= h {
            return [0.0; 3];
        }
        let (Some(c), Some(l), Some(r), Some(t), Some(b)) =
            (at(u, v), at(u - 1, v), at(u + 1, v), at(u, v - 1), at(u, v + 1))
        else {
            return [0.0; 3];
        };
        let n = (r - l).cross(b - t);
        let len = n.length();
        if len <= 0.0 || !len.is_finite() {
            return [0.0; 3];
        }
        // Orient towards the camera: the viewing ray to the pixel is +c.
        let n = if n.dot(c) > 0.0 { -n / len } else { n / len };
        n.to_array()
    })
}

fn check<D>(depth: &Image<D>, intr: &Intrinsics) -> Result<(), GeometryError> {
    intr.validate()?;
    depth.check_size("depth image vs intrinsics", intr.width, intr.height)
}

#[cfg(test)]
mod window_tests {
    use super::*;

    #[test]
    fn the_window_median_ignores_unmeasured_pixels() {
        let mut depth = Image::new(10, 10, 0u16);
        for (x, v) in [(4, 800), (5, 810), (6, 900)] {
            depth.set(x, 5, v);
        }
        assert_eq!(window_median(&depth, 5.2, 5.7, 2), Some(810));
        assert_eq!(window_median(&depth, 0.5, 0.5, 2), None);
        assert_eq!(window_median(&depth, f32::NAN, 0.5, 2), None);
        assert_eq!(window_quantile(&depth, 5.2, 5.7, 2, 0.0), Some(800));
        assert_eq!(window_quantile(&depth, 5.2, 5.7, 2, 1.0), Some(900));
    }
}
