//! Small rotation math shared by skinning, Jacobians and the anatomical pose: Rodrigues' formula,
//! its inverse, the left Jacobian of SO(3) and a swing–twist split, on plain `[f64; 3]` arrays.

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A 3×3 matrix, row-major (`m[row][col]`).
pub type Mat3 = [[f64; 3]; 3];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Below this angle (rad) the closed forms switch to Taylor series (their terms lose precision).
const SMALL_ANGLE: f64 = 1e-4;

/// a + b.
#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s·a.
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a · b.
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b.
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// ‖a‖.
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// a / ‖a‖, or `None` for a (near-)zero vector.
#[inline]
pub fn normalize(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 1e-12).then(|| scale(a, 1.0 / n))
}

/// M·x.
#[inline]
pub fn mat_vec(m: &Mat3, x: Vec3) -> Vec3 {
    [dot(m[0], x), dot(m[1], x), dot(m[2], x)]
}

/// Mᵀ·x.
#[inline]
pub fn mat_t_vec(m: &Mat3, x: Vec3) -> Vec3 {
    [
        m[0][0] * x[0] + m[1][0] * x[1] + m[2][0] * x[2],
        m[0][1] * x[0] + m[1][1] * x[1] + m[2][1] * x[2],
        m[0][2] * x[0] + m[1][2] * x[1] + m[2][2] * x[2],
    ]
}

/// A·B.
#[inline]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, cij) in row.iter_mut().enumerate() {
            *cij = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

/// Aᵀ.
#[inline]
pub fn transpose(a: &Mat3) -> Mat3 {
    [
        [a[0][0], a[1][0], a[2][0]],
        [a[0][1], a[1][1], a[2][1]],
        [a[0][2], a[1][2], a[2][2]],
    ]
}

/// The cross-product matrix [w]× (so that [w]×·x = w × x).
#[inline]
pub fn skew(w: Vec3) -> Mat3 {
    [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
}

/// Rodrigues' formula R = exp([r]×) = I + sin θ/θ·[r]× + (1 − cos θ)/θ²·[r]×², θ = ‖r‖.
pub fn rodrigues(r: Vec3) -> Mat3 {
    let theta2 = dot(r, r);
    let theta = theta2.sqrt();
    // a = sin θ/θ, b = (1 − cos θ)/θ².
    let (a, b) = if theta < SMALL_ANGLE {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    let k = skew(r);
    let k2 = mat_mul(&k, &k);
    let mut m = IDENTITY;
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] += a * k[i][j] + b * k2[i][j];
        }
    }
    m
}

/// The left Jacobian of SO(3): d exp(r)/dr_i · exp(r)ᵀ = [J_l(r)·e_i]×, with
/// J_l(r) = I + (1 − cos θ)/θ²·[r]× + (θ − sin θ)/θ³·[r]×².
pub fn left_jacobian(r: Vec3) -> Mat3 {
    let theta2 = dot(r, r);
    let theta = theta2.sqrt();
    let (b, c) = if theta < SMALL_ANGLE {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    let k = skew(r);
    let k2 = mat_mul(&k, &k);
    let mut m = IDENTITY;
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] += b * k[i][j] + c * k2[i][j];
        }
    }
    m
}

/// A unit quaternion `[w, x, y, z]` from a rotation matrix (Shepperd's method, stable everywhere).
pub fn mat_to_quat(m: &Mat3) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// The axis-angle vector (angle in [0, π]) of a unit quaternion `[w, x, y, z]`.
pub fn quat_to_axis_angle(q: [f64; 4]) -> Vec3 {
    // q and −q are the same rotation: take w ≥ 0 so that the angle is at most π.
    let (w, v) = if q[0] < 0.0 {
        (-q[0], [-q[1], -q[2], -q[3]])
    } else {
        (q[0], [q[1], q[2], q[3]])
    };
    let s = norm(v);
    if s < 1e-12 {
        // θ ≈ 2·s/w: first-order inverse near the identity.
        return scale(v, 2.0 / w.max(1e-300));
    }
    let angle = 2.0 * s.atan2(w);
    scale(v, angle / s)
}

/// The axis-angle vector of a rotation matrix (inverse of [`rodrigues`], angle in [0, π]).
pub fn log_rotation(m: &Mat3) -> Vec3 {
    quat_to_axis_angle(mat_to_quat(m))
}

/// The signed angle of the twist of R about the unit axis `axis` in the swing–twist split
/// R = R_swing·R_twist (R_twist about `axis`, R_swing about an axis ⊥ `axis`). The twist is the
/// rotation about `axis` closest to R in the quaternion metric.
pub fn twist_angle(m: &Mat3, axis: Vec3) -> f64 {
    let q = mat_to_quat(m);
    let p = dot([q[1], q[2], q[3]], axis);
    let mut angle = 2.0 * p.atan2(q[0]);
    // Wrap to (−π, π].
    if angle > std::f64::consts::PI {
        angle -= 2.0 * std::f64::consts::PI;
    } else if angle <= -std::f64::consts::PI {
        angle += 2.0 * std::f64::consts::PI;
    }
    angle
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rodrigues_log_round_trip() {
        for r in [
            [0.3, -0.2, 0.9],
            [1e-7, 2e-7, -1e-7],
            [0.0, 0.0, 3.0],
            [-2.0, 1.0, 0.5],
        ] {
            let back = log_rotation(&rodrigues(r));
            for i in 0..3 {
                assert!((back[i] - r[i]).abs() < 1e-9, "{r:?} → {back:?}");
            }
        }
    }

    #[test]
    fn left_jacobian_matches_finite_differences() {
        let r = [0.4, -0.7, 0.2];
        let jl = left_jacobian(r);
        let rt = transpose(&rodrigues(r));
        let h = 1e-6;
        for i in 0..3 {
            let (mut rp, mut rm) = (r, r);
            rp[i] += h;
            rm[i] -= h;
            let (p, m) = (rodrigues(rp), rodrigues(rm));
            let mut d = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    d[a][b] = (p[a][b] - m[a][b]) / (2.0 * h);
                }
            }
            let w = mat_mul(&d, &rt);
            let expect = [w[2][1], w[0][2], w[1][0]];
            for a in 0..3 {
                assert!((expect[a] - jl[a][i]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn twist_of_pure_rotation_is_its_angle() {
        let axis = normalize([1.0, 2.0, -0.5]).expect("non-zero");
        let m = rodrigues(scale(axis, -0.8));
        assert!((twist_angle(&m, axis) + 0.8).abs() < 1e-12);
    }
}
