//! The visibility buffer a render leaves behind, and the images derived from it: depth, mask,
//! interpolated per-vertex attributes (correspondence image F, normals), per-triangle attributes.

use glam::{DVec3, Vec2, Vec3, Vec4};

use super::gradients::{BarycentricJacobian, barycentric_gradients};
use super::{NO_TRIANGLE, RasterStats, TriCoeffs};
use crate::camera::Intrinsics;
use crate::error::GeometryError;
use crate::image::Image;

/// An inclusive pixel rectangle: columns `x0..=x1`, rows `y0..=y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Last column (inclusive).
    pub x1: u32,
    /// Last row (inclusive).
    pub y1: u32,
}

impl PixelRect {
    /// The smallest rectangle containing both.
    pub fn union(self, o: PixelRect) -> PixelRect {
        PixelRect {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }

    /// Number of columns.
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0) + 1
    }

    /// Number of rows.
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0) + 1
    }

    /// True when pixel (x, y) lies inside.
    pub fn contains(&self, x: u32, y: u32) -> bool {
        (self.x0..=self.x1).contains(&x) && (self.y0..=self.y1).contains(&y)
    }
}

/// What the rasterizer knows about one covered pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Index of the visible triangle in the triangle list rendered.
    pub triangle: u32,
    /// Depth z (metres along the optical axis) of the surface at the pixel centre.
    pub depth: f32,
    /// Perspective-correct barycentrics of the pixel centre w.r.t. the triangle's vertices in the
    /// order given; they sum to 1 and may be a hair outside [0, 1] at edges.
    pub bary: [f32; 3],
}

/// Per pixel: the visible triangle, its depth and barycentrics; plus a copy of the mesh rendered,
/// so that attribute images and derivatives need nothing else.
///
/// Pixels no triangle covers have triangle id [`NO_TRIANGLE`], depth 0 and barycentrics 0.
#[derive(Clone, Debug, Default)]
pub struct VisBuffer {
    pub(super) ids: Image<u32>,
    pub(super) depth: Image<f32>,
    pub(super) bary: Image<[f32; 3]>,
    pub(super) rect: Option<PixelRect>,
    pub(super) intr: Intrinsics,
    pub(super) vertices: Vec<[f32; 3]>,
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) coeffs: Vec<TriCoeffs>,
    pub(super) stats: RasterStats,
    /// Whether depth and barycentrics were resolved (false after [`super::Rasterizer::render_ids`]).
    pub(super) resolved: bool,
}

impl VisBuffer {
    /// Re-shapes the buffer to `width × height`, every pixel empty, keeping its allocations.
    pub(super) fn reset_size(&mut self, width: u32, height: u32) {
        self.ids.reset(width, height, NO_TRIANGLE);
        self.depth.reset(width, height, 0.0);
        self.bary.reset(width, height, [0.0; 3]);
    }

    /// Resets the pixels of `r` to "no triangle" (barycentrics too when `bary`).
    pub(super) fn clear_rect(&mut self, r: PixelRect, bary: bool) {
        let w = self.ids.width() as usize;
        for y in r.y0..=r.y1 {
            let span = y as usize * w + r.x0 as usize..=y as usize * w + r.x1 as usize;
            if let Some(s) = self.ids.data_mut().get_mut(span.clone()) {
                s.fill(NO_TRIANGLE);
            }
            if let Some(s) = self.depth.data_mut().get_mut(span.clone()) {
                s.fill(0.0);
            }
            if bary && let Some(s) = self.bary.data_mut().get_mut(span) {
                s.fill([0.0; 3]);
            }
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.ids.width()
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.ids.height()
    }

    /// The intrinsics of the render.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intr
    }

    /// Whether depth and barycentrics hold the resolved values ([`super::Rasterizer::render`]);
    /// false after [`super::Rasterizer::render_ids`], where only the triangle ids, the stats and
    /// the covered rectangle are meaningful.
    pub fn is_resolved(&self) -> bool {
        self.resolved
    }

    /// Counts of what happened to the triangles.
    pub fn stats(&self) -> RasterStats {
        self.stats
    }

    /// Per-pixel visible triangle index, [`NO_TRIANGLE`] where none.
    pub fn triangle_ids(&self) -> &Image<u32> {
        &self.ids
    }

    /// Rendered depth in metres (z along the optical axis), 0 where no triangle is visible.
    pub fn depth(&self) -> &Image<f32> {
        &self.depth
    }

    /// Per-pixel perspective-correct barycentrics, `[0; 3]` where no triangle is visible.
    pub fn barycentrics(&self) -> &Image<[f32; 3]> {
        &self.bary
    }

    /// The vertices rendered (camera frame, metres).
    pub fn vertices(&self) -> &[[f32; 3]] {
        &self.vertices
    }

    /// The triangles rendered, as given (including skipped ones).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Tight bounding rectangle of the covered pixels, `None` when nothing is visible.
    pub fn covered_rect(&self) -> Option<PixelRect> {
        self.rect
    }

    /// The sample at pixel (x, y), `None` outside the image or where nothing is visible.
    pub fn sample(&self, x: u32, y: u32) -> Option<Sample> {
        let i = self.ids.index(x, y)?;
        let triangle = *self.ids.data().get(i)?;
        if triangle == NO_TRIANGLE {
            return None;
        }
        Some(Sample {
            triangle,
            depth: *self.depth.data().get(i)?,
            bary: *self.bary.data().get(i)?,
        })
    }

    /// Every covered pixel as `(x, y, sample)`, row-major.
    pub fn covered(&self) -> impl Iterator<Item = (u32, u32, Sample)> + '_ {
        self.rect.into_iter().flat_map(move |r| {
            (r.y0..=r.y1)
                .flat_map(move |y| (r.x0..=r.x1).filter_map(move |x| self.sample(x, y).map(|s| (x, y, s))))
        })
    }

    /// Rendered depth in millimetres as a camera stores it: `round(1000·z)`, 0 where nothing is
    /// visible or beyond 65.535 m.
    pub fn depth_mm(&self) -> Image<u16> {
        self.depth.map(|&z| crate::depth::metres_to_mm(z))
    }

    /// Silhouette mask: 255 where a triangle is visible, 0 elsewhere.
    pub fn mask(&self) -> Image<u8> {
        self.ids.map(|&id| if id == NO_TRIANGLE { 0 } else { 255 })
    }

    /// An image of a per-vertex attribute interpolated with the perspective-correct barycentrics
    /// (e.g. the correspondence image F from per-vertex colours, or normals), `background`
    /// elsewhere. Errors if `attrs` is shorter than the vertex list rendered.
    pub fn interpolate<A: Interpolate>(&self, attrs: &[A], background: A) -> Result<Image<A>, GeometryError> {
        let mut out = Image::new(self.width(), self.height(), background);
        self.interpolate_into(attrs, &mut out)?;
        Ok(out)
    }

    /// Like [`VisBuffer::interpolate`] but writes only the covered pixels of `out`, leaving the
    /// rest as it was (reuse a buffer, or composite over an existing image).
    pub fn interpolate_into<A: Interpolate>(
        &self,
        attrs: &[A],
        out: &mut Image<A>,
    ) -> Result<(), GeometryError> {
        self.interpolate_with(attrs, out, A::interpolate)
    }

    /// Interpolation with a caller-given blend `f(vertex values, barycentrics)`, for attribute
    /// types without an [`Interpolate`] impl. Writes only the covered pixels of `out`.
    pub fn interpolate_with<A: Copy, F: Fn([A; 3], [f32; 3]) -> A>(
        &self,
        attrs: &[A],
        out: &mut Image<A>,
        f: F,
    ) -> Result<(), GeometryError> {
        if attrs.len() < self.vertices.len() {
            return Err(GeometryError::AttributeCount {
                what: "per-vertex attribute",
                expected: self.vertices.len(),
                got: attrs.len(),
            });
        }
        out.check_size("attribute image vs render", self.width(), self.height())?;
        let dst = out.data_mut();
        self.for_each_covered(|i, _, _, id, bary| {
            let Some(tri) = self.triangles.get(id as usize) else {
                return;
            };
            let (Some(&a), Some(&b), Some(&c)) = (
                attrs.get(tri[0] as usize),
                attrs.get(tri[1] as usize),
                attrs.get(tri[2] as usize),
            ) else {
                return;
            };
            if let Some(p) = dst.get_mut(i) {
                *p = f([a, b, c], bary);
            }
        });
        Ok(())
    }

    /// An image of a per-triangle attribute (e.g. a segment label), `background` elsewhere.
    /// Errors if `attrs` is shorter than the triangle list rendered.
    pub fn per_triangle<A: Copy>(&self, attrs: &[A], background: A) -> Result<Image<A>, GeometryError> {
        if attrs.len() < self.triangles.len() {
            return Err(GeometryError::AttributeCount {
                what: "per-triangle attribute",
                expected: self.triangles.len(),
                got: attrs.len(),
            });
        }
        let mut out = Image::new(self.width(), self.height(), background);
        let dst = out.data_mut();
        self.for_each_covered(|i, _, _, id, _| {
            if let (Some(p), Some(&a)) = (dst.get_mut(i), attrs.get(id as usize)) {
                *p = a;
            }
        });
        Ok(out)
    }

    /// Calls `f(linear index, x, y, triangle, barycentrics)` for every covered pixel, row-major,
    /// scanning row slices of the covered rectangle only.
    pub(super) fn for_each_covered(&self, mut f: impl FnMut(usize, u32, u32, u32, [f32; 3])) {
        let Some(r) = self.rect else { return };
        let w = self.width() as usize;
        for y in r.y0..=r.y1 {
            let base = y as usize * w;
            let span = base + r.x0 as usize..=base + r.x1 as usize;
            let (Some(ids), Some(bary)) = (self.ids.data().get(span.clone()), self.bary.data().get(span))
            else {
                return;
            };
            for (k, (&id, &b)) in ids.iter().zip(bary).enumerate() {
                if id != NO_TRIANGLE {
                    f(base + r.x0 as usize + k, r.x0 + k as u32, y, id, b);
                }
            }
        }
    }

    /// The visible triangle at (x, y) with the derivatives of its barycentrics and depth at that
    /// pixel centre w.r.t. its three vertices (as rendered); `None` where nothing is visible.
    pub fn jacobian_at(&self, x: u32, y: u32) -> Option<(u32, BarycentricJacobian)> {
        let s = self.sample(x, y)?;
        let tri = self.triangles.get(s.triangle as usize)?;
        let v = [
            self.vertices.get(tri[0] as usize)?,
            self.vertices.get(tri[1] as usize)?,
            self.vertices.get(tri[2] as usize)?,
        ]
        .map(|p| p.map(f64::from));
        Some((
            s.triangle,
            barycentric_gradients(v, [x as f64, y as f64], &self.intr)?,
        ))
    }

    /// Unit normal of triangle `tri`'s plane, facing the camera.
    pub(super) fn face_normal(&self, tri: u32) -> Option<DVec3> {
        let c = self.coeffs.get(tri as usize)?;
        let n = c.n[0] + c.n[1] + c.n[2];
        // N = Σ nᵢ = (v1−v0)×(v2−v0); k = v0·N > 0 means N points away from the camera.
        let n = if c.k > 0.0 { -n } else { n };
        n.try_normalize()
    }
}

/// Attribute types that interpolate linearly with barycentrics: `Σ bᵢ·aᵢ`.
pub trait Interpolate: Copy {
    /// The blend of three vertex values with barycentric weights `b` (summing to 1).
    fn interpolate(v: [Self; 3], b: [f32; 3]) -> Self;
}

impl Interpolate for f32 {
    fn interpolate(v: [f32; 3], b: [f32; 3]) -> f32 {
        v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
    }
}

impl Interpolate for f64 {
    fn interpolate(v: [f64; 3], b: [f32; 3]) -> f64 {
        v[0] * b[0] as f64 + v[1] * b[1] as f64 + v[2] * b[2] as f64
    }
}

impl<const N: usize> Interpolate for [f32; N] {
    fn interpolate(v: [[f32; N]; 3], b: [f32; 3]) -> [f32; N] {
        std::array::from_fn(|c| v[0][c] * b[0] + v[1][c] * b[1] + v[2][c] * b[2])
    }
}

/// Rounded and clamped to 0–255 (colours).
impl<const N: usize> Interpolate for [u8; N] {
    fn interpolate(v: [[u8; N]; 3], b: [f32; 3]) -> [u8; N] {
        std::array::from_fn(|c| {
            // Round half up; the saturating `as` clamps to 0–255 (and maps NaN to 0).
            (v[0][c] as f32 * b[0] + v[1][c] as f32 * b[1] + v[2][c] as f32 * b[2] + 0.5) as u8
        })
    }
}

impl Interpolate for Vec2 {
    fn interpolate(v: [Vec2; 3], b: [f32; 3]) -> Vec2 {
        v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
    }
}

impl Interpolate for Vec3 {
    fn interpolate(v: [Vec3; 3], b: [f32; 3]) -> Vec3 {
        v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
    }
}

impl Interpolate for Vec4 {
    fn interpolate(v: [Vec4; 3], b: [f32; 3]) -> Vec4 {
        v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
    }
}
