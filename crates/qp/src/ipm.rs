//! The interior-point iteration (Mehrotra's predictor-corrector), its start, its termination
//! test and its infeasibility test.
//!
//! Each iteration: residuals and `μ` (`residuals.rs`); the termination test; the barrier weights
//! and one Riccati factorization (`step.rs`, `riccati.rs`); the predictor with `rc = λ t`, its
//! step length `α_aff` and `μ_aff`; the centring `σ = (μ_aff / μ)³`; the corrector with
//! `rc = λ t + Δλ_aff Δt_aff − σ μ` on the same factorization; the step
//! `α = min(1, τ α_max)` of every variable.

use std::time::Instant;

use crate::linalg::norm_inf;
use crate::problem::OcpQp;
use crate::residuals::{Norms, Scales, add_constraint_transpose, constraint_values};
use crate::settings::WarmStart;
use crate::solution::Solution;
use crate::status::{Info, Status};
use crate::workspace::{HARD, Workspace};

/// Steps shorter than this count as no progress.
const TINY_STEP: f64 = 1e-10;
/// Consecutive tiny steps before the solve is declared in numerical trouble.
const STALL_LIMIT: usize = 5;

/// Solves the QP from the start `settings.warm_start` selects, writing the last iterate to `sol`
/// (unless the status is [`Status::InvalidData`], which leaves `sol` unchanged). The wall-clock
/// limit is `settings.time_limit` from now. No allocation, I/O or lock.
pub fn solve(ws: &mut Workspace, qp: &OcpQp, sol: &mut Solution) -> Status {
    let deadline = ws.settings.time_limit.and_then(|d| Instant::now().checked_add(d));
    solve_until(ws, qp, sol, deadline)
}

/// As [`solve`], with an absolute deadline (the caller's control-cycle clock) instead of
/// `settings.time_limit`.
pub fn solve_until(ws: &mut Workspace, qp: &OcpQp, sol: &mut Solution, deadline: Option<Instant>) -> Status {
    let start = Instant::now();
    let warm = ws.settings.warm_start;
    if qp.dims() != &ws.dims
        || !qp.sizes_match()
        || !sol.sizes_match(&ws.dims)
        || !qp.data_valid()
        || (warm != WarmStart::None && !solution_finite(sol))
    {
        ws.info = Info {
            status: Status::InvalidData,
            solve_time: start.elapsed(),
            ..Info::default()
        };
        return Status::InvalidData;
    }
    let scales = ws.load(qp);
    ws.initialize(sol, warm);
    let mut info = Info::default();
    let mut stalls = 0;
    let status = loop {
        let norms = ws.residuals();
        info.res_stat = norms.stat;
        info.res_eq = norms.eq;
        info.res_ineq = norms.ineq;
        info.mu = norms.mu;
        if ws.converged(&norms, &scales) {
            // A start that is already a KKT point was never factorized: check that it is a
            // minimum, not a saddle.
            if info.iterations == 0 {
                ws.barrier_weights();
                if ws.factorize().is_err() {
                    break Status::NotPositiveDefinite;
                }
            }
            break Status::Solved;
        }
        if !(norms.stat.is_finite() && norms.eq.is_finite() && norms.ineq.is_finite()) {
            break Status::NumericalTrouble;
        }
        if ws.certifies_infeasibility(&scales) {
            break Status::PrimalInfeasible;
        }
        if info.iterations >= ws.settings.max_iter {
            break Status::MaxIterations;
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            break Status::DeadlineHit;
        }
        let t0 = Instant::now();
        ws.barrier_weights();
        if ws.factorize().is_err() {
            info.factor_time += t0.elapsed();
            break Status::NotPositiveDefinite;
        }
        let t1 = Instant::now();
        info.factor_time += t1 - t0;
        // Predictor.
        ws.rc_affine();
        ws.barrier_rhs();
        ws.riccati_solve();
        ws.recover();
        if ws.n_ineq > 0 && norms.mu > 0.0 {
            let a_aff = ws.max_step();
            let mu_aff = ws.mu_after(a_aff);
            let sigma = (mu_aff / norms.mu).clamp(0.0, 1.0).powi(3);
            // Corrector, on the same factorization.
            // The centring target never falls below a tenth of the complementarity tolerance:
            // a μ far below it while stationarity still lags leaves slacks so close to zero
            // that the barrier weights λ/t lose every digit (measured on random QPs).
            ws.rc_corrector((sigma * norms.mu).max(0.1 * ws.settings.tol_comp));
            ws.barrier_rhs();
            ws.riccati_solve();
            ws.recover();
        }
        info.riccati_solve_time += t1.elapsed();
        if !ws.step_finite() {
            break Status::NumericalTrouble;
        }
        // One step length for the primal and the dual variables: separate ones break the
        // linearity of the stationarity residual of a QP, and measured worse here (20 of 20
        // random QPs with exact L1 penalties failed, against 0 of 20).
        let alpha = if ws.n_ineq == 0 {
            1.0
        } else {
            (ws.settings.tau * ws.max_step()).min(1.0)
        };
        ws.update(alpha);
        info.iterations += 1;
        stalls = if alpha < TINY_STEP { stalls + 1 } else { 0 };
        if stalls >= STALL_LIMIT {
            ws.residuals();
            break Status::NumericalTrouble;
        }
    };
    ws.write_solution(sol);
    info.status = status;
    info.objective = ws.objective();
    info.solve_time = start.elapsed();
    ws.info = info;
    status
}

fn solution_finite(sol: &Solution) -> bool {
    [
        &sol.x,
        &sol.u,
        &sol.sl,
        &sol.su,
        &sol.pi,
        &sol.lam_lb,
        &sol.lam_ub,
        &sol.lam_sl,
        &sol.lam_su,
        &sol.t_lb,
        &sol.t_ub,
    ]
    .iter()
    .all(|vs| vs.iter().all(|v| v.iter().all(|x| x.is_finite())))
}

impl Workspace {
    /// The start: the primal point zero (cold) or from `sol`, the multipliers `mu0 / slack` or
    /// from `sol` pushed `warm_min` off zero; inequality slacks at least 1 from the primal point,
    /// or, for a primal-dual warm start, `sol`'s pushed `warm_min` off zero.
    fn initialize(&mut self, sol: &Solution, warm: WarmStart) {
        let mu0 = self.settings.mu0;
        let floor = self.settings.warm_min;
        let warm_primal = matches!(warm, WarmStart::Primal | WarmStart::PrimalDual);
        let warm_dual = matches!(warm, WarmStart::Dual | WarmStart::PrimalDual);
        let n = self.stages.len();
        for k in 0..n {
            let st = &mut self.stages[k];
            let nu = st.nu;
            if warm_primal {
                st.w.rows_mut(0, nu).copy_from(&sol.u[k]);
                st.w.rows_mut(nu, st.nx).copy_from(&sol.x[k]);
            } else {
                st.w.fill(0.0);
            }
            if warm_dual && k < n - 1 {
                st.pi.copy_from(&sol.pi[k]);
            } else {
                st.pi.fill(0.0);
            }
            constraint_values(&st.idxb, &st.dct, &st.dct_sp, st.w.as_slice(), st.cval.as_mut_slice());
            for j in 0..st.ns {
                let i = st.idxs[j];
                let (l, u) = match warm {
                    WarmStart::None | WarmStart::Dual => (1.0, 1.0),
                    WarmStart::Primal => (sol.sl[k][j].max(1.0), sol.su[k][j].max(1.0)),
                    WarmStart::PrimalDual => (sol.sl[k][j].max(floor), sol.su[k][j].max(floor)),
                };
                st.sl[j] = st.mask_l[i] * l;
                st.su[j] = st.mask_u[i] * u;
                let (ll, lu) = if warm_dual {
                    (sol.lam_sl[k][j].max(floor), sol.lam_su[k][j].max(floor))
                } else {
                    (mu0 / l, mu0 / u)
                };
                st.lam_sl[j] = st.mask_l[i] * ll;
                st.lam_su[j] = st.mask_u[i] * lu;
            }
            for i in 0..st.cval.len() {
                let s = st.soft_of[i];
                let (sl, su) = if s == HARD { (0.0, 0.0) } else { (st.sl[s], st.su[s]) };
                let (tl, tu) = if warm == WarmStart::PrimalDual {
                    (sol.t_lb[k][i].max(floor), sol.t_ub[k][i].max(floor))
                } else {
                    (
                        (st.cval[i] - st.lb[i] + sl).max(1.0),
                        (st.ub[i] - st.cval[i] + su).max(1.0),
                    )
                };
                let (mut ll, mut lu) = if warm_dual {
                    (sol.lam_lb[k][i].max(floor), sol.lam_ub[k][i].max(floor))
                } else {
                    (mu0 / tl, mu0 / tu)
                };
                // A start without duals splits a soft side's slack stationarity
                // `Z s + z = λ + λ_s` evenly between the two multipliers where that is larger
                // than `mu0 / t`: a large (exact) L1 weight otherwise starts the iteration far
                // off dual feasibility, and Mehrotra's corrector then diverges (measured:
                // `docs/qp.md`).
                if s != HARD && !warm_dual {
                    let half_l = 0.5 * (st.zl2[s] * sl + st.zl[s]);
                    let half_u = 0.5 * (st.zu2[s] * su + st.zu[s]);
                    ll = ll.max(half_l);
                    lu = lu.max(half_u);
                    st.lam_sl[s] = st.mask_l[i] * st.lam_sl[s].max(half_l);
                    st.lam_su[s] = st.mask_u[i] * st.lam_su[s].max(half_u);
                }
                // Inactive sides: t = 1, λ = 0, fixed.
                let (ml, mu) = (st.mask_l[i], st.mask_u[i]);
                st.t_l[i] = if ml != 0.0 { tl } else { 1.0 };
                st.t_u[i] = if mu != 0.0 { tu } else { 1.0 };
                st.lam_l[i] = ml * ll;
                st.lam_u[i] = mu * lu;
            }
        }
    }

    fn converged(&self, n: &Norms, sc: &Scales) -> bool {
        let s = &self.settings;
        n.stat <= s.tol_stat * sc.stat
            && n.eq <= s.tol_eq * sc.eq
            && n.ineq <= s.tol_ineq * sc.ineq
            && n.mu <= s.tol_comp
    }

    /// Whether the multipliers, scaled to unit size, are a certificate of primal infeasibility:
    /// the homogeneous stationarity `BAᵀ π_k − [0; π_{k−1}] − ∇cᵀ (λl − λu) = 0`,
    /// `−λl − λsl = 0`, `−λu − λsu = 0` holds, and `Σ πᵀ b + λlᵀ lb − λuᵀ ub > 0`, which no
    /// feasible point allows (its Lagrangian without objective would be both that constant and
    /// at most zero). Tested only once the multipliers are large.
    fn certifies_infeasibility(&mut self, sc: &Scales) -> bool {
        let mut scale: f64 = 0.0;
        for st in &self.stages {
            for v in [&st.pi, &st.lam_l, &st.lam_u, &st.lam_sl, &st.lam_su] {
                scale = scale.max(norm_inf(v.as_slice()));
            }
        }
        if scale <= self.settings.infeasibility_threshold * sc.stat {
            return false;
        }
        let mut res: f64 = 0.0;
        let mut phi = 0.0;
        let n = self.stages.len();
        for k in 0..n {
            let (head, tail) = self.stages.split_at_mut(k);
            let st = &mut tail[0];
            st.gh.fill(0.0);
            if st.nx1 > 0 {
                crate::linalg::gemv_t_block(1.0, &st.ba, 0, 0, st.pi.as_slice(), st.gh.as_mut_slice());
                phi += st.pi.dot(&st.b_off);
            }
            if let Some(p) = head.last() {
                for (g, v) in st.gh.as_mut_slice()[st.nu..].iter_mut().zip(p.pi.iter()) {
                    *g -= v;
                }
            }
            for i in 0..st.dc.len() {
                st.dc[i] = st.lam_l[i] - st.lam_u[i];
                if st.mask_l[i] != 0.0 {
                    phi += st.lam_l[i] * st.lb[i];
                }
                if st.mask_u[i] != 0.0 {
                    phi -= st.lam_u[i] * st.ub[i];
                }
            }
            add_constraint_transpose(
                &st.idxb,
                &st.dct,
                &st.dct_sp,
                -1.0,
                st.dc.as_slice(),
                st.gh.as_mut_slice(),
            );
            res = res.max(norm_inf(st.gh.as_slice()));
            for j in 0..st.ns {
                let i = st.idxs[j];
                res = res
                    .max((st.lam_l[i] + st.lam_sl[j]).abs())
                    .max((st.lam_u[i] + st.lam_su[j]).abs());
            }
        }
        let tol = self.settings.tol_infeas;
        res / scale <= tol && phi / scale >= tol
    }

    /// The objective at the iterate, `Σ ½ wᵀ RSQ w + gᵀ w` plus the slack penalties (`gh` as
    /// scratch).
    fn objective(&mut self) -> f64 {
        let mut f = 0.0;
        for st in &mut self.stages {
            st.gh.fill(0.0);
            crate::linalg::gemv_block(0.5, &st.rsq, 0, 0, st.w.as_slice(), st.gh.as_mut_slice());
            st.gh += &st.g;
            f += crate::linalg::dot(st.gh.as_slice(), st.w.as_slice());
            for j in 0..st.ns {
                let (l, u) = (st.sl[j], st.su[j]);
                f += (0.5 * st.zl2[j] * l + st.zl[j]) * l + (0.5 * st.zu2[j] * u + st.zu[j]) * u;
            }
        }
        f
    }

    fn write_solution(&self, sol: &mut Solution) {
        for (k, st) in self.stages.iter().enumerate() {
            sol.u[k].copy_from(&st.w.rows(0, st.nu));
            sol.x[k].copy_from(&st.w.rows(st.nu, st.nx));
            if k < self.stages.len() - 1 {
                sol.pi[k].copy_from(&st.pi);
            }
            sol.sl[k].copy_from(&st.sl);
            sol.su[k].copy_from(&st.su);
            sol.lam_lb[k].copy_from(&st.lam_l);
            sol.lam_ub[k].copy_from(&st.lam_u);
            sol.lam_sl[k].copy_from(&st.lam_sl);
            sol.lam_su[k].copy_from(&st.lam_su);
            sol.t_lb[k].copy_from(&st.t_l);
            sol.t_ub[k].copy_from(&st.t_u);
        }
    }
}
