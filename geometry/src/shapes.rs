//! Procedural closed meshes: spheres, capsules and quads, outward-wound.
//! For tests and benches, and for the synthetic source's props (ball, table, clutter).

use glam::Vec3;

/// A triangle mesh: vertices (metres) and vertex-index triples, counter-clockwise seen from
/// outside (outward normals `(v1−v0)×(v2−v0)`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A UV sphere: `rings ≥ 2` latitude bands and `segments ≥ 3` longitudes (smaller values are
    /// raised), poles along ±y. Closed: `2 + (rings − 1)·segments` vertices,
    /// `2·(rings − 1)·segments` triangles.
    pub fn uv_sphere(center: [f32; 3], radius: f32, rings: u32, segments: u32) -> TriMesh {
        let rings = rings.max(2);
        let profile: Vec<(f32, f32)> = (1..rings)
            .map(|i| {
                let theta = std::f32::consts::PI * i as f32 / rings as f32;
                (radius * theta.sin(), radius * theta.cos())
            })
            .collect();
        let c = Vec3::from_array(center);
        lathe(
            c + Vec3::Y * radius,
            c - Vec3::Y * radius,
            Vec3::Y,
            &profile,
            segments,
        )
    }

    /// A capsule (cylinder with hemispherical caps) of `radius` around the segment a→b;
    /// `cap_rings ≥ 1` latitude bands per cap, `segments ≥ 3` longitudes. Closed.
    /// If a = b it degenerates to a sphere.
    pub fn capsule(a: [f32; 3], b: [f32; 3], radius: f32, cap_rings: u32, segments: u32) -> TriMesh {
        let (a, b) = (Vec3::from_array(a), Vec3::from_array(b));
        let axis = (b - a).try_normalize().unwrap_or(Vec3::Y);
        let half = (b - a).length() / 2.0;
        let n = cap_rings.max(1);
        let mut profile = Vec::with_capacity(2 * n as usize);
        // Upper cap from the pole down to the equator at +half, then the lower cap below −half.
        for i in 1..=n {
            let t = std::f32::consts::FRAC_PI_2 * i as f32 / n as f32;
            profile.push((radius * t.sin(), half + radius * t.cos()));
        }
        for i in 0..n {
            let t = std::f32::consts::FRAC_PI_2 * i as f32 / n as f32;
            profile.push((radius * t.cos(), -half - radius * t.sin()));
        }
        let mid = (a + b) / 2.0;
        lathe(
            mid + axis * (half + radius),
            mid - axis * (half + radius),
            axis,
            &profile,
            segments,
        )
    }

    /// Two triangles (p0, p1, p2) and (p0, p2, p3): front side where p0→p1→p2 turns counter-
    /// clockwise.
    pub fn quad(p: [[f32; 3]; 4]) -> TriMesh {
        TriMesh {
            vertices: p.to_vec(),
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    /// Appends another mesh (its indices are offset).
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i.saturating_add(base))));
    }

    /// The mesh moved by `offset`.
    pub fn translated(mut self, offset: [f32; 3]) -> TriMesh {
        let o = Vec3::from_array(offset);
        for v in &mut self.vertices {
            *v = (Vec3::from_array(*v) + o).to_array();
        }
        self
    }
}

/// A closed surface of revolution about `axis` between poles `top` and `bottom`; `profile` holds
/// (ring radius, position along the axis from the middle of the poles), top to bottom.
fn lathe(top: Vec3, bottom: Vec3, axis: Vec3, profile: &[(f32, f32)], segments: u32) -> TriMesh {
    let seg = segments.max(3);
    let w = axis.normalize_or(Vec3::Y);
    let u = w.any_orthonormal_vector();
    // v = w × u makes (u, v, w) right-handed, which fixes the outward winding below.
    let v = w.cross(u);
    let mid = (top + bottom) / 2.0;
    let mut mesh = TriMesh {
        vertices: vec![top.to_array()],
        triangles: Vec::new(),
    };
    for &(r, h) in profile {
        for j in 0..seg {
            let phi = std::f32::consts::TAU * j as f32 / seg as f32;
            mesh.vertices
                .push((mid + w * h + (u * phi.cos() + v * phi.sin()) * r).to_array());
        }
    }
    let bottom_idx = mesh.vertices.len() as u32;
    mesh.vertices.push(bottom.to_array());
    let ring = |i: u32, j: u32| 1 + i * seg + j % seg;
    let rings = profile.len() as u32;
    if rings == 0 {
        return TriMesh::default();
    }
    for j in 0..seg {
        mesh.triangles.push([0, ring(0, j), ring(0, j + 1)]);
    }
    for i in 0..rings - 1 {
        for j in 0..seg {
            let (a, b, c, d) = (ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1));
            mesh.triangles.push([a, b, c]);
            mesh.triangles.push([a, c, d]);
        }
    }
    for j in 0..seg {
        mesh.triangles
            .push([bottom_idx, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    mesh
}
