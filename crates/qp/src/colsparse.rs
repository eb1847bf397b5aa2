//! A stage matrix with its zeros left out: the products of the Riccati recursion that touch only
//! its nonzeros.
//!
//! The OCPs of `nmpc-ocp` carry copies of earlier variables in the stage state, so most rows of
//! their dynamics `BA_k` are unit rows, and their constraint rows read a few entries each: in the
//! decomposed OCP, 42 of `BA_k`'s 300 entries and 45 of the rows' 240 are not zero. The dense
//! kernels of [`crate::linalg`] spend most of an iteration on those zeros (`docs/qp.md`).
//!
//! [`ColSparse`] keeps a column-compressed copy of one stage matrix, pattern and values, rebuilt
//! from the dense matrix at every load (a solve's data may put a zero anywhere), in memory sized
//! for a dense matrix once. A matrix denser than [`SPARSE_DENSITY`] keeps the dense kernels.
//!
//! Why hand-written: `nalgebra-sparse` allocates in its products and has no product with the
//! trailing block of a dense factor; these are a few loops over preallocated columns.

use nalgebra::DMatrix;

/// The largest share of nonzero entries for which the sparse kernels are used. A nonzero costs
/// the sparse kernels an index load and a gather more than an entry costs the dense ones.
pub const SPARSE_DENSITY: f64 = 0.35;

/// A column-compressed copy of a stage matrix (module docs).
#[derive(Clone, Debug)]
pub(crate) struct ColSparse {
    nrows: usize,
    /// Column `j`'s entries are `idx[ptr[j]..ptr[j + 1]]`, `val[..]`.
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
    /// Whether the last load chose the sparse kernels.
    sparse: bool,
}

impl ColSparse {
    /// Memory for an `nrows × ncols` matrix.
    pub(crate) fn new(nrows: usize, ncols: usize) -> Self {
        Self {
            nrows,
            ptr: vec![0; ncols + 1],
            idx: vec![0; nrows * ncols],
            val: vec![0.0; nrows * ncols],
            sparse: false,
        }
    }

    /// Copies the nonzeros of `a` and chooses the kernels: sparse when `enabled` and `a` is at
    /// most [`SPARSE_DENSITY`] full. No allocation.
    pub(crate) fn load(&mut self, a: &DMatrix<f64>, enabled: bool) {
        debug_assert_eq!(a.nrows(), self.nrows);
        debug_assert_eq!(a.ncols() + 1, self.ptr.len());
        let s = a.as_slice();
        let mut n = 0;
        for j in 0..a.ncols() {
            self.ptr[j] = n;
            for (i, &v) in s[j * self.nrows..(j + 1) * self.nrows].iter().enumerate() {
                if v != 0.0 {
                    self.idx[n] = i;
                    self.val[n] = v;
                    n += 1;
                }
            }
        }
        self.ptr[a.ncols()] = n;
        self.sparse = enabled && (n as f64) <= SPARSE_DENSITY * s.len() as f64;
    }

    /// Whether the sparse kernels are in use.
    #[inline]
    pub(crate) fn is_sparse(&self) -> bool {
        self.sparse
    }

    #[inline(always)]
    fn col(&self, j: usize) -> (&[usize], &[f64]) {
        let r = self.ptr[j]..self.ptr[j + 1];
        (&self.idx[r.clone()], &self.val[r])
    }

    /// `Σ_i A[i, j] x_i`.
    #[inline(always)]
    fn col_dot(&self, j: usize, x: &[f64]) -> f64 {
        let (idx, val) = self.col(j);
        idx.iter().zip(val).map(|(&i, &v)| v * x[i]).sum()
    }

    /// `y += α A x`.
    pub(crate) fn gemv(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                let f = alpha * xj;
                let (idx, val) = self.col(j);
                for (&i, &v) in idx.iter().zip(val) {
                    y[i] += f * v;
                }
            }
        }
    }

    /// `y += α Aᵀ x`.
    pub(crate) fn gemv_t(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        for (j, yj) in y.iter_mut().enumerate() {
            *yj += alpha * self.col_dot(j, x);
        }
    }

    /// `C = P A` with `P = p[r0.., r0..]`, the trailing square block of a partial factor
    /// (`nrows × nrows`), and `C` dense `nrows × ncols`: each column of `C` is a combination of
    /// the columns of `P` that `A`'s column selects.
    pub(crate) fn left_mul_block(&self, p: &DMatrix<f64>, r0: usize, c: &mut DMatrix<f64>) {
        let (m, ldp) = (self.nrows, p.nrows());
        debug_assert_eq!(ldp - r0, m);
        let ps = p.as_slice();
        let cs = c.as_mut_slice();
        for j in 0..self.ptr.len() - 1 {
            let cj = &mut cs[j * m..(j + 1) * m];
            cj.fill(0.0);
            let (idx, val) = self.col(j);
            for (&r, &v) in idx.iter().zip(val) {
                let off = (r0 + r) * ldp + r0;
                crate::linalg::axpy(v, &ps[off..off + m], cj);
            }
        }
    }

    /// The lower triangle of `M += Aᵀ B`, `B` dense `nrows × ncols`, for a product known to be
    /// symmetric (`Aᵀ P A`).
    pub(crate) fn at_b_lower_add(&self, b: &DMatrix<f64>, m: &mut DMatrix<f64>) {
        let (nr, n) = (self.nrows, m.nrows());
        let bs = b.as_slice();
        let ms = m.as_mut_slice();
        for j in 0..n {
            let bj = &bs[j * nr..(j + 1) * nr];
            for i in j..n {
                ms[j * n + i] += self.col_dot(i, bj);
            }
        }
    }

    /// The lower triangle of `M += d a aᵀ` for column `r` of `A` (a general row's barrier term,
    /// with `A = ∇cᵀ`).
    pub(crate) fn syr_col_lower(&self, d: f64, r: usize, m: &mut DMatrix<f64>) {
        let n = m.nrows();
        let ms = m.as_mut_slice();
        let (idx, val) = self.col(r);
        // The indices ascend within a column, so `a ≥ b` below.
        for (q, (&b, &vb)) in idx.iter().zip(val).enumerate() {
            let f = d * vb;
            for (&a, &va) in idx[q..].iter().zip(&val[q..]) {
                ms[b * n + a] += f * va;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{gemm_nn_block, gemm_nn_lower_add, gemv_block, gemv_t_block, syr_lower};

    /// A matrix with about a fifth of its entries nonzero.
    fn sparse(nrows: usize, ncols: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed;
        DMatrix::from_fn(nrows, ncols, |_, _| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            if u < 0.2 { 10.0 * u - 1.0 } else { 0.0 }
        })
    }

    fn lower(m: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| if i >= j { m[(i, j)] } else { 0.0 })
    }

    #[test]
    fn sparse_products_equal_the_dense_kernels() {
        let (nx1, nv) = (15, 20);
        let a = sparse(nx1, nv, 3);
        let mut sp = ColSparse::new(nx1, nv);
        sp.load(&a, true);
        assert!(sp.is_sparse());
        // A partial factor whose trailing block is a symmetric P.
        let r0 = 4;
        let g = sparse(nx1 + r0, nx1 + r0, 5) + DMatrix::identity(nx1 + r0, nx1 + r0);
        let p = &g * g.transpose();
        let mut c_dense = DMatrix::zeros(nx1, nv);
        let mut c_sparse = DMatrix::from_element(nx1, nv, 7.0);
        gemm_nn_block(&p, r0, &a, &mut c_dense);
        sp.left_mul_block(&p, r0, &mut c_sparse);
        assert!((&c_dense - &c_sparse).amax() <= 1e-12 * c_dense.amax());

        let m0 = DMatrix::from_fn(nv, nv, |i, j| (i + 2 * j) as f64);
        let (mut m_dense, mut m_sparse) = (m0.clone(), m0.clone());
        gemm_nn_lower_add(&a.transpose(), &c_dense, &mut m_dense);
        sp.at_b_lower_add(&c_dense, &mut m_sparse);
        assert!((lower(&m_dense) - lower(&m_sparse)).amax() <= 1e-12 * m_dense.amax());

        let x: Vec<f64> = (0..nv).map(|i| (i as f64).sin()).collect();
        let z: Vec<f64> = (0..nx1).map(|i| (i as f64).cos()).collect();
        let (mut y_dense, mut y_sparse) = (vec![1.0; nx1], vec![1.0; nx1]);
        gemv_block(-0.5, &a, 0, 0, &x, &mut y_dense);
        sp.gemv(-0.5, &x, &mut y_sparse);
        let (mut w_dense, mut w_sparse) = (vec![1.0; nv], vec![1.0; nv]);
        gemv_t_block(2.0, &a, 0, 0, &z, &mut w_dense);
        sp.gemv_t(2.0, &z, &mut w_sparse);
        for (u, v) in y_dense.iter().zip(&y_sparse).chain(w_dense.iter().zip(&w_sparse)) {
            assert!((u - v).abs() <= 1e-12 * u.abs().max(1.0), "{u} {v}");
        }

        // The rows: A is ∇cᵀ (nv × ng).
        let dct = sparse(nv, 12, 9);
        let mut rows = ColSparse::new(nv, 12);
        rows.load(&dct, true);
        let (mut m_dense, mut m_sparse) = (m0.clone(), m0);
        for r in 0..12 {
            syr_lower(0.3 * r as f64, dct.column(r).as_slice(), &mut m_dense);
            rows.syr_col_lower(0.3 * r as f64, r, &mut m_sparse);
        }
        assert!((lower(&m_dense) - lower(&m_sparse)).amax() <= 1e-12 * m_dense.amax());
    }

    #[test]
    fn dense_or_disabled_matrices_keep_the_dense_kernels() {
        let mut sp = ColSparse::new(3, 3);
        sp.load(&DMatrix::from_element(3, 3, 1.0), true);
        assert!(!sp.is_sparse());
        sp.load(&DMatrix::identity(3, 3), true);
        assert!(sp.is_sparse());
        sp.load(&DMatrix::identity(3, 3), false);
        assert!(!sp.is_sparse());
    }
}
