//! E3d (paper §4, after Mueller et al.): the point-to-point plus point-to-plane distance of each
//! active C3d pair (data point p, matched model vertex v), under a robust loss.
//!
//! Per match i with d = v − p and the depth normal n: s_i = (1 − α)·‖d‖² + α·(n·d)² = dᵀA_i d,
//! A_i = (1 − α)·I + α·n nᵀ; E3d = Σ_i ρ(s_i). Matches are grouped by vertex: with the IRLS weight
//! ρ'_i, vertex v contributes ∇ = 2·J_vᵀ·Σ_i ρ'_i A_i d_i and H = 2·J_vᵀ (Σ_i ρ'_i A_i) J_v, so
//! each matched vertex costs three Jacobian rows however many pixels matched it.

// Index loops over 3×3 blocks read like the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::{Energy, Workspace};
use sharpy_core::vec3::{dot, sub};
use sharpy_hand::NUM_PARAMS;

/// Per-vertex sums M_v = Σ ρ'_i A_i and g_v = Σ ρ'_i A_i d_i, and the vertices touched in order.
#[derive(Clone, Debug, Default)]
pub struct PerVertex {
    m: Vec<[[f64; 3]; 3]>,
    g: Vec<[f64; 3]>,
    seen: Vec<bool>,
    touched: Vec<u32>,
}

impl PerVertex {
    pub(super) fn reset(&mut self, n: usize) {
        // Only the touched entries are non-zero: clear those, resize once.
        for &v in &self.touched {
            self.m[v as usize] = [[0.0; 3]; 3];
            self.g[v as usize] = [0.0; 3];
            self.seen[v as usize] = false;
        }
        self.touched.clear();
        self.seen.resize(n, false);
        self.m.resize(n, [[0.0; 3]; 3]);
        self.g.resize(n, [0.0; 3]);
    }
}

/// The squared residual s = dᵀA d of one match and A (point-to-point/point-to-plane mix α).
#[inline]
pub fn match_residual(v: [f64; 3], p: [f64; 3], n: [f64; 3], alpha: f64) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let d = sub(v, p);
    let mut a = [[0.0; 3]; 3];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = alpha * n[r] * n[c] + if r == c { 1.0 - alpha } else { 0.0 };
        }
    }
    let nd = dot(n, d);
    let s = (1.0 - alpha) * dot(d, d) + alpha * nd * nd;
    (s, d, a)
}

/// Σ ρ(s_i) over the active matches (unweighted) and their count; with `derivs`, adds
/// w·(∇, rows) to the normal equations.
pub(crate) fn accumulate(e: &Energy<'_>, w: f64, derivs: bool, ws: &mut Workspace) -> (f64, usize) {
    let n = ws.skin.vertices.len();
    ws.per_vertex.reset(n);
    let alpha = e.cfg.point_to_plane.clamp(0.0, 1.0);
    let (mut energy, mut count) = (0.0, 0usize);
    for (m, _) in e.data.c3d.iter().zip(e.data.active).filter(|(_, a)| **a) {
        let vi = m.vertex as usize;
        let Some(&v) = ws.skin.vertices.get(vi) else {
            continue;
        };
        let (s, d, a) = match_residual(v, m.point.map(f64::from), m.normal.map(f64::from), alpha);
        energy += e.cfg.robust.rho(s);
        count += 1;
        if !derivs {
            continue;
        }
        let rw = e.cfg.robust.weight(s);
        let pv = &mut ws.per_vertex;
        if !pv.seen[vi] {
            pv.seen[vi] = true;
            pv.touched.push(vi as u32);
        }
        // A d = (1 − α)·d + α·n·(n·d): no 3×3 product needed for g.
        let n = m.normal.map(f64::from);
        let nd = alpha * dot(n, d);
        let (mv, gv) = (&mut pv.m[vi], &mut pv.g[vi]);
        for r in 0..3 {
            for c in 0..3 {
                mv[r][c] += rw * a[r][c];
            }
            gv[r] += rw * ((1.0 - alpha) * d[r] + nd * n[r]);
        }
    }
    if derivs {
        let sw = w.sqrt();
        let pv = &ws.per_vertex;
        for &v in &pv.touched {
            let slot = ws.slot[v as usize];
            let Some(jv) = ws.jac.vertex_jac.get(slot as usize) else {
                continue;
            };
            let (m, g) = (&pv.m[v as usize], &pv.g[v as usize]);
            // ∇ += 2·w·J_vᵀ g_v (through ∂E/∂v, folded in once per vertex).
            if let Some(dv) = ws.vertex_grad.get_mut(slot as usize) {
                for a in 0..3 {
                    dv[a] += 2.0 * w * g[a];
                }
            }
            // Rows √w·Lᵀ J_v with L Lᵀ = M_v, so that their JᵀJ is w·J_vᵀ M_v J_v, kept only in
            // the columns the vertex moves with (`normal`'s groups).
            if ws.normal.collect {
                let l = cholesky3(m);
                let g = ws
                    .normal
                    .group(ws.vertex_mask.get(slot as usize).copied().unwrap_or(u64::MAX));
                // J_v gathered into the group's columns once (contiguous rows below).
                let width = ws.normal.columns(g).len();
                let mut compact = [[0.0; NUM_PARAMS]; 3];
                for (dst, jrow) in compact.iter_mut().zip(jv) {
                    ws.normal.gather(g, jrow, dst);
                }
                let (_, rows) = ws.normal.rows(g, 3);
                for k in 0..3 {
                    let row = &mut rows[k * width..(k + 1) * width];
                    for a in k..3 {
                        let c = sw * l[a][k];
                        if c != 0.0 {
                            for (dst, j) in row.iter_mut().zip(&compact[a][..width]) {
                                *dst += c * j;
                            }
                        }
                    }
                }
            }
        }
    }
    (energy, count)
}

/// Lower-triangular L with L·Lᵀ = M for a symmetric positive semi-definite 3×3 M; a pivot that
/// is (numerically) zero gives a zero column, as M's null space needs no row.
pub fn cholesky3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut l = [[0.0; 3]; 3];
    let scale = m[0][0].abs() + m[1][1].abs() + m[2][2].abs();
    let eps = 1e-12 * scale;
    for j in 0..3 {
        let mut d = m[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if d <= eps {
            continue;
        }
        let dj = d.sqrt();
        l[j][j] = dj;
        for i in j + 1..3 {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / dj;
        }
    }
    l
}
