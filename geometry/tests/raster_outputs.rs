//! Images derived from the visibility buffer (depth, mask, attributes, shading) and the analytic
//! barycentric Jacobians.

mod common;

use common::plane_distance;
use sharpy_geometry::{
    Colors, CullMode, GeometryError, Image, Intrinsics, RasterOptions, Rasterizer, ShadeOptions, TriMesh,
    backproject, barycentric_gradients,
};

fn sphere() -> (TriMesh, [f64; 3], f64) {
    let c = [0.01, -0.02, 0.5];
    let r = 0.1;
    (TriMesh::uv_sphere([0.01, -0.02, 0.5], 0.1, 32, 64), c, r)
}

#[test]
fn rendered_depth_backprojects_onto_the_mesh() {
    let k = Intrinsics::default_vga();
    let (mesh, c, r) = sphere();
    let mut rast = Rasterizer::new(RasterOptions {
        cull: CullMode::Back,
        ..RasterOptions::default()
    });
    let vis = rast.render(&mesh.vertices, &mesh.triangles, &k).unwrap();
    let covered = vis.stats().covered_pixels;
    assert!(covered > 40_000, "{covered}");
    let points = backproject(vis.depth(), &k).unwrap();
    let mm_points = backproject(&vis.depth_mm(), &k).unwrap();
    let mut n = 0;
    for (u, v, s) in vis.covered() {
        let p = points.get(u, v).unwrap().map(f64::from);
        let tri = mesh.triangles[s.triangle as usize].map(|i| mesh.vertices[i as usize].map(f64::from));
        assert!(
            plane_distance(p, tri) < 1e-5,
            "({u},{v}) off its triangle's plane"
        );
        let dist = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
        assert!((dist - r).abs() < 1e-3, "({u},{v}) {dist}");
        let q = mm_points.get(u, v).unwrap().map(f64::from);
        let dq = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        assert!(dq < 1e-3, "mm quantisation moved ({u},{v}) by {dq}");
        n += 1;
    }
    assert_eq!(n, covered);
    // Uncovered pixels are missing depth.
    assert_eq!(vis.depth().data().iter().filter(|&&z| z > 0.0).count(), covered);
    assert_eq!(vis.mask().data().iter().filter(|&&m| m == 255).count(), covered);
}

#[test]
fn interpolated_positions_equal_backprojected_depth() {
    // Perspective-correct barycentrics: interpolating vertex positions gives the surface point
    // on the pixel's ray.
    let k = Intrinsics::default_vga().scaled(200, 150).unwrap();
    let (mesh, ..) = sphere();
    let mut rast = Rasterizer::new(RasterOptions::default());
    let vis = rast.render(&mesh.vertices, &mesh.triangles, &k).unwrap();
    let pos = vis.interpolate(&mesh.vertices, [f32::NAN; 3]).unwrap();
    let back = backproject(vis.depth(), &k).unwrap();
    let mut worst = 0.0f32;
    for (u, v, p) in pos.pixels() {
        let q = back.get(u, v).unwrap();
        if vis.sample(u, v).is_none() {
            assert!(p[0].is_nan() && q[0].is_nan());
            continue;
        }
        for i in 0..3 {
            assert!((p[i] - q[i]).abs() < 2e-6, "({u},{v}) {p:?} vs {q:?}");
        }
        let b = vis.sample(u, v).unwrap().bary;
        assert!((b[0] + b[1] + b[2] - 1.0).abs() < 1e-5);
        worst = b.iter().fold(worst, |w, &x| w.max(-x).max(x - 1.0));
    }
    // Coverage uses snapped vertices, barycentrics the exact triangle: a hair outside [0, 1].
    eprintln!("worst barycentric overshoot {worst}");
    assert!(worst < 1e-3, "{worst}");
    // Scalars, u8 colours, per-triangle labels, custom blends.
    let zs: Vec<f32> = mesh.vertices.iter().map(|v| v[2]).collect();
    let zi = vis.interpolate(&zs, 0.0f32).unwrap();
    for (u, v, z) in zi.pixels() {
        assert!((z - vis.depth().get(u, v).unwrap()).abs() < 2e-6);
    }
    let grey = vec![[200u8, 100, 0]; mesh.vertices.len()];
    let col = vis.interpolate(&grey, [0u8; 3]).unwrap();
    assert!(
        vis.covered()
            .all(|(u, v, _)| col.get(u, v) == Some(&[200, 100, 0]))
    );
    let labels: Vec<u8> = (0..mesh.triangles.len()).map(|t| (t % 200) as u8 + 1).collect();
    let lab = vis.per_triangle(&labels, 0).unwrap();
    assert!(
        vis.covered()
            .all(|(u, v, s)| lab.get(u, v) == Some(&labels[s.triangle as usize]))
    );
    let mut out = Image::new(k.width, k.height, -1.0f32);
    vis.interpolate_with(&zs, &mut out, |z, b| z[0] * b[0] + z[1] * b[1] + z[2] * b[2])
        .unwrap();
    assert_eq!(
        out.data().iter().filter(|&&z| z > 0.0).count(),
        vis.stats().covered_pixels
    );
    // Too few attributes, wrong output size.
    assert!(matches!(
        vis.interpolate(&zs[..10], 0.0),
        Err(GeometryError::AttributeCount { .. })
    ));
    assert!(vis.per_triangle(&labels[..5], 0).is_err());
    let mut wrong = Image::new(3, 3, 0.0f32);
    assert!(matches!(
        vis.interpolate_into(&zs, &mut wrong),
        Err(GeometryError::SizeMismatch { .. })
    ));
}

#[test]
fn normals_interpolate_and_shading_composites() {
    let k = Intrinsics::new(100.0, 100.0, 31.5, 31.5, 64, 64).unwrap();
    // A quad facing the camera, anticlockwise as seen in the image.
    let quad = TriMesh::quad([
        [-0.1, -0.1, 1.0],
        [-0.1, 0.1, 1.0],
        [0.1, 0.1, 1.0],
        [0.1, -0.1, 1.0],
    ]);
    let mut rast = Rasterizer::new(RasterOptions {
        cull: CullMode::Back,
        ..RasterOptions::default()
    });
    let vis = rast.render(&quad.vertices, &quad.triangles, &k).unwrap();
    assert!(vis.stats().covered_pixels > 300);
    let vn = sharpy_geometry::vertex_normals(&quad.vertices, &quad.triangles);
    assert!(vn.iter().all(|n| (n[2] + 1.0).abs() < 1e-6), "{vn:?}");
    let nimg = vis.interpolate(&vn, [0.0; 3]).unwrap();
    assert!(
        vis.covered()
            .all(|(u, v, _)| (nimg.get(u, v).unwrap()[2] + 1.0).abs() < 1e-5)
    );

    let bg = Image::new(64, 64, [10u8, 20, 30]);
    let head_on = ShadeOptions {
        light_dir: [0.0, 0.0, -1.0],
        ambient: 0.0,
        diffuse: 1.0,
        ..Default::default()
    };
    for smooth in [true, false] {
        let opts = ShadeOptions { smooth, ..head_on };
        let img = vis.shade(Colors::Uniform([1.0, 0.5, 0.0]), &opts, &bg).unwrap();
        for (u, v, px) in img.pixels() {
            let want = if vis.sample(u, v).is_some() {
                [255, 128, 0]
            } else {
                [10, 20, 30]
            };
            assert_eq!(*px, want, "({u},{v})");
        }
    }
    // Light from the side: only ambient.
    let side = ShadeOptions {
        light_dir: [1.0, 0.0, 0.0],
        ambient: 0.2,
        diffuse: 0.8,
        ..Default::default()
    };
    let img = vis
        .shade(Colors::PerTriangle(&[[1.0; 3], [1.0; 3]]), &side, &bg)
        .unwrap();
    assert_eq!(img.get(32, 32), Some(&[51, 51, 51]));
    // Half opacity blends with the background.
    let half = ShadeOptions {
        opacity: 0.5,
        ..head_on
    };
    let img = vis
        .shade(Colors::PerVertex(&[[1.0, 1.0, 1.0]; 4]), &half, &bg)
        .unwrap();
    assert_eq!(img.get(32, 32), Some(&[133, 138, 143]));
    // Errors.
    assert!(
        vis.shade(Colors::Uniform([1.0; 3]), &head_on, &Image::new(2, 2, [0; 3]))
            .is_err()
    );
    assert!(vis.shade(Colors::PerVertex(&[[1.0; 3]]), &head_on, &bg).is_err());
    let dark = ShadeOptions {
        light_dir: [0.0; 3],
        ..head_on
    };
    assert!(vis.shade(Colors::Uniform([1.0; 3]), &dark, &bg).is_err());
}

#[test]
fn barycentric_gradients_match_finite_differences() {
    let k = Intrinsics::new(580.0, 610.0, 318.2, 241.7, 640, 480).unwrap();
    let mut rng = sharpy_rng::SplitMix64(12345);
    let mut rnd = move || rng.uniform() - 0.5;
    for _ in 0..50 {
        let tri: [[f64; 3]; 3] = std::array::from_fn(|_| [0.2 * rnd(), 0.2 * rnd(), 0.5 + 0.3 * rnd()]);
        let pixel = [320.0 + 200.0 * rnd(), 240.0 + 150.0 * rnd()];
        let Some(j) = barycentric_gradients(tri, pixel, &k) else {
            continue;
        };
        assert!((j.bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let h = 1e-7;
        for col in 0..9 {
            let (vj, c) = (col / 3, col % 3);
            let mut plus = tri;
            let mut minus = tri;
            plus[vj][c] += h;
            minus[vj][c] -= h;
            let (jp, jm) = (
                barycentric_gradients(plus, pixel, &k).unwrap(),
                barycentric_gradients(minus, pixel, &k).unwrap(),
            );
            let scale = 1.0 + j.d_bary.iter().map(|r| r[col].abs()).fold(0.0, f64::max);
            for i in 0..3 {
                let fd = (jp.bary[i] - jm.bary[i]) / (2.0 * h);
                assert!(
                    (fd - j.d_bary[i][col]).abs() < 1e-5 * scale,
                    "b{i} col {col}: {fd} vs {}",
                    j.d_bary[i][col]
                );
            }
            let fd = (jp.depth - jm.depth) / (2.0 * h);
            assert!(
                (fd - j.d_depth[col]).abs() < 1e-5 * (1.0 + j.d_depth[col].abs()),
                "z col {col}"
            );
            // Barycentrics sum to 1, so each column of ∂b sums to 0.
            assert!((0..3).map(|i| j.d_bary[i][col]).sum::<f64>().abs() < 1e-9 * scale);
        }
    }
    // A ray parallel to the triangle's plane has no hit.
    let edge_on = [[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.0, 2.0]];
    assert!(barycentric_gradients(edge_on, [k.cx + 1.0, k.cy], &k).is_none());
}

#[test]
fn visibility_jacobians_agree_with_the_rendered_barycentrics() {
    let k = Intrinsics::default_vga().scaled(160, 120).unwrap();
    let (mesh, ..) = sphere();
    let mut rast = Rasterizer::new(RasterOptions::default());
    let vis = rast.render(&mesh.vertices, &mesh.triangles, &k).unwrap();
    let mut checked = 0;
    for (u, v, s) in vis.covered().step_by(7) {
        let (tri, j) = vis.jacobian_at(u, v).unwrap();
        assert_eq!(tri, s.triangle);
        for i in 0..3 {
            assert!((j.bary[i] as f32 - s.bary[i]).abs() < 1e-5);
        }
        assert!((j.depth as f32 - s.depth).abs() < 1e-6);
        checked += 1;
    }
    assert!(checked > 100);
    assert!(vis.jacobian_at(0, 0).is_none());
}
