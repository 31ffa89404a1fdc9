//! Shared test helpers: a brute-force ray caster used as the rasterizer's reference.

#![allow(dead_code)]

pub use sharpy_core::vec3::dot;
use sharpy_core::vec3::{cross, sub};
use sharpy_geometry::Intrinsics;

/// Nearest hit of the ray through pixel centre (u, v) over all triangles (both sides), with
/// z ≥ z_near: (triangle index, depth z). Möller–Trumbore in f64.
pub fn ray_cast(
    vertices: &[[f32; 3]],
    triangles: &[[u32; 3]],
    intr: &Intrinsics,
    u: u32,
    v: u32,
    z_near: f64,
) -> Option<(u32, f64)> {
    let d = intr.ray(u as f64, v as f64);
    let mut best: Option<(u32, f64)> = None;
    for (id, t) in triangles.iter().enumerate() {
        let [a, b, c] = t.map(|i| vertices[i as usize].map(f64::from));
        let Some(tt) = moller_trumbore(d, a, b, c) else {
            continue;
        };
        // d has z = 1, so the ray parameter is the depth.
        if tt >= z_near && best.is_none_or(|(_, z)| tt < z) {
            best = Some((id as u32, tt));
        }
    }
    best
}

/// Ray from the origin along d against triangle (a, b, c): the ray parameter of the hit.
pub fn moller_trumbore(d: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Option<f64> {
    let e1 = sub(b, a);
    let e2 = sub(c, a);
    let p = cross(d, e2);
    let det = dot(e1, p);
    if det.abs() < 1e-15 {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub([0.0; 3], a);
    let bu = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&bu) {
        return None;
    }
    let q = cross(s, e1);
    let bv = dot(d, q) * inv;
    if bv < 0.0 || bu + bv > 1.0 {
        return None;
    }
    Some(dot(e2, q) * inv)
}

/// Distance of point p from the plane of triangle t.
pub fn plane_distance(p: [f64; 3], t: [[f64; 3]; 3]) -> f64 {
    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
    let len = dot(n, n).sqrt();
    (dot(sub(p, t[0]), n) / len).abs()
}
