//! The Newton step of the interior point as one Riccati recursion over the stages (HPIPM's
//! `d_ocp_qp_fact_solve_kkt_step`, in its classical, not square-root, form, so that `P_k` may be
//! semidefinite).
//!
//! After the slacks and inequality multipliers are eliminated stage by stage (`step.rs`), the
//! Newton system is the KKT system of the equality-constrained QP
//!
//! ```text
//! min Σ_k ½ Δw_kᵀ M̃_k Δw_k + g̃_kᵀ Δw_k   s.t.  Δx_{k+1} = BA_k Δw_k + r_b,k,
//! M̃_k = RSQ_k + ∇c_kᵀ diag(D) ∇c_k,   g̃_k = r_w,k + ∇c_kᵀ (ql − qu).
//! ```
//!
//! **Factorization**, `k = N, …, 0`, with `P_{N+1} = 0`:
//! `M_k = M̃_k + BA_kᵀ P_{k+1} BA_k = [M_uu M_ux; M_xu M_xx]`; `M_uu = L Lᵀ` (Cholesky),
//! `L21 = M_xu L⁻ᵀ`, `P_k = M_xx − L21 L21ᵀ`. At `k = 0` the whole `M_0` is factorized (`x_0` is a
//! variable). A pivot that is not positive means the reduced Hessian is not positive definite.
//!
//! **Backward solve:** `ĝ_k = g̃_k + BA_kᵀ (P_{k+1} r_b,k + p_{k+1})`, `y_k = L⁻¹ ĝ_u`,
//! `p_k = ĝ_x − L21 y_k`.
//!
//! **Forward solve:** `Δw_0 = −M_0⁻¹ ĝ_0`; `Δx_{k+1} = BA_k Δw_k + r_b,k`,
//! `Δu_{k+1} = −L⁻ᵀ (y_{k+1} + L21ᵀ Δx_{k+1})`, `Δπ_k = P_{k+1} Δx_{k+1} + p_{k+1}`.

use crate::linalg::{
    cholesky_partial, gemm_nn_block, gemm_nn_lower_add, gemv_block, gemv_t_block, solve_lower, solve_lower_t,
    symmetrize_trailing, syr_lower,
};
use crate::residuals::{add_constraint_transpose, dynamics_gemv, dynamics_gemv_t};
use crate::workspace::Workspace;

/// The factorization failed at this stage: its reduced Hessian is not positive definite.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NotPositiveDefinite;

impl Workspace {
    /// Builds `M_k` from the barrier weights `dd` and factorizes the recursion.
    pub(crate) fn factorize(&mut self) -> Result<(), NotPositiveDefinite> {
        let n = self.stages.len();
        for k in (0..n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let st = &mut head[k];
            let next = tail.first();
            st.m.copy_from(&st.rsq);
            // ∇cᵀ diag(D) ∇c: boxes on the diagonal, general rows as rank-one updates.
            for (i, &j) in st.idxb.iter().enumerate() {
                st.m[(j, j)] += st.dd[i];
            }
            for r in 0..st.ng {
                let d = st.dd[st.nb + r];
                if d != 0.0 {
                    if st.dct_sp.is_sparse() {
                        st.dct_sp.syr_col_lower(d, r, &mut st.m);
                    } else {
                        syr_lower(d, st.dct.column(r).as_slice(), &mut st.m);
                    }
                }
            }
            if let Some(nx) = next {
                // P_{k+1} is the trailing block of the next stage's factor.
                if st.ba_sp.is_sparse() {
                    st.ba_sp.left_mul_block(&nx.m, nx.nu, &mut st.pba);
                    st.ba_sp.at_b_lower_add(&st.pba, &mut st.m);
                } else {
                    gemm_nn_block(&nx.m, nx.nu, &st.ba, &mut st.pba);
                    gemm_nn_lower_add(&st.bat, &st.pba, &mut st.m);
                }
            }
            let ncols = if k == 0 { st.nv } else { st.nu };
            if !cholesky_partial(&mut st.m, ncols) {
                return Err(NotPositiveDefinite);
            }
            if k > 0 {
                symmetrize_trailing(&mut st.m, st.nu);
            }
        }
        Ok(())
    }

    /// Solves the Newton system for the right-hand side in `res_w`, `res_b` and `qe`, writing
    /// `dw` and `dpi`.
    pub(crate) fn riccati_solve(&mut self) {
        let n = self.stages.len();
        // Backward.
        for k in (0..n).rev() {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let st = &mut head[k];
            let next = tail.first();
            st.gh.copy_from(&st.res_w);
            add_constraint_transpose(
                &st.idxb,
                &st.dct,
                &st.dct_sp,
                1.0,
                st.qe.as_slice(),
                st.gh.as_mut_slice(),
            );
            if let Some(nx) = next {
                // tmp1 = P_{k+1} r_b + p_{k+1}
                st.tmp1.copy_from(&nx.p);
                gemv_block(1.0, &nx.m, nx.nu, nx.nu, st.res_b.as_slice(), st.tmp1.as_mut_slice());
                dynamics_gemv_t(&st.ba, &st.ba_sp, 1.0, st.tmp1.as_slice(), st.gh.as_mut_slice());
            }
            let nu = st.nu;
            if k == 0 {
                let nv = st.nv;
                solve_lower(&st.m, nv, st.gh.as_mut_slice());
            } else {
                solve_lower(&st.m, nu, &mut st.gh.as_mut_slice()[..nu]);
                // p = ĝ_x − L21 y
                st.p.copy_from(&st.gh.rows(nu, st.nx));
                gemv_block(-1.0, &st.m, nu, 0, &st.gh.as_slice()[..nu], st.p.as_mut_slice());
            }
        }
        // Forward.
        {
            let st = &mut self.stages[0];
            let nv = st.nv;
            st.dw.copy_from(&st.gh);
            solve_lower_t(&st.m, nv, st.dw.as_mut_slice());
            st.dw.neg_mut();
        }
        for k in 0..n - 1 {
            let (head, tail) = self.stages.split_at_mut(k + 1);
            let st = &mut head[k];
            let nx = &mut tail[0];
            let nu1 = nx.nu;
            // Δx_{k+1} = BA Δw_k + r_b
            {
                let dx = &mut nx.dw.as_mut_slice()[nu1..];
                dx.copy_from_slice(st.res_b.as_slice());
                dynamics_gemv(&st.ba, &st.ba_sp, 1.0, st.dw.as_slice(), dx);
            }
            // Δu_{k+1} = −L⁻ᵀ (y + L21ᵀ Δx)
            {
                let (du, dx) = nx.dw.as_mut_slice().split_at_mut(nu1);
                du.copy_from_slice(&nx.gh.as_slice()[..nu1]);
                gemv_t_block(1.0, &nx.m, nu1, 0, dx, du);
                solve_lower_t(&nx.m, nu1, du);
                for v in du.iter_mut() {
                    *v = -*v;
                }
            }
            // Δπ_k = P_{k+1} Δx_{k+1} + p_{k+1}
            st.dpi.copy_from(&nx.p);
            gemv_block(1.0, &nx.m, nu1, nu1, &nx.dw.as_slice()[nu1..], st.dpi.as_mut_slice());
        }
    }
}
