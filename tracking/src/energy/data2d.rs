//! E2d (paper §4): the squared difference between the predicted correspondence image F and the one
//! rendered from the current model, F_v = Σ_i b_i·c(v_i), at the C2d pixels the model covers.
//!
//! The derivative goes through the perspective-correct barycentrics b_i of the pixel's ray on its
//! visible triangle (analytic, `sharpy_geometry::barycentric_gradients`), chained with the vertex
//! Jacobians: ∂F_v/∂Ω = Σ_j (Σ_i c(v_i)·∂b_i/∂v_j)·J_vj. Which triangle a pixel sees is held fixed
//! within an evaluation (it is piecewise constant). C2d pixels the model does not cover give no
//! residual: the term pulls the covered part into agreement and λ (Jaccard) rewards coverage; there
//! is no separate silhouette term.

use super::{Energy, EnergyError, Workspace};
use sharpy_core::vec3::{dot, sub};
use sharpy_geometry::{CullMode, Intrinsics, NO_TRIANGLE, RasterOptions, barycentric_gradients};
use sharpy_hand::{HandParams, NUM_PARAMS};

/// A C2d pixel the rendered model covers, with its visible triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Covered {
    /// Index into C2d.
    pub index: u32,
    /// Visible triangle.
    pub triangle: u32,
}

/// Renders the posed model (`ws.skin.vertices`) into the workspace's visibility buffer.
pub(crate) fn render(e: &Energy<'_>, intr: &Intrinsics, ws: &mut Workspace) -> Result<(), EnergyError> {
    // The hand is a closed mesh with outward winding: back faces are never visible, skip them.
    ws.raster.set_options(RasterOptions {
        cull: CullMode::Back,
        ..RasterOptions::default()
    });
    ws.verts32.clear();
    ws.verts32
        .extend(ws.skin.vertices.iter().map(|v| v.map(|x| x as f32)));
    // Only the visible triangle per pixel is used (E2d recomputes barycentrics analytically).
    ws.raster.render_ids(&ws.verts32, &e.ctx.faces, intr)?;
    Ok(())
}

/// Which C2d pixels the last render covers (in C2d order).
pub(crate) fn coverage(e: &Energy<'_>, ws: &mut Workspace) {
    ws.coverage.clear();
    let ids = ws.raster.visibility().triangle_ids();
    for (i, m) in e.data.c2d.iter().enumerate() {
        if let Some(&t) = ids.get(m.pixel[0], m.pixel[1])
            && t != NO_TRIANGLE
        {
            ws.coverage.push(Covered {
                index: i as u32,
                triangle: t,
            });
        }
    }
}

/// The Jaccard index J = |M ∩ M_v| / |M ∪ M_v| of the predicted mask and the last render's
/// silhouette; `None` without a mask or when both are empty.
pub(crate) fn jaccard_of_render(e: &Energy<'_>, ws: &Workspace) -> Option<f64> {
    let (mask, bbox) = e.data.mask?;
    let vis = ws.raster.visibility();
    let ids = vis.triangle_ids();
    let rendered = vis.stats().covered_pixels;
    let (mut predicted, mut both) = (0usize, 0usize);
    for (x, y, &m) in mask.pixels() {
        if m == 0 {
            continue;
        }
        predicted += 1;
        if ids
            .get(bbox.x0 + x, bbox.y0 + y)
            .is_some_and(|&t| t != NO_TRIANGLE)
        {
            both += 1;
        }
    }
    let union = predicted + rendered - both;
    (union > 0).then(|| both as f64 / union as f64)
}

impl Energy<'_> {
    /// The Jaccard index of the predicted mask and the model rendered at Ω (for λ); `None` without
    /// intrinsics or a mask.
    pub fn jaccard(&self, x: &HandParams, ws: &mut Workspace) -> Result<Option<f64>, EnergyError> {
        if self.data.intrinsics.is_none() || self.data.mask.is_none() {
            return Ok(None);
        }
        self.ctx.skinner.forward_hand_without_normals(x, &mut ws.skin)?;
        self.jaccard_of_posed(ws)
    }

    /// [`Self::jaccard`] of the model already posed in `ws.skin` (no second forward pass).
    pub(crate) fn jaccard_of_posed(&self, ws: &mut Workspace) -> Result<Option<f64>, EnergyError> {
        let (Some(intr), Some(_)) = (self.data.intrinsics, self.data.mask) else {
            return Ok(None);
        };
        render(self, intr, ws)?;
        Ok(jaccard_of_render(self, ws))
    }
}

impl Energy<'_> {
    /// E2d (unweighted) and its gradient at Ω = `x`, with the visible triangle of each pixel taken
    /// from the model rendered at `visibility` (a smooth function of `x`: what finite differences
    /// can check; the fit itself re-renders at every evaluation). `None` without intrinsics.
    pub fn e2d_with_visibility_of(
        &self,
        x: &HandParams,
        visibility: &HandParams,
        ws: &mut Workspace,
    ) -> Result<Option<(f64, [f64; NUM_PARAMS])>, EnergyError> {
        let Some(intr) = self.data.intrinsics else {
            return Ok(None);
        };
        let s = &self.ctx.skinner;
        s.forward_hand(visibility, &mut ws.skin)?;
        render(self, intr, ws)?;
        coverage(self, ws);
        s.forward_with_jacobian(x, &mut ws.skin, &mut ws.jac)?;
        ws.slot.clear();
        ws.slot.extend(0..s.num_vertices() as u32);
        ws.normal.reset(false);
        super::reset_vertex_gradient(ws);
        let (e, _) = accumulate_covered(self, intr, 1.0, true, ws);
        super::fold_vertex_gradient(ws);
        Ok(Some((e, ws.normal.gradient)))
    }
}

/// Per-triangle sums over the covered pixels that see it, in the 9 coordinates of its corners
/// (3j + k: vertex j, axis k): M_t = Σ_px Σ_ch G_chᵀ G_ch and a_t = Σ_px Σ_ch r_ch·G_ch, with G_ch
/// the pixel's ∂F_v[ch]/∂(v_0, v_1, v_2); then J_pᵀJ_p summed over a triangle's pixels is
/// J_tᵀ M_t J_t, nine rows per triangle however many pixels see it.
#[derive(Clone, Debug, Default)]
pub struct PerTriangle {
    m: Vec<[[f64; 9]; 9]>,
    a: Vec<[f64; 9]>,
    seen: Vec<bool>,
    touched: Vec<u32>,
}

impl PerTriangle {
    pub(super) fn reset(&mut self, n: usize) {
        // Only the touched entries are non-zero: clear those, resize once.
        for &t in &self.touched {
            self.m[t as usize] = [[0.0; 9]; 9];
            self.a[t as usize] = [0.0; 9];
            self.seen[t as usize] = false;
        }
        self.touched.clear();
        self.seen.resize(n, false);
        self.m.resize(n, [[0.0; 9]; 9]);
        self.a.resize(n, [0.0; 9]);
    }
}

/// Σ ‖F_v − F‖² (unweighted) over the covered C2d pixels of `ws.coverage` and their count; with
/// `derivs`, adds w·(∇, rows) to the normal equations.
// Index loops over the 9×9 blocks read like the matrix formulas they implement.
#[allow(clippy::needless_range_loop)]
pub(crate) fn accumulate_covered(
    e: &Energy<'_>,
    intr: &Intrinsics,
    w: f64,
    derivs: bool,
    ws: &mut Workspace,
) -> (f64, usize) {
    let (mut energy, mut count) = (0.0, 0usize);
    ws.per_triangle.reset(e.ctx.faces.len());
    for cov in &ws.coverage {
        let (Some(m), Some(tri)) = (
            e.data.c2d.get(cov.index as usize),
            e.ctx.faces.get(cov.triangle as usize),
        ) else {
            continue;
        };
        let idx = tri.map(|i| i as usize);
        let (Some(&v0), Some(&v1), Some(&v2)) = (
            ws.skin.vertices.get(idx[0]),
            ws.skin.vertices.get(idx[1]),
            ws.skin.vertices.get(idx[2]),
        ) else {
            continue;
        };
        let pixel = [m.pixel[0] as f64, m.pixel[1] as f64];
        let Some(bj) = barycentric_gradients([v0, v1, v2], pixel, intr) else {
            continue;
        };
        let c = idx.map(|i| e.ctx.colors[i]);
        // r = F_v − F = Σ_i b_i·c(v_i) − F.
        let mut r = [0.0; 3];
        for (ch, rc) in r.iter_mut().enumerate() {
            *rc = bj.bary[0] * c[0][ch] + bj.bary[1] * c[1][ch] + bj.bary[2] * c[2][ch] - m.target[ch] as f64;
        }
        energy += dot(r, r);
        count += 1;
        if !derivs {
            continue;
        }
        // G[col][ch] = Σ_i c(v_i)[ch]·∂b_i/∂v[col] (col = 3j + k: corner j, axis k). The b_i sum
        // to 1, so Σ_i ∂b_i/∂v = 0 and G = Σ_{i=1,2} e_i ⊗ ∂b_i/∂v with e_i = c(v_i) − c(v_0):
        // rank 2. With K_ij = e_i·e_j = (Q Qᵀ)_ij (Cholesky, 2×2), Σ_ch G_ch G_chᵀ = E_1 E_1ᵀ + E_2 E_2ᵀ
        // for E_1 = q11·∂b_1 + q21·∂b_2, E_2 = q22·∂b_2: two rank-1 updates instead of three.
        let (e1, e2) = (sub(c[1], c[0]), sub(c[2], c[0]));
        let (k11, k12, k22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
        let (q11, q21) = if k11 > 0.0 {
            let q = k11.sqrt();
            (q, k12 / q)
        } else {
            (0.0, 0.0)
        };
        let q22 = (k22 - q21 * q21).max(0.0).sqrt();
        let (d1, d2) = (&bj.d_bary[1], &bj.d_bary[2]);
        let big_e: [[f64; 9]; 2] = [
            std::array::from_fn(|p| q11 * d1[p] + q21 * d2[p]),
            std::array::from_fn(|p| q22 * d2[p]),
        ];
        // Σ_ch r_ch·G_ch = (r·e_1)·∂b_1 + (r·e_2)·∂b_2.
        let (r1, r2) = (dot(r, e1), dot(r, e2));
        let t = cov.triangle as usize;
        let pt = &mut ws.per_triangle;
        if !pt.seen[t] {
            pt.seen[t] = true;
            pt.touched.push(t as u32);
        }
        let (a, mt) = (&mut pt.a[t], &mut pt.m[t]);
        for p in 0..9 {
            // a_t += Σ_ch r_ch·G_ch (the gradient's coefficients on the corners' rows).
            a[p] += r1 * d1[p] + r2 * d2[p];
            // M_t += Σ_ch G_ch G_chᵀ (upper triangle; mirrored when used).
            let (x1, x2) = (big_e[0][p], big_e[1][p]);
            for q in p..9 {
                mt[p][q] += x1 * big_e[0][q] + x2 * big_e[1][q];
            }
        }
    }
    if derivs {
        let sw = w.sqrt();
        let pt = &ws.per_triangle;
        for &t in &pt.touched {
            let Some(tri) = e.ctx.faces.get(t as usize) else {
                continue;
            };
            let slots = tri.map(|i| ws.slot.get(i as usize).copied().unwrap_or(u32::MAX));
            let (Some(j0), Some(j1), Some(j2)) = (
                ws.jac.vertex_jac.get(slots[0] as usize),
                ws.jac.vertex_jac.get(slots[1] as usize),
                ws.jac.vertex_jac.get(slots[2] as usize),
            ) else {
                continue;
            };
            // J_t: the triangle's nine vertex-Jacobian rows, row 3j + k = ∂v_j[k]/∂Ω.
            let jt: [&[f64; NUM_PARAMS]; 9] =
                std::array::from_fn(|p| [j0, j1, j2][p / 3].get(p % 3).unwrap_or(&ZERO_ROW));
            // ∇ += 2·w·J_tᵀ a_t (through ∂E/∂v of the corners, folded in once per vertex).
            let a = &pt.a[t as usize];
            for (j, &s) in slots.iter().enumerate() {
                if let Some(dv) = ws.vertex_grad.get_mut(s as usize) {
                    for k in 0..3 {
                        dv[k] += 2.0 * w * a[3 * j + k];
                    }
                }
            }
            // Rows √w·Lᵀ J_t with L Lᵀ = M_t, so that their JᵀJ is w·J_tᵀ M_t J_t.
            // Kept only in the columns the triangle's corners move with (`normal`'s groups).
            if ws.normal.collect {
                let l = cholesky9(&pt.m[t as usize]);
                // (A vertex without a mask, never expected, keeps every column.)
                let mask = slots.iter().fold(0, |m, &s| {
                    m | ws.vertex_mask.get(s as usize).copied().unwrap_or(u64::MAX)
                });
                let g = ws.normal.group(mask);
                // J_t gathered into the group's columns once, so that the combinations below
                // run over contiguous rows.
                let width = ws.normal.columns(g).len();
                let compact = &mut ws.gathered;
                compact.resize(9, [0.0; NUM_PARAMS]);
                for (dst, jrow) in compact.iter_mut().zip(&jt) {
                    ws.normal.gather(g, jrow, dst);
                }
                // One row per non-zero column of L (M_t's rank: at most 2 per pixel).
                let used: [bool; 9] = std::array::from_fn(|k| (k..9).any(|p| l[p][k] != 0.0));
                let count = used.iter().filter(|&&u| u).count();
                let (_, rows) = ws.normal.rows(g, count);
                let mut chunks = rows.chunks_exact_mut(width.max(1));
                for k in (0..9).filter(|&k| used[k]) {
                    let Some(row) = chunks.next() else {
                        break;
                    };
                    for (p, jrow) in compact.iter().enumerate().skip(k) {
                        let cf = sw * l[p][k];
                        if cf != 0.0 {
                            for (dst, j) in row.iter_mut().zip(&jrow[..width]) {
                                *dst += cf * j;
                            }
                        }
                    }
                }
            }
        }
    }
    (energy, count)
}

/// A Jacobian row of zeros (stands in for a missing row; never expected).
static ZERO_ROW: [f64; NUM_PARAMS] = [0.0; NUM_PARAMS];

/// Lower-triangular L with L·Lᵀ = M for a symmetric positive semi-definite 9×9 M given by its
/// upper triangle (M[p][q], q ≥ p); a (numerically) zero pivot gives a zero column.
#[allow(clippy::needless_range_loop)]
fn cholesky9(m: &[[f64; 9]; 9]) -> [[f64; 9]; 9] {
    let mut l = [[0.0; 9]; 9];
    let scale: f64 = (0..9).map(|i| m[i][i].abs()).sum();
    let eps = 1e-12 * scale;
    for j in 0..9 {
        // d = M_jj − Σ_k L_jk².
        let d = m[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if d <= eps {
            continue;
        }
        let dj = d.sqrt();
        l[j][j] = dj;
        for i in j + 1..9 {
            // L_ij = (M_ij − Σ_k L_ik·L_jk) / L_jj, with M_ij = M[j][i] from the upper triangle.
            let s = m[j][i] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            l[i][j] = s / dj;
        }
    }
    l
}
