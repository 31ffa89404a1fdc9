//! CPU triangle rasterizer producing a visibility buffer (triangle id, depth, barycentrics).
//! The synthetic source renders frames with it, `refine` renders the hand for E2d, sinks overlay.
//!
//! How it works, and why:
//! - Coverage uses 12-bit sub-pixel fixed-point edge functions in `i64`, evaluated incrementally over
//!   the triangle's bounding box with the top-left fill rule, so a closed mesh is watertight: every
//!   pixel centre inside it is drawn exactly once per surface layer.
//! - Depth testing uses `1/z`, which is affine in screen space, in `f32` (larger = closer).
//! - After all triangles, a resolve pass recomputes, for each visible pixel only, the
//!   perspective-correct barycentrics and depth in `f64` from the camera-space ray formula
//!   `bᵢ ∝ d·(vⱼ × vₖ)`, `d = ((u − cx)/fx, (v − cy)/fy, 1)`. This is exact for the true
//!   (unsnapped) triangle, independent of clipping, and is the same formula
//!   [`barycentric_gradients`] differentiates.
//! - Triangles crossing `z_near` or projecting far outside the image are clipped in camera space
//!   against the near plane and a guard band, then fan-triangulated; only coverage comes from the
//!   pieces, barycentrics still refer to the original triangle. Pixels along a near-plane cut may
//!   differ from their neighbour triangle's by one (the cut vertices are re-rounded).
//! - Buffers are owned by [`Rasterizer`] and only the area touched by the previous frame is
//!   cleared, so a frame costs in proportion to what it covers.
//!
//! Sampling follows the crate convention: pixel (u, v) is sampled at projected coordinates exactly
//! (u, v), the point `Intrinsics::project` maps to it and `Intrinsics::unproject` maps back.

mod clip;
mod gradients;
mod shade;
mod visbuf;

pub use gradients::{BarycentricJacobian, barycentric_gradients};
pub use shade::{Colors, ShadeOptions, vertex_normals};
pub use visbuf::{Interpolate, PixelRect, Sample, VisBuffer};

use glam::DVec3;
use std::ops::RangeInclusive;

use crate::camera::Intrinsics;
use crate::error::GeometryError;
use clip::{Poly, clip_planes};

/// Marks a pixel no triangle covers in [`VisBuffer::triangle_ids`].
pub const NO_TRIANGLE: u32 = u32::MAX;

/// Largest image side the rasterizer accepts (keeps the fixed-point edge functions exact in i64).
pub const MAX_SIDE: u32 = 8192;

/// Sub-pixel bits of the fixed-point vertex positions: coordinates stay below 2^27 and edge
/// function values below 2^56, exact in i64.
const SUB_BITS: u32 = 12;
const SUB: i64 = 1 << SUB_BITS;
/// Guard band beyond each image side, pixels: vertices within it are rasterized directly.
const GUARD: f64 = 8192.0;

/// Which triangles to skip by facing. A front face is counter-clockwise seen from outside
/// (its normal `(v1−v0)×(v2−v0)` points towards the camera).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CullMode {
    /// Draw both sides (correct for any mesh; the z-buffer resolves a closed mesh).
    #[default]
    None,
    /// Skip back faces (about twice as fast for a closed mesh with outward winding).
    Back,
    /// Skip front faces.
    Front,
}

/// Rasterizer parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterOptions {
    /// Near clipping plane, metres along the optical axis (default 0.01 = 1 cm); geometry closer
    /// than this is cut away. Must be finite and positive.
    pub z_near: f32,
    /// Face culling (default [`CullMode::None`]).
    pub cull: CullMode,
}

impl Default for RasterOptions {
    fn default() -> Self {
        Self {
            z_near: 0.01,
            cull: CullMode::None,
        }
    }
}

/// What happened to the triangles of the last frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct RasterStats {
    /// Triangles given.
    pub triangles: usize,
    /// Triangles whose coverage was scanned (they may still cover no pixel centre).
    pub drawn: usize,
    /// Of `drawn`, how many needed near-plane or guard-band clipping.
    pub clipped: usize,
    /// Skipped by [`CullMode`].
    pub culled: usize,
    /// Skipped: a vertex index out of range or a non-finite vertex.
    pub invalid: usize,
    /// Skipped: zero area, or seen edge-on (the plane passes through the camera centre).
    pub degenerate: usize,
    /// Skipped: entirely behind the near plane or outside the guard band.
    pub outside: usize,
    /// Pixels covered in the final image.
    pub covered_pixels: usize,
}

/// Per-triangle resolve data (f64): barycentric numerator normals `nᵢ = vⱼ × vₖ` and `k = v0·N`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct TriCoeffs {
    pub n: [DVec3; 3],
    pub k: f64,
}

/// A projected vertex: fixed-point screen position, and whether the fast path may use it.
#[derive(Clone, Copy, Debug, Default)]
struct ProjVert {
    p: [i64; 2],
    simple: bool,
    finite: bool,
}

/// A reusable rasterizer: owns its visibility buffer and scratch space, so rendering frame after
/// frame allocates nothing once sizes settle. Single-threaded and deterministic (ties in depth go
/// to the triangle that comes first).
#[derive(Clone, Debug, Default)]
pub struct Rasterizer {
    opts: RasterOptions,
    vis: VisBuffer,
    proj: Vec<ProjVert>,
    /// Bounding rectangle of every pixel written this frame (cleared at the next render).
    touched: Option<PixelRect>,
}

/// Refuses an image side above [`MAX_SIDE`].
fn check_size(width: u32, height: u32) -> Result<(), GeometryError> {
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(GeometryError::ImageTooLarge {
            width,
            height,
            max: MAX_SIDE,
        });
    }
    Ok(())
}

impl Rasterizer {
    /// A rasterizer with the given options; buffers are allocated on the first render.
    pub fn new(opts: RasterOptions) -> Self {
        Self {
            opts,
            ..Self::default()
        }
    }

    /// The options in use.
    pub fn options(&self) -> RasterOptions {
        self.opts
    }

    /// Changes the options for the following renders.
    pub fn set_options(&mut self, opts: RasterOptions) {
        self.opts = opts;
    }

    /// Sizes the buffers for renders of `width × height` now, so that the first such render
    /// allocates nothing (a node that allocates at start, not when a hand first appears). Sides
    /// above [`MAX_SIDE`] are refused as [`Self::render`] refuses them.
    pub fn reserve(&mut self, width: u32, height: u32) -> Result<(), GeometryError> {
        check_size(width, height)?;
        self.resize(width, height);
        Ok(())
    }

    /// Re-shapes the buffers to `width × height` (all pixels empty) unless they have that size;
    /// whether they were re-shaped.
    fn resize(&mut self, width: u32, height: u32) -> bool {
        if self.vis.ids.size() == (width, height) {
            return false;
        }
        self.vis.reset_size(width, height);
        self.touched = None;
        true
    }

    /// The visibility buffer of the last render (empty 0×0 before the first).
    pub fn visibility(&self) -> &VisBuffer {
        &self.vis
    }

    /// Renders a mesh given in camera coordinates (metres) into the visibility buffer, sized by
    /// `intr` (`width × height`).
    ///
    /// Triangles with an out-of-range vertex index or a non-finite vertex are skipped and counted
    /// in [`RasterStats::invalid`]; degenerate ones likewise. Errors only for invalid intrinsics,
    /// an image side above [`MAX_SIDE`], or an invalid `z_near`.
    pub fn render(
        &mut self,
        vertices: &[[f32; 3]],
        triangles: &[[u32; 3]],
        intr: &Intrinsics,
    ) -> Result<&VisBuffer, GeometryError> {
        self.render_with(vertices, triangles, intr, true)
    }

    /// Like [`Self::render`], but only which triangle each pixel sees (triangle ids, the stats and
    /// the covered rectangle): the resolve pass is skipped, so depth holds the scan's `1/z` and
    /// the barycentrics stay zero ([`VisBuffer::is_resolved`] is false; use the ids only). The ids
    /// are exactly those of [`Self::render`]. For callers that recompute what they need at a few
    /// pixels, like the refine stage's E2d (its barycentrics and their gradients are analytic).
    pub fn render_ids(
        &mut self,
        vertices: &[[f32; 3]],
        triangles: &[[u32; 3]],
        intr: &Intrinsics,
    ) -> Result<&VisBuffer, GeometryError> {
        self.render_with(vertices, triangles, intr, false)
    }

    /// [`Self::render`], with the resolve pass only when `resolve`.
    fn render_with(
        &mut self,
        vertices: &[[f32; 3]],
        triangles: &[[u32; 3]],
        intr: &Intrinsics,
        resolve: bool,
    ) -> Result<&VisBuffer, GeometryError> {
        intr.validate()?;
        check_size(intr.width, intr.height)?;
        let z_near = self.opts.z_near;
        if !(z_near.is_finite() && z_near > 0.0) {
            return Err(GeometryError::InvalidParameter {
                name: "z_near",
                value: z_near as f64,
                reason: "must be finite and positive",
            });
        }
        self.prepare(vertices, triangles, intr, resolve);
        let mut stats = RasterStats {
            triangles: triangles.len(),
            ..RasterStats::default()
        };
        self.project_vertices(vertices, intr);

        let (w, h) = (intr.width as f64, intr.height as f64);
        let planes = clip_planes(
            z_near as f64,
            intr.fx,
            intr.fy,
            intr.cx,
            intr.cy,
            [-GUARD, w + GUARD],
            [-GUARD, h + GUARD],
        );
        let screen = Screen::new(intr);
        for (id, tri) in triangles.iter().enumerate() {
            // Ids must stay below NO_TRIANGLE; a list that long is skipped past that point.
            let (Some(idx), true) = (tri_indices(tri, vertices.len()), id < NO_TRIANGLE as usize) else {
                stats.invalid += 1;
                continue;
            };
            if idx.iter().any(|&i| !self.proj[i].finite) {
                stats.invalid += 1;
                continue;
            }
            let [v0, v1, v2] = idx.map(|i| DVec3::from_array(vertices[i].map(f64::from)));
            // N = (v1 − v0) × (v2 − v0); front-facing iff the camera centre is on N's side: v0·N < 0.
            let normal = (v1 - v0).cross(v2 - v0);
            let k = v0.dot(normal);
            if !(k != 0.0 && k.is_finite()) {
                stats.degenerate += 1;
                continue;
            }
            let front = k < 0.0;
            let cull = match self.opts.cull {
                CullMode::None => false,
                CullMode::Back => !front,
                CullMode::Front => front,
            };
            if cull {
                stats.culled += 1;
                continue;
            }
            // 1/z = (d·N)/k with d = ((u − cx)/fx, (v − cy)/fy, 1): affine in (u − cx, v − cy).
            let plane = InvZPlane {
                a: (normal.x / (intr.fx * k)) as f32,
                b: (normal.y / (intr.fy * k)) as f32,
                c: (normal.z / k) as f32,
            };
            let id32 = id as u32;
            if resolve && let Some(slot) = self.vis.coeffs.get_mut(id) {
                *slot = TriCoeffs {
                    n: [v1.cross(v2), v2.cross(v0), v0.cross(v1)],
                    k,
                };
            }
            if idx.iter().all(|&i| self.proj[i].simple) {
                let [p0, p1, p2] = idx.map(|i| self.proj[i].p);
                self.scan(p0, p1, p2, id32, &plane, &screen);
                stats.drawn += 1;
                continue;
            }
            let mut poly = Poly::triangle(v0, v1, v2);
            for plane in &planes {
                poly = poly.clip(plane);
                if poly.len < 3 {
                    break;
                }
            }
            if poly.len < 3 {
                stats.outside += 1;
                continue;
            }
            let pts = poly.v.map(|p| fixed_point(&screen, p));
            for i in 1..poly.len - 1 {
                self.scan(pts[0], pts[i], pts[i + 1], id32, &plane, &screen);
            }
            stats.drawn += 1;
            stats.clipped += 1;
        }
        stats.covered_pixels = if resolve {
            self.resolve(&screen)
        } else {
            self.count_covered()
        };
        self.vis.resolved = resolve;
        self.vis.stats = stats;
        Ok(&self.vis)
    }

    /// Sizes the buffers, clears what the previous frame touched, stores the mesh copy (only
    /// when resolving: an ids-only render leaves the mesh copy and the coefficients empty).
    fn prepare(&mut self, vertices: &[[f32; 3]], triangles: &[[u32; 3]], intr: &Intrinsics, resolve: bool) {
        if !self.resize(intr.width, intr.height)
            && let Some(r) = self.touched.take()
        {
            // An ids-only frame wrote no barycentrics: they are still zero.
            self.vis.clear_rect(r, self.vis.resolved);
        }
        let vis = &mut self.vis;
        vis.intr = *intr;
        vis.rect = None;
        vis.vertices.clear();
        vis.triangles.clear();
        vis.coeffs.clear();
        if resolve {
            vis.vertices.extend_from_slice(vertices);
            vis.triangles.extend_from_slice(triangles);
            vis.coeffs.resize(triangles.len(), TriCoeffs::default());
        }
    }

    fn project_vertices(&mut self, vertices: &[[f32; 3]], intr: &Intrinsics) {
        let z_near = self.opts.z_near as f64;
        let (umax, vmax) = (intr.width as f64 + GUARD, intr.height as f64 + GUARD);
        self.proj.clear();
        self.proj.extend(vertices.iter().map(|v| {
            let [x, y, z] = v.map(f64::from);
            let finite = x.is_finite() && y.is_finite() && z.is_finite();
            if !finite || z < z_near {
                return ProjVert {
                    p: [0, 0],
                    simple: false,
                    finite,
                };
            }
            let u = intr.fx * x / z + intr.cx;
            let w = intr.fy * y / z + intr.cy;
            let inside = (-GUARD..=umax).contains(&u) && (-GUARD..=vmax).contains(&w);
            if !inside {
                return ProjVert {
                    p: [0, 0],
                    simple: false,
                    finite,
                };
            }
            ProjVert {
                p: [to_fixed(u), to_fixed(w)],
                simple: true,
                finite,
            }
        }));
    }

    /// Scans one screen triangle (fixed point) over its bounding box: coverage by the top-left
    /// rule, z-test on `1/z`, writes triangle id and `1/z` (resolved to z later).
    fn scan(
        &mut self,
        p0: [i64; 2],
        p1: [i64; 2],
        p2: [i64; 2],
        id: u32,
        plane: &InvZPlane,
        screen: &Screen,
    ) {
        // Twice the signed area; orient so that the interior has all edge functions > 0.
        let area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]);
        let (p1, p2) = match area {
            0 => return,
            a if a < 0 => (p2, p1),
            _ => (p1, p2),
        };
        let xmin = ceil_div(p0[0].min(p1[0]).min(p2[0])).max(0);
        let ymin = ceil_div(p0[1].min(p1[1]).min(p2[1])).max(0);
        let xmax = floor_div(p0[0].max(p1[0]).max(p2[0])).min(screen.w - 1);
        let ymax = floor_div(p0[1].max(p1[1]).max(p2[1])).min(screen.h - 1);
        if xmin > xmax || ymin > ymax {
            return;
        }
        let start = [xmin * SUB, ymin * SUB];
        let e = [
            Edge::new(p1, p2, start),
            Edge::new(p2, p0, start),
            Edge::new(p0, p1, start),
        ];
        let width = screen.w as usize;
        let (x0, x1) = (xmin as usize, xmax as usize);
        let mut row = [e[0].start, e[1].start, e[2].start];
        let ids = self.vis.ids.data_mut();
        let zbuf = self.vis.depth.data_mut();
        for y in ymin..=ymax {
            let base = y as usize * width;
            let (Some(zrow), Some(irow)) = (
                zbuf.get_mut(base + x0..=base + x1),
                ids.get_mut(base + x0..=base + x1),
            ) else {
                break;
            };
            let row_z = plane.b * (y as f32 - screen.cy) + plane.c;
            let [mut w0, mut w1, mut w2] = row;
            let mut xf = x0 as f32 - screen.cx;
            // The triangle is convex, so each row's coverage is one span: stop after leaving it.
            let mut entered = false;
            for (z, tid) in zrow.iter_mut().zip(irow.iter_mut()) {
                if (w0 | w1 | w2) >= 0 {
                    entered = true;
                    // Plain multiply-add: `mul_add` is a slow libm call without the fma target feature.
                    let inv_z = plane.a * xf + row_z;
                    if inv_z > *z {
                        *z = inv_z;
                        *tid = id;
                    }
                } else if entered {
                    break;
                }
                w0 += e[0].step_x;
                w1 += e[1].step_x;
                w2 += e[2].step_x;
                xf += 1.0;
            }
            for (r, ed) in row.iter_mut().zip(&e) {
                *r += ed.step_y;
            }
        }
        let r = PixelRect {
            x0: xmin as u32,
            y0: ymin as u32,
            x1: xmax as u32,
            y1: ymax as u32,
        };
        self.touched = Some(self.touched.map_or(r, |t| t.union(r)));
    }

    /// The ids-only counterpart of [`Self::resolve`]: counts the covered pixels and sets the
    /// tight covered rectangle, leaving depth (`1/z`) and barycentrics as they are.
    fn count_covered(&mut self) -> usize {
        let Some(r) = self.touched else { return 0 };
        let vis = &mut self.vis;
        let (count, tight) = scan_rows(r, vis.ids.width() as usize, |_, span| {
            let ids = vis.ids.data().get(span)?;
            let covered = ids.iter().filter(|&&id| id != NO_TRIANGLE).count();
            let first = ids.iter().position(|&id| id != NO_TRIANGLE).unwrap_or(0);
            let last = ids.iter().rposition(|&id| id != NO_TRIANGLE).unwrap_or(0);
            Some((covered, first, last))
        });
        vis.rect = tight;
        count
    }

    /// Turns `1/z` into z and fills the barycentrics of every covered pixel; returns their count.
    fn resolve(&mut self, screen: &Screen) -> usize {
        let Some(r) = self.touched else { return 0 };
        let vis = &mut self.vis;
        let x0 = r.x0 as usize;
        let (count, tight) = scan_rows(r, vis.ids.width() as usize, |y, span| {
            let (Some(ids), Some(depth), Some(bary)) = (
                vis.ids.data().get(span.clone()),
                vis.depth.data_mut().get_mut(span.clone()),
                vis.bary.data_mut().get_mut(span),
            ) else {
                return None;
            };
            let dy = (y as f64 - screen.cy64) / screen.fy;
            let (mut covered, mut first, mut last) = (0, usize::MAX, 0);
            for (k, ((&id, z), b)) in ids.iter().zip(depth.iter_mut()).zip(bary.iter_mut()).enumerate() {
                if id == NO_TRIANGLE {
                    continue;
                }
                let Some(c) = vis.coeffs.get(id as usize) else {
                    continue;
                };
                // bᵢ = d·nᵢ / S, S = Σ d·nᵢ = d·N, z = (v0·N)/(d·N).
                let d = DVec3::new(((x0 + k) as f64 - screen.cx64) / screen.fx, dy, 1.0);
                let s = [d.dot(c.n[0]), d.dot(c.n[1]), d.dot(c.n[2])];
                let sum = s[0] + s[1] + s[2];
                if sum != 0.0 {
                    let inv = 1.0 / sum;
                    *b = s.map(|si| (si * inv) as f32);
                    *z = (c.k * inv) as f32;
                } else {
                    *b = [1.0 / 3.0; 3];
                }
                covered += 1;
                first = first.min(k);
                last = k;
            }
            Some((covered, first, last))
        });
        vis.rect = tight;
        count
    }
}

/// The row scan [`Rasterizer::resolve`] and [`Rasterizer::count_covered`] share: for each row `y`
/// of the touched rectangle `r` (in a buffer `width` pixels wide), `row(y, span)` handles the
/// row's buffer indices `span` and returns how many pixels it covers and the offsets in the span
/// of its first and last (ignored when none), or `None` to stop (a buffer shorter than `r`).
/// Returns the covered count and the tight covered rectangle.
fn scan_rows(
    r: PixelRect,
    width: usize,
    mut row: impl FnMut(u32, RangeInclusive<usize>) -> Option<(usize, usize, usize)>,
) -> (usize, Option<PixelRect>) {
    let (x0, x1) = (r.x0 as usize, r.x1 as usize);
    let mut count = 0;
    let mut tight: Option<PixelRect> = None;
    for y in r.y0..=r.y1 {
        let base = y as usize * width;
        let Some((covered, first, last)) = row(y, base + x0..=base + x1) else {
            break;
        };
        if covered == 0 {
            continue;
        }
        count += covered;
        let p = PixelRect {
            x0: (x0 + first) as u32,
            y0: y,
            x1: (x0 + last) as u32,
            y1: y,
        };
        tight = Some(tight.map_or(p, |t| t.union(p)));
    }
    (count, tight)
}

/// `1/z = a·(u − cx) + b·(v − cy) + c` over a triangle's plane, f32 for the scan loop.
struct InvZPlane {
    a: f32,
    b: f32,
    c: f32,
}

/// Image size and intrinsics in the forms the loops need.
struct Screen {
    w: i64,
    h: i64,
    cx: f32,
    cy: f32,
    fx: f64,
    fy: f64,
    cx64: f64,
    cy64: f64,
}

impl Screen {
    fn new(intr: &Intrinsics) -> Self {
        Self {
            w: intr.width as i64,
            h: intr.height as i64,
            cx: intr.cx as f32,
            cy: intr.cy as f32,
            fx: intr.fx,
            fy: intr.fy,
            cx64: intr.cx,
            cy64: intr.cy,
        }
    }
}

/// One edge a→b: its fixed-point edge function at the scan start (biased by the fill rule so
/// that "covered" is `≥ 0`) and its increments per pixel step in x and y.
struct Edge {
    start: i64,
    step_x: i64,
    step_y: i64,
}

impl Edge {
    fn new(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> Self {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        // E(p) = dx·(p.y − a.y) − dy·(p.x − a.x), > 0 inside for our orientation.
        let e = dx * (p[1] - a[1]) - dy * (p[0] - a[0]);
        // Top-left rule (y down, interior on the right of a→b): a top edge runs in +x with dy = 0,
        // a left edge runs upwards (dy < 0). Pixels exactly on other edges are not covered.
        let top_left = dy < 0 || (dy == 0 && dx > 0);
        Self {
            start: if top_left { e } else { e - 1 },
            step_x: -dy * SUB,
            step_y: dx * SUB,
        }
    }
}

fn tri_indices(tri: &[u32; 3], n: usize) -> Option<[usize; 3]> {
    let idx = tri.map(|i| i as usize);
    idx.iter().all(|&i| i < n).then_some(idx)
}

fn to_fixed(x: f64) -> i64 {
    (x * SUB as f64).round() as i64
}

/// Fixed-point screen position of a clipped camera-space point (z ≥ z_near by construction; the
/// guard band bounds the result, the clamp only absorbs rounding).
fn fixed_point(screen: &Screen, p: DVec3) -> [i64; 2] {
    let z = p.z.max(f64::MIN_POSITIVE);
    let lim = |x: f64, side: i64| x.clamp(-GUARD - 1.0, side as f64 + GUARD + 1.0);
    [
        to_fixed(lim(screen.fx * p.x / z + screen.cx64, screen.w)),
        to_fixed(lim(screen.fy * p.y / z + screen.cy64, screen.h)),
    ]
}

/// ⌈a / SUB⌉ for fixed-point a: the first pixel whose sample is ≥ a.
fn ceil_div(a: i64) -> i64 {
    (a + SUB - 1).div_euclid(SUB)
}

/// ⌊a / SUB⌋ for fixed-point a: the last pixel whose sample is ≤ a.
fn floor_div(a: i64) -> i64 {
    a.div_euclid(SUB)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::TriMesh;

    fn scene() -> (TriMesh, Intrinsics) {
        let mut m = TriMesh::uv_sphere([0.02, -0.01, 0.5], 0.08, 12, 20);
        m.append(&TriMesh::uv_sphere([-0.05, 0.03, 0.45], 0.04, 8, 12));
        (m, Intrinsics::default_vga().scaled(160, 120).expect("valid size"))
    }

    #[test]
    fn render_ids_matches_render_and_leaves_buffers_clean() {
        let (m, k) = scene();
        let opts = RasterOptions {
            cull: CullMode::Back,
            ..RasterOptions::default()
        };
        let mut full = Rasterizer::new(opts);
        let reference = full
            .render(&m.vertices, &m.triangles, &k)
            .expect("renders")
            .clone();
        assert!(reference.is_resolved());
        // One rasterizer alternating full and ids-only frames of a moving mesh, at a size that
        // changes from frame to frame (its buffers are re-shaped in place): each frame's ids,
        // stats and rectangle must equal a fresh full render's, and the full frames' buffers too.
        let mut r = Rasterizer::new(opts);
        let sizes = [
            (160, 120),
            (160, 120),
            (200, 90),
            (120, 160),
            (160, 120),
            (200, 90),
        ];
        for (i, (dx, (w, h))) in [0.0f32, 0.01, -0.02, 0.0, 0.01, -0.01]
            .iter()
            .zip(sizes)
            .enumerate()
        {
            let k = Intrinsics::default_vga().scaled(w, h).expect("valid size");
            let moved: Vec<[f32; 3]> = m.vertices.iter().map(|v| [v[0] + dx, v[1], v[2]]).collect();
            let fresh = Rasterizer::new(opts)
                .render(&moved, &m.triangles, &k)
                .expect("renders")
                .clone();
            let ids_only = i % 2 == 1;
            let vis = if ids_only {
                r.render_ids(&moved, &m.triangles, &k)
            } else {
                r.render(&moved, &m.triangles, &k)
            }
            .expect("renders");
            assert_eq!(vis.is_resolved(), !ids_only);
            assert_eq!(
                vis.triangle_ids().data(),
                fresh.triangle_ids().data(),
                "frame {i}"
            );
            assert_eq!(vis.stats(), fresh.stats(), "frame {i}");
            assert_eq!(vis.covered_rect(), fresh.covered_rect(), "frame {i}");
            if ids_only {
                assert!(vis.barycentrics().data().iter().all(|b| *b == [0.0; 3]));
            } else {
                assert_eq!(vis.depth().data(), fresh.depth().data(), "frame {i}");
                assert_eq!(
                    vis.barycentrics().data(),
                    fresh.barycentrics().data(),
                    "frame {i}"
                );
            }
        }
        assert!(reference.stats().covered_pixels > 0);
    }
}
