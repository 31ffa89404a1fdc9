//! Camera-space polygon clipping for the rare triangles the fixed-point fast path cannot take:
//! those crossing the near plane or projecting beyond the guard band around the image.

use glam::DVec3;

/// Most vertices a triangle can have after clipping against 5 planes (each adds at most one).
pub(super) const MAX_POLY: usize = 8;

/// A half-space `n·p ≥ 0` or `z ≥ z_near`, in camera coordinates.
#[derive(Clone, Copy, Debug)]
pub(super) struct Plane {
    pub n: DVec3,
    pub d: f64,
}

impl Plane {
    fn eval(&self, p: DVec3) -> f64 {
        self.n.dot(p) + self.d
    }
}

/// A convex polygon of at most [`MAX_POLY`] vertices.
#[derive(Clone, Copy, Debug)]
pub(super) struct Poly {
    pub v: [DVec3; MAX_POLY],
    pub len: usize,
}

impl Poly {
    pub fn triangle(a: DVec3, b: DVec3, c: DVec3) -> Self {
        let mut v = [DVec3::ZERO; MAX_POLY];
        v[0] = a;
        v[1] = b;
        v[2] = c;
        Self { v, len: 3 }
    }

    /// Sutherland–Hodgman against one half-space; keeps the vertex order (and so the winding).
    pub fn clip(&self, plane: &Plane) -> Poly {
        let mut out = Poly {
            v: [DVec3::ZERO; MAX_POLY],
            len: 0,
        };
        let n = self.len.min(MAX_POLY);
        for i in 0..n {
            let a = self.v[i];
            let b = self.v[(i + 1) % n];
            let (fa, fb) = (plane.eval(a), plane.eval(b));
            if fa >= 0.0 {
                out.push(a);
            }
            if (fa >= 0.0) != (fb >= 0.0) {
                // Edge crosses the plane at a + t·(b − a), t = fa/(fa − fb).
                let t = fa / (fa - fb);
                out.push(a + (b - a) * t);
            }
        }
        out
    }

    fn push(&mut self, p: DVec3) {
        if self.len < MAX_POLY {
            self.v[self.len] = p;
            self.len += 1;
        }
    }
}

/// The 5 half-spaces of the clip volume: `z ≥ z_near` and the guard-band frustum
/// `u_min ≤ fx·x/z + cx ≤ u_max`, `v_min ≤ fy·y/z + cy ≤ v_max` (planes through the origin).
pub(super) fn clip_planes(
    z_near: f64,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    u: [f64; 2],
    v: [f64; 2],
) -> [Plane; 5] {
    [
        Plane {
            n: DVec3::Z,
            d: -z_near,
        },
        // fx·x + (cx − u_min)·z ≥ 0  ⇔  u ≥ u_min (z > 0)
        Plane {
            n: DVec3::new(fx, 0.0, cx - u[0]),
            d: 0.0,
        },
        Plane {
            n: DVec3::new(-fx, 0.0, u[1] - cx),
            d: 0.0,
        },
        Plane {
            n: DVec3::new(0.0, fy, cy - v[0]),
            d: 0.0,
        },
        Plane {
            n: DVec3::new(0.0, -fy, v[1] - cy),
            d: 0.0,
        },
    ]
}
