//! The residuals of the KKT conditions at the current iterate, with the Lagrangian of
//! [`crate::solution`]:
//!
//! ```text
//! r_w  = RSQ w + [r; q] + BAᵀ π_k − [0; π_{k−1}] − ∇cᵀ (λl − λu)      stationarity in w_k
//! r_sl = Zl sl + zl − λl − λsl,   r_su = Zu su + zu − λu − λsu        stationarity in the slacks
//! r_b  = BA w_k + b_k − x_{k+1}                                        dynamics
//! r_l  = c − lb + sl − tl,        r_u  = ub − c + su − tu              inequalities
//! μ    = (λlᵀ tl + λuᵀ tu + λslᵀ sl + λsuᵀ su) / m                     complementarity
//! ```
//!
//! and the loading of the data into the solver's stage layout.

use nalgebra::DMatrix;

use crate::colsparse::ColSparse;
use crate::linalg::{dot, gemv_block, gemv_t_block, norm_inf};
use crate::problem::OcpQp;
use crate::workspace::{HARD, StageWork, Workspace};

/// The norms of the residuals, and the scales of the termination test.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Norms {
    pub stat: f64,
    pub eq: f64,
    pub ineq: f64,
    pub mu: f64,
}

/// The data scales the tolerances are relative to.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Scales {
    pub stat: f64,
    pub eq: f64,
    pub ineq: f64,
}

impl Workspace {
    /// Copies the QP into the stage layout, sets the masks of the finite sides and counts the
    /// inequalities. Returns the data scales.
    pub(crate) fn load(&mut self, qp: &OcpQp) -> Scales {
        let mut sc = Scales {
            stat: 1.0,
            eq: 1.0,
            ineq: 1.0,
        };
        let mut n_ineq = 0;
        let sparse = self.settings.sparse_kernels;
        for (k, (st, data)) in self.stages.iter_mut().zip(&qp.stages).enumerate() {
            let (nu, nx) = (st.nu, st.nx);
            for j in 0..nu {
                for i in 0..nu {
                    st.rsq[(i, j)] = data.r_uu[(i, j)];
                }
                for i in 0..nx {
                    st.rsq[(nu + i, j)] = data.s_xu[(i, j)];
                    st.rsq[(j, nu + i)] = data.s_xu[(i, j)];
                }
            }
            for j in 0..nx {
                for i in 0..nx {
                    st.rsq[(nu + i, nu + j)] = data.q_xx[(i, j)];
                }
            }
            st.g.rows_mut(0, nu).copy_from(&data.r);
            st.g.rows_mut(nu, nx).copy_from(&data.q);
            st.ba.columns_mut(0, nu).copy_from(&data.b);
            st.ba.columns_mut(nu, nx).copy_from(&data.a);
            st.ba.transpose_to(&mut st.bat);
            st.ba_sp.load(&st.ba, sparse);
            st.b_off.copy_from(&data.b_off);
            for r in 0..st.ng {
                for j in 0..nu {
                    st.dct[(j, r)] = data.d[(r, j)];
                }
                for j in 0..nx {
                    st.dct[(nu + j, r)] = data.c[(r, j)];
                }
            }
            st.dct_sp.load(&st.dct, sparse);
            for i in 0..st.lb.len() {
                let (lb, ub) = qp.bounds(k, i);
                st.lb[i] = lb;
                st.ub[i] = ub;
                st.mask_l[i] = if lb.is_finite() { 1.0 } else { 0.0 };
                st.mask_u[i] = if ub.is_finite() { 1.0 } else { 0.0 };
                for b in [lb, ub] {
                    if b.is_finite() {
                        sc.ineq = sc.ineq.max(b.abs());
                    }
                }
                let sides = (st.mask_l[i] + st.mask_u[i]) as usize;
                n_ineq += if st.soft_of[i] == HARD { sides } else { 2 * sides };
            }
            st.zl.copy_from(&data.zl);
            st.zu.copy_from(&data.zu);
            st.zl2.copy_from(&data.zl2);
            st.zu2.copy_from(&data.zu2);
            sc.stat = sc
                .stat
                .max(norm_inf(st.g.as_slice()))
                .max(norm_inf(st.zl.as_slice()))
                .max(norm_inf(st.zu.as_slice()));
            sc.eq = sc.eq.max(norm_inf(st.b_off.as_slice()));
        }
        self.n_ineq = n_ineq;
        sc
    }

    /// Computes every residual at the iterate and returns their norms and `μ`.
    pub(crate) fn residuals(&mut self) -> Norms {
        let n = self.stages.len();
        let mut out = Norms::default();
        let mut comp = 0.0;
        for k in 0..n {
            // r_b needs x_{k+1}; r_w needs π_{k−1}: split the borrows.
            let (head, tail) = self.stages.split_at_mut(k);
            let (st, rest) = tail.split_first_mut().expect("k < n");
            let prev = head.last();
            let next = rest.first();
            stage_residuals(st, prev, next);
            out.stat = out
                .stat
                .max(norm_inf(st.res_w.as_slice()))
                .max(norm_inf(st.res_sl.as_slice()))
                .max(norm_inf(st.res_su.as_slice()));
            out.eq = out.eq.max(norm_inf(st.res_b.as_slice()));
            out.ineq = out
                .ineq
                .max(norm_inf(st.res_l.as_slice()))
                .max(norm_inf(st.res_u.as_slice()));
            comp += complementarity(st);
        }
        out.mu = if self.n_ineq > 0 {
            comp / self.n_ineq as f64
        } else {
            0.0
        };
        out
    }
}

/// `Σ λ t` over the stage's inequalities (the inactive sides hold zeros).
pub(crate) fn complementarity(st: &StageWork) -> f64 {
    dot(st.lam_l.as_slice(), st.t_l.as_slice())
        + dot(st.lam_u.as_slice(), st.t_u.as_slice())
        + dot(st.lam_sl.as_slice(), st.sl.as_slice())
        + dot(st.lam_su.as_slice(), st.su.as_slice())
}

/// The constraint values `c = ∇c v` of a stage vector `v` (boxes, then general rows).
pub(crate) fn constraint_values(idxb: &[usize], dct: &DMatrix<f64>, sp: &ColSparse, v: &[f64], c: &mut [f64]) {
    for (ci, &j) in c.iter_mut().zip(idxb) {
        *ci = v[j];
    }
    let g = &mut c[idxb.len()..];
    g.fill(0.0);
    if sp.is_sparse() {
        sp.gemv_t(1.0, v, g);
    } else {
        gemv_t_block(1.0, dct, 0, 0, v, g);
    }
}

/// `y += α ∇cᵀ v` for a vector `v` over the stage's constraints.
pub(crate) fn add_constraint_transpose(
    idxb: &[usize],
    dct: &DMatrix<f64>,
    sp: &ColSparse,
    alpha: f64,
    v: &[f64],
    y: &mut [f64],
) {
    for (&vi, &j) in v.iter().zip(idxb) {
        y[j] += alpha * vi;
    }
    if sp.is_sparse() {
        sp.gemv(alpha, &v[idxb.len()..], y);
    } else {
        gemv_block(alpha, dct, 0, 0, &v[idxb.len()..], y);
    }
}

/// `y += α BA x` with the stage's dynamics `ba` and their sparse copy `sp`.
pub(crate) fn dynamics_gemv(ba: &DMatrix<f64>, sp: &ColSparse, alpha: f64, x: &[f64], y: &mut [f64]) {
    if sp.is_sparse() {
        sp.gemv(alpha, x, y);
    } else {
        gemv_block(alpha, ba, 0, 0, x, y);
    }
}

/// `y += α BAᵀ x`.
pub(crate) fn dynamics_gemv_t(ba: &DMatrix<f64>, sp: &ColSparse, alpha: f64, x: &[f64], y: &mut [f64]) {
    if sp.is_sparse() {
        sp.gemv_t(alpha, x, y);
    } else {
        gemv_t_block(alpha, ba, 0, 0, x, y);
    }
}

fn stage_residuals(st: &mut StageWork, prev: Option<&StageWork>, next: Option<&StageWork>) {
    let nu = st.nu;
    // r_w = RSQ w + g + BAᵀ π − [0; π_prev] − ∇cᵀ (λl − λu)
    st.res_w.copy_from(&st.g);
    gemv_block(1.0, &st.rsq, 0, 0, st.w.as_slice(), st.res_w.as_mut_slice());
    if st.nx1 > 0 {
        dynamics_gemv_t(&st.ba, &st.ba_sp, 1.0, st.pi.as_slice(), st.res_w.as_mut_slice());
    }
    if let Some(p) = prev {
        for (r, v) in st.res_w.as_mut_slice()[nu..].iter_mut().zip(p.pi.iter()) {
            *r -= v;
        }
    }
    // dc as scratch: λl − λu
    for ((d, l), u) in st
        .dc
        .as_mut_slice()
        .iter_mut()
        .zip(st.lam_l.as_slice())
        .zip(st.lam_u.as_slice())
    {
        *d = l - u;
    }
    add_constraint_transpose(
        &st.idxb,
        &st.dct,
        &st.dct_sp,
        -1.0,
        st.dc.as_slice(),
        st.res_w.as_mut_slice(),
    );

    // r_b = BA w + b − x_{k+1}
    if let Some(nx) = next {
        st.res_b.copy_from(&st.b_off);
        dynamics_gemv(&st.ba, &st.ba_sp, 1.0, st.w.as_slice(), st.res_b.as_mut_slice());
        for (r, x) in st.res_b.iter_mut().zip(&nx.w.as_slice()[nx.nu..]) {
            *r -= x;
        }
    }

    constraint_values(&st.idxb, &st.dct, &st.dct_sp, st.w.as_slice(), st.cval.as_mut_slice());
    // An inactive side (an infinite bound) has no residual: zero, not `0 · ∞`.
    let n = st.cval.len();
    let (c, lb, ub) = (&st.cval.as_slice()[..n], &st.lb.as_slice()[..n], &st.ub.as_slice()[..n]);
    let (ml, mu) = (&st.mask_l.as_slice()[..n], &st.mask_u.as_slice()[..n]);
    let (tl, tu) = (&st.t_l.as_slice()[..n], &st.t_u.as_slice()[..n]);
    let (rl, ru) = (&mut st.res_l.as_mut_slice()[..n], &mut st.res_u.as_mut_slice()[..n]);
    for i in 0..n {
        rl[i] = if ml[i] != 0.0 { c[i] - lb[i] - tl[i] } else { 0.0 };
        ru[i] = if mu[i] != 0.0 { ub[i] - c[i] - tu[i] } else { 0.0 };
    }
    for j in 0..st.ns {
        let i = st.idxs[j];
        if st.mask_l[i] != 0.0 {
            st.res_l[i] += st.sl[j];
        }
        if st.mask_u[i] != 0.0 {
            st.res_u[i] += st.su[j];
        }
    }
    for j in 0..st.ns {
        let i = st.idxs[j];
        st.res_sl[j] = st.mask_l[i] * (st.zl2[j] * st.sl[j] + st.zl[j] - st.lam_l[i] - st.lam_sl[j]);
        st.res_su[j] = st.mask_u[i] * (st.zu2[j] * st.su[j] + st.zu[j] - st.lam_u[i] - st.lam_su[j]);
    }
}
