//! Camera geometry and a CPU rasterizer: the pixel/metre layer under every sharpy node.
//! Sources render with it, `match` back-projects with it, `refine` differentiates through it.
//!
//! Conventions (shared by every item of this crate):
//! - Camera frame: OpenCV, x right, y down, z forward, metres.
//! - Pixel (u, v) — column u, row v — has its centre at exactly (u, v) in projected coordinates
//!   (`u = fx·x/z + cx`), so `cx = (width − 1)/2` is the image centre. The rasterizer samples at
//!   integer coordinates and [`Intrinsics::unproject`] inverts [`Intrinsics::project`], so rendered
//!   depth back-projects onto the rendered surface.
//! - Depth images: `Image<u16>` in millimetres at the edge, `Image<f32>` in metres inside; 0 means
//!   missing.
//! - Triangles are vertex-index triples; a front face is counter-clockwise seen from outside in a
//!   right-handed frame (MANO's convention), i.e. its normal `(v1−v0)×(v2−v0)` points outwards.
//! - Nothing here panics on bad input: bad sizes and intrinsics are typed errors, bad triangles
//!   are skipped and counted.
//!
//! Modules: [`image`] (the owned image type), [`camera`] (pinhole intrinsics), [`depth`]
//! (back-projection and normals), [`raster`] (visibility-buffer rasterizer, attribute images,
//! shading, barycentric derivatives), [`register`] (depth moved onto the colour camera's grid),
//! [`shapes`] (procedural meshes for tests, benches and scenes).
//!
//! ```
//! use sharpy_geometry::{backproject, CullMode, Intrinsics, RasterOptions, Rasterizer, TriMesh};
//!
//! let k = Intrinsics::default_vga();
//! let ball = TriMesh::uv_sphere([0.0, 0.0, 0.5], 0.05, 16, 24);
//! let mut raster = Rasterizer::new(RasterOptions { cull: CullMode::Back, ..Default::default() });
//! let vis = raster.render(&ball.vertices, &ball.triangles, &k)?;
//! let depth_mm = vis.depth_mm(); // what a camera would deliver
//! let mask = vis.mask();
//! let points = backproject(&depth_mm, &k)?; // back onto the surface, within quantisation
//! assert_eq!(mask.get(320, 240), Some(&255));
//! assert!((points.get(320, 240).unwrap()[2] - 0.45).abs() < 1e-3);
//! // Per-vertex attributes (here the positions themselves) interpolated per pixel.
//! let f = vis.interpolate(&ball.vertices, [0.0; 3])?;
//! assert!((f.get(320, 240).unwrap()[2] - 0.45).abs() < 1e-3);
//! # Ok::<(), sharpy_geometry::GeometryError>(())
//! ```

#![warn(missing_docs)]

pub mod camera;
pub mod depth;
pub mod error;
pub mod image;
pub mod raster;
pub mod register;
pub mod shapes;

pub use camera::Intrinsics;
pub use depth::{DepthValue, PixelPoint, backproject, backproject_points, normals_from_points};
pub use error::GeometryError;
pub use image::Image;
pub use raster::{
    BarycentricJacobian, Colors, CullMode, Interpolate, NO_TRIANGLE, PixelRect, RasterOptions, RasterStats,
    Rasterizer, Sample, ShadeOptions, VisBuffer, barycentric_gradients, vertex_normals,
};
pub use register::{Extrinsic, RegisterStats, Registration};
pub use shapes::TriMesh;
