//! A KKT checker independent of the solver: it recomputes every optimality residual of a
//! [`Solution`] from the problem data alone, with plain nalgebra arithmetic (it allocates; it is
//! for tests and diagnostics, not for the real-time path). With the Lagrangian of
//! [`crate::solution`]:
//!
//! ```text
//! stationarity     Q x + S u + q + Aᵀπ_k − π_{k−1} − Σ_i (λl_i − λu_i) ∇_x c_i = 0,   likewise in u,
//!                  Zl sl + zl − λl − λsl = 0,   Zu su + zu − λu − λsu = 0
//! dynamics         A x + B u + b − x_{k+1} = 0
//! primal           lb − sl ≤ c ≤ ub + su,  sl, su ≥ 0
//! dual             λ ≥ 0
//! complementarity  λl (c − lb + sl) = 0,  λu (ub − c + su) = 0,  λsl sl = 0,  λsu su = 0
//! ```

use nalgebra::DVector;

use crate::problem::OcpQp;
use crate::solution::Solution;

/// The largest violation of each KKT condition (∞-norms).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct KktResiduals {
    /// Stationarity of the Lagrangian in every primal variable.
    pub stationarity: f64,
    /// The dynamics.
    pub dynamics: f64,
    /// Bound and row violations beyond the slacks, and negative slacks.
    pub primal: f64,
    /// Negative multipliers.
    pub dual: f64,
    /// The largest complementarity product.
    pub complementarity: f64,
}

impl KktResiduals {
    /// The largest of the five.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.dynamics)
            .max(self.primal)
            .max(self.dual)
            .max(self.complementarity)
    }
}

/// Recomputes the KKT residuals of `sol` for `qp`.
pub fn kkt_residuals(qp: &OcpQp, sol: &Solution) -> KktResiduals {
    let dims = qp.dims();
    let n = dims.horizon();
    let mut out = KktResiduals::default();
    for k in 0..=n {
        let s = dims.stage(k);
        let st = &qp.stages[k];
        let (x, u) = (&sol.x[k], &sol.u[k]);
        let mut gx: DVector<f64> = &st.q_xx * x + &st.s_xu * u + &st.q;
        let mut gu: DVector<f64> = st.s_xu.transpose() * x + &st.r_uu * u + &st.r;
        if k < n {
            gx += st.a.transpose() * &sol.pi[k];
            gu += st.b.transpose() * &sol.pi[k];
            let dyn_res = &st.a * x + &st.b * u + &st.b_off - &sol.x[k + 1];
            out.dynamics = out.dynamics.max(dyn_res.amax());
        }
        if k > 0 {
            gx -= &sol.pi[k - 1];
        }
        let (nbu, nbx) = (s.nbu(), s.nbx());
        for i in 0..s.nc() {
            let lam = sol.lam_lb[k][i] - sol.lam_ub[k][i];
            if i < nbu {
                gu[s.idxbu[i]] -= lam;
            } else if i < nbu + nbx {
                gx[s.idxbx[i - nbu]] -= lam;
            } else {
                let r = i - nbu - nbx;
                gx -= st.c.row(r).transpose() * lam;
                gu -= st.d.row(r).transpose() * lam;
            }
            let (lb, ub) = qp.bounds(k, i);
            let c = qp.constraint_value(k, i, x, u);
            let (sl, su) = match s.idxs.binary_search(&i) {
                Ok(j) => {
                    let (sl, su) = (sol.sl[k][j], sol.su[k][j]);
                    let (ll, lu) = (sol.lam_sl[k][j], sol.lam_su[k][j]);
                    let r_l = st.zl2[j] * sl + st.zl[j] - sol.lam_lb[k][i] - ll;
                    let r_u = st.zu2[j] * su + st.zu[j] - sol.lam_ub[k][i] - lu;
                    // An infinite side has no slack: its stationarity does not apply.
                    if lb.is_finite() {
                        out.stationarity = out.stationarity.max(r_l.abs());
                        out.complementarity = out.complementarity.max((ll * sl).abs());
                        out.dual = out.dual.max(-ll);
                        out.primal = out.primal.max(-sl);
                    }
                    if ub.is_finite() {
                        out.stationarity = out.stationarity.max(r_u.abs());
                        out.complementarity = out.complementarity.max((lu * su).abs());
                        out.dual = out.dual.max(-lu);
                        out.primal = out.primal.max(-su);
                    }
                    (sl, su)
                }
                Err(_) => (0.0, 0.0),
            };
            if lb.is_finite() {
                let gap = c - lb + sl;
                out.primal = out.primal.max(-gap);
                out.complementarity = out.complementarity.max((sol.lam_lb[k][i] * gap.max(0.0)).abs());
                out.dual = out.dual.max(-sol.lam_lb[k][i]);
            } else {
                out.dual = out.dual.max(sol.lam_lb[k][i].abs());
            }
            if ub.is_finite() {
                let gap = ub - c + su;
                out.primal = out.primal.max(-gap);
                out.complementarity = out.complementarity.max((sol.lam_ub[k][i] * gap.max(0.0)).abs());
                out.dual = out.dual.max(-sol.lam_ub[k][i]);
            } else {
                out.dual = out.dual.max(sol.lam_ub[k][i].abs());
            }
        }
        out.stationarity = out.stationarity.max(gx.amax()).max(gu.amax());
    }
    out.primal = out.primal.max(0.0);
    out.dual = out.dual.max(0.0);
    out
}
