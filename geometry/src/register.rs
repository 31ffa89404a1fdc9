//! Depth registered to colour: a depth image from its own camera (intrinsics, resolution) moved
//! onto the colour camera's pixel grid through the depth → colour extrinsic, as sources need it.
//!
//! Each measured depth pixel is back-projected, moved into the colour camera's frame and splatted
//! as its own footprint there: the colour pixels whose centres fall inside the projection of the
//! depth pixel's square (its size on the colour grid, from the focal lengths and the depth), with
//! a z-buffer, so the nearest surface wins. A footprint covers exactly what the resolution
//! difference would leave open between neighbours on one surface, and nothing across a depth
//! edge: the background behind a foreground object's border (what the colour camera sees but the
//! depth camera did not) stays empty, and so do unmeasured pixels.
//!
//! Lens distortion is not modelled: both cameras are taken as pinholes (rectified images).

use crate::camera::Intrinsics;
use crate::depth::{METRES_PER_MM, metres_to_mm};
use crate::error::GeometryError;
use crate::image::Image;

/// How far RᵀR may stray from the identity (largest entry) for R to count as a rotation.
const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// The rigid transform from the depth camera's frame to the colour camera's: p_c = R·p_d + t
/// (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extrinsic {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

impl Extrinsic {
    /// The identity: both images from one camera.
    pub const IDENTITY: Extrinsic = Extrinsic {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// R (row-major) and t; refuses non-finite values and an R that is not a rotation
    /// (RᵀR = I within 1e-6, det R = +1), naming the entry.
    pub fn new(rotation: [[f64; 3]; 3], translation: [f64; 3]) -> Result<Self, GeometryError> {
        for (i, row) in rotation.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(GeometryError::InvalidParameter {
                        name: ROTATION_NAMES[i][j],
                        value: v,
                        reason: "not finite",
                    });
                }
            }
        }
        for (k, &v) in translation.iter().enumerate() {
            if !v.is_finite() {
                return Err(GeometryError::InvalidParameter {
                    name: ["t[0]", "t[1]", "t[2]"][k],
                    value: v,
                    reason: "not finite",
                });
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| rotation[k][i] * rotation[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > ORTHONORMAL_TOLERANCE {
                    return Err(GeometryError::InvalidParameter {
                        name: "rotation",
                        value: dot,
                        reason: "not orthonormal (RᵀR is not the identity)",
                    });
                }
            }
        }
        let r = &rotation;
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        if det < 0.0 {
            return Err(GeometryError::InvalidParameter {
                name: "rotation",
                value: det,
                reason: "a reflection, not a rotation (det R = −1)",
            });
        }
        Ok(Self {
            rotation,
            translation,
        })
    }

    /// R·p + t.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.translation[i])
    }

    /// The transform back: p = Rᵀ·(p' − t).
    pub fn inverse(&self) -> Extrinsic {
        let r = &self.rotation;
        let rotation: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| r[j][i]));
        let t = &self.translation;
        let translation = std::array::from_fn(|i| -(0..3).map(|k| rotation[i][k] * t[k]).sum::<f64>());
        Extrinsic {
            rotation,
            translation,
        }
    }

    /// `self`, then `next`: p ↦ R_n·(R·p + t) + t_n.
    pub fn then(&self, next: &Extrinsic) -> Extrinsic {
        let (a, b) = (&self.rotation, &next.rotation);
        let rotation =
            std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| b[i][k] * a[k][j]).sum()));
        let moved = next.apply(self.translation);
        Extrinsic {
            rotation,
            translation: moved,
        }
    }

    /// R, row-major.
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        self.rotation
    }

    /// t, metres.
    pub fn translation(&self) -> [f64; 3] {
        self.translation
    }
}

const ROTATION_NAMES: [[&str; 3]; 3] = [
    ["R[0][0]", "R[0][1]", "R[0][2]"],
    ["R[1][0]", "R[1][1]", "R[1][2]"],
    ["R[2][0]", "R[2][1]", "R[2][2]"],
];

/// What one registration did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RegisterStats {
    /// Measured depth pixels.
    pub measured: u32,
    /// Of them, those that landed in the colour image (in front of the colour camera, inside it).
    pub landed: u32,
    /// Colour pixels given a depth.
    pub filled: u32,
}

/// Registers depth images of one depth camera to one colour camera (module doc), reusing its
/// per-pixel rays; `register` takes `&self`, so one registration serves several threads.
#[derive(Clone, Debug)]
pub struct Registration {
    depth: Intrinsics,
    color: Intrinsics,
    extrinsic: Extrinsic,
    /// Per depth image row v, the turned ray R·((0 − cx)/fx, (v − cy)/fy, 1) of its column 0;
    /// column u's is that plus u·`ray_step`, so that a depth z at (u, v) lands at z·ray + t
    /// (rays are linear in u: nothing per pixel to store).
    row_rays: Vec<[f32; 3]>,
    /// R·(1/fx, 0, 0): the turned ray's change per depth column.
    ray_step: [f32; 3],
}

impl Registration {
    /// For depth images of `depth`'s size, into images of `color`'s size.
    /// Refuses invalid intrinsics and an image side above the rasterizer's
    /// [`crate::raster::MAX_SIDE`] (a calibration file must not make it allocate without bound).
    pub fn new(depth: Intrinsics, color: Intrinsics, extrinsic: Extrinsic) -> Result<Self, GeometryError> {
        for k in [&depth, &color] {
            k.validate()?;
            if k.width > crate::raster::MAX_SIDE || k.height > crate::raster::MAX_SIDE {
                return Err(GeometryError::ImageTooLarge {
                    width: k.width,
                    height: k.height,
                    max: crate::raster::MAX_SIDE,
                });
            }
        }
        let turn = |r: [f64; 3]| {
            let moved = extrinsic.apply(r);
            let t = extrinsic.translation;
            [0, 1, 2].map(|i| (moved[i] - t[i]) as f32)
        };
        let row_rays = (0..depth.height)
            .map(|v| turn([-depth.cx / depth.fx, (v as f64 - depth.cy) / depth.fy, 1.0]))
            .collect();
        let ray_step = turn([1.0 / depth.fx, 0.0, 0.0]);
        Ok(Self {
            depth,
            color,
            extrinsic,
            row_rays,
            ray_step,
        })
    }

    /// The colour camera's intrinsics (the grid the images are registered onto).
    pub fn color(&self) -> &Intrinsics {
        &self.color
    }

    /// The depth camera's intrinsics (the size of the images registered).
    pub fn depth(&self) -> &Intrinsics {
        &self.depth
    }

    /// `depth` (mm, 0 = none, the depth camera's size) on the colour camera's grid, into `out`
    /// (resized to the colour size; 0 = no depth there).
    pub fn register(&self, depth: &Image<u16>, out: &mut Image<u16>) -> Result<RegisterStats, GeometryError> {
        depth.check_size(
            "depth image vs the depth camera's intrinsics",
            self.depth.width,
            self.depth.height,
        )?;
        let (cw, ch) = (self.color.width as usize, self.color.height as usize);
        // The z-buffer (mm; u16::MAX = empty), one per colour pixel: `out` itself, so that a
        // caller who keeps `out` allocates nothing per frame.
        out.reset(self.color.width, self.color.height, u16::MAX);
        let zbuf = out.data_mut();
        let c = &self.color;
        let (fx, fy, cx, cy) = (c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
        let t = self.extrinsic.translation.map(|v| v as f32);
        // Half the side of a depth pixel on the colour grid, per unit of depth ratio z_d / z_c.
        let (half_x, half_y) = (0.5 * fx / self.depth.fx as f32, 0.5 * fy / self.depth.fy as f32);
        let (wf, hf) = (cw as f32, ch as f32);
        let mut stats = RegisterStats::default();
        let step = self.ray_step;
        let dw = self.depth.width as usize;
        // Per depth row, every pixel's footprint first, without branches (the loop vectorises),
        // then the writes into the z-buffer.
        let mut fp = Footprints::new(dw);
        for (row, base) in depth.data().chunks_exact(dw).zip(&self.row_rays) {
            let (x0s, x1s, y0s, y1s, zcs) = (
                &mut fp.x0[..dw],
                &mut fp.x1[..dw],
                &mut fp.y0[..dw],
                &mut fp.y1[..dw],
                &mut fp.zc[..dw],
            );
            for u in 0..dw {
                let d = row[u];
                let uf = u as f32;
                let ray = [
                    base[0] + uf * step[0],
                    base[1] + uf * step[1],
                    base[2] + uf * step[2],
                ];
                let z = f32::from(d) * METRES_PER_MM as f32;
                let p = [z * ray[0] + t[0], z * ray[1] + t[1], z * ray[2] + t[2]];
                let inv = 1.0 / p[2];
                let (cu, cv) = (fx * p[0] * inv + cx, fy * p[1] * inv + cy);
                // The footprint: a depth pixel z metres away spans fx_c/fx_d · z/z_c colour
                // pixels; colour pixel centres i with u − hx ≤ i < u + hx (half-open:
                // neighbouring footprints tile without overlap).
                let scale = z * inv;
                let (hx, hy) = (half_x * scale, half_y * scale);
                let (x0, x1) = (ceil_clamped(cu - hx, wf), ceil_clamped(cu + hx, wf));
                let (y0, y1) = (ceil_clamped(cv - hy, hf), ceil_clamped(cv + hy, hf));
                // Measured, in front of the colour camera, within what a u16 in mm holds, and
                // on the colour image. A point over 4× nearer the colour camera than the depth
                // camera means a transform that puts the two far apart: its footprint would
                // cover much of the image, and every such pixel would write all of it.
                let lands = d != 0 && p[2] > 1e-3 && p[2] < 65.0 && scale < 4.0 && x0 < x1 && y0 < y1;
                let zc = metres_to_mm(p[2]);
                (x0s[u], x1s[u], y0s[u], y1s[u]) = (x0, x1, y0, y1);
                // A landed depth is under 65 m: never u16::MAX, which marks the others.
                zcs[u] = if lands { zc } else { u16::MAX };
            }
            stats.measured += row.iter().map(|&d| u32::from(d != 0)).sum::<u32>();
            for u in 0..dw {
                let zc = zcs[u];
                if zc == u16::MAX {
                    continue;
                }
                stats.landed += 1;
                let (x0, x1, y0, y1) = (x0s[u] as usize, x1s[u] as usize, y0s[u] as usize, y1s[u] as usize);
                let (w, h) = (x1 - x0, y1 - y0);
                if w <= 2 && h <= 2 && x0 + 2 <= cw && y0 + 2 <= ch {
                    splat_window::<2>(&mut zbuf[y0 * cw + x0..], cw, zc, w, h);
                } else if w <= 3 && h <= 3 && x0 + 3 <= cw && y0 + 3 <= ch {
                    splat_window::<3>(&mut zbuf[y0 * cw + x0..], cw, zc, w, h);
                } else {
                    for y in y0..y1 {
                        if let Some(cells) = zbuf.get_mut(y * cw + x0..y * cw + x1) {
                            for cell in cells {
                                *cell = (*cell).min(zc);
                            }
                        }
                    }
                }
            }
        }
        stats.filled = close_one_pixel_gaps(zbuf, cw, ch);
        Ok(stats)
    }
}

/// The usual footprint (a few colour pixels a side): `zc` into the `w × h` top-left cells of a
/// fixed `N × N` window of `zbuf` (rows `stride` apart), written without branches; the cells
/// outside the footprint take an empty depth, which leaves them as they are (a footprint of
/// varying size would mispredict its loops at every pixel). A depth pixel covers under two
/// colour pixels a side when the colour camera's focal length is under twice the depth
/// camera's: then every footprint fits the 2 × 2 window.
fn splat_window<const N: usize>(zbuf: &mut [u16], stride: usize, zc: u16, w: usize, h: usize) {
    // 0 inside the footprint, u16::MAX outside: zc | mask is zc or empty.
    let mask = |i: usize, n: usize| if i < n { 0 } else { u16::MAX };
    let cols: [u16; N] = std::array::from_fn(|i| mask(i, w));
    for dy in 0..N {
        let Some(cells) = zbuf.get_mut(dy * stride..).and_then(|r| r.first_chunk_mut::<N>()) else {
            return;
        };
        let rows = mask(dy, h);
        for (cell, c) in cells.iter_mut().zip(cols) {
            *cell = (*cell).min(zc | c | rows);
        }
    }
}

/// One depth row's footprints on the colour grid: columns `x0..x1`, rows `y0..y1`, depth `zc`
/// (mm; u16::MAX where the pixel lands nowhere).
struct Footprints {
    x0: Vec<u32>,
    x1: Vec<u32>,
    y0: Vec<u32>,
    y1: Vec<u32>,
    zc: Vec<u16>,
}

impl Footprints {
    fn new(width: usize) -> Self {
        Self {
            x0: vec![0; width],
            x1: vec![0; width],
            y0: vec![0; width],
            y1: vec![0; width],
            zc: vec![u16::MAX; width],
        }
    }
}

/// ⌈x⌉ clamped to [0, max], as an index. By hand, because `f32::ceil` is a library call on
/// baseline x86_64 and this runs four times per depth pixel: truncation is the ceiling of a
/// negative number or an integer, one less than it of a positive fraction.
fn ceil_clamped(x: f32, max: f32) -> u32 {
    let x = x.clamp(-1.0, max);
    let t = x as i32;
    (t + i32::from(x > t as f32)).max(0) as u32
}

/// Two depths (mm) on one surface: within 2 % of the nearer, and at least 10 mm.
fn same_surface(a: u16, b: u16) -> bool {
    let tol = (u32::from(a.min(b)) / 50).max(10);
    u32::from(a.abs_diff(b)) <= tol
}

/// Where a steep surface's footprints leave a one-pixel gap, the pixel is empty or shows what lies
/// behind: given a pair of opposite neighbours (left–right or up–down) on one surface
/// and nearer than it, the pixel takes their mean. A pixel between two surfaces, or beside an
/// empty one, is left as it is. In place on the `w × h` z-buffer (u16::MAX = empty, which becomes
/// 0 = no depth), each pixel judged by the depths the splat left, never by a closed neighbour.
/// Returns the pixels with depth.
fn close_one_pixel_gaps(zbuf: &mut [u16], w: usize, h: usize) -> u32 {
    if w >= 3 && h >= 3 {
        // The splat's rows above and at the one being closed (closing overwrites them).
        let mut above = zbuf[..w].to_vec();
        let mut here = vec![0u16; w];
        for y in 1..h - 1 {
            here.copy_from_slice(&zbuf[y * w..(y + 1) * w]);
            let (head, tail) = zbuf.split_at_mut((y + 1) * w);
            close_row(&above, &here, &tail[..w], &mut head[y * w..]);
            std::mem::swap(&mut above, &mut here);
        }
    }
    let mut filled = 0;
    for z in zbuf {
        // u16::MAX (empty) becomes 0 without a branch: MAX + 1 wraps to 0.
        let measured = *z != u16::MAX;
        *z = z.wrapping_add(1).wrapping_sub(u16::from(measured));
        filled += u32::from(measured);
    }
    filled
}

/// One row of [`close_one_pixel_gaps`]: `row` between `up` and `down` (the splat's depths) into
/// `out`.
fn close_row(up: &[u16], row: &[u16], down: &[u16], out: &mut [u16]) {
    // Runs of this many pixels are first checked at once (the check vectorises): almost every
    // pixel is measured and no more than the smallest tolerance behind its four neighbours, and
    // a pair's mean is at least its nearer member, so such a pixel cannot be a see-through gap.
    const RUN: usize = 16;
    let w = row.len();
    let mut x = 1;
    while x < w - 1 {
        let end = (x + RUN).min(w - 1);
        let quiet = up[x..end]
            .iter()
            .zip(&row[x - 1..end - 1])
            .zip(&row[x..end])
            .zip(&row[x + 1..end + 1])
            .zip(&down[x..end])
            .fold(true, |quiet, ((((&u, &l), &c), &r), &d)| {
                quiet & (c != u16::MAX && c <= u.min(l).min(r).min(d).saturating_add(10))
            });
        if !quiet {
            for i in x..end {
                let here = row[i];
                if here != u16::MAX
                    && here
                        <= up[i]
                            .min(row[i - 1])
                            .min(row[i + 1])
                            .min(down[i])
                            .saturating_add(10)
                {
                    continue;
                }
                for (za, zb) in [(row[i - 1], row[i + 1]), (up[i], down[i])] {
                    if za == u16::MAX || zb == u16::MAX || !same_surface(za, zb) {
                        continue;
                    }
                    let mean = ((u32::from(za) + u32::from(zb)) / 2) as u16;
                    if here == u16::MAX || (here > mean && !same_surface(here, mean)) {
                        out[i] = mean;
                        break;
                    }
                }
            }
        }
        x = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_transform_that_puts_the_cameras_far_apart_lands_nothing_instead_of_flooding() {
        // The colour camera 0.9 m in front of the depth camera: a wall 1 m from the depth camera
        // is 0.1 m from it, and each depth pixel's footprint would be ten times its size.
        let k = Intrinsics::new(500.0, 500.0, 319.5, 239.5, 640, 480).unwrap();
        let e = Extrinsic::new(Extrinsic::IDENTITY.rotation, [0.0, 0.0, -0.9]).unwrap();
        let reg = Registration::new(k, k, e).unwrap();
        let mut out = Image::new(1, 1, 0u16);
        let stats = reg.register(&Image::new(640, 480, 1000u16), &mut out).unwrap();
        assert_eq!((stats.measured, stats.landed, stats.filled), (640 * 480, 0, 0));
    }

    #[test]
    fn an_extrinsic_composes_with_its_inverse_to_the_identity() {
        let (s, c) = 0.3f64.sin_cos();
        let e = Extrinsic::new([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], [0.1, -0.2, 0.3]).unwrap();
        let p = [0.4, 0.5, 1.6];
        let back = e.inverse().apply(e.apply(p));
        let round = e.then(&e.inverse()).apply(p);
        let twice = e.then(&e).apply(p);
        for i in 0..3 {
            assert!((back[i] - p[i]).abs() < 1e-12 && (round[i] - p[i]).abs() < 1e-12);
            assert!((twice[i] - e.apply(e.apply(p))[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_rotation_is_checked_entry_by_entry() {
        let r = Extrinsic::IDENTITY.rotation;
        assert!(Extrinsic::new(r, [0.025, 0.0, 0.0]).is_ok());
        let mut bad = r;
        bad[1][2] = f64::NAN;
        let e = Extrinsic::new(bad, [0.0; 3]).unwrap_err().to_string();
        assert!(e.contains("R[1][2]") && e.contains("not finite"), "{e}");
        let e = Extrinsic::new(r, [0.0, f64::INFINITY, 0.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("t[1]"), "{e}");
        let mut scaled = r;
        scaled[0][0] = 1.1;
        let e = Extrinsic::new(scaled, [0.0; 3]).unwrap_err().to_string();
        assert!(e.contains("not orthonormal"), "{e}");
        let mut mirror = r;
        mirror[2][2] = -1.0;
        let e = Extrinsic::new(mirror, [0.0; 3]).unwrap_err().to_string();
        assert!(e.contains("reflection"), "{e}");
    }

    #[test]
    fn the_identity_on_one_camera_gives_the_depth_back() {
        let k = Intrinsics::new(500.0, 500.0, 15.5, 11.5, 32, 24).unwrap();
        let reg = Registration::new(k, k, Extrinsic::IDENTITY).unwrap();
        let depth = Image::from_fn(
            32,
            24,
            |x, y| if x < 5 && y < 5 { 0 } else { 600 + (x + y) as u16 },
        );
        let mut out = Image::new(1, 1, 0);
        let stats = reg.register(&depth, &mut out).unwrap();
        assert_eq!(out, depth);
        assert_eq!(stats.measured, 32 * 24 - 25);
        assert_eq!(stats.filled, stats.measured);
    }

    #[test]
    fn an_image_too_large_to_allocate_is_refused() {
        let huge = Intrinsics::new(500.0, 500.0, 100.0, 100.0, 100_000, 100_000).unwrap();
        let k = Intrinsics::default_vga();
        assert!(matches!(
            Registration::new(huge, k, Extrinsic::IDENTITY),
            Err(GeometryError::ImageTooLarge { .. })
        ));
    }

    #[test]
    fn a_depth_image_of_the_wrong_size_is_refused() {
        let k = Intrinsics::default_vga();
        let reg = Registration::new(k, k, Extrinsic::IDENTITY).unwrap();
        let e = reg
            .register(&Image::new(10, 10, 0), &mut Image::new(1, 1, 0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("depth camera"), "{e}");
    }
}
