//! The normal equations of the refine stage's least-squares energy: residual-Jacobian rows are
//! stacked and multiplied once per evaluation (H = 2·JᵀJ), grouped by which θ columns they touch.
//!
//! The gradient 2·Jᵀr is accumulated by the terms directly (they know r), the rows only feed H,
//! and the diagonal priors add to H's diagonal without rows.
//!
//! Sparsity. A posed point moves only with the joints above it in the kinematic tree
//! (`sharpy_hand::jacobian`: ∂v/∂θ_i = 0 unless θ_i's joint is an ancestor of one of v's skinning
//! joints), so a fingertip's rows are zero in the other fingers' θ columns. Rows are therefore kept
//! in groups by the set of θ columns that are non-zero in them (R, t and β columns are always kept),
//! each group stored compactly with only its columns, and JᵀJ = Σ_groups scatter(J_gᵀJ_g): about a
//! third of the multiply-adds of the dense 39×39 product for a hand seen from one side. Groups are
//! multiplied in the order of their first row in this evaluation, so the result depends only on
//! the rows pushed since [`NormalEquations::reset`] (not on the workspace's history: bit-identical
//! whichever thread's workspace evaluates it).

use sharpy_hand::NUM_PARAMS;
use sharpy_hand::pose::{PARAM_BETA, PARAM_THETA};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Hashes a column mask (one u64) by a multiplicative mix: the map is looked up once per vertex
/// and triangle, where SipHash's cost would show.
#[derive(Default)]
struct MaskHasher(u64);

impl Hasher for MaskHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, x: u64) {
        // The product's high half depends on every bit of x; fold it into the low half, which
        // picks the bucket.
        let h = (self.0 ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 32);
    }
}

/// Columns every row keeps: R, t (before θ) and β (after θ).
const DENSE: u64 = ((1u64 << PARAM_THETA) - 1) | (((1u64 << NUM_PARAMS) - 1) & !((1u64 << PARAM_BETA) - 1));

/// The θ columns in which any of `rows` is non-zero, as a bit mask over Ω's columns (bit i:
/// column i) for [`NormalEquations::group`].
pub fn theta_mask(rows: &[[f64; NUM_PARAMS]]) -> u64 {
    let mut mask = 0;
    for row in rows {
        for (i, &x) in row.iter().enumerate().take(PARAM_BETA).skip(PARAM_THETA) {
            if x != 0.0 {
                mask |= 1 << i;
            }
        }
    }
    mask
}

/// Rows sharing one set of columns, stored compactly (row-major, `cols.len()` wide).
#[derive(Clone, Debug, Default)]
struct Group {
    /// The columns of Ω this group's compact rows hold, increasing.
    cols: Vec<usize>,
    /// The same columns as runs of consecutive ones (start, length): R and t, each finger's θ,
    /// β, so that gathering a row copies a few slices.
    runs: Vec<(usize, usize)>,
    /// Compact rows, row-major.
    rows: Vec<f64>,
    /// The evaluation in which this group last received a row (`NormalEquations::epoch`).
    epoch: u64,
}

/// Stacked Jacobian rows (grouped by their column set), the gradient and H's extra diagonal.
#[derive(Clone, Debug)]
pub struct NormalEquations {
    /// Every group seen so far (kept to reuse their buffers), by column mask.
    groups: Vec<Group>,
    index: HashMap<u64, usize, BuildHasherDefault<MaskHasher>>,
    /// The groups used this evaluation, in the order of their first row.
    order: Vec<usize>,
    /// The group of the last row pushed (consecutive rows usually share one).
    last: Option<(u64, usize)>,
    epoch: u64,
    rows: usize,
    /// Scratch for one group's product.
    product: Vec<f64>,
    /// Whether rows are being collected this evaluation (only for the Gauss–Newton Hessian).
    pub collect: bool,
    /// ∇E accumulated by the data terms.
    pub gradient: [f64; NUM_PARAMS],
    /// Diagonal added to H (the quadratic priors' exact second derivatives).
    pub diagonal: [f64; NUM_PARAMS],
}

impl Default for NormalEquations {
    fn default() -> Self {
        Self {
            groups: Vec::new(),
            index: HashMap::default(),
            order: Vec::new(),
            last: None,
            epoch: 0,
            rows: 0,
            product: Vec::new(),
            collect: false,
            gradient: [0.0; NUM_PARAMS],
            diagonal: [0.0; NUM_PARAMS],
        }
    }
}

impl NormalEquations {
    /// Clears for a new evaluation.
    pub fn reset(&mut self, collect: bool) {
        for &g in &self.order {
            self.groups[g].rows.clear();
        }
        self.order.clear();
        self.last = None;
        self.epoch += 1;
        self.rows = 0;
        self.collect = collect;
        self.gradient = [0.0; NUM_PARAMS];
        self.diagonal = [0.0; NUM_PARAMS];
    }

    /// Appends one row of the (weighted) residual Jacobian; ignored unless collecting. The terms
    /// use [`Self::group`] and [`Self::rows`] instead, which skip the zero columns from the start.
    pub fn push(&mut self, row: &[f64; NUM_PARAMS]) {
        if !self.collect {
            return;
        }
        let g = self.group(theta_mask(std::slice::from_ref(row)));
        let (cols, dst) = self.rows(g, 1);
        for (d, &c) in dst.iter_mut().zip(cols) {
            *d = row[c];
        }
    }

    /// The group of rows whose θ columns are within `mask` (from [`theta_mask`]; the R, t and β
    /// columns are always part of a group).
    pub fn group(&mut self, mask: u64) -> usize {
        let mask = mask | DENSE;
        match self.last {
            Some((m, g)) if m == mask => g,
            _ => {
                let g = *self.index.entry(mask).or_insert_with(|| {
                    let cols: Vec<usize> = (0..NUM_PARAMS).filter(|&i| mask & (1 << i) != 0).collect();
                    let mut runs: Vec<(usize, usize)> = Vec::new();
                    for &c in &cols {
                        match runs.last_mut() {
                            Some((start, len)) if *start + *len == c => *len += 1,
                            _ => runs.push((c, 1)),
                        }
                    }
                    self.groups.push(Group {
                        cols,
                        runs,
                        ..Group::default()
                    });
                    self.groups.len() - 1
                });
                self.last = Some((mask, g));
                g
            }
        }
    }

    /// The columns of group `g` (increasing indices into Ω).
    pub fn columns(&self, g: usize) -> &[usize] {
        &self.groups[g].cols
    }

    /// Copies the values of a full row `src` at group `g`'s columns into `dst` (its first
    /// `columns(g).len()` values): a compact row of that group.
    pub fn gather(&self, g: usize, src: &[f64; NUM_PARAMS], dst: &mut [f64]) {
        let mut at = 0;
        for &(start, len) in &self.groups[g].runs {
            if let (Some(d), Some(s)) = (dst.get_mut(at..at + len), src.get(start..start + len)) {
                d.copy_from_slice(s);
            }
            at += len;
        }
    }

    /// Appends `count` zero rows to group `g` and returns the group's columns (increasing
    /// indices into Ω) with the new compact rows (row-major, one value per column) to fill in.
    /// Nothing is appended unless collecting (the slice is then empty).
    pub fn rows(&mut self, g: usize, count: usize) -> (&[usize], &mut [f64]) {
        let count = if self.collect { count } else { 0 };
        let group = &mut self.groups[g];
        if group.epoch != self.epoch {
            group.epoch = self.epoch;
            self.order.push(g);
        }
        let start = group.rows.len();
        group.rows.resize(start + count * group.cols.len(), 0.0);
        self.rows += count;
        (&group.cols, &mut group.rows[start..])
    }

    /// Rows stacked so far.
    pub fn num_rows(&self) -> usize {
        self.rows
    }

    /// H = 2·JᵀJ + diag, row-major 39×39.
    pub fn hessian(&mut self) -> Vec<f64> {
        let n = NUM_PARAMS;
        let mut h = vec![0.0; n * n];
        for &g in &self.order {
            let group = &self.groups[g];
            let w = group.cols.len();
            let k = group.rows.len() / w.max(1);
            if k == 0 {
                continue;
            }
            self.product.clear();
            self.product.resize(w * w, 0.0);
            // C (w×w) = 2·Aᵀ·A with A the k×w row-major rows: Aᵀ has strides (1, w), A (w, 1).
            // SAFETY: the pointers cover k·w (A) and w·w (C) f64 values with the strides given,
            // C does not alias A, and matrixmultiply reads/writes only within those bounds.
            unsafe {
                matrixmultiply::dgemm(
                    w,
                    k,
                    w,
                    2.0,
                    group.rows.as_ptr(),
                    1,
                    w as isize,
                    group.rows.as_ptr(),
                    w as isize,
                    1,
                    0.0,
                    self.product.as_mut_ptr(),
                    w as isize,
                    1,
                );
            }
            for (a, &ca) in group.cols.iter().enumerate() {
                let dst = &mut h[ca * n..(ca + 1) * n];
                for (&cb, &p) in group.cols.iter().zip(&self.product[a * w..(a + 1) * w]) {
                    dst[cb] += p;
                }
            }
        }
        for (i, d) in self.diagonal.iter().enumerate() {
            h[i * n + i] += d;
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic row with the given θ columns non-zero (R, t, β always).
    fn row(seed: u64, theta: &[usize]) -> [f64; NUM_PARAMS] {
        let mut r = [0.0; NUM_PARAMS];
        let mut rng = sharpy_rng::SplitMix64(seed);
        let mut next = || rng.uniform() - 0.5;
        for (i, x) in r.iter_mut().enumerate() {
            if !(PARAM_THETA..PARAM_BETA).contains(&i) || theta.contains(&(i - PARAM_THETA)) {
                *x = next();
            }
        }
        r
    }

    #[test]
    fn grouped_product_equals_dense_jtj() {
        let mut ne = NormalEquations::default();
        // Two evaluations, the second with another order of groups: each must be exact.
        for pass in 0..2u64 {
            ne.reset(true);
            let patterns: [&[usize]; 4] = [&[0, 1, 2, 3], &[16, 17, 18], &[], &[0, 1, 4, 5, 8]];
            let mut rows = Vec::new();
            for i in 0..40u64 {
                let p = patterns[((i + pass) % 4) as usize];
                let r = row(i * 7 + pass, p);
                ne.push(&r);
                rows.push(r);
            }
            ne.diagonal[5] = 0.25;
            assert_eq!(ne.num_rows(), 40);
            let h = ne.hessian();
            for a in 0..NUM_PARAMS {
                for b in 0..NUM_PARAMS {
                    let dense: f64 = 2.0 * rows.iter().map(|r| r[a] * r[b]).sum::<f64>()
                        + if a == b { ne.diagonal[a] } else { 0.0 };
                    let got = h[a * NUM_PARAMS + b];
                    assert!(
                        (got - dense).abs() <= 1e-12 * (1.0 + dense.abs()),
                        "H[{a}][{b}] {got} vs {dense}"
                    );
                }
            }
        }
    }

    #[test]
    fn gather_copies_the_group_columns() {
        let mut ne = NormalEquations::default();
        ne.reset(true);
        let r = row(3, &[1, 2, 7]);
        let g = ne.group(theta_mask(std::slice::from_ref(&r)));
        let cols = ne.columns(g).to_vec();
        assert_eq!(cols.len(), PARAM_THETA + 3 + (NUM_PARAMS - PARAM_BETA));
        let mut dst = vec![0.0; cols.len()];
        ne.gather(g, &r, &mut dst);
        for (d, &c) in dst.iter().zip(&cols) {
            assert_eq!(*d, r[c]);
        }
    }

    #[test]
    fn not_collecting_ignores_rows() {
        let mut ne = NormalEquations::default();
        ne.reset(false);
        ne.push(&row(1, &[2]));
        assert_eq!(ne.num_rows(), 0);
        assert!(ne.hessian().iter().all(|&x| x == 0.0));
    }
}
