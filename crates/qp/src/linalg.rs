//! Dense stage kernels on preallocated, column-major [`DMatrix`] storage: the products of the
//! Riccati recursion, a partial Cholesky factorization and the triangular solves. None of them
//! allocates.
//!
//! Why hand-written: nalgebra's `gemm` hands matrices larger than 5×5 to `matrixmultiply`, whose
//! packing costs more than the product at the stage sizes here (nx ≤ 25); `benches/benches/qp.rs`
//! (`kernels/*`) measures both, and `docs/qp.md` has the numbers. The kernels loop over whole
//! columns so that the compiler vectorizes the inner loops.

use nalgebra::{DMatrix, DVector};

/// `Σ_i a_i b_i` with four accumulators (the compiler may not reassociate one).
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        acc[0] += a[i] * b[i];
        acc[1] += a[i + 1] * b[i + 1];
        acc[2] += a[i + 2] * b[i + 2];
        acc[3] += a[i + 3] * b[i + 3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for i in 4 * chunks..n {
        s += a[i] * b[i];
    }
    s
}

/// `y += α x`.
#[inline(always)]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `C[0..m, j] (+)= Σ_l A[a0 + i + l lda] B[l + j ldb]` for the columns `j < n`, rows from
/// `i_start(j)`: the register-blocked core of the products. Four rows of a column of `C` stay in
/// an accumulator over the whole inner dimension (one vector register with AVX2), so `C` is
/// loaded and stored once per entry.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gemm_core(
    a: &[f64],
    lda: usize,
    a0: usize,
    m: usize,
    k: usize,
    b: &[f64],
    ldb: usize,
    n: usize,
    c: &mut [f64],
    ldc: usize,
    alpha: f64,
    accumulate: bool,
    lower: bool,
) {
    for j in 0..n {
        let bj = &b[j * ldb..j * ldb + k];
        let cj = &mut c[j * ldc..j * ldc + m];
        // In lower mode the rows above the diagonal's block of four are skipped (the few
        // entries above the diagonal that are computed are never read).
        let mut i0 = if lower { j / 4 * 4 } else { 0 };
        while i0 + 4 <= m {
            let mut acc = [0.0f64; 4];
            for (l, &blj) in bj.iter().enumerate() {
                let off = a0 + i0 + l * lda;
                let av = &a[off..off + 4];
                acc[0] += av[0] * blj;
                acc[1] += av[1] * blj;
                acc[2] += av[2] * blj;
                acc[3] += av[3] * blj;
            }
            let cv = &mut cj[i0..i0 + 4];
            if accumulate {
                cv[0] += alpha * acc[0];
                cv[1] += alpha * acc[1];
                cv[2] += alpha * acc[2];
                cv[3] += alpha * acc[3];
            } else {
                cv[0] = alpha * acc[0];
                cv[1] = alpha * acc[1];
                cv[2] = alpha * acc[2];
                cv[3] = alpha * acc[3];
            }
            i0 += 4;
        }
        for i in i0..m {
            let mut acc = 0.0;
            for (l, &blj) in bj.iter().enumerate() {
                acc += a[a0 + i + l * lda] * blj;
            }
            if accumulate {
                cj[i] += alpha * acc;
            } else {
                cj[i] = alpha * acc;
            }
        }
    }
}

/// The body of [`gemm_nn_block`].
#[inline(always)]
fn gemm_nn_block_body(a: &DMatrix<f64>, r0: usize, b: &DMatrix<f64>, c: &mut DMatrix<f64>) {
    let lda = a.nrows();
    let m = lda - r0;
    let n = b.ncols();
    debug_assert_eq!(b.nrows(), m);
    debug_assert_eq!(c.shape(), (m, n));
    gemm_core(
        a.as_slice(),
        lda,
        r0 * lda + r0,
        m,
        m,
        b.as_slice(),
        m,
        n,
        c.as_mut_slice(),
        m,
        1.0,
        false,
        false,
    );
}

/// The body of [`gemm_nn_lower_add`].
#[inline(always)]
fn gemm_nn_lower_add_body(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &mut DMatrix<f64>) {
    let (n, p) = a.shape();
    debug_assert_eq!(b.shape(), (p, n));
    debug_assert_eq!(c.shape(), (n, n));
    gemm_core(
        a.as_slice(),
        n,
        0,
        n,
        p,
        b.as_slice(),
        p,
        n,
        c.as_mut_slice(),
        n,
        1.0,
        true,
        true,
    );
}

/// The body of [`cholesky_partial`].
#[inline(always)]
fn cholesky_partial_body(m: &mut DMatrix<f64>, ncols: usize) -> bool {
    let n = m.nrows();
    debug_assert!(ncols <= n && m.ncols() == n);
    let a = m.as_mut_slice();
    for j in 0..ncols {
        let pivot = a[j + j * n];
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let l = pivot.sqrt();
        a[j + j * n] = l;
        let inv = 1.0 / l;
        for i in j + 1..n {
            a[i + j * n] *= inv;
        }
        // Right-looking update of the trailing lower triangle, column by column.
        let (head, tail) = a.split_at_mut((j + 1) * n);
        let col_j = &head[j * n..(j + 1) * n];
        for c in j + 1..n {
            let f = col_j[c];
            if f != 0.0 {
                let off = (c - j - 1) * n;
                axpy(-f, &col_j[c..n], &mut tail[off + c..off + n]);
            }
        }
    }
    true
}

/// Copies the lower triangle of the trailing block `M[r.., r..]` into its upper triangle.
pub fn symmetrize_trailing(m: &mut DMatrix<f64>, r: usize) {
    let n = m.nrows();
    for j in r..n {
        for i in j + 1..n {
            m[(j, i)] = m[(i, j)];
        }
    }
}

/// Solves `L11 y = y` in place (forward substitution), `L11` the leading `k × k` lower factor of
/// `m`.
pub fn solve_lower(m: &DMatrix<f64>, k: usize, y: &mut [f64]) {
    let n = m.nrows();
    let a = m.as_slice();
    for j in 0..k {
        let yj = y[j] / a[j + j * n];
        y[j] = yj;
        for i in j + 1..k {
            y[i] -= a[i + j * n] * yj;
        }
    }
}

/// Solves `L11ᵀ y = y` in place (back substitution).
pub fn solve_lower_t(m: &DMatrix<f64>, k: usize, y: &mut [f64]) {
    let n = m.nrows();
    let a = m.as_slice();
    for j in (0..k).rev() {
        let s = dot(&a[j * n + j + 1..j * n + k], &y[j + 1..k]);
        y[j] = (y[j] - s) / a[j + j * n];
    }
}

/// The body of [`gemv_block`]: the product core with one column.
#[inline(always)]
fn gemv_block_body(alpha: f64, a: &DMatrix<f64>, r0: usize, c0: usize, x: &[f64], y: &mut [f64]) {
    let lda = a.nrows();
    let (m, k) = (y.len(), x.len());
    gemm_core(
        a.as_slice(),
        lda,
        c0 * lda + r0,
        m,
        k,
        x,
        k,
        1,
        y,
        m,
        alpha,
        true,
        false,
    );
}

/// The body of [`gemv_t_block`].
#[inline(always)]
fn gemv_t_block_body(alpha: f64, a: &DMatrix<f64>, r0: usize, c0: usize, x: &[f64], y: &mut [f64]) {
    let m = a.nrows();
    let s = a.as_slice();
    for (l, yl) in y.iter_mut().enumerate() {
        let col = &s[(c0 + l) * m + r0..(c0 + l) * m + r0 + x.len()];
        *yl += alpha * dot(col, x);
    }
}

/// `y += α A x` for the whole of `A`.
pub fn gemv(alpha: f64, a: &DMatrix<f64>, x: &DVector<f64>, y: &mut DVector<f64>) {
    gemv_block(alpha, a, 0, 0, x.as_slice(), y.as_mut_slice());
}

/// `y += α Aᵀ x` for the whole of `A`.
pub fn gemv_t(alpha: f64, a: &DMatrix<f64>, x: &DVector<f64>, y: &mut DVector<f64>) {
    gemv_t_block(alpha, a, 0, 0, x.as_slice(), y.as_mut_slice());
}

/// `‖v‖∞` (0 for an empty slice).
#[inline]
pub fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The eigen-decomposition `M = V diag(w) Vᵀ` of the symmetric `M` by cyclic Jacobi rotations,
/// in place: `M` is overwritten (its diagonal ends as `w`, in no order), `V` (same size) receives
/// the eigenvectors as columns, `w` the eigenvalues. Returns the number of sweeps, or `None` if
/// the off-diagonal part was not below `1e-15 ‖M‖_F` after 50 sweeps (or not finite).
///
/// Why hand-written: nalgebra's `SymmetricEigen` allocates its tridiagonal form and its results
/// for a `DMatrix`, and the SQP regularises Hessian blocks inside a solve, which allocates nothing.
/// At the stage sizes here (n ≤ 25) Jacobi converges quadratically in a few sweeps (at most 12 in
/// the tests).
pub fn sym_eigen_jacobi(m: &mut DMatrix<f64>, v: &mut DMatrix<f64>, w: &mut [f64]) -> Option<usize> {
    let n = m.nrows();
    debug_assert!(m.ncols() == n && v.nrows() == n && v.ncols() == n && w.len() >= n);
    v.fill(0.0);
    v.fill_diagonal(1.0);
    let total: f64 = m.iter().map(|x| x * x).sum();
    let mut sweeps = 0;
    let converged = loop {
        let off: f64 = (0..n)
            .flat_map(|j| (0..j).map(move |i| (i, j)))
            .map(|(i, j)| m[(i, j)] * m[(i, j)])
            .sum();
        if !off.is_finite() {
            break false;
        }
        if off <= 1e-30 * total || off == 0.0 {
            break true;
        }
        if sweeps == 50 {
            break false;
        }
        sweeps += 1;
        for q in 1..n {
            for p in 0..q {
                let apq = m[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                // The rotation in the (p, q) plane that zeroes M[p, q].
                let theta = (m[(q, q)] - m[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + theta.hypot(1.0));
                let c = 1.0 / t.hypot(1.0);
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[(k, p)], m[(k, q)]);
                    m[(k, p)] = c * mkp - s * mkq;
                    m[(k, q)] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[(p, k)], m[(q, k)]);
                    m[(p, k)] = c * mpk - s * mqk;
                    m[(q, k)] = s * mpk + c * mqk;
                }
                m[(p, q)] = 0.0;
                m[(q, p)] = 0.0;
                for k in 0..n {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    };
    for (i, wi) in w.iter_mut().take(n).enumerate() {
        *wi = m[(i, i)];
    }
    converged.then_some(sweeps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        let g = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 13 + seed as usize) % 11) as f64 - 5.0);
        &g * g.transpose() + DMatrix::identity(n, n) * (n as f64)
    }

    #[test]
    fn jacobi_eigen_matches_nalgebra() {
        for (n, seed) in [(1, 1), (2, 2), (7, 3), (20, 4), (25, 5)] {
            // An indefinite symmetric matrix.
            let b = spd(n, seed) - DMatrix::identity(n, n) * (n as f64);
            let mut m = b.clone();
            let mut v = DMatrix::zeros(n, n);
            let mut w = vec![0.0; n];
            let sweeps = sym_eigen_jacobi(&mut m, &mut v, &mut w).expect("converges");
            assert!(sweeps <= 12, "n {n}: {sweeps} sweeps");
            let back = &v * DMatrix::from_diagonal(&DVector::from_column_slice(&w)) * v.transpose();
            assert!((&back - &b).amax() < 1e-10 * b.amax().max(1.0), "n {n}: V W Vᵀ ≠ M");
            assert!((v.transpose() * &v - DMatrix::identity(n, n)).amax() < 1e-12);
            let mut want: Vec<f64> = nalgebra::SymmetricEigen::new(b.clone())
                .eigenvalues
                .iter()
                .copied()
                .collect();
            let mut got = w.clone();
            want.sort_by(f64::total_cmp);
            got.sort_by(f64::total_cmp);
            for (g, e) in got.iter().zip(&want) {
                assert!(
                    (g - e).abs() < 1e-10 * b.amax().max(1.0),
                    "n {n}: eigenvalue {g} against {e}"
                );
            }
        }
        let mut nan = DMatrix::from_element(3, 3, f64::NAN);
        assert!(sym_eigen_jacobi(&mut nan, &mut DMatrix::zeros(3, 3), &mut [0.0; 3]).is_none());
    }

    #[test]
    fn products_match_nalgebra() {
        let a = DMatrix::from_fn(7, 5, |i, j| (i as f64) - 0.5 * (j as f64) + 0.1);
        let b = DMatrix::from_fn(5, 9, |i, j| (i * j) as f64 * 0.3 - 1.0);
        let _ = b;
        let b2 = DMatrix::from_fn(7, 5, |i, j| (i + 2 * j) as f64 * 0.1);
        let mut l = DMatrix::from_element(5, 5, 1.0);
        gemm_nn_lower_add(&a.transpose(), &b2, &mut l);
        let full = a.transpose() * &b2 + DMatrix::from_element(5, 5, 1.0);
        let p = DMatrix::from_fn(9, 9, |i, j| (i * 9 + j) as f64 * 0.01);
        let bb = DMatrix::from_fn(6, 4, |i, j| (i + j) as f64 - 2.0);
        let mut pb = DMatrix::zeros(6, 4);
        gemm_nn_block(&p, 3, &bb, &mut pb);
        assert!((pb - p.view((3, 3), (6, 6)) * &bb).amax() < 1e-12);
        for j in 0..5 {
            for i in j..5 {
                assert!((l[(i, j)] - full[(i, j)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn partial_cholesky_leaves_the_schur_complement() {
        let m0 = spd(6, 3);
        let mut m = m0.clone();
        assert!(cholesky_partial(&mut m, 2));
        symmetrize_trailing(&mut m, 2);
        let m11 = m0.view((0, 0), (2, 2));
        let m21 = m0.view((2, 0), (4, 2));
        let schur = m0.view((2, 2), (4, 4)) - m21 * m11.try_inverse().expect("spd") * m21.transpose();
        assert!((m.view((2, 2), (4, 4)) - schur).amax() < 1e-10);
        // Full factorization and the two triangular solves give M⁻¹ v.
        let mut f = m0.clone();
        assert!(cholesky_partial(&mut f, 6));
        let v = DVector::from_fn(6, |i, _| i as f64 - 2.0);
        let mut y = v.clone();
        solve_lower(&f, 6, y.as_mut_slice());
        solve_lower_t(&f, 6, y.as_mut_slice());
        assert!((&m0 * &y - &v).amax() < 1e-10);
        let mut indefinite = -m0;
        assert!(!cholesky_partial(&mut indefinite, 1));
    }

    #[test]
    fn matrix_vector_blocks() {
        let a = DMatrix::from_fn(5, 4, |i, j| (i * 4 + j) as f64);
        let x = [1.0, -1.0];
        let mut y = [0.0; 3];
        gemv_block(2.0, &a, 1, 2, &x, &mut y);
        let want = 2.0 * a.view((1, 2), (3, 2)) * DVector::from_column_slice(&x);
        assert!((DVector::from_column_slice(&y) - want).amax() < 1e-12);
        let xt = [1.0, 2.0, 3.0];
        let mut yt = [0.5; 2];
        gemv_t_block(1.0, &a, 1, 2, &xt, &mut yt);
        let want_t = a.view((1, 2), (3, 2)).transpose() * DVector::from_column_slice(&xt);
        assert!((DVector::from_column_slice(&yt) - want_t - DVector::from_element(2, 0.5)).amax() < 1e-12);
    }
}

/// `M[i, c] += d v_i v_c` for `i ≥ c`: the lower triangle of a rank-one update `M += d v vᵀ`.
#[inline(always)]
fn syr_lower_body(d: f64, v: &[f64], m: &mut DMatrix<f64>) {
    let n = m.nrows();
    let a = m.as_mut_slice();
    for c in 0..n {
        let f = d * v[c];
        if f != 0.0 {
            axpy(f, &v[c..n], &mut a[c * n + c..(c + 1) * n]);
        }
    }
}

/// Generates, for each kernel body, the public kernel that runs it compiled for AVX2 and FMA
/// where the processor has them (detected at run time; the detection is cached and does not
/// allocate), and for the baseline target elsewhere. The kernels are the same code: the
/// compiler vectorizes the column loops four doubles wide instead of two.
macro_rules! dispatch {
    ($(#[$doc:meta])* $name:ident, $avx:ident, $body:ident, ($($arg:ident: $ty:ty),*) $(-> $ret:ty)?) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the processor supports the features the function is compiled for.
                    return unsafe { $avx($($arg),*) };
                }
            }
            $body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $avx($($arg: $ty),*) $(-> $ret)? {
            $body($($arg),*)
        }
    };
}

dispatch!(
    /// `C = A[r0.., r0..] B`: the product with the trailing square block of `A` from row and
    /// column `r0` (the `P_{k+1}` of a partial factor).
    gemm_nn_block, gemm_nn_block_avx2, gemm_nn_block_body,
    (a: &DMatrix<f64>, r0: usize, b: &DMatrix<f64>, c: &mut DMatrix<f64>)
);
dispatch!(
    /// The lower triangle of `C += A B` (`A` is `n × p`, `B` is `p × n`, `C` is `n × n`), for a
    /// product known to be symmetric: the entries `i ≥ j` are exact, a few above the diagonal
    /// are overwritten with partial sums (the recursion never reads them).
    gemm_nn_lower_add, gemm_nn_lower_add_avx2, gemm_nn_lower_add_body,
    (a: &DMatrix<f64>, b: &DMatrix<f64>, c: &mut DMatrix<f64>)
);
dispatch!(
    /// Factorizes the first `ncols` columns of the symmetric `M` (lower triangle) in place:
    ///
    /// ```text
    /// M = [M11 M12; M21 M22] = [L11 0; L21 I] [I 0; 0 M22 − L21 L21ᵀ] [L11ᵀ L21ᵀ; 0 I]
    /// ```
    ///
    /// so that `L11` (lower, `ncols × ncols`) and `L21` replace `M11`, `M21`, and the lower
    /// triangle of `M22` becomes the Schur complement `M22 − L21 L21ᵀ`. With `ncols = n` this is
    /// a full Cholesky factorization. Returns `false`, leaving `M` partly factorized, when a pivot
    /// is not positive (or not finite): `M11` is not positive definite.
    cholesky_partial, cholesky_partial_avx2, cholesky_partial_body,
    (m: &mut DMatrix<f64>, ncols: usize) -> bool
);
dispatch!(
    /// `y += α A x` for a block of `A`: the columns `c0..c0 + x.len()`, rows
    /// `r0..r0 + y.len()`.
    gemv_block, gemv_block_avx2, gemv_block_body,
    (alpha: f64, a: &DMatrix<f64>, r0: usize, c0: usize, x: &[f64], y: &mut [f64])
);
dispatch!(
    /// `y += α Aᵀ x` for a block of `A`: rows `r0..r0 + x.len()`, columns `c0..c0 + y.len()`.
    gemv_t_block, gemv_t_block_avx2, gemv_t_block_body,
    (alpha: f64, a: &DMatrix<f64>, r0: usize, c0: usize, x: &[f64], y: &mut [f64])
);
dispatch!(
    /// The lower triangle of `M += d v vᵀ` (a general row's barrier term).
    syr_lower, syr_lower_avx2, syr_lower_body,
    (d: f64, v: &[f64], m: &mut DMatrix<f64>)
);
