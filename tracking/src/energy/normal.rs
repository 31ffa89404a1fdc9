//! The normal equations of the refine stage's least-squares energy: residual-Jacobian rows are
//! stacked and multiplied once per evaluation (H = 2·JᵀJ through a single-threaded GEMM).
//!
//! The gradient 2·Jᵀr is accumulated by the terms directly (they know r), the rows only feed H,
//! and the diagonal priors add to H's diagonal without rows.

use sharpy_hand::NUM_PARAMS;

/// Stacked Jacobian rows (row-major n×39), the gradient and H's extra diagonal.
#[derive(Clone, Debug)]
pub struct NormalEquations {
    rows: Vec<f64>,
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
            rows: Vec::new(),
            collect: false,
            gradient: [0.0; NUM_PARAMS],
            diagonal: [0.0; NUM_PARAMS],
        }
    }
}

impl NormalEquations {
    /// Clears for a new evaluation.
    pub fn reset(&mut self, collect: bool) {
        self.rows.clear();
        self.collect = collect;
        self.gradient = [0.0; NUM_PARAMS];
        self.diagonal = [0.0; NUM_PARAMS];
    }

    /// Appends one row of the (weighted) residual Jacobian; ignored unless collecting.
    #[inline]
    pub fn push(&mut self, row: &[f64; NUM_PARAMS]) {
        if self.collect {
            self.rows.extend_from_slice(row);
        }
    }

    /// Rows stacked so far.
    pub fn num_rows(&self) -> usize {
        self.rows.len() / NUM_PARAMS
    }

    /// H = 2·JᵀJ + diag, row-major 39×39.
    pub fn hessian(&self) -> Vec<f64> {
        let n = NUM_PARAMS;
        let mut h = vec![0.0; n * n];
        let k = self.num_rows();
        if k > 0 {
            // C (n×n) = 2·Aᵀ·A with A the k×n row-major rows: Aᵀ has strides (1, n), A (n, 1).
            // SAFETY: the pointers cover k·n (A) and n·n (C) f64 values with the strides given,
            // C does not alias A, and matrixmultiply reads/writes only within those bounds.
            unsafe {
                matrixmultiply::dgemm(
                    n,
                    k,
                    n,
                    2.0,
                    self.rows.as_ptr(),
                    1,
                    n as isize,
                    self.rows.as_ptr(),
                    n as isize,
                    1,
                    0.0,
                    h.as_mut_ptr(),
                    n as isize,
                    1,
                );
            }
        }
        for (i, d) in self.diagonal.iter().enumerate() {
            h[i * n + i] += d;
        }
        h
    }
}
