//! E2d (paper §4): the squared difference between the predicted correspondence image F and the one
//! rendered from the current model, F_v = Σ_i b_i·c(v_i), at the C2d pixels the model covers.
//!
//! The derivative goes through the perspective-correct barycentrics b_i of the pixel's ray on its
//! visible triangle (analytic, `sharpy_geometry::barycentric_gradients`), chained with the vertex
//! Jacobians: ∂F_v/∂Ω = Σ_j (Σ_i c(v_i)·∂b_i/∂v_j)·J_vj. Which triangle a pixel sees is held fixed
//! within an evaluation (it is piecewise constant). C2d pixels the model does not cover give no
//! residual: the term pulls the covered part into agreement and λ (Jaccard) rewards coverage; there
//! is no separate silhouette term.

use super::{Energy, Workspace};
use crate::fit::FitError;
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
pub(crate) fn render(e: &Energy<'_>, intr: &Intrinsics, ws: &mut Workspace) -> Result<(), FitError> {
    // The hand is a closed mesh with outward winding: back faces are never visible, skip them.
    ws.raster.set_options(RasterOptions {
        cull: CullMode::Back,
        ..RasterOptions::default()
    });
    ws.verts32.clear();
    ws.verts32
        .extend(ws.skin.vertices.iter().map(|v| v.map(|x| x as f32)));
    ws.raster
        .render(&ws.verts32, &e.ctx.faces, intr)
        .map_err(|err| FitError::Render(err.to_string()))?;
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
    pub fn jaccard(&self, x: &HandParams, ws: &mut Workspace) -> Result<Option<f64>, FitError> {
        let (Some(intr), Some(_)) = (self.data.intrinsics, self.data.mask) else {
            return Ok(None);
        };
        self.ctx
            .skinner
            .forward_hand(x, &mut ws.skin)
            .map_err(|err| FitError::Model(err.to_string()))?;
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
    ) -> Result<Option<(f64, [f64; NUM_PARAMS])>, FitError> {
        let Some(intr) = self.data.intrinsics else {
            return Ok(None);
        };
        let s = &self.ctx.skinner;
        s.forward_hand(visibility, &mut ws.skin)
            .map_err(|err| FitError::Model(err.to_string()))?;
        render(self, intr, ws)?;
        coverage(self, ws);
        s.forward_with_jacobian(x, &mut ws.skin, &mut ws.jac)
            .map_err(|err| FitError::Model(err.to_string()))?;
        ws.slot.clear();
        ws.slot.extend(0..s.num_vertices() as u32);
        ws.normal.reset(false);
        let (e, _) = accumulate_covered(self, intr, 1.0, true, ws);
        Ok(Some((e, ws.normal.gradient)))
    }
}

/// Σ ‖F_v − F‖² (unweighted) over the covered C2d pixels of `ws.coverage` and their count; with
/// `derivs`, adds w·(∇, rows) to the normal equations.
pub(crate) fn accumulate_covered(
    e: &Energy<'_>,
    intr: &Intrinsics,
    w: f64,
    derivs: bool,
    ws: &mut Workspace,
) -> (f64, usize) {
    let sw = w.sqrt();
    let (mut energy, mut count) = (0.0, 0usize);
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
        energy += r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        count += 1;
        if !derivs {
            continue;
        }
        let slots = idx.map(|i| ws.slot.get(i).copied().unwrap_or(u32::MAX));
        let (Some(j0), Some(j1), Some(j2)) = (
            ws.jac.vertex_jac.get(slots[0] as usize),
            ws.jac.vertex_jac.get(slots[1] as usize),
            ws.jac.vertex_jac.get(slots[2] as usize),
        ) else {
            continue;
        };
        let jv = [j0, j1, j2];
        // G[ch][3j + k] = Σ_i c(v_i)[ch]·∂b_i/∂v_j[k]; J_p[ch] = Σ_{j,k} G[ch][3j + k]·J_vj[k]
        // (all three channels per Jacobian row, so each row of J_vj is read once).
        let mut rows = [[0.0; NUM_PARAMS]; 3];
        for (j, jvj) in jv.iter().enumerate() {
            for (k, jrow) in jvj.iter().enumerate() {
                let col = 3 * j + k;
                let g: [f64; 3] = std::array::from_fn(|ch| {
                    c[0][ch] * bj.d_bary[0][col] + c[1][ch] * bj.d_bary[1][col] + c[2][ch] * bj.d_bary[2][col]
                });
                let [r0, r1, r2] = &mut rows;
                for q in 0..NUM_PARAMS {
                    r0[q] += g[0] * jrow[q];
                    r1[q] += g[1] * jrow[q];
                    r2[q] += g[2] * jrow[q];
                }
            }
        }
        for (ch, row) in rows.iter_mut().enumerate() {
            // ∇ += 2·w·J_pᵀ r; row √w·J_p.
            let gr = 2.0 * w * r[ch];
            for (dst, x) in ws.normal.gradient.iter_mut().zip(row.iter()) {
                *dst += gr * x;
            }
            if ws.normal.collect {
                row.iter_mut().for_each(|x| *x *= sw);
                ws.normal.push(row);
            }
        }
    }
    (energy, count)
}
