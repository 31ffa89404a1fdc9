//! The static world behind the synthetic hand: a textured back wall, a wooden table plane and
//! clutter (boxes, spheres) at 0.7–1.2 m, rendered once per run into a depth and colour layer.
//!
//! Textures are procedural (hashed value noise) and depend only on the seed, so the background is
//! deterministic and costs nothing per frame; the hands, the ball and the forearm are rendered on
//! top of it each frame (`render.rs`).

use crate::rng::Rng;
use sharpy_geometry::{GeometryError, Image, Intrinsics, NO_TRIANGLE, RasterOptions, Rasterizer, TriMesh};
use std::sync::Arc;

/// The surface look of a scene object: how its albedo varies over its surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// Mottled plaster with a faint tile grid.
    Wall {
        /// Base colour (linear 0–1).
        base: [f32; 3],
        /// Tile size (m).
        tile: f32,
    },
    /// Wood: stripes along x, warped by noise.
    Wood {
        /// Base colour.
        base: [f32; 3],
    },
    /// Painted with stripes of a second colour.
    Striped {
        /// First colour.
        a: [f32; 3],
        /// Second colour.
        b: [f32; 3],
        /// Stripe period (m).
        period: f32,
    },
    /// Checkerboard of two colours.
    Checker {
        /// First colour.
        a: [f32; 3],
        /// Second colour.
        b: [f32; 3],
        /// Square size (m).
        size: f32,
    },
    /// A photograph, mapped onto the plane across the surface normal's largest axis and tiled
    /// (mirrored at the edges so the tiling shows no seams).
    Photo {
        /// The image (RGB8).
        image: Arc<Image<[u8; 3]>>,
        /// Metres per image width.
        size: f32,
        /// Offset of the mapping (m).
        shift: [f32; 2],
        /// Colour gain per channel.
        tint: [f32; 3],
    },
}

impl Material {
    /// Albedo at camera-frame point `p` (m) of a surface with normal `n`.
    pub fn albedo(&self, p: [f32; 3], n: [f32; 3], seed: u32) -> [f32; 3] {
        match *self {
            Material::Wall { base, tile } => {
                let n = 0.85 + 0.15 * fbm(p[0] * 9.0, p[1] * 9.0, seed);
                let gx = (p[0] / tile).fract().abs();
                let gy = (p[1] / tile).fract().abs();
                let grout = if gx < 0.02 || gy < 0.02 { 0.8 } else { 1.0 };
                base.map(|c| c * n * grout)
            }
            Material::Wood { base } => {
                let warp = 0.02 * fbm(p[0] * 4.0, p[2] * 4.0, seed);
                let ring = ((p[2] + warp) * 140.0).sin() * 0.5 + 0.5;
                let n = 0.8 + 0.12 * ring + 0.08 * fbm(p[0] * 30.0, p[2] * 3.0, seed ^ 7);
                base.map(|c| c * n)
            }
            Material::Striped { a, b, period } => {
                let s = ((p[0] + p[1] + p[2]) / period).rem_euclid(1.0);
                if s < 0.5 { a } else { b }
            }
            Material::Checker { a, b, size } => {
                let k = (p[0] / size).floor() + (p[1] / size).floor() + (p[2] / size).floor();
                if (k as i64).rem_euclid(2) == 0 { a } else { b }
            }
            Material::Photo {
                ref image,
                size,
                shift,
                tint,
            } => {
                let axis = (0..3)
                    .max_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs()))
                    .unwrap_or(2);
                let (u, v) = match axis {
                    0 => (p[2], p[1]),
                    1 => (p[0], p[2]),
                    _ => (p[0], p[1]),
                };
                let (w, h) = image.size();
                let px = w as f32 / size.max(1e-3);
                // Mirrored tiling: position t in [0, 2·len) folds back into [0, len).
                let fold = |t: f32, len: u32| {
                    let l = len.max(1) as f32;
                    let t = t.rem_euclid(2.0 * l);
                    (if t < l { t } else { 2.0 * l - 1.0 - t }).clamp(0.0, l - 1.0) as u32
                };
                let c = image
                    .get(fold((u + shift[0]) * px, w), fold((v + shift[1]) * px, h))
                    .copied()
                    .unwrap_or([128; 3]);
                std::array::from_fn(|k| (c[k] as f32 / 255.0 * tint[k]).min(1.0))
            }
        }
    }
}

/// How the scene looks: the wall, the table and the clutter, and the light.
#[derive(Clone, Debug)]
pub struct SceneStyle {
    /// Wall material.
    pub wall: Material,
    /// Wall distance (m).
    pub wall_z: f32,
    /// Table material.
    pub table: Material,
    /// Table height: the plane y = `table_y` (m, camera y points down), before the pitch.
    pub table_y: f32,
    /// Where the table's near edge is (m, z before the pitch).
    pub table_near: f32,
    /// How far the camera looks down (rad about its x axis; 0 = level): the whole scene is
    /// rotated by it, so a pitched camera sees the table from above.
    pub pitch: f32,
    /// Clutter objects: (mesh, material).
    pub clutter: Vec<(TriMesh, Material)>,
    /// Direction towards the light (camera frame, unit).
    pub light: [f32; 3],
    /// Ambient fraction.
    pub ambient: f32,
    /// Seed of the textures.
    pub texture_seed: u32,
}

impl SceneStyle {
    /// The scene of `seed`; `randomize` varies colours, textures, table height and light much more
    /// (training data), otherwise a calm default room with seed-dependent clutter.
    pub fn new(seed: u64, randomize: bool) -> Self {
        Self::build(seed, randomize, None, &[])
    }

    /// A randomized scene whose wall, table and clutter are, each with some probability,
    /// `photos` mapped onto them (real textures beside the procedural ones; none when empty).
    /// `looking_down` = (pitch, table height): a head-mounted camera pitched down by `pitch`
    /// (rad) over a table `table_y` below it (m), which, reaching under the camera, fills most of
    /// the view.
    pub fn with_photos(seed: u64, looking_down: Option<(f32, f32)>, photos: &[Arc<Image<[u8; 3]>>]) -> Self {
        Self::build(seed, true, looking_down, photos)
    }

    fn build(
        seed: u64,
        randomize: bool,
        looking_down: Option<(f32, f32)>,
        photos: &[Arc<Image<[u8; 3]>>],
    ) -> Self {
        let mut rng = Rng::stream(seed, 0x0005_CE4E, 0);
        let mut colour = |lo: f64, hi: f64| -> [f32; 3] {
            [
                rng.range(lo, hi) as f32,
                rng.range(lo, hi) as f32,
                rng.range(lo, hi) as f32,
            ]
        };
        let (mut wall, mut table, wall_z, table_y) = if randomize {
            let wall = Material::Wall {
                base: colour(0.2, 0.95),
                tile: 0.1 + 0.3 * (seed % 5) as f32 / 5.0,
            };
            let table = Material::Wood {
                base: colour(0.2, 0.8),
            };
            (
                wall,
                table,
                1.3 + (seed % 7) as f32 * 0.1,
                0.16 + (seed % 5) as f32 * 0.02,
            )
        } else {
            let wall = Material::Wall {
                base: [0.78, 0.76, 0.7],
                tile: 0.25,
            };
            let table = Material::Wood {
                base: [0.62, 0.42, 0.25],
            };
            (wall, table, 1.6, 0.2)
        };
        let (pitch, table_y, table_near) = match looking_down {
            Some((pitch, y)) => (pitch, y, -0.6),
            None => (0.0, table_y, 0.3),
        };
        let mut rng = Rng::stream(seed, 0xC1_077E, 0);
        let count = if randomize { 2 + rng.below(5) } else { 3 };
        let mut clutter = Vec::new();
        for k in 0..count {
            // Alternate sides so objects fill both halves of the view behind the hand.
            let side = if k % 2 == 0 { -1.0 } else { 1.0 };
            let x = side * rng.range(0.12, 0.4) as f32;
            let z = rng.range(0.7, 1.2) as f32;
            let size = rng.range(0.05, 0.15) as f32;
            let c1 = [
                rng.range(0.1, 0.9) as f32,
                rng.range(0.1, 0.9) as f32,
                rng.range(0.1, 0.9) as f32,
            ];
            let c2 = c1.map(|c| (1.0 - c) * 0.8 + 0.1);
            let material = match rng.below(3) {
                0 => Material::Striped {
                    a: c1,
                    b: c2,
                    period: size * 0.4,
                },
                1 => Material::Checker {
                    a: c1,
                    b: c2,
                    size: size * 0.3,
                },
                _ => Material::Striped {
                    a: c1,
                    b: c1.map(|c| c * 0.8),
                    period: size,
                },
            };
            let mesh = if rng.below(2) == 0 {
                let h = size * rng.range(0.8, 2.0) as f32;
                cuboid(
                    [x, table_y - h / 2.0, z],
                    [size / 2.0, h / 2.0, size / 2.0],
                    rng.range(0.0, 1.5) as f32,
                )
            } else {
                let r = size / 2.0;
                TriMesh::uv_sphere([x, table_y - r, z], r, 12, 20)
            };
            clutter.push((mesh, material));
        }
        if !photos.is_empty() {
            // Its own stream: the procedural draws above stay what they are without photos.
            let mut rng = Rng::stream(seed, 0x0000_F070, 0);
            let photo = |rng: &mut Rng, size: (f64, f64)| Material::Photo {
                image: photos[rng.below(photos.len() as u64) as usize].clone(),
                size: rng.range(size.0, size.1) as f32,
                shift: [rng.range(0.0, 3.0) as f32, rng.range(0.0, 3.0) as f32],
                tint: [0, 1, 2].map(|_| rng.range(0.7, 1.2) as f32),
            };
            if rng.uniform() < 0.5 {
                wall = photo(&mut rng, (0.4, 1.6));
            }
            if rng.uniform() < 0.5 {
                table = photo(&mut rng, (0.3, 1.2));
            }
            for (_, m) in clutter.iter_mut() {
                if rng.uniform() < 0.4 {
                    *m = photo(&mut rng, (0.1, 0.4));
                }
            }
        }
        let mut rng = Rng::stream(seed, 0x0001_1947, 0);
        let light = if randomize {
            unit3([rng.range(-0.7, 0.7) as f32, rng.range(-1.0, 0.2) as f32, -1.0])
        } else {
            unit3([0.3, -0.6, -1.0])
        };
        SceneStyle {
            wall,
            wall_z,
            table,
            table_y,
            table_near,
            pitch,
            clutter,
            light,
            ambient: if randomize {
                rng.range(0.2, 0.5) as f32
            } else {
                0.35
            },
            texture_seed: (seed as u32) ^ 0x7E57,
        }
    }
}

/// The rendered background: ideal depth, shaded colour and the cosine between surface normal and
/// viewing ray (the depth sensor loses grazing surfaces).
#[derive(Clone, Debug)]
pub struct Background {
    /// Depth (m), 0 where nothing is (never, with the wall).
    pub depth: Image<f32>,
    /// Shaded colour.
    pub color: Image<[u8; 3]>,
    /// |cos| of the angle between surface normal and viewing ray.
    pub facing: Image<f32>,
}

/// A box of half-extents `h` centred at `c`, turned by `yaw` about the vertical, outward-wound
/// (24 vertices so every face has its own corners).
pub fn cuboid(c: [f32; 3], h: [f32; 3], yaw: f32) -> TriMesh {
    let (s, co) = yaw.sin_cos();
    let corner = |x: f32, y: f32, z: f32| {
        let (px, pz) = (x * h[0], z * h[2]);
        [c[0] + co * px + s * pz, c[1] + y * h[1], c[2] - s * px + co * pz]
    };
    // Each face: four corners counter-clockwise seen from outside (normal = axis · sign).
    let faces: [[[f32; 3]; 4]; 6] = [
        [[1., -1., -1.], [1., 1., -1.], [1., 1., 1.], [1., -1., 1.]],
        [[-1., -1., 1.], [-1., 1., 1.], [-1., 1., -1.], [-1., -1., -1.]],
        [[-1., 1., -1.], [-1., 1., 1.], [1., 1., 1.], [1., 1., -1.]],
        [[-1., -1., 1.], [-1., -1., -1.], [1., -1., -1.], [1., -1., 1.]],
        [[-1., -1., 1.], [1., -1., 1.], [1., 1., 1.], [-1., 1., 1.]],
        [[1., -1., -1.], [-1., -1., -1.], [-1., 1., -1.], [1., 1., -1.]],
    ];
    let mut mesh = TriMesh::default();
    for f in faces {
        mesh.append(&TriMesh::quad(f.map(|p| corner(p[0], p[1], p[2]))));
    }
    mesh
}

/// The wall, table and clutter of a style, camera frame (sized to fill `intr`'s view), with
/// each triangle's material: what the background is rendered from, by either camera.
pub fn background_mesh(style: &SceneStyle, intr: &Intrinsics) -> (TriMesh, Vec<Material>) {
    let far = style.wall_z;
    // The wall and the table extend well past the view frustum.
    let (wx, wy) = (
        far * (intr.width as f32 / intr.fx as f32 + 0.5),
        far * (intr.height as f32 / intr.fy as f32 + 0.5),
    );
    let mut mesh = TriMesh::quad([[-wx, -wy, far], [-wx, wy, far], [wx, wy, far], [wx, -wy, far]]);
    let mut materials = vec![style.wall.clone(); 2];
    let ty = style.table_y;
    let near = style.table_near;
    mesh.append(&TriMesh::quad([
        [-wx, ty, near],
        [-wx, ty, far],
        [wx, ty, far],
        [wx, ty, near],
    ]));
    materials.extend(std::iter::repeat_n(style.table.clone(), 2));
    for (m, mat) in &style.clutter {
        mesh.append(m);
        materials.extend(std::iter::repeat_n(mat.clone(), m.triangles.len()));
    }
    if style.pitch != 0.0 {
        // The camera looks down by `pitch`: the scene turns up about the camera's x axis.
        let (s, c) = style.pitch.sin_cos();
        for v in &mut mesh.vertices {
            *v = [v[0], v[1] * c - v[2] * s, v[1] * s + v[2] * c];
        }
    }
    (mesh, materials)
}

/// Renders the static scene once.
pub fn render_background(style: &SceneStyle, intr: &Intrinsics) -> Result<Background, GeometryError> {
    let (mesh, materials) = background_mesh(style, intr);
    let mut raster = Rasterizer::new(RasterOptions::default());
    let vis = raster.render(&mesh.vertices, &mesh.triangles, intr)?;
    let (w, h) = (intr.width, intr.height);
    let mut depth = Image::new(w, h, 0.0f32);
    let mut color = Image::new(w, h, [0u8; 3]);
    let mut facing = Image::new(w, h, 0.0f32);
    let light = style.light;
    let ids = vis.triangle_ids();
    let z = vis.depth();
    for y in 0..h {
        for x in 0..w {
            let (Some(&id), Some(&zz)) = (ids.get(x, y), z.get(x, y)) else {
                continue;
            };
            if id == NO_TRIANGLE {
                continue;
            }
            let ray = intr.ray(x as f64, y as f64).map(|v| v as f32);
            let p = ray.map(|r| r * zz);
            let n = face_normal(&mesh, id as usize).unwrap_or([0.0, 0.0, -1.0]);
            let cos_view = -dot3(n, unit3(ray));
            let n = if cos_view < 0.0 { n.map(|v| -v) } else { n };
            let mat = materials.get(id as usize).unwrap_or(&style.wall);
            let albedo = mat.albedo(p, n, style.texture_seed);
            let shade = style.ambient + (1.0 - style.ambient) * dot3(n, light).max(0.0);
            depth.set(x, y, zz);
            facing.set(x, y, cos_view.abs());
            color.set(x, y, to_u8(albedo.map(|c| c * shade)));
        }
    }
    Ok(Background { depth, color, facing })
}

fn face_normal(mesh: &TriMesh, tri: usize) -> Option<[f32; 3]> {
    let t = mesh.triangles.get(tri)?;
    let [a, b, c] = [
        *mesh.vertices.get(t[0] as usize)?,
        *mesh.vertices.get(t[1] as usize)?,
        *mesh.vertices.get(t[2] as usize)?,
    ];
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    Some(unit3([
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]))
}

/// Linear colour (0–1) to bytes.
pub fn to_u8(c: [f32; 3]) -> [u8; 3] {
    // `as` saturates; +0.5 rounds.
    c.map(|v| (v * 255.0 + 0.5) as u8)
}

/// Dot product.
pub fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Unit vector (zero stays zero).
pub fn unit3(a: [f32; 3]) -> [f32; 3] {
    let n = dot3(a, a).sqrt();
    if n > 0.0 { a.map(|v| v / n) } else { a }
}

/// Hash of a lattice point to [0, 1).
fn hash2(x: i32, y: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8DA6_B343)
        ^ (y as u32).wrapping_mul(0xD816_3841)
        ^ seed.wrapping_mul(0xCB1A_B31F);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5BD1_E995);
    h ^= h >> 15;
    (h & 0xFF_FFFF) as f32 / 16_777_216.0
}

/// Bilinear value noise in [0, 1).
fn value_noise(x: f32, y: f32, seed: u32) -> f32 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (ix, iy) = (x0 as i32, y0 as i32);
    let a = hash2(ix, iy, seed);
    let b = hash2(ix + 1, iy, seed);
    let c = hash2(ix, iy + 1, seed);
    let d = hash2(ix + 1, iy + 1, seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Three octaves of value noise, in [0, 1).
pub fn fbm(x: f32, y: f32, seed: u32) -> f32 {
    (value_noise(x, y, seed) * 0.57
        + value_noise(2.0 * x, 2.0 * y, seed ^ 1) * 0.29
        + value_noise(4.0 * x, 4.0 * y, seed ^ 2) * 0.14)
        .clamp(0.0, 0.999)
}
