//! A simple shaded colour rendering (Lambert + ambient) composited over a background image:
//! the skin of the synthetic source's colour frames and the mesh of the overlay sink.

use glam::Vec3;

use super::VisBuffer;
use crate::error::GeometryError;
use crate::image::Image;

/// Surface colour, linear values in [0, 1] per channel (mapped to 0–255 without gamma).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Colors<'a> {
    /// One colour for the whole mesh.
    Uniform([f32; 3]),
    /// One colour per vertex, interpolated (at least as many as vertices rendered).
    PerVertex(&'a [[f32; 3]]),
    /// One colour per triangle (at least as many as triangles rendered), e.g. by segment.
    PerTriangle(&'a [[f32; 3]]),
}

/// Lighting and compositing parameters for [`VisBuffer::shade`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadeOptions {
    /// Direction from the surface towards the light, camera frame (normalised internally; must be
    /// non-zero). Default: from above and behind the camera, `(0, −0.5, −1)`.
    pub light_dir: [f32; 3],
    /// Ambient term, fraction of the surface colour (default 0.3).
    pub ambient: f32,
    /// Diffuse (Lambert) weight (default 0.7).
    pub diffuse: f32,
    /// Interpolate area-weighted vertex normals (true, default) or use flat face normals.
    pub smooth: bool,
    /// Opacity of the mesh over the background, 0–1 (default 1).
    pub opacity: f32,
}

impl Default for ShadeOptions {
    fn default() -> Self {
        Self {
            light_dir: [0.0, -0.5, -1.0],
            ambient: 0.3,
            diffuse: 0.7,
            smooth: true,
            opacity: 1.0,
        }
    }
}

impl VisBuffer {
    /// The mesh shaded with `colors` over `background` (same size as the render); see
    /// [`VisBuffer::shade_into`].
    pub fn shade(
        &self,
        colors: Colors<'_>,
        opts: &ShadeOptions,
        background: &Image<[u8; 3]>,
    ) -> Result<Image<[u8; 3]>, GeometryError> {
        let mut out = background.clone();
        self.shade_into(colors, opts, &mut out)?;
        Ok(out)
    }

    /// Shades the covered pixels of `target` in place:
    /// `c·(ambient + diffuse·max(0, n·l))`, blended over the pixel by `opacity`. Normals are
    /// turned to face the camera (two-sided lighting). Errors on a size or colour-count mismatch
    /// or a zero light direction.
    pub fn shade_into(
        &self,
        colors: Colors<'_>,
        opts: &ShadeOptions,
        target: &mut Image<[u8; 3]>,
    ) -> Result<(), GeometryError> {
        target.check_size("background vs render", self.width(), self.height())?;
        let light =
            Vec3::from_array(opts.light_dir)
                .try_normalize()
                .ok_or(GeometryError::InvalidParameter {
                    name: "light_dir",
                    value: 0.0,
                    reason: "must be a non-zero, finite direction",
                })?;
        match colors {
            Colors::PerVertex(c) if c.len() < self.vertices.len() => {
                return Err(GeometryError::AttributeCount {
                    what: "per-vertex colour",
                    expected: self.vertices.len(),
                    got: c.len(),
                });
            }
            Colors::PerTriangle(c) if c.len() < self.triangles.len() => {
                return Err(GeometryError::AttributeCount {
                    what: "per-triangle colour",
                    expected: self.triangles.len(),
                    got: c.len(),
                });
            }
            _ => {}
        }
        let vnormals: Vec<Vec3> = if opts.smooth {
            vertex_normals(&self.vertices, &self.triangles)
                .into_iter()
                .map(Vec3::from_array)
                .collect()
        } else {
            Vec::new()
        };
        let alpha = opts.opacity.clamp(0.0, 1.0);
        let (ifx, ify) = (1.0 / self.intr.fx as f32, 1.0 / self.intr.fy as f32);
        let (cx, cy) = (self.intr.cx as f32, self.intr.cy as f32);
        let dst = target.data_mut();
        self.for_each_covered(|i, x, y, id, b| {
            let Some(tri) = self.triangles.get(id as usize) else {
                return;
            };
            let corner = |k: usize| tri[k] as usize;
            let color = match colors {
                Colors::Uniform(c) => Vec3::from_array(c),
                Colors::PerVertex(c) => {
                    let at = |k| c.get(corner(k)).map_or(Vec3::ZERO, |v| Vec3::from_array(*v));
                    at(0) * b[0] + at(1) * b[1] + at(2) * b[2]
                }
                Colors::PerTriangle(c) => c.get(id as usize).map_or(Vec3::ZERO, |v| Vec3::from_array(*v)),
            };
            let view = Vec3::new((x as f32 - cx) * ifx, (y as f32 - cy) * ify, 1.0);
            let normal = if opts.smooth {
                let at = |k| vnormals.get(corner(k)).copied().unwrap_or(Vec3::ZERO);
                (at(0) * b[0] + at(1) * b[1] + at(2) * b[2]).try_normalize()
            } else {
                None
            }
            .or_else(|| self.face_normal(id).map(|n| n.as_vec3()))
            .unwrap_or(-Vec3::Z);
            // Two-sided: the lit side is the one facing the camera (n·view < 0).
            let normal = if normal.dot(view) > 0.0 { -normal } else { normal };
            let shade = opts.ambient + opts.diffuse * normal.dot(light).max(0.0);
            let lit = (color * shade).clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
            if let Some(px) = dst.get_mut(i) {
                for (c, l) in px.iter_mut().zip(lit.to_array()) {
                    // Round half up; the saturating `as` keeps it in 0–255.
                    *c = (*c as f32 * (1.0 - alpha) + l * alpha + 0.5) as u8;
                }
            }
        });
        Ok(())
    }
}

/// Area-weighted vertex normals (sum of the adjacent faces' `(v1−v0)×(v2−v0)`, normalised);
/// zero for unused vertices. Triangles with out-of-range indices are ignored.
pub fn vertex_normals(vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![Vec3::ZERO; vertices.len()];
    for tri in triangles {
        let (Some(a), Some(b), Some(c)) = (
            vertices.get(tri[0] as usize),
            vertices.get(tri[1] as usize),
            vertices.get(tri[2] as usize),
        ) else {
            continue;
        };
        let (a, b, c) = (Vec3::from_array(*a), Vec3::from_array(*b), Vec3::from_array(*c));
        let n = (b - a).cross(c - a);
        if !n.is_finite() {
            continue;
        }
        for &i in tri {
            if let Some(slot) = acc.get_mut(i as usize) {
                *slot += n;
            }
        }
    }
    acc.into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::ZERO).to_array())
        .collect()
}
