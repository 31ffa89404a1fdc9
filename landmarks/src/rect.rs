//! The rotated regions MediaPipe Hands works in: a palm's or a hand's region of interest, and the
//! warp that samples such a region of the colour image into a model's input tensor.

use sharpy_geometry::Image;

/// A rotated rectangle in pixel coordinates of the full image (MediaPipe's `NormalizedRect`,
/// kept in pixels so that a square region is square): centre, side lengths along its own axes,
/// and the rotation that turns the image's axes onto the rectangle's (radians, counter-clockwise
/// on screen is negative because y points down — the same sign MediaPipe uses).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotatedRect {
    /// Centre column, pixels.
    pub cx: f32,
    /// Centre row, pixels.
    pub cy: f32,
    /// Extent along the rectangle's own x axis, pixels.
    pub width: f32,
    /// Extent along the rectangle's own y axis, pixels.
    pub height: f32,
    /// Rotation, radians.
    pub rotation: f32,
}

/// `angle` wrapped into [−π, π) (MediaPipe's `NormalizeRadians`).
pub fn normalize_radians(angle: f32) -> f32 {
    use std::f32::consts::PI;
    angle - 2.0 * PI * ((angle + PI) / (2.0 * PI)).floor()
}

/// The rotation that brings the vector from `from` to `to` to point up in the region (MediaPipe's
/// `ComputeRotation` with a target angle of 90°): wrist → middle finger is "up" in every crop.
pub fn rotation_up(from: [f32; 2], to: [f32; 2]) -> f32 {
    normalize_radians(std::f32::consts::FRAC_PI_2 - (-(to[1] - from[1])).atan2(to[0] - from[0]))
}

impl RotatedRect {
    /// A point given in the rectangle's unit square (0..1 along each of its axes, (0.5, 0.5) the
    /// centre) in image pixels (MediaPipe's `LandmarkProjectionCalculator`).
    pub fn to_image(&self, u: f32, v: f32) -> [f32; 2] {
        let (x, y) = ((u - 0.5) * self.width, (v - 0.5) * self.height);
        let (sin, cos) = self.rotation.sin_cos();
        [cos * x - sin * y + self.cx, sin * x + cos * y + self.cy]
    }

    /// Shifted by (`shift_x`, `shift_y`) of its own size along its own axes, squared to its longer
    /// side and scaled (MediaPipe's `RectTransformationCalculator` with `square_long`).
    pub fn transformed(&self, scale: f32, shift_x: f32, shift_y: f32) -> RotatedRect {
        let (sin, cos) = self.rotation.sin_cos();
        let (dx, dy) = (self.width * shift_x, self.height * shift_y);
        let side = self.width.max(self.height) * scale;
        RotatedRect {
            cx: self.cx + cos * dx - sin * dy,
            cy: self.cy + sin * dx + cos * dy,
            width: side,
            height: side,
            rotation: self.rotation,
        }
    }

    /// Intersection over union of the axis-aligned boxes of the two rectangles' unrotated extents
    /// (what MediaPipe's `AssociationNormRectCalculator` compares: rotation ignored).
    pub fn iou_unrotated(&self, other: &RotatedRect) -> f32 {
        let extent = |r: &RotatedRect| {
            [
                r.cx - r.width / 2.0,
                r.cy - r.height / 2.0,
                r.cx + r.width / 2.0,
                r.cy + r.height / 2.0,
            ]
        };
        box_iou(extent(self), extent(other))
    }

    /// Whether every field is a finite number and the sides are positive.
    pub fn is_valid(&self) -> bool {
        [self.cx, self.cy, self.width, self.height, self.rotation]
            .iter()
            .all(|v| v.is_finite())
            && self.width > 0.0
            && self.height > 0.0
    }
}

/// Intersection over union of two boxes (x0, y0, x1, y1); 0 when either is empty.
pub fn box_iou(a: [f32; 4], b: [f32; 4]) -> f32 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |r: [f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// What a warp puts where the region leaves the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// Zeros (the palm detector's letterbox).
    Zero,
    /// The nearest edge pixel (the landmark model's crops).
    Replicate,
}

/// Samples `region` of `image` into a `size × size` RGB tensor, NHWC, values in [0, 1], bilinearly
/// (MediaPipe's `ImageToTensorCalculator`: the region's corners map onto the tensor's corners).
/// `out` is resized to `size · size · 3`.
pub fn warp_to_tensor(
    image: &Image<[u8; 3]>,
    region: &RotatedRect,
    size: usize,
    border: Border,
    out: &mut Vec<f32>,
) {
    out.clear();
    out.resize(size * size * 3, 0.0);
    let (w, h) = (image.width() as i64, image.height() as i64);
    if w == 0 || h == 0 {
        return;
    }
    let data = image.data();
    let (sin, cos) = region.rotation.sin_cos();
    // Tensor pixel (i, j) at corner coordinates maps to the region's point (i/size, j/size).
    let (sx, sy) = (region.width / size as f32, region.height / size as f32);
    let origin = region.to_image(0.0, 0.0);
    let fetch = |x: i64, y: i64| -> Option<[u8; 3]> {
        match border {
            Border::Zero if x < 0 || y < 0 || x >= w || y >= h => None,
            _ => Some(data[(y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize]),
        }
    };
    let (wu, hu) = (w as usize, h as usize);
    for (j, row) in out.chunks_exact_mut(size * 3).enumerate() {
        for (i, px) in row.chunks_exact_mut(3).enumerate() {
            let (u, v) = (i as f32 * sx, j as f32 * sy);
            let x = origin[0] + cos * u - sin * v;
            let y = origin[1] + sin * u + cos * v;
            // floor() by hand: it is a library call on baseline x86_64.
            let (x0, y0) = (floor_to_i64(x), floor_to_i64(y));
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let weights = [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy];
            let mut acc = [0.0f32; 3];
            if x0 >= 0 && y0 >= 0 && (x0 as usize) + 1 < wu && (y0 as usize) + 1 < hu {
                // Inside the image: the four neighbours are there. A zero weight adds +0.0, so
                // the sums are those of the border path, which skips it.
                let top = y0 as usize * wu + x0 as usize;
                acc = interior_sample(data, top, top + wu, weights);
            } else {
                for ((dx, dy), weight) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().zip(weights) {
                    if weight == 0.0 {
                        continue;
                    }
                    if let Some(p) = fetch(x0 + dx, y0 + dy) {
                        for c in 0..3 {
                            acc[c] += weight * p[c] as f32;
                        }
                    }
                }
            }
            for (o, a) in px.iter_mut().zip(acc) {
                *o = a / 255.0;
            }
        }
    }
}

/// The bilinear sum of the pixels `top`, `top + 1`, `below` and `below + 1` (indices into
/// `data`, all in it) with `weights`, in that order: w₀·p₀ + w₁·p₁ + w₂·p₂ + w₃·p₃.
fn interior_sample(data: &[[u8; 3]], top: usize, below: usize, weights: [f32; 4]) -> [f32; 3] {
    #[cfg(target_arch = "x86_64")]
    if below + 2 < data.len() {
        // SAFETY: SSE2 is part of the x86_64 baseline, so every x86_64 CPU runs it.
        return unsafe { interior_sample_sse2(data.as_flattened(), top, below, weights) };
    }
    let (t, b) = (&data[top..top + 2], &data[below..below + 2]);
    let mut acc = [0.0f32; 3];
    for c in 0..3 {
        acc[c] = weights[0] * t[0][c] as f32;
        acc[c] += weights[1] * t[1][c] as f32;
        acc[c] += weights[2] * b[0][c] as f32;
        acc[c] += weights[3] * b[1][c] as f32;
    }
    acc
}

/// [`interior_sample`] with SSE2 (baseline on x86_64) over the image's bytes: a pixel's three
/// channels in one register, read as 4 bytes (the fourth, the next pixel's, is ignored: the caller
/// leaves one pixel to spare after `below + 1`). The same multiplies and adds in the same order as
/// the scalar sum, so the same values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
fn interior_sample_sse2(bytes: &[u8], top: usize, below: usize, weights: [f32; 4]) -> [f32; 3] {
    use std::arch::x86_64::*;
    let lanes = |pixel: usize| {
        let b = &bytes[3 * pixel..3 * pixel + 4];
        let word = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let z = _mm_setzero_si128();
        _mm_cvtepi32_ps(_mm_unpacklo_epi16(
            _mm_unpacklo_epi8(_mm_cvtsi32_si128(word), z),
            z,
        ))
    };
    let mut acc = _mm_mul_ps(_mm_set1_ps(weights[0]), lanes(top));
    acc = _mm_add_ps(acc, _mm_mul_ps(_mm_set1_ps(weights[1]), lanes(top + 1)));
    acc = _mm_add_ps(acc, _mm_mul_ps(_mm_set1_ps(weights[2]), lanes(below)));
    acc = _mm_add_ps(acc, _mm_mul_ps(_mm_set1_ps(weights[3]), lanes(below + 1)));
    [
        _mm_cvtss_f32(acc),
        _mm_cvtss_f32(_mm_shuffle_ps::<0x55>(acc, acc)),
        _mm_cvtss_f32(_mm_shuffle_ps::<0xAA>(acc, acc)),
    ]
}

/// ⌊x⌋ of a finite pixel coordinate (|x| < 2²⁴, where f32 holds every integer).
fn floor_to_i64(x: f32) -> i64 {
    let t = x as i64;
    if (t as f32) > x { t - 1 } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unit_square_maps_onto_the_rotated_rectangle() {
        let r = RotatedRect {
            cx: 100.0,
            cy: 50.0,
            width: 40.0,
            height: 20.0,
            rotation: std::f32::consts::FRAC_PI_2,
        };
        // A quarter turn: the rectangle's x axis points down the image, its y axis to the left.
        for ((u, v), want) in [
            ((0.5, 0.5), [100.0, 50.0]),
            ((1.0, 0.5), [100.0, 70.0]),
            ((0.5, 1.0), [90.0, 50.0]),
        ] {
            let p = r.to_image(u, v);
            assert!(
                (p[0] - want[0]).abs() < 1e-4 && (p[1] - want[1]).abs() < 1e-4,
                "{p:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn rotation_up_is_zero_for_a_hand_pointing_up() {
        // Wrist below the middle finger (y grows downwards): already upright.
        assert!(rotation_up([10.0, 20.0], [10.0, 5.0]).abs() < 1e-6);
        // Fingers to the right: the crop turns by −90° so that they point up in it.
        let r = rotation_up([0.0, 0.0], [10.0, 0.0]);
        assert!((r - std::f32::consts::FRAC_PI_2).abs() < 1e-6, "{r}");
    }

    #[test]
    fn a_shift_along_a_rotated_rect_follows_its_axes() {
        let r = RotatedRect {
            cx: 0.0,
            cy: 0.0,
            width: 10.0,
            height: 20.0,
            rotation: std::f32::consts::FRAC_PI_2,
        };
        let t = r.transformed(2.0, 0.0, -0.5);
        // −0.5 of the height along the rect's own y axis, which a quarter turn points along −x.
        assert!((t.cx - 10.0).abs() < 1e-5 && t.cy.abs() < 1e-5, "{t:?}");
        assert_eq!((t.width, t.height), (40.0, 40.0));
    }

    #[test]
    fn the_warp_of_an_axis_aligned_region_copies_pixels() {
        let image = Image::from_fn(8, 8, |x, y| [(x * 30) as u8, (y * 30) as u8, 7]);
        let region = RotatedRect {
            cx: 4.0,
            cy: 4.0,
            width: 8.0,
            height: 8.0,
            rotation: 0.0,
        };
        let mut out = Vec::new();
        warp_to_tensor(&image, &region, 8, Border::Zero, &mut out);
        // Tensor pixel (3, 5) samples image point (3, 5).
        let at = (5 * 8 + 3) * 3;
        assert!((out[at] - 90.0 / 255.0).abs() < 1e-6 && (out[at + 1] - 150.0 / 255.0).abs() < 1e-6);
    }

    /// The bilinear sample of the definition, one neighbour at a time with the border rule.
    fn sample(image: &Image<[u8; 3]>, x: f32, y: f32, border: Border) -> [f32; 3] {
        let (w, h) = (image.width() as i64, image.height() as i64);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let mut acc = [0.0f32; 3];
        for (dx, dy, weight) in [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ] {
            let (px, py) = (x0 as i64 + dx, y0 as i64 + dy);
            let outside = px < 0 || py < 0 || px >= w || py >= h;
            if weight == 0.0 || (outside && border == Border::Zero) {
                continue;
            }
            let p = image.data()[(py.clamp(0, h - 1) * w + px.clamp(0, w - 1)) as usize];
            for c in 0..3 {
                acc[c] += weight * p[c] as f32;
            }
        }
        acc.map(|a| a / 255.0)
    }

    #[test]
    fn the_warp_of_a_turned_region_across_the_border_is_the_bilinear_sample_of_each_point() {
        let image = Image::from_fn(37, 23, |x, y| {
            [(x * 7 % 256) as u8, (y * 11 % 256) as u8, ((x * y) % 256) as u8]
        });
        let region = RotatedRect {
            cx: 30.0,
            cy: 4.0,
            width: 25.0,
            height: 18.0,
            rotation: 0.7,
        };
        for border in [Border::Zero, Border::Replicate] {
            let mut out = Vec::new();
            warp_to_tensor(&image, &region, 16, border, &mut out);
            let origin = region.to_image(0.0, 0.0);
            let (sin, cos) = region.rotation.sin_cos();
            let (sx, sy) = (region.width / 16.0, region.height / 16.0);
            for j in 0..16 {
                for i in 0..16 {
                    let (u, v) = (i as f32 * sx, j as f32 * sy);
                    let x = origin[0] + cos * u - sin * v;
                    let y = origin[1] + sin * u + cos * v;
                    let at = (j * 16 + i) * 3;
                    assert_eq!(
                        out[at..at + 3],
                        sample(&image, x, y, border),
                        "{border:?} ({i}, {j})"
                    );
                }
            }
        }
    }
}
