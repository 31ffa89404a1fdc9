//! Analytic derivatives of perspective-correct barycentrics and depth at a fixed pixel w.r.t. the
//! triangle's camera-space vertices: the "exact derivatives through the rasterizer" of E2d.

use glam::DVec3;

use crate::camera::Intrinsics;

/// Barycentrics and depth of a pixel's viewing ray on a triangle, with their Jacobians.
///
/// Column index `3·j + c` is vertex j's coordinate c (x, y, z; camera frame), so each row is
/// `∂/∂(v0.x, v0.y, v0.z, v1.x, …, v2.z)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarycentricJacobian {
    /// Perspective-correct barycentrics (sum 1) of the ray's hit on the triangle's plane.
    pub bary: [f64; 3],
    /// Depth z of the hit, metres.
    pub depth: f64,
    /// `d_bary[i][3j + c] = ∂bᵢ/∂vⱼ[c]` (a 3×9 matrix).
    pub d_bary: [[f64; 9]; 3],
    /// `d_depth[3j + c] = ∂z/∂vⱼ[c]`.
    pub d_depth: [f64; 9],
}

/// Barycentrics and depth of the ray through `pixel` (projected coordinates, the pixel centre of
/// (u, v) is exactly (u, v)) on the plane of triangle `tri` (camera frame, metres), and their
/// derivatives w.r.t. the 9 vertex coordinates, holding the pixel fixed.
///
/// With `d = ((u − cx)/fx, (v − cy)/fy, 1)` and `sᵢ = d·(vⱼ × vₖ)` for cyclic (i, j, k):
/// `bᵢ = sᵢ/S`, `S = Σ sᵢ`, `z = det(v0, v1, v2)/S`; then `∂sᵢ/∂vⱼ = vₖ × d`,
/// `∂sᵢ/∂vₖ = d × vⱼ`, `∂bᵢ = (∂sᵢ − bᵢ·∂S)/S` and `∂z = (∂det − z·∂S)/S`.
/// The hit need not lie inside the triangle (the formulas hold on the whole plane).
///
/// `None` when the ray is parallel to the plane (S = 0) or a value is not finite.
pub fn barycentric_gradients(
    tri: [[f64; 3]; 3],
    pixel: [f64; 2],
    intr: &Intrinsics,
) -> Option<BarycentricJacobian> {
    let v = tri.map(DVec3::from_array);
    let d = DVec3::new(
        (pixel[0] - intr.cx) / intr.fx,
        (pixel[1] - intr.cy) / intr.fy,
        1.0,
    );
    // ds[i][j] = ∂sᵢ/∂vⱼ as a 3-vector.
    let mut ds = [[DVec3::ZERO; 3]; 3];
    let mut s = [0.0; 3];
    for i in 0..3 {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        s[i] = d.dot(v[j].cross(v[k]));
        ds[i][j] = v[k].cross(d);
        ds[i][k] = d.cross(v[j]);
    }
    let sum = s[0] + s[1] + s[2];
    let det = v[0].dot(v[1].cross(v[2]));
    if sum == 0.0 || !sum.is_finite() || !det.is_finite() {
        return None;
    }
    let bary = s.map(|si| si / sum);
    let depth = det / sum;
    // ∂det/∂vⱼ = vⱼ₊₁ × vⱼ₊₂ (the determinant is cyclic).
    let ddet = [v[1].cross(v[2]), v[2].cross(v[0]), v[0].cross(v[1])];
    let mut d_bary = [[0.0; 9]; 3];
    let mut d_depth = [0.0; 9];
    for j in 0..3 {
        let d_sum = ds[0][j] + ds[1][j] + ds[2][j];
        for (i, row) in d_bary.iter_mut().enumerate() {
            let g = (ds[i][j] - bary[i] * d_sum) / sum;
            row[3 * j..3 * j + 3].copy_from_slice(&g.to_array());
        }
        let g = (ddet[j] - depth * d_sum) / sum;
        d_depth[3 * j..3 * j + 3].copy_from_slice(&g.to_array());
    }
    let all_finite = d_bary.iter().flatten().chain(&d_depth).all(|x| x.is_finite());
    all_finite.then_some(BarycentricJacobian {
        bary,
        depth,
        d_bary,
        d_depth,
    })
}
