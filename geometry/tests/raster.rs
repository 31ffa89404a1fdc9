//! Rasterizer correctness: agreement with a brute-force ray caster, watertightness, clipping,
//! invalid and degenerate input, buffer reuse.

mod common;

use common::ray_cast;
use sharpy_geometry::{CullMode, Intrinsics, NO_TRIANGLE, RasterOptions, Rasterizer, TriMesh};

fn small_camera() -> Intrinsics {
    Intrinsics::default_vga()
        .scaled(160, 120)
        .expect("scaled intrinsics")
}

/// A sphere and a capsule overlapping it, in front of a tilted back plane.
fn scene() -> TriMesh {
    let mut m = TriMesh::uv_sphere([0.02, -0.01, 0.5], 0.08, 12, 20);
    m.append(&TriMesh::capsule(
        [-0.15, 0.05, 0.45],
        [0.1, 0.08, 0.55],
        0.025,
        4,
        12,
    ));
    // Listed anticlockwise as seen in the image (y down), so its front faces the camera.
    m.append(&TriMesh::quad([
        [-0.4, -0.3, 0.7],
        [-0.4, 0.3, 0.7],
        [0.4, 0.3, 0.8],
        [0.4, -0.3, 0.8],
    ]));
    m
}

fn compare_with_ray_cast(mesh: &TriMesh, k: &Intrinsics, opts: RasterOptions) -> (usize, usize) {
    let mut r = Rasterizer::new(opts);
    let vis = r
        .render(&mesh.vertices, &mesh.triangles, k)
        .expect("rendering the mesh");
    let (mut agree, mut total) = (0, 0);
    for v in 0..k.height {
        for u in 0..k.width {
            total += 1;
            let reference = ray_cast(&mesh.vertices, &mesh.triangles, k, u, v, opts.z_near as f64);
            match (reference, vis.sample(u, v)) {
                (None, None) => agree += 1,
                (Some((id, z)), Some(s)) if s.triangle == id => {
                    agree += 1;
                    assert!(
                        (s.depth as f64 - z).abs() < 1e-5,
                        "pixel ({u},{v}): depth {} vs {z}",
                        s.depth
                    );
                }
                (Some((_, z)), Some(s)) => {
                    // Different triangle at a shared edge: same surface, same depth.
                    assert!(
                        (s.depth as f64 - z).abs() < 1e-3,
                        "pixel ({u},{v}): depth {} vs {z}",
                        s.depth
                    );
                }
                _ => {}
            }
        }
    }
    (agree, total)
}

#[test]
fn agrees_with_brute_force_ray_cast() {
    let (agree, total) = compare_with_ray_cast(&scene(), &small_camera(), RasterOptions::default());
    eprintln!("ray cast agreement {agree}/{total}");
    assert!(agree as f64 >= 0.995 * total as f64, "{agree}/{total}");
}

#[test]
fn agrees_with_ray_cast_when_culling_back_faces() {
    // The scene's meshes are closed and outward-wound; the quad faces the camera.
    let opts = RasterOptions {
        cull: CullMode::Back,
        ..RasterOptions::default()
    };
    let (agree, total) = compare_with_ray_cast(&scene(), &small_camera(), opts);
    assert!(agree as f64 >= 0.995 * total as f64, "{agree}/{total}");
}

#[test]
fn agrees_with_ray_cast_across_the_near_plane() {
    // A floor that starts behind the camera and runs away from it, and a sphere cut by z_near.
    let mut m = TriMesh::quad([
        [-1.0, 0.1, -0.5],
        [-1.0, 0.1, 3.0],
        [1.0, 0.1, 3.0],
        [1.0, 0.1, -0.5],
    ]);
    m.append(&TriMesh::uv_sphere([0.0, -0.02, 0.05], 0.06, 10, 16));
    let opts = RasterOptions {
        z_near: 0.03,
        ..RasterOptions::default()
    };
    let k = small_camera();
    let (agree, total) = compare_with_ray_cast(&m, &k, opts);
    assert!(agree as f64 >= 0.995 * total as f64, "{agree}/{total}");
    let mut r = Rasterizer::new(opts);
    let vis = r.render(&m.vertices, &m.triangles, &k).unwrap();
    assert!(vis.stats().clipped > 0);
    assert!(
        vis.depth()
            .data()
            .iter()
            .all(|&z| z == 0.0 || z >= 0.03 * (1.0 - 1e-6))
    );
}

#[test]
fn closed_mesh_is_watertight() {
    // Render each front face alone: every pixel of the silhouette must be covered exactly once.
    let k = Intrinsics::new(90.0, 90.0, 31.5, 31.5, 64, 64).unwrap();
    let mesh = TriMesh::uv_sphere([0.003, -0.002, 0.5], 0.2, 9, 13);
    let opts = RasterOptions {
        cull: CullMode::Back,
        ..RasterOptions::default()
    };
    let mut r = Rasterizer::new(opts);
    let full = r.render(&mesh.vertices, &mesh.triangles, &k).unwrap().mask();
    let mut count = vec![0u32; 64 * 64];
    for t in &mesh.triangles {
        let vis = r.render(&mesh.vertices, std::slice::from_ref(t), &k).unwrap();
        for (c, &id) in count.iter_mut().zip(vis.triangle_ids().data()) {
            *c += (id != NO_TRIANGLE) as u32;
        }
    }
    for (i, (&c, &m)) in count.iter().zip(full.data()).enumerate() {
        assert_eq!(c, (m != 0) as u32, "pixel {i}: drawn {c} times, mask {m}");
    }
    assert!(full.data().iter().filter(|&&m| m != 0).count() > 1000);
}

#[test]
fn fill_rule_on_edges_through_pixel_centres() {
    // A planar grid whose vertices sit exactly on pixel centres, so many edges (horizontal,
    // vertical, diagonal) pass exactly through pixel centres: each pixel drawn at most once,
    // and exactly once strictly inside.
    let k = Intrinsics::new(100.0, 100.0, 0.0, 0.0, 40, 40).unwrap();
    let z = 1.0f32;
    let at = |u: f32, v: f32| [u / 100.0 * z, v / 100.0 * z, z];
    let mut m = TriMesh::default();
    let n = 6;
    for i in 0..=n {
        for j in 0..=n {
            m.vertices.push(at(4.0 + 5.0 * j as f32, 3.0 + 5.0 * i as f32));
        }
    }
    for i in 0..n {
        for j in 0..n {
            let a = i * (n + 1) + j;
            let (b, c, d) = (a + 1, a + n + 2, a + n + 1);
            // Alternate the diagonal so both diagonal directions occur.
            if (i + j) % 2 == 0 {
                m.triangles.extend([[a, b, c], [a, c, d]]);
            } else {
                m.triangles.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    let mut r = Rasterizer::new(RasterOptions::default());
    let mut count = vec![0u32; 40 * 40];
    for t in &m.triangles {
        let vis = r.render(&m.vertices, std::slice::from_ref(t), &k).unwrap();
        for (c, &id) in count.iter_mut().zip(vis.triangle_ids().data()) {
            *c += (id != NO_TRIANGLE) as u32;
        }
    }
    for v in 0..40u32 {
        for u in 0..40u32 {
            let c = count[(v * 40 + u) as usize];
            let inside = (5..34).contains(&u) && (4..33).contains(&v);
            let outside = !(4..=34).contains(&u) || !(3..=33).contains(&v);
            assert!(c <= 1, "({u},{v}) drawn {c} times");
            if inside {
                assert_eq!(c, 1, "({u},{v}) missing");
            }
            if outside {
                assert_eq!(c, 0, "({u},{v}) outside drawn");
            }
        }
    }
    // Top-left rule on the outer boundary: the left and top edges are in, right and bottom out.
    assert_eq!(count[(10 * 40 + 4) as usize], 1);
    assert_eq!(count[(3 * 40 + 10) as usize], 1);
    assert_eq!(count[(10 * 40 + 34) as usize], 0);
    assert_eq!(count[(33 * 40 + 10) as usize], 0);
}

#[test]
fn triangles_behind_the_near_plane_are_rejected() {
    let k = small_camera();
    let m = TriMesh::quad([
        [-1.0, -1.0, 0.005],
        [1.0, -1.0, 0.005],
        [1.0, 1.0, 0.005],
        [-1.0, 1.0, 0.005],
    ]);
    let behind = TriMesh::quad([
        [-1.0, -1.0, -1.0],
        [1.0, -1.0, -1.0],
        [1.0, 1.0, -1.0],
        [-1.0, 1.0, -1.0],
    ]);
    let mut r = Rasterizer::new(RasterOptions::default());
    for mesh in [m, behind] {
        let vis = r.render(&mesh.vertices, &mesh.triangles, &k).unwrap();
        assert_eq!(vis.stats().covered_pixels, 0);
        assert_eq!(vis.stats().outside, 2);
        assert!(vis.covered_rect().is_none());
    }
}

#[test]
fn huge_triangles_use_the_guard_band() {
    // Vertices hundreds of thousands of pixels off-screen; the plane must still fill the image.
    let k = small_camera();
    let m = TriMesh::quad([
        [-500.0, -500.0, 1.0],
        [500.0, -500.0, 1.0],
        [500.0, 500.0, 1.0],
        [-500.0, 500.0, 1.0],
    ]);
    let mut r = Rasterizer::new(RasterOptions::default());
    let vis = r.render(&m.vertices, &m.triangles, &k).unwrap();
    assert_eq!(vis.stats().covered_pixels, 160 * 120);
    assert_eq!(vis.stats().clipped, 2);
    assert!(vis.depth().data().iter().all(|&z| (z - 1.0).abs() < 1e-6));
}

#[test]
fn invalid_degenerate_and_empty_input() {
    let k = small_camera();
    let mut r = Rasterizer::new(RasterOptions::default());
    let vis = r.render(&[], &[], &k).unwrap();
    assert_eq!(vis.stats().covered_pixels, 0);
    assert_eq!(vis.mask().data().iter().filter(|&&m| m != 0).count(), 0);
    assert_eq!(vis.covered().count(), 0);

    let v = [
        [0.0, 0.0, 1.0],
        [0.1, 0.0, 1.0],
        [0.2, 0.0, 1.0], // collinear with 0 and 1
        [0.0, 0.1, 1.0],
        [f32::NAN, 0.0, 1.0],
        [0.0, 0.0, 2.0], // with 0 and 1: a plane through the camera centre, seen edge-on
    ];
    let tris = [[0, 1, 2], [0, 1, 99], [0, 4, 3], [0, 1, 5], [0, 0, 3], [0, 1, 3]];
    let vis = r.render(&v, &tris, &k).unwrap();
    let s = vis.stats();
    assert_eq!((s.invalid, s.degenerate, s.drawn), (2, 3, 1), "{s:?}");
    assert!(vis.covered().all(|(_, _, smp)| smp.triangle == 5));
    assert!(s.covered_pixels > 0);
}

#[test]
fn bad_parameters_are_errors() {
    let mut r = Rasterizer::new(RasterOptions {
        z_near: 0.0,
        ..RasterOptions::default()
    });
    assert!(r.render(&[], &[], &small_camera()).is_err());
    let mut r = Rasterizer::new(RasterOptions::default());
    let bad = Intrinsics {
        fy: f64::NAN,
        ..small_camera()
    };
    assert!(r.render(&[], &[], &bad).is_err());
    let huge = Intrinsics {
        width: 10_000,
        ..small_camera()
    };
    assert!(r.render(&[], &[], &huge).is_err());
}

#[test]
fn reusing_buffers_equals_a_fresh_render() {
    let k = small_camera();
    let a = scene();
    let b = TriMesh::uv_sphere([-0.05, 0.04, 0.4], 0.05, 10, 14);
    let mut reused = Rasterizer::new(RasterOptions::default());
    reused.render(&a.vertices, &a.triangles, &k).unwrap();
    let got = reused.render(&b.vertices, &b.triangles, &k).unwrap().clone();
    let mut fresh = Rasterizer::new(RasterOptions::default());
    let want = fresh.render(&b.vertices, &b.triangles, &k).unwrap();
    assert_eq!(got.triangle_ids(), want.triangle_ids());
    assert_eq!(got.depth(), want.depth());
    assert_eq!(got.barycentrics(), want.barycentrics());
    assert_eq!(got.covered_rect(), want.covered_rect());
    // A size change reallocates.
    let k2 = k.scaled(80, 60).unwrap();
    assert_eq!(reused.render(&b.vertices, &b.triangles, &k2).unwrap().width(), 80);
}

#[test]
fn culling_modes() {
    let k = small_camera();
    let m = TriMesh::uv_sphere([0.0, 0.0, 0.5], 0.1, 12, 18);
    let render = |cull| {
        let mut r = Rasterizer::new(RasterOptions {
            cull,
            ..RasterOptions::default()
        });
        r.render(&m.vertices, &m.triangles, &k).unwrap().clone()
    };
    let (none, back, front) = (
        render(CullMode::None),
        render(CullMode::Back),
        render(CullMode::Front),
    );
    assert_eq!(none.triangle_ids(), back.triangle_ids());
    assert_eq!(none.mask(), front.mask());
    assert!(back.stats().culled > 0 && front.stats().culled > 0);
    // Front culling shows the inside of the far hemisphere: farther everywhere.
    for (a, b) in none.depth().data().iter().zip(front.depth().data()) {
        assert!(*a == 0.0 || b > a);
    }
}
