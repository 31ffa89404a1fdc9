//! Speed target of the rasterizer: a 640×480 frame of a ~1500-vertex, ~3000-triangle hand-sized
//! mesh covering ~15 % of the image in under 2 ms on one core, plus the derived images.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_geometry::{
    Colors, CullMode, Image, Intrinsics, RasterOptions, Rasterizer, ShadeOptions, TriMesh,
};

/// A 0.2 m sphere (1452 vertices, 2900 triangles) at 0.5 m: ~47 k pixels, 15 % of VGA.
fn sphere() -> TriMesh {
    TriMesh::uv_sphere([0.01, -0.01, 0.5], 0.1, 30, 50)
}

/// A capsule hand: an ellipsoid palm and five 3-bone capsule fingers, many small triangles and
/// self-occlusion, posed so it covers ~15 % of the image at 0.37 m.
fn capsule_hand() -> TriMesh {
    let mut palm = TriMesh::uv_sphere([0.0; 3], 1.0, 14, 24);
    for v in &mut palm.vertices {
        *v = [v[0] * 0.05, v[1] * 0.055, v[2] * 0.018];
    }
    let mut hand = palm;
    let bases = [
        (-0.05, -0.03, 0.6),
        (-0.03, -0.055, 0.0),
        (0.0, -0.06, 0.0),
        (0.025, -0.055, 0.0),
        (0.045, -0.045, 0.0),
    ];
    for (f, &(x, y, splay)) in bases.iter().enumerate() {
        let (len, r) = if f == 0 {
            (0.035, 0.011)
        } else {
            (0.03 - 0.002 * f as f32, 0.009)
        };
        let dir = if f == 0 {
            [-0.8f32, -0.6 + splay * 0.0, -0.1]
        } else {
            [0.08 * (f as f32 - 2.5), -1.0, -0.15]
        };
        let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let mut a = [x, y, 0.0f32];
        for _ in 0..3 {
            let b = [
                a[0] + dir[0] / n * len,
                a[1] + dir[1] / n * len,
                a[2] + dir[2] / n * len,
            ];
            hand.append(&TriMesh::capsule(a, b, r, 3, 12));
            a = b;
        }
    }
    hand.translated([0.0, 0.03, 0.37])
}

fn coverage(mesh: &TriMesh, k: &Intrinsics) -> f64 {
    let mut r = Rasterizer::new(RasterOptions::default());
    let vis = r
        .render(&mesh.vertices, &mesh.triangles, k)
        .expect("valid intrinsics");
    vis.stats().covered_pixels as f64 / (k.width * k.height) as f64
}

fn bench_render(c: &mut Criterion) {
    let k = Intrinsics::default_vga();
    for (name, mesh) in [("sphere", sphere()), ("capsule_hand", capsule_hand())] {
        eprintln!(
            "{name}: {} vertices, {} triangles, {:.1} % of the image",
            mesh.vertices.len(),
            mesh.triangles.len(),
            100.0 * coverage(&mesh, &k)
        );
        for (cull_name, cull) in [("no_cull", CullMode::None), ("cull_back", CullMode::Back)] {
            let mut r = Rasterizer::new(RasterOptions {
                cull,
                ..RasterOptions::default()
            });
            c.bench_function(&format!("render_vga/{name}/{cull_name}"), |b| {
                b.iter(|| {
                    let vis = r
                        .render(black_box(&mesh.vertices), black_box(&mesh.triangles), &k)
                        .expect("render");
                    black_box(vis.stats().covered_pixels)
                })
            });
        }
    }
}

fn bench_outputs(c: &mut Criterion) {
    let k = Intrinsics::default_vga();
    let mesh = capsule_hand();
    let mut r = Rasterizer::new(RasterOptions::default());
    let vis = r
        .render(&mesh.vertices, &mesh.triangles, &k)
        .expect("render")
        .clone();
    let colours: Vec<[f32; 3]> = mesh
        .vertices
        .iter()
        .map(|v| [v[0] * 5.0 + 0.5, v[1] * 5.0 + 0.5, 0.7])
        .collect();
    let mut f_image = Image::new(k.width, k.height, [0.0f32; 3]);
    c.bench_function("outputs_vga/correspondence_image_into", |b| {
        b.iter(|| {
            vis.interpolate_into(black_box(&colours), &mut f_image)
                .expect("sizes match")
        })
    });
    c.bench_function("outputs_vga/mask", |b| b.iter(|| black_box(vis.mask())));
    c.bench_function("outputs_vga/depth_mm", |b| b.iter(|| black_box(vis.depth_mm())));
    let mut canvas = Image::new(k.width, k.height, [40u8, 60, 80]);
    let opts = ShadeOptions::default();
    c.bench_function("outputs_vga/shade_into", |b| {
        b.iter(|| {
            vis.shade_into(Colors::PerVertex(black_box(&colours)), &opts, &mut canvas)
                .expect("sizes match")
        })
    });
}

criterion_group!(benches, bench_render, bench_outputs);
criterion_main!(benches);
