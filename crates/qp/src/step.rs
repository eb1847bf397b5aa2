//! The per-stage elimination of the inequality slacks `t`, multipliers `λ` and soft slacks `s`
//! from the Newton system, the recovery of their steps, the step length and the update.
//!
//! For the lower side of constraint `i` (the upper side is the same with `−Δc`), with the
//! complementarity right-hand side `rc` (`λ t` for the predictor, Mehrotra's
//! `λ t + Δλ_aff Δt_aff − σ μ` for the corrector):
//!
//! ```text
//! d = λ / t,  ρ = (rc + λ r_l) / t                                hard rows:  D = d,  q = ρ
//! soft rows:  d_s = λ_s / s,  ζ = Z + d + d_s,  α = r_s + ρ + rc_s / s,
//!             D = d (Z + d_s) / ζ,  q = ρ − d α / ζ
//! recovery:   Δs = −(α + d Δc) / ζ,  Δt = Δc + Δs + r_l,  Δλ = −(rc + λ Δt) / t,
//!             Δλ_s = −(rc_s + λ_s Δs) / s
//! ```
//!
//! so that the reduced system has the barrier Hessian `∇cᵀ diag(Dl + Du) ∇c` and the gradient
//! term `∇cᵀ (ql − qu)` (`riccati.rs`).

use nalgebra::DVector;

use crate::linalg::norm_inf;
use crate::residuals::constraint_values;
use crate::workspace::Workspace;

impl Workspace {
    /// The barrier weights `D = Dl + Du`, the soft sides' `ζ`, and `1 / t` of every side (for
    /// the right-hand sides and the recovery of this iteration).
    ///
    /// The loops run over whole slices, hard rows first: an inactive side holds `t = 1`,
    /// `λ = 0` and zero residuals, and its mask zeroes what it adds. The soft rows are then
    /// corrected one by one.
    pub(crate) fn barrier_weights(&mut self) {
        for st in &mut self.stages {
            let n = st.dd.len();
            let (ml, mu) = (&st.mask_l.as_slice()[..n], &st.mask_u.as_slice()[..n]);
            let (ll, lu) = (&st.lam_l.as_slice()[..n], &st.lam_u.as_slice()[..n]);
            let (tl, tu) = (&st.t_l.as_slice()[..n], &st.t_u.as_slice()[..n]);
            let (il, iu) = (&mut st.inv_t_l.as_mut_slice()[..n], &mut st.inv_t_u.as_mut_slice()[..n]);
            let dd = &mut st.dd.as_mut_slice()[..n];
            for i in 0..n {
                il[i] = 1.0 / tl[i];
                iu[i] = 1.0 / tu[i];
                dd[i] = ml[i] * ll[i] * il[i] + mu[i] * lu[i] * iu[i];
            }
            for s in 0..st.ns {
                let i = st.idxs[s];
                let dl = st.mask_l[i] * st.lam_l[i] * st.inv_t_l[i];
                let du = st.mask_u[i] * st.lam_u[i] * st.inv_t_u[i];
                let (mut eff_l, mut eff_u) = (dl, du);
                if st.mask_l[i] != 0.0 {
                    let ds = st.lam_sl[s] / st.sl[s];
                    let zeta = st.zl2[s] + dl + ds;
                    st.zeta_l[s] = zeta;
                    eff_l = dl * (st.zl2[s] + ds) / zeta;
                }
                if st.mask_u[i] != 0.0 {
                    let ds = st.lam_su[s] / st.su[s];
                    let zeta = st.zu2[s] + du + ds;
                    st.zeta_u[s] = zeta;
                    eff_u = du * (st.zu2[s] + ds) / zeta;
                }
                st.dd[i] = eff_l + eff_u;
            }
        }
    }

    /// The predictor's complementarity right-hand side, `rc = λ t`.
    pub(crate) fn rc_affine(&mut self) {
        for st in &mut self.stages {
            rc_mul(&mut st.rc_l, &st.lam_l, &st.t_l, &st.mask_l);
            rc_mul(&mut st.rc_u, &st.lam_u, &st.t_u, &st.mask_u);
            for j in 0..st.ns {
                let i = st.idxs[j];
                st.rc_sl[j] = st.mask_l[i] * st.lam_sl[j] * st.sl[j];
                st.rc_su[j] = st.mask_u[i] * st.lam_su[j] * st.su[j];
            }
        }
    }

    /// The corrector's right-hand side, `rc = λ t + Δλ_aff Δt_aff − σμ`, from the predictor's
    /// step still in the step buffers.
    pub(crate) fn rc_corrector(&mut self, sigma_mu: f64) {
        for st in &mut self.stages {
            rc_corrector_side(
                &mut st.rc_l,
                &st.lam_l,
                &st.t_l,
                &st.dlam_l,
                &st.dt_l,
                &st.mask_l,
                sigma_mu,
            );
            rc_corrector_side(
                &mut st.rc_u,
                &st.lam_u,
                &st.t_u,
                &st.dlam_u,
                &st.dt_u,
                &st.mask_u,
                sigma_mu,
            );
            for j in 0..st.ns {
                let i = st.idxs[j];
                st.rc_sl[j] = st.mask_l[i] * (st.lam_sl[j] * st.sl[j] + st.dlam_sl[j] * st.dsl[j] - sigma_mu);
                st.rc_su[j] = st.mask_u[i] * (st.lam_su[j] * st.su[j] + st.dlam_su[j] * st.dsu[j] - sigma_mu);
            }
        }
    }

    /// The barrier's gradient term `qe = ql − qu` for the current `rc`.
    pub(crate) fn barrier_rhs(&mut self) {
        for st in &mut self.stages {
            let n = st.qe.len();
            let (ml, mu) = (&st.mask_l.as_slice()[..n], &st.mask_u.as_slice()[..n]);
            let (rl, ru) = (&st.rc_l.as_slice()[..n], &st.rc_u.as_slice()[..n]);
            let (ll, lu) = (&st.lam_l.as_slice()[..n], &st.lam_u.as_slice()[..n]);
            let (el, eu) = (&st.res_l.as_slice()[..n], &st.res_u.as_slice()[..n]);
            let (il, iu) = (&st.inv_t_l.as_slice()[..n], &st.inv_t_u.as_slice()[..n]);
            let qe = &mut st.qe.as_mut_slice()[..n];
            for i in 0..n {
                let rho_l = (rl[i] + ll[i] * el[i]) * il[i];
                let rho_u = (ru[i] + lu[i] * eu[i]) * iu[i];
                qe[i] = ml[i] * rho_l - mu[i] * rho_u;
            }
            for s in 0..st.ns {
                let i = st.idxs[s];
                let mut ql = 0.0;
                let mut qu = 0.0;
                if st.mask_l[i] != 0.0 {
                    let rho = (st.rc_l[i] + st.lam_l[i] * st.res_l[i]) * st.inv_t_l[i];
                    let d = st.lam_l[i] * st.inv_t_l[i];
                    let a = st.res_sl[s] + rho + st.rc_sl[s] / st.sl[s];
                    st.alpha_l[s] = a;
                    ql = rho - d * a / st.zeta_l[s];
                }
                if st.mask_u[i] != 0.0 {
                    let rho = (st.rc_u[i] + st.lam_u[i] * st.res_u[i]) * st.inv_t_u[i];
                    let d = st.lam_u[i] * st.inv_t_u[i];
                    let a = st.res_su[s] + rho + st.rc_su[s] / st.su[s];
                    st.alpha_u[s] = a;
                    qu = rho - d * a / st.zeta_u[s];
                }
                st.qe[i] = ql - qu;
            }
        }
    }

    /// Recovers `Δt`, `Δλ`, `Δs`, `Δλ_s` from `Δw` (module docs).
    pub(crate) fn recover(&mut self) {
        for st in &mut self.stages {
            constraint_values(&st.idxb, &st.dct, &st.dct_sp, st.dw.as_slice(), st.dc.as_mut_slice());
            let n = st.dc.len();
            let dc = &st.dc.as_slice()[..n];
            let (ml, mu) = (&st.mask_l.as_slice()[..n], &st.mask_u.as_slice()[..n]);
            let (rl, ru) = (&st.rc_l.as_slice()[..n], &st.rc_u.as_slice()[..n]);
            let (ll, lu) = (&st.lam_l.as_slice()[..n], &st.lam_u.as_slice()[..n]);
            let (el, eu) = (&st.res_l.as_slice()[..n], &st.res_u.as_slice()[..n]);
            let (il, iu) = (&st.inv_t_l.as_slice()[..n], &st.inv_t_u.as_slice()[..n]);
            {
                let (dtl, dll) = (&mut st.dt_l.as_mut_slice()[..n], &mut st.dlam_l.as_mut_slice()[..n]);
                for i in 0..n {
                    let dt = ml[i] * (dc[i] + el[i]);
                    dtl[i] = dt;
                    dll[i] = -ml[i] * (rl[i] + ll[i] * dt) * il[i];
                }
            }
            {
                let (dtu, dlu) = (&mut st.dt_u.as_mut_slice()[..n], &mut st.dlam_u.as_mut_slice()[..n]);
                for i in 0..n {
                    let dt = mu[i] * (eu[i] - dc[i]);
                    dtu[i] = dt;
                    dlu[i] = -mu[i] * (ru[i] + lu[i] * dt) * iu[i];
                }
            }
            for s in 0..st.ns {
                let i = st.idxs[s];
                let dc = st.dc[i];
                if st.mask_l[i] != 0.0 {
                    let (it, lam) = (st.inv_t_l[i], st.lam_l[i]);
                    let ds = -(st.alpha_l[s] + lam * it * dc) / st.zeta_l[s];
                    st.dsl[s] = ds;
                    st.dlam_sl[s] = -(st.rc_sl[s] + st.lam_sl[s] * ds) / st.sl[s];
                    let dt = dc + ds + st.res_l[i];
                    st.dt_l[i] = dt;
                    st.dlam_l[i] = -(st.rc_l[i] + lam * dt) * it;
                } else {
                    st.dsl[s] = 0.0;
                    st.dlam_sl[s] = 0.0;
                }
                if st.mask_u[i] != 0.0 {
                    let (it, lam) = (st.inv_t_u[i], st.lam_u[i]);
                    let ds = -(st.alpha_u[s] - lam * it * dc) / st.zeta_u[s];
                    st.dsu[s] = ds;
                    st.dlam_su[s] = -(st.rc_su[s] + st.lam_su[s] * ds) / st.su[s];
                    let dt = -dc + ds + st.res_u[i];
                    st.dt_u[i] = dt;
                    st.dlam_u[i] = -(st.rc_u[i] + lam * dt) * it;
                } else {
                    st.dsu[s] = 0.0;
                    st.dlam_su[s] = 0.0;
                }
            }
        }
    }

    /// The largest `α ≤ 1` that keeps every slack and multiplier nonnegative.
    pub(crate) fn max_step(&self) -> f64 {
        // `x + a dx ≥ 0` fails only where `x < −a dx`: a division only where `a` shrinks.
        fn limit(a: &mut f64, v: &[f64], dv: &[f64]) {
            for (&x, &dx) in v.iter().zip(dv) {
                if x < -*a * dx {
                    *a = -x / dx;
                }
            }
        }
        let mut a = 1.0f64;
        for st in &self.stages {
            // Inactive sides have zero steps, so they never limit.
            for (v, dv) in [
                (&st.t_l, &st.dt_l),
                (&st.t_u, &st.dt_u),
                (&st.sl, &st.dsl),
                (&st.su, &st.dsu),
                (&st.lam_l, &st.dlam_l),
                (&st.lam_u, &st.dlam_u),
                (&st.lam_sl, &st.dlam_sl),
                (&st.lam_su, &st.dlam_su),
            ] {
                limit(&mut a, v.as_slice(), dv.as_slice());
            }
        }
        a
    }

    /// `μ` after a step of length `alpha` along the step buffers.
    pub(crate) fn mu_after(&self, alpha: f64) -> f64 {
        if self.n_ineq == 0 {
            return 0.0;
        }
        let mut s = 0.0;
        for st in &self.stages {
            // Inactive sides hold λ = 0 with zero steps, so they add nothing.
            for (x, dx, y, dy) in [
                (&st.t_l, &st.dt_l, &st.lam_l, &st.dlam_l),
                (&st.t_u, &st.dt_u, &st.lam_u, &st.dlam_u),
                (&st.sl, &st.dsl, &st.lam_sl, &st.dlam_sl),
                (&st.su, &st.dsu, &st.lam_su, &st.dlam_su),
            ] {
                let n = x.len();
                let (x, dx, y, dy) = (
                    &x.as_slice()[..n],
                    &dx.as_slice()[..n],
                    &y.as_slice()[..n],
                    &dy.as_slice()[..n],
                );
                let mut pair = 0.0;
                for i in 0..n {
                    pair += (x[i] + alpha * dx[i]) * (y[i] + alpha * dy[i]);
                }
                s += pair;
            }
        }
        s / self.n_ineq as f64
    }

    /// Whether every step entry is finite.
    pub(crate) fn step_finite(&self) -> bool {
        self.stages.iter().all(|st| {
            [
                &st.dw,
                &st.dpi,
                &st.dt_l,
                &st.dt_u,
                &st.dlam_l,
                &st.dlam_u,
                &st.dsl,
                &st.dsu,
                &st.dlam_sl,
                &st.dlam_su,
            ]
            .iter()
            .all(|v| norm_inf(v.as_slice()).is_finite())
        })
    }

    /// The update `z += α Δz` of every primal and dual variable.
    pub(crate) fn update(&mut self, alpha: f64) {
        for st in &mut self.stages {
            st.w.axpy(alpha, &st.dw, 1.0);
            st.t_l.axpy(alpha, &st.dt_l, 1.0);
            st.t_u.axpy(alpha, &st.dt_u, 1.0);
            st.sl.axpy(alpha, &st.dsl, 1.0);
            st.su.axpy(alpha, &st.dsu, 1.0);
            st.pi.axpy(alpha, &st.dpi, 1.0);
            st.lam_l.axpy(alpha, &st.dlam_l, 1.0);
            st.lam_u.axpy(alpha, &st.dlam_u, 1.0);
            st.lam_sl.axpy(alpha, &st.dlam_sl, 1.0);
            st.lam_su.axpy(alpha, &st.dlam_su, 1.0);
        }
    }
}

fn rc_mul(rc: &mut DVector<f64>, lam: &DVector<f64>, t: &DVector<f64>, mask: &DVector<f64>) {
    let n = rc.len();
    let (rc, lam, t, mask) = (
        &mut rc.as_mut_slice()[..n],
        &lam.as_slice()[..n],
        &t.as_slice()[..n],
        &mask.as_slice()[..n],
    );
    for i in 0..n {
        rc[i] = mask[i] * lam[i] * t[i];
    }
}

/// `rc = mask (λ t + Δλ Δt − σμ)` of one side.
fn rc_corrector_side(
    rc: &mut DVector<f64>,
    lam: &DVector<f64>,
    t: &DVector<f64>,
    dlam: &DVector<f64>,
    dt: &DVector<f64>,
    mask: &DVector<f64>,
    sigma_mu: f64,
) {
    let n = rc.len();
    let (rc, lam, t, dlam, dt, mask) = (
        &mut rc.as_mut_slice()[..n],
        &lam.as_slice()[..n],
        &t.as_slice()[..n],
        &dlam.as_slice()[..n],
        &dt.as_slice()[..n],
        &mask.as_slice()[..n],
    );
    for i in 0..n {
        rc[i] = mask[i] * (lam[i] * t[i] + dlam[i] * dt[i] - sigma_mu);
    }
}
