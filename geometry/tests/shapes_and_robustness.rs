//! Procedural meshes are closed and outward-wound; the rasterizer survives hostile input.

use std::collections::HashMap;

use sharpy_geometry::{CullMode, Intrinsics, RasterOptions, Rasterizer, TriMesh};

/// Every directed edge appears once and its reverse once: closed, consistently wound.
fn assert_closed(m: &TriMesh) {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &edges {
        assert_eq!(n, 1, "edge {a}->{b} used {n} times");
        assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}->{b} has no twin");
    }
}

/// Signed volume Σ v0·(v1×v2)/6: positive for outward winding.
fn volume(m: &TriMesh) -> f64 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.vertices[i as usize].map(f64::from));
            let cross = [
                b[1] * c[2] - b[2] * c[1],
                b[2] * c[0] - b[0] * c[2],
                b[0] * c[1] - b[1] * c[0],
            ];
            (a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]) / 6.0
        })
        .sum()
}

#[test]
fn spheres_and_capsules_are_closed_and_outward() {
    let s = TriMesh::uv_sphere([0.1, 0.2, 0.3], 0.5, 16, 24);
    assert_eq!(s.vertices.len(), 2 + 15 * 24);
    assert_eq!(s.triangles.len(), 2 * 15 * 24);
    assert_closed(&s);
    let v = volume(&s);
    assert!(
        (v - 4.0 / 3.0 * std::f64::consts::PI * 0.125).abs() < 0.03 * v,
        "{v}"
    );

    let c = TriMesh::capsule([0.0, 0.0, 0.0], [0.3, 0.4, 0.0], 0.1, 6, 20);
    assert_closed(&c);
    let want = std::f64::consts::PI * 0.01 * 0.5 + 4.0 / 3.0 * std::f64::consts::PI * 0.001;
    assert!(
        (volume(&c) - want).abs() < 0.05 * want,
        "{} vs {want}",
        volume(&c)
    );

    let mut both = s.clone();
    both.append(&c.translated([1.0, 0.0, 0.0]));
    assert_closed(&both);
    // Tiny parameters are raised to a valid minimum.
    assert_closed(&TriMesh::uv_sphere([0.0; 3], 1.0, 0, 0));
    assert_closed(&TriMesh::capsule([0.0; 3], [0.0; 3], 1.0, 0, 1));
}

#[test]
fn hostile_input_never_panics() {
    let k = Intrinsics::default_vga().scaled(64, 48).unwrap();
    let mut rng = sharpy_rng::SplitMix64(99);
    let mut next = move || rng.next_u64() >> 16;
    let specials = [
        0.0f32,
        -0.0,
        1e-30,
        -1e-30,
        1e30,
        -1e30,
        f32::MAX,
        f32::MIN,
        f32::INFINITY,
        f32::NAN,
        0.01,
        0.0099999,
    ];
    for round in 0..200 {
        let n = (next() % 12) as usize;
        let vertices: Vec<[f32; 3]> = (0..n)
            .map(|_| {
                std::array::from_fn(|_| match next() % 3 {
                    0 => specials[(next() % specials.len() as u64) as usize],
                    _ => (next() % 2000) as f32 / 1000.0 - 1.0,
                })
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..(next() % 20))
            .map(|_| std::array::from_fn(|_| (next() % (n as u64 + 2)) as u32))
            .collect();
        let cull = [CullMode::None, CullMode::Back, CullMode::Front][round % 3];
        let mut r = Rasterizer::new(RasterOptions {
            cull,
            ..RasterOptions::default()
        });
        let vis = r.render(&vertices, &triangles, &k).unwrap();
        let s = vis.stats();
        assert_eq!(
            s.triangles,
            s.drawn + s.culled + s.invalid + s.degenerate + s.outside,
            "{s:?}"
        );
        assert!(vis.depth().data().iter().all(|z| z.is_finite() && *z >= 0.0));
        let _ = vis.mask();
        let _ = vis.depth_mm();
        let _ = vis.interpolate(&vertices, [0.0; 3]).unwrap();
    }
}
