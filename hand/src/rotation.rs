//! Small rotation math shared by skinning, Jacobians and the anatomical pose: Rodrigues' formula,
//! its inverse, the left Jacobian of SO(3) and a swing–twist split, on plain `[f64; 3]` arrays
//! (the vector algebra itself lives in `sharpy_core::vec3`).

use sharpy_core::vec3::{IDENTITY, Mat3, Vec3, dot, mat_mul, norm, scale, skew};

/// Below this angle (rad) the closed forms switch to Taylor series (their terms lose precision).
const SMALL_ANGLE: f64 = 1e-4;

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

/// The rotation matrix of a unit quaternion `[w, x, y, z]` (the inverse of [`mat_to_quat`]).
pub fn quat_to_mat([w, x, y, z]: [f64; 4]) -> Mat3 {
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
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
    use sharpy_core::vec3::{normalize, transpose};

    #[test]
    fn a_quaternion_and_its_matrix_round_trip() {
        for r in [[0.3, -0.2, 0.9], [2.8, 0.1, -0.4], [0.0, 0.0, 3.1]] {
            let m = rodrigues(r);
            let back = quat_to_mat(mat_to_quat(&m));
            for i in 0..3 {
                for j in 0..3 {
                    assert!((back[i][j] - m[i][j]).abs() < 1e-12, "{r:?}");
                }
            }
        }
    }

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
