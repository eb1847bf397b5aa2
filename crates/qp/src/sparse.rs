//! The same QP in the sparse conic form of general solvers (Clarabel, OSQP):
//!
//! ```text
//! min ½ zᵀ P z + cᵀ z   s.t.  A z + s = b,  s ∈ {0}^{n_eq} × ℝ₊^{n_ineq}
//! ```
//!
//! with `z` the stages' `[u_k; x_k; sl_k; su_k]` one after another. The dynamics are the
//! equality rows; each finite side of a constraint, and each slack's `s ≥ 0`, is an inequality
//! row; the slack of an infinite side is pinned to zero by an equality row, as the interior point
//! holds it. It serves as the input of an independent oracle (the tests and the benchmarks check
//! this crate against Clarabel on it) and is not used by the solver.

use crate::problem::OcpQp;
use crate::solution::Solution;

/// A compressed-sparse-column matrix.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Csc {
    /// Rows.
    pub nrows: usize,
    /// Columns.
    pub ncols: usize,
    /// Column pointers (`ncols + 1`).
    pub colptr: Vec<usize>,
    /// Row indices, ascending within a column.
    pub rowval: Vec<usize>,
    /// Values.
    pub nzval: Vec<f64>,
}

impl Csc {
    /// From triplets (duplicates are summed, zeros dropped).
    pub fn from_triplets(nrows: usize, ncols: usize, mut t: Vec<(usize, usize, f64)>) -> Self {
        t.sort_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0; ncols + 1];
        let mut rowval = Vec::with_capacity(t.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(t.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in t {
            if last == Some((r, c)) {
                if let Some(x) = nzval.last_mut() {
                    *x += v;
                }
                continue;
            }
            last = Some((r, c));
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
        }
        for c in 0..ncols {
            colptr[c + 1] += colptr[c];
        }
        Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        }
    }
}

/// The sparse form of an [`OcpQp`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SparseQp {
    /// The number of variables.
    pub n: usize,
    /// The upper triangle of the Hessian.
    pub p: Csc,
    /// The linear cost.
    pub c: Vec<f64>,
    /// The constraint matrix, equality rows first.
    pub a: Csc,
    /// The right-hand side.
    pub b: Vec<f64>,
    /// The number of equality rows.
    pub n_eq: usize,
    /// The number of inequality rows.
    pub n_ineq: usize,
    /// Where each stage's variables start in `z`.
    pub offsets: Vec<usize>,
}

impl SparseQp {
    /// Builds the sparse form.
    pub fn from_ocp(qp: &OcpQp) -> Self {
        let dims = qp.dims();
        let n_st = dims.horizon() + 1;
        let mut offsets = Vec::with_capacity(n_st + 1);
        let mut n = 0;
        for s in dims.stages() {
            offsets.push(n);
            n += s.nv() + 2 * s.ns();
        }
        offsets.push(n);
        let mut p = Vec::new();
        let mut c = vec![0.0; n];
        let mut eq: Vec<(usize, usize, f64)> = Vec::new();
        let mut beq = Vec::new();
        let mut ineq: Vec<(usize, usize, f64)> = Vec::new();
        let mut bineq = Vec::new();
        for k in 0..n_st {
            let s = dims.stage(k);
            let st = &qp.stages[k];
            let (o, nu, nx, ns) = (offsets[k], s.nu, s.nx, s.ns());
            let (ou, ox, osl, osu) = (o, o + nu, o + nu + nx, o + nu + nx + ns);
            // Hessian, upper triangle: [R Sᵀ; S Q] in the order [u; x].
            for j in 0..nu {
                for i in 0..=j {
                    p.push((ou + i, ou + j, st.r_uu[(i, j)]));
                }
            }
            for j in 0..nx {
                for i in 0..nu {
                    p.push((ou + i, ox + j, st.s_xu[(j, i)]));
                }
                for i in 0..=j {
                    p.push((ox + i, ox + j, st.q_xx[(i, j)]));
                }
            }
            for j in 0..ns {
                p.push((osl + j, osl + j, st.zl2[j]));
                p.push((osu + j, osu + j, st.zu2[j]));
                c[osl + j] = st.zl[j];
                c[osu + j] = st.zu[j];
            }
            for i in 0..nu {
                c[ou + i] = st.r[i];
            }
            for i in 0..nx {
                c[ox + i] = st.q[i];
            }
            if k + 1 < n_st {
                let ox1 = offsets[k + 1] + dims.stage(k + 1).nu;
                for r in 0..dims.nx_next(k) {
                    let row = beq.len();
                    eq.push((row, ox1 + r, 1.0));
                    for j in 0..nx {
                        eq.push((row, ox + j, -st.a[(r, j)]));
                    }
                    for j in 0..nu {
                        eq.push((row, ou + j, -st.b[(r, j)]));
                    }
                    beq.push(st.b_off[r]);
                }
            }
            // The gradient of constraint i as (variable, coefficient) pairs.
            let (nbu, nbx) = (s.nbu(), s.nbx());
            let grad = |i: usize| -> Vec<(usize, f64)> {
                if i < nbu {
                    vec![(ou + s.idxbu[i], 1.0)]
                } else if i < nbu + nbx {
                    vec![(ox + s.idxbx[i - nbu], 1.0)]
                } else {
                    let r = i - nbu - nbx;
                    (0..nu)
                        .map(|j| (ou + j, st.d[(r, j)]))
                        .chain((0..nx).map(|j| (ox + j, st.c[(r, j)])))
                        .collect()
                }
            };
            for i in 0..s.nc() {
                let (lb, ub) = qp.bounds(k, i);
                let soft = s.idxs.binary_search(&i).ok();
                for (bound, sign, slack) in [(lb, -1.0, osl), (ub, 1.0, osu)] {
                    if bound.is_finite() {
                        let row = bineq.len();
                        for (v, g) in grad(i) {
                            ineq.push((row, v, sign * g));
                        }
                        if let Some(j) = soft {
                            ineq.push((row, slack + j, -1.0));
                            ineq.push((row + 1, slack + j, -1.0));
                            bineq.push(sign * bound);
                            bineq.push(0.0);
                        } else {
                            bineq.push(sign * bound);
                        }
                    } else if let Some(j) = soft {
                        eq.push((beq.len(), slack + j, 1.0));
                        beq.push(0.0);
                    }
                }
            }
        }
        let n_eq = beq.len();
        let n_ineq = bineq.len();
        let mut a = eq;
        a.extend(ineq.into_iter().map(|(r, v, g)| (r + n_eq, v, g)));
        let mut b = beq;
        b.extend(bineq);
        Self {
            n,
            p: Csc::from_triplets(n, n, p),
            c,
            a: Csc::from_triplets(n_eq + n_ineq, n, a),
            b,
            n_eq,
            n_ineq,
            offsets,
        }
    }

    /// Writes the primal part of `z` into `sol` (`x`, `u`, `sl`, `su`).
    pub fn primal_into(&self, z: &[f64], qp: &OcpQp, sol: &mut Solution) {
        for (k, s) in qp.dims().stages().iter().enumerate() {
            let o = self.offsets[k];
            let (nu, nx, ns) = (s.nu, s.nx, s.ns());
            sol.u[k].copy_from_slice(&z[o..o + nu]);
            sol.x[k].copy_from_slice(&z[o + nu..o + nu + nx]);
            sol.sl[k].copy_from_slice(&z[o + nu + nx..o + nu + nx + ns]);
            sol.su[k].copy_from_slice(&z[o + nu + nx + ns..o + nu + nx + 2 * ns]);
        }
    }
}
