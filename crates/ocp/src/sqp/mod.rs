//! A structure-exploiting SQP for the controller's OCPs, on the Riccati interior point of
//! [`nmpc_qp`] (in the spirit of acados' SQP on HPIPM): IPOPT's problem, solved another way.
//!
//! * **The same OCP.** The SQP reads the OCP through the NLP interface IPOPT reads it through
//!   ([`crate::ipopt::Nlp`]: the exact gradient, Jacobian and Lagrangian Hessian), and puts every
//!   entry into its stage ([`staging`]). Nothing of the OCP is implemented twice.
//! * **One iteration.** At `x̄` with multipliers `λ̄`: the QP of the step (the Lagrangian Hessian
//!   at `(x̄, λ̄)`, or only the cost's, [`SqpHessian`]), solved by the Riccati interior point.
//!   When the exact Hessian's QP is not strictly convex, it is solved again with the cost's
//!   Hessian, then the cost's plus a multiple of the identity growing tenfold from `1e-8` (the
//!   inertia correction of IPOPT, stage by stage in one go). With `hessian = "projected"` the
//!   indefinite stage blocks of the exact Hessian are projected first (the private module
//!   `regularize`), there and where the line search cuts an exact step below `α = 0.1` with
//!   `dᵀHd < −1e-8 dᵀd` along it.
//! * **Globalisation** (`converged`): a backtracking line search on the exact L1 merit function
//!   `f + ν Σ_r viol_r`, with `ν` kept above the largest row multiplier; the multipliers move by
//!   the same step. `rti` takes the full step of one QP.
//! * **The real-time iteration's two phases** (`rti`). The preparation
//!   ([`OcpSolver::prepare`]), after the previous feedback, at the predicted instance: the
//!   Jacobian, the Hessian and the QP's matrices. The feedback ([`OcpSolver::solve_prepared`]),
//!   at the actual instance: the rows, the gradient and the bounds at the point with the actual
//!   initial state and first input, one QP, the full step (`docs/ocp.md`).
//! * **Termination** (`converged`) as IPOPT's: the scaled optimality error
//!   `max(dual / s_d, primal, compl / s_d) ≤ tol` with IPOPT's `s_d` (`s_max = 100`), and the
//!   unscaled dual, primal and complementarity errors within IPOPT's `dual_inf_tol` (1),
//!   `constr_viol_tol` (1e-4) and `compl_inf_tol` (1e-4).
//! * **Real time.** Every buffer is sized when the solver is built or when the pattern of fixed
//!   variables first changes (a warm-up); a solve allocates nothing, takes no lock, and checks
//!   its deadline before every iteration and inside the QP.

mod regularize;
pub mod staging;

use crate::error::Result;
use crate::horizon::{HorizonOcp, OcpSolver};
use crate::ipopt::{Nlp, Point, SolveReport, SolveStatus};
use crate::problem::Layout;
use crate::settings::{OcpSettings, SqpHessian, SqpMode};
use nmpc_qp::{OcpQp, Settings as QpSettings, Solution, Status as QpStatus, WarmStart, Workspace};
use regularize::Regularizer;
use staging::{Home, Staging};
use std::time::Instant;

/// The report of a solve that began at `start`.
fn report(status: SolveStatus, iterations: u32, objective: f64, start: Instant) -> SolveReport {
    SolveReport {
        status,
        ipopt_status: 0,
        iterations,
        objective,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// The stage of every variable and the interval of every dynamics row of an OCP ([`staging`]).
#[derive(Debug, Clone)]
pub struct StageHomes {
    pub(crate) vars: Vec<Home>,
    pub(crate) dynamics: Vec<Option<usize>>,
}

impl StageHomes {
    pub(crate) fn of(layout: &Layout) -> Self {
        let (vars, dynamics) = staging::homes(layout);
        Self { vars, dynamics }
    }
}

/// An OCP whose variables and rows have stages ([`staging`]): both OCPs of the controller.
pub trait Staged {
    /// Where each variable and row lives.
    fn stage_homes(&self) -> StageHomes;
}

/// Prints every SQP iteration to stderr (diagnostics; allocates while on).
static TRACE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Turns the iteration trace on stderr on or off (diagnostics only: it allocates).
#[doc(hidden)]
pub fn set_trace(on: bool) {
    TRACE.store(on, std::sync::atomic::Ordering::Relaxed);
}

fn tracing() -> bool {
    TRACE.load(std::sync::atomic::Ordering::Relaxed)
}

/// Armijo's constant of the line search.
const ARMIJO: f64 = 1e-4;
/// The shortest step the line search tries before it takes the step anyway.
const MIN_STEP: f64 = 1e-6;
/// IPOPT's `s_max` of the scaled optimality error.
const S_MAX: f64 = 100.0;
/// IPOPT's default `constr_viol_tol`, `dual_inf_tol` and `compl_inf_tol`.
const CONSTR_VIOL_TOL: f64 = 1e-4;
const DUAL_INF_TOL: f64 = 1.0;
const COMPL_INF_TOL: f64 = 1e-4;
/// Inertia correction: first and largest multiple of the identity.
const DELTA_FIRST: f64 = 1e-8;
const DELTA_MAX: f64 = 1e4;
/// An exact Hessian's step that the line search cuts below `RETRY_BELOW` and along which
/// `dᵀHd < −CURVATURE_MIN dᵀd` is made again with the Hessian projected ([`regularize`]).
const RETRY_BELOW: f64 = 0.1;
/// The least slack and multiplier of a QP's warm start (`nmpc_qp::Settings::warm_min`). The
/// point's slacks and multipliers at the step zero are the QP's, but the start shifts some of
/// them off their rows (the fixed first input's jerk, the coarse tail's inputs on the fine
/// grid), and an interior point started that close to its boundary crawls: QP iterations per
/// real-time iteration, Table 3's one-obstacle row, k = 10 (`docs/ocp.md`): 1e-8 → 8.1 with
/// 33 of 62 QPs in numerical trouble, 1e-4 → 18.1, 1e-2 → 14.7, 1 → 14.1 (cold: 21.0).
const QP_WARM_MIN: f64 = 1.0;
const CURVATURE_MIN: f64 = 1e-8;

/// The QP of one pattern of fixed variables and its memory.
struct QpParts {
    staging: Staging,
    qp: OcpQp,
    ws: Workspace,
    sol: Solution,
    regularizer: Regularizer,
}

impl QpParts {
    /// Solves the QP, from the point's multipliers and slacks if `warm` (a primal-dual warm
    /// start at the step zero, `Staging::write_start`), else cold; `settings` are the cold
    /// start's, `warm_settings` the warm one's. No allocation.
    fn solve(
        &mut self,
        point: &Point,
        warm: bool,
        warm_settings: &QpSettings,
        settings: &QpSettings,
        deadline: Option<Instant>,
    ) -> QpStatus {
        if !warm {
            return nmpc_qp::solve_until(&mut self.ws, &self.qp, &mut self.sol, deadline);
        }
        self.staging.write_start(&self.qp, point, &mut self.sol);
        // Both were validated when the solver was built.
        let _ = self.ws.set_settings(warm_settings.clone());
        let status = nmpc_qp::solve_until(&mut self.ws, &self.qp, &mut self.sol, deadline);
        let _ = self.ws.set_settings(settings.clone());
        status
    }
}

/// Values of the NLP at one point.
struct Eval {
    f: f64,
    g: Vec<f64>,
    grad: Vec<f64>,
}

/// The SQP solver of one OCP (module docs).
pub struct SqpSolver<O> {
    ocp: O,
    mode: SqpMode,
    hessian: SqpHessian,
    /// The QP solver's settings, validated when the solver is built.
    qp_settings: QpSettings,
    /// `qp_settings` with a primal-dual warm start ([`QpParts::solve`]).
    qp_warm_settings: QpSettings,
    /// Whether this solve's exact-Hessian QPs start from the point (`run`).
    qp_warm: bool,
    tol: f64,
    max_iter: u32,
    homes: Vec<Home>,
    dynamics: Vec<Option<usize>>,
    point: Point,
    /// The QP's result in the NLP's signs (multipliers), and the step.
    qp_point: Point,
    dx: Vec<f64>,
    bounds: [Vec<f64>; 4],
    fixed: Vec<bool>,
    at: Eval,
    trial: Eval,
    trial_x: Vec<f64>,
    jac: Vec<f64>,
    hess: Vec<f64>,
    /// Scratch: `∇f + ∇gᵀλ`.
    lagrangian: Vec<f64>,
    jac_rows: Vec<usize>,
    jac_cols: Vec<usize>,
    hess_rows: Vec<usize>,
    hess_cols: Vec<usize>,
    parts: Option<QpParts>,
    /// The merit function's penalty, kept across solves of one instance.
    nu: f64,
    /// QP iterations of the last solve.
    qp_iterations: usize,
    /// QPs solved with a projected Hessian since the solver was built.
    projected_qps: usize,
    /// `rti`: the QP's matrices are those of the point, for the pattern of fixed variables of
    /// the parts ([`OcpSolver::prepare`]).
    prepared: bool,
    /// The prepared Hessian was projected (some stage block was not positive definite).
    prepared_projection: bool,
    /// Solves that used a preparation since the solver was built.
    prepared_solves: usize,
}

impl<O: Nlp + Staged> SqpSolver<O> {
    /// An SQP solver of `ocp`.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`](crate::Error::InvalidSettings) when the QP solver refuses its
    /// settings (`ocp.sqp.qp_mu0`).
    pub fn new(ocp: O, settings: &OcpSettings) -> Result<Self> {
        let qp_settings = QpSettings {
            max_iter: 100,
            // The QP's stationarity test is relative to its largest data, here the exact L1
            // weights of the soft rows (about 1e5): at 1e-10 a QP "solved" to a residual of
            // 1e-5, above what the SQP's own dual test asks for (1e-6 at `tol` 1e-8), and the SQP
            // took full steps of 1e-9 at that floor until its 300-iteration limit (5 of 320
            // solves of Table 3's one obstacle, decomposed, k = 10). At 1e-12 none does
            // (`docs/ocp.md`, "The QP's stationarity floor").
            tol_stat: 1e-12,
            tol_eq: 1e-10,
            tol_ineq: 1e-10,
            tol_comp: 1e-10,
            mu0: settings.sqp.qp_mu0,
            ..QpSettings::default()
        };
        qp_settings.validate().map_err(|e| crate::Error::InvalidSettings {
            field: "ocp.sqp.qp_mu0",
            problem: format!("the QP solver refuses its settings: {e}"),
        })?;
        let sizes = ocp.sizes();
        let (n, m) = (sizes.variables, sizes.constraints);
        let StageHomes { vars: homes, dynamics } = ocp.stage_homes();
        let mut rows = vec![0i32; sizes.jacobian_nonzeros];
        let mut cols = vec![0i32; sizes.jacobian_nonzeros];
        ocp.jacobian_structure(&mut rows, &mut cols);
        let mut h_rows = vec![0i32; sizes.hessian_nonzeros];
        let mut h_cols = vec![0i32; sizes.hessian_nonzeros];
        ocp.hessian_structure(&mut h_rows, &mut h_cols);
        let to_usize = |v: &i32| usize::try_from(*v).unwrap_or(0);
        let point = || Point {
            x: vec![0.0; n],
            z_l: vec![0.0; n],
            z_u: vec![0.0; n],
            lambda: vec![0.0; m],
        };
        let eval = || Eval {
            f: 0.0,
            g: vec![0.0; m],
            grad: vec![0.0; n],
        };
        Ok(Self {
            ocp,
            mode: settings.sqp.mode,
            hessian: settings.sqp.hessian,
            qp_warm_settings: QpSettings {
                warm_start: WarmStart::PrimalDual,
                warm_min: QP_WARM_MIN,
                ..qp_settings.clone()
            },
            qp_settings,
            qp_warm: true,
            tol: settings.tol,
            max_iter: settings.max_iter,
            homes,
            dynamics,
            point: point(),
            qp_point: point(),
            dx: vec![0.0; n],
            bounds: [vec![0.0; n], vec![0.0; n], vec![0.0; m], vec![0.0; m]],
            fixed: vec![false; n],
            at: eval(),
            trial: eval(),
            trial_x: vec![0.0; n],
            jac: vec![0.0; sizes.jacobian_nonzeros],
            hess: vec![0.0; sizes.hessian_nonzeros],
            lagrangian: vec![0.0; n],
            jac_rows: rows.iter().map(to_usize).collect(),
            jac_cols: cols.iter().map(to_usize).collect(),
            hess_rows: h_rows.iter().map(to_usize).collect(),
            hess_cols: h_cols.iter().map(to_usize).collect(),
            parts: None,
            nu: 0.0,
            qp_iterations: 0,
            projected_qps: 0,
            prepared: false,
            prepared_projection: false,
            prepared_solves: 0,
        })
    }

    /// Whether every QP's exact Hessian is regularised stage by stage before its first attempt
    /// ([`regularize`]): in `rti` mode with `hessian = "projected"`. The real-time iteration's
    /// feedback then has no indefinite QP to fall back from, and its preparation does the
    /// projection off the latency. Not with `"exact"`: the full OCP's exact Hessian is
    /// indefinite at nearly every point and its QP converges anyway; projected first, its RTI
    /// tracked the converged SQP 17% worse by RMS (`docs/ocp.md`).
    fn regularizes_first(&self) -> bool {
        self.mode == SqpMode::Rti && self.hessian == SqpHessian::Projected
    }

    /// QP iterations of the last solve (all its SQP iterations together).
    pub fn qp_iterations(&self) -> usize {
        self.qp_iterations
    }

    /// Solves that used a preparation (their feedback phase only) since the solver was built.
    pub fn prepared_solves(&self) -> usize {
        self.prepared_solves
    }

    /// QPs solved with a projected Hessian (`hessian = "projected"`) since the solver was built.
    pub fn projected_qps(&self) -> usize {
        self.projected_qps
    }

    /// The QP parts for the current pattern of fixed variables (built on first use or change).
    fn prepare_parts(&mut self) {
        if self.parts.as_ref().is_some_and(|p| p.staging.fixes(&self.fixed)) {
            return;
        }
        let staging = Staging::new(&self.ocp, &self.homes, &self.dynamics, &self.fixed);
        let qp = OcpQp::new(staging.dims());
        // The settings were validated in `new`, and they are all `Workspace::new` checks.
        let ws = Workspace::new(staging.dims(), self.qp_settings.clone())
            .unwrap_or_else(|e| unreachable!("QP settings validated when built: {e}"));
        let sol = Solution::new(staging.dims());
        let regularizer = Regularizer::new(staging.dims());
        self.parts = Some(QpParts {
            staging,
            qp,
            ws,
            sol,
            regularizer,
        });
    }

    fn evaluate(ocp: &mut O, x: &[f64], out: &mut Eval) {
        out.f = ocp.objective(x);
        ocp.constraints(x, &mut out.g);
        ocp.gradient(x, &mut out.grad);
    }

    /// `Σ_r viol_r`: how far the rows `g` are outside their bounds.
    fn violation(&self, g: &[f64]) -> f64 {
        let [_, _, g_l, g_u] = &self.bounds;
        g.iter()
            .zip(g_l.iter().zip(g_u))
            .map(|(&v, (&l, &u))| (l - v).max(0.0) + (v - u).max(0.0))
            .sum()
    }

    /// IPOPT's optimality errors at the current point: `(scaled, dual, primal, compl)`.
    fn optimality(&mut self) -> (f64, f64, f64, f64) {
        let [x_l, x_u, g_l, g_u] = &self.bounds;
        let p = &self.point;
        self.lagrangian.copy_from_slice(&self.at.grad);
        for e in 0..self.jac.len() {
            self.lagrangian[self.jac_cols[e]] += self.jac[e] * p.lambda[self.jac_rows[e]];
        }
        let (mut dual, mut compl) = (0.0f64, 0.0f64);
        let mut sum = 0.0;
        let mut count = 0usize;
        for v in 0..p.x.len() {
            if self.fixed[v] {
                continue;
            }
            dual = dual.max((self.lagrangian[v] - p.z_l[v] + p.z_u[v]).abs());
            if x_l[v] > -crate::ipopt::INFINITY * 0.5 {
                compl = compl.max(p.z_l[v] * (p.x[v] - x_l[v]));
            }
            if x_u[v] < crate::ipopt::INFINITY * 0.5 {
                compl = compl.max(p.z_u[v] * (x_u[v] - p.x[v]));
            }
            sum += p.z_l[v].abs() + p.z_u[v].abs();
            count += 1;
        }
        let g = &self.at.g;
        let mut primal = 0.0f64;
        for r in 0..g.len() {
            primal = primal.max(g_l[r] - g[r]).max(g[r] - g_u[r]);
            let lam = p.lambda[r];
            sum += lam.abs();
            count += 1;
            if g_l[r] == g_u[r] {
                continue;
            }
            if lam < 0.0 {
                compl = compl.max(-lam * (g[r] - g_l[r]).max(0.0));
            } else if lam > 0.0 {
                compl = compl.max(lam * (g_u[r] - g[r]).max(0.0));
            }
        }
        let s_d = (S_MAX.max(sum / count.max(1) as f64)) / S_MAX;
        (dual.max(compl) / s_d, dual, primal, compl)
    }

    /// Reads the instance's bounds and fixed variables, and clamps the point into the bounds
    /// (a fixed variable takes its value). False when the point is not finite.
    fn load(&mut self) -> bool {
        {
            let [x_l, x_u, g_l, g_u] = &mut self.bounds;
            self.ocp.bounds(x_l, x_u, g_l, g_u);
        }
        let (x_l, x_u) = (&self.bounds[0], &self.bounds[1]);
        for v in 0..self.point.x.len() {
            self.fixed[v] = x_l[v] == x_u[v];
            self.point.x[v] = self.point.x[v].clamp(x_l[v], x_u[v].max(x_l[v]));
        }
        self.point.x.iter().all(|v| v.is_finite())
    }

    /// One solve (module docs).
    fn run(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        let start = Instant::now();
        self.qp_iterations = 0;
        self.prepared = false;
        let finite = self.load();
        if !warm {
            self.point.z_l.fill(0.0);
            self.point.z_u.fill(0.0);
            self.point.lambda.fill(0.0);
        }
        if !finite {
            return report(SolveStatus::Failed, 0, f64::NAN, start);
        }
        self.prepare_parts();
        Self::evaluate(&mut self.ocp, &self.point.x, &mut self.at);
        self.ocp.jacobian_values(&self.point.x, &mut self.jac);
        let mut iterations = 0u32;
        self.qp_warm = true;
        let mut last = f64::INFINITY;
        loop {
            let (scaled, dual, primal, compl) = self.optimality();
            // The QPs start from the point while the optimality error falls; once it rises, the
            // rest of the solve starts them cold. A QP that is not convex has more than one KKT
            // point, and a warm start can land on another one at every iteration: traced, the
            // projected SQP went round a cycle of four full steps until its 300-iteration limit
            // (`benches/tests/sqp_tail.rs`: obstacle + band, direct, k = 20, t = 1.2 s).
            if scaled.max(primal) > last {
                self.qp_warm = false;
            }
            last = scaled.max(primal);
            if tracing() {
                let [_, _, g_l, g_u] = &self.bounds;
                let worst = (0..self.at.g.len())
                    .map(|r| (r, (g_l[r] - self.at.g[r]).max(self.at.g[r] - g_u[r])))
                    .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
                eprintln!(
                    "sqp it {iterations:3} f {:.6e} scaled {scaled:.2e} dual {dual:.2e} primal {primal:.2e} (row {}) compl {compl:.2e} nu {:.2e}",
                    self.at.f, worst.0, self.nu
                );
            }
            let converged = scaled.max(primal) <= self.tol
                && dual <= DUAL_INF_TOL
                && primal <= CONSTR_VIOL_TOL
                && compl <= COMPL_INF_TOL;
            if converged || (self.mode == SqpMode::Rti && iterations == 1) {
                return report(SolveStatus::Converged, iterations, self.at.f, start);
            }
            if !(self.at.f.is_finite() && scaled.is_finite() && primal.is_finite()) {
                return report(SolveStatus::Failed, iterations, self.at.f, start);
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return report(SolveStatus::DeadlineHit, iterations, self.at.f, start);
            }
            if iterations >= self.max_iter {
                return report(SolveStatus::IterationLimit, iterations, self.at.f, start);
            }
            iterations += 1;
            match self.step(deadline) {
                Ok(()) => {}
                Err(status) => return report(status, iterations, self.at.f, start),
            }
        }
    }

    /// The preparation phase of a real-time iteration ([`OcpSolver::prepare`]): the Jacobian and
    /// the Hessian at the point, for the current instance, written into the QP's matrices.
    fn prepare_matrices(&mut self) {
        self.prepared = false;
        if self.mode == SqpMode::Rti && self.load() {
            self.prepare_parts();
            self.ocp.jacobian_values(&self.point.x, &mut self.jac);
            let lambda = if self.hessian == SqpHessian::Cost {
                self.qp_point.lambda.fill(0.0);
                &self.qp_point.lambda
            } else {
                &self.point.lambda
            };
            self.ocp.hessian_values(&self.point.x, 1.0, lambda, &mut self.hess);
            let first = self.regularizes_first();
            if let Some(parts) = self.parts.as_mut() {
                parts.staging.fill_matrices(&mut parts.qp, &self.jac, &self.hess, 0.0);
                // The real-time iteration regularises its Hessian before the QP
                // ([`Self::regularizes_first`]); a block that is not finite leaves nothing
                // prepared (the feedback is then an unprepared solve, with its fall-backs).
                let projected = if first {
                    parts.regularizer.project(&mut parts.qp)
                } else {
                    Some(0)
                };
                self.prepared_projection = projected.unwrap_or(0) > 0;
                self.prepared = projected.is_some();
            }
        }
    }

    /// The feedback phase of a real-time iteration ([`OcpSolver::solve_prepared`]): the rows,
    /// the gradient and the bounds at the point with the instance's fixed variables (its
    /// initial state and first input), the prepared matrices, one QP, the full step. Without a
    /// preparation for this pattern of fixed variables, an unprepared solve.
    fn feedback(&mut self, deadline: Option<Instant>) -> SolveReport {
        let start = Instant::now();
        let prepared = std::mem::take(&mut self.prepared);
        if !(prepared && self.load() && self.parts.as_ref().is_some_and(|p| p.staging.fixes(&self.fixed))) {
            return self.run(true, deadline);
        }
        self.qp_iterations = 0;
        self.prepared_solves += 1;
        Self::evaluate(&mut self.ocp, &self.point.x, &mut self.at);
        // As the unprepared iteration: an objective that is not finite fails the solve (the
        // rows and the gradient are the QP's data, which the QP refuses when they are not).
        if !self.at.f.is_finite() {
            return report(SolveStatus::Failed, 0, self.at.f, start);
        }
        let Some(parts) = self.parts.as_mut() else {
            return report(SolveStatus::Failed, 0, f64::NAN, start);
        };
        let bounds = [&self.bounds[0][..], &self.bounds[1], &self.bounds[2], &self.bounds[3]];
        parts
            .staging
            .fill_vectors(&mut parts.qp, &self.point.x, bounds, &self.at.grad, &self.at.g);
        let status = parts.solve(&self.point, true, &self.qp_warm_settings, &self.qp_settings, deadline);
        self.qp_iterations = parts.ws.info().iterations;
        if tracing() {
            let info = parts.ws.info();
            eprintln!(
                "    feedback qp {status:?} its {} {:.0} us",
                info.iterations,
                info.solve_time.as_secs_f64() * 1e6
            );
        }
        match status {
            QpStatus::Solved => {
                if self.prepared_projection {
                    self.projected_qps += 1;
                }
                parts.staging.read(&parts.sol, &mut self.dx, &mut self.qp_point);
            }
            QpStatus::NotPositiveDefinite | QpStatus::NumericalTrouble | QpStatus::MaxIterations => {
                // The prepared QP is not strictly convex: the QP of an unprepared iteration, with
                // its fall-backs, at this point.
                self.ocp.jacobian_values(&self.point.x, &mut self.jac);
                if let Err(status) = self.solve_qp(deadline, false, false) {
                    return report(status, 1, self.at.f, start);
                }
            }
            QpStatus::DeadlineHit => return report(SolveStatus::DeadlineHit, 1, self.at.f, start),
            QpStatus::PrimalInfeasible => return report(SolveStatus::Infeasible, 1, self.at.f, start),
            _ => return report(SolveStatus::Failed, 1, self.at.f, start),
        }
        self.trial_point(1.0);
        std::mem::swap(&mut self.point.x, &mut self.trial_x);
        self.take_qp_multipliers();
        report(SolveStatus::Converged, 1, self.at.f, start)
    }

    /// `trial_x = x + α dx`, clamped into the bounds.
    fn trial_point(&mut self, alpha: f64) {
        let (x_l, x_u) = (&self.bounds[0], &self.bounds[1]);
        for v in 0..self.dx.len() {
            self.trial_x[v] = (self.point.x[v] + alpha * self.dx[v]).clamp(x_l[v], x_u[v].max(x_l[v]));
        }
    }

    /// The QP's multipliers become the point's: the full dual step (they belong to the new
    /// linearisation, whatever the primal step length).
    fn take_qp_multipliers(&mut self) {
        self.point.lambda.copy_from_slice(&self.qp_point.lambda);
        self.point.z_l.copy_from_slice(&self.qp_point.z_l);
        self.point.z_u.copy_from_slice(&self.qp_point.z_u);
    }

    /// `dxᵀ H dx` with the Hessian `hess` (lower triangle in the NLP's pattern).
    fn curvature(&self) -> f64 {
        let d = &self.dx;
        self.hess
            .iter()
            .zip(self.hess_rows.iter().zip(&self.hess_cols))
            .map(|(h, (&i, &j))| if i == j { h * d[i] * d[i] } else { 2.0 * h * d[i] * d[j] })
            .sum()
    }

    /// One SQP iteration from the current point: the QP, the line search, the new point.
    fn step(&mut self, deadline: Option<Instant>) -> std::result::Result<(), SolveStatus> {
        let exact = self.solve_qp(deadline, false, self.qp_warm)?;
        let mut alpha = self.line_search();
        // The exact Hessian's step, cut short by the line search, along which the Lagrangian
        // curves down: the QP was not convex on the step's subspace (the interior point's
        // Riccati test sees the rows' barrier terms too, so such a QP can pass it). The step is
        // made again with the indefinite stage blocks projected ([`regularize`]). A step with
        // `α ≥ RETRY_BELOW` is kept whatever its curvature: the full (paper) OCP's steps curve
        // down at nearly every iteration and converge (`docs/ocp.md`, "The Hessian's
        // regularisation").
        if exact
            && self.hessian == SqpHessian::Projected
            && alpha < RETRY_BELOW
            && self.curvature() < -CURVATURE_MIN * self.dx.iter().map(|d| d * d).sum::<f64>()
        {
            if tracing() {
                eprintln!("    alpha {alpha:.2e} with negative curvature along the step: projected");
            }
            self.solve_qp(deadline, true, self.qp_warm)?;
            alpha = self.line_search();
        }
        if tracing() {
            let step = self.dx.iter().fold(0.0f64, |a, d| a.max(d.abs()));
            eprintln!("    alpha {alpha:.2e} |dx| {step:.2e}");
        }
        // The new point: the primal step of the line search, and the QP's multipliers.
        std::mem::swap(&mut self.point.x, &mut self.trial_x);
        std::mem::swap(&mut self.at, &mut self.trial);
        self.take_qp_multipliers();
        self.ocp.jacobian_values(&self.point.x, &mut self.jac);
        Ok(())
    }

    /// The QP of the step, solved into `dx` and `qp_point` (module docs, "One iteration"):
    /// with the exact Hessian if asked for (projected from the start if `project`), from the
    /// point's multipliers if `warm_first` and then cold, falling back to the projected, then to
    /// the cost's Hessian, then to the cost's plus `δI`, until the QP is strictly convex.
    /// Returns whether the step is the exact, unprojected Hessian's, whose values are then in
    /// `hess`.
    fn solve_qp(
        &mut self,
        deadline: Option<Instant>,
        project: bool,
        warm_first: bool,
    ) -> std::result::Result<bool, SolveStatus> {
        let mut exact = self.hessian != SqpHessian::Cost;
        let mut warm = warm_first && exact;
        let first = self.regularizes_first();
        let mut project = project || first;
        let mut delta = 0.0;
        loop {
            if exact {
                self.ocp
                    .hessian_values(&self.point.x, 1.0, &self.point.lambda, &mut self.hess);
            } else {
                self.qp_point.lambda.fill(0.0);
                self.ocp
                    .hessian_values(&self.point.x, 1.0, &self.qp_point.lambda, &mut self.hess);
            }
            let Some(parts) = self.parts.as_mut() else {
                return Err(SolveStatus::Failed);
            };
            let bounds = [&self.bounds[0][..], &self.bounds[1], &self.bounds[2], &self.bounds[3]];
            parts.staging.fill(
                &mut parts.qp,
                &self.point.x,
                bounds,
                &self.at.grad,
                &self.at.g,
                &self.jac,
                &self.hess,
                delta,
            );
            let mut changed = 0;
            if exact && project {
                match parts.regularizer.project(&mut parts.qp) {
                    Some(c) if c > 0 || first => changed = c,
                    // Every block is semidefinite already (the QP failed for another reason), or
                    // one is not finite: the cost's Hessian next.
                    _ => {
                        exact = false;
                        continue;
                    }
                }
            }
            // The exact Hessian's QP starts from the point's multipliers first; the fall-backs
            // start cold.
            let status = parts.solve(&self.point, warm, &self.qp_warm_settings, &self.qp_settings, deadline);
            self.qp_iterations += parts.ws.info().iterations;
            let info = parts.ws.info();
            if tracing() {
                eprintln!(
                    "    qp {status:?} its {} exact {exact} warm {warm} project {project} delta {delta:.1e} res {:.1e} {:.1e} {:.1e} mu {:.1e} {:.0} us",
                    info.iterations,
                    info.res_stat,
                    info.res_eq,
                    info.res_ineq,
                    info.mu,
                    info.solve_time.as_secs_f64() * 1e6
                );
            }
            match status {
                QpStatus::Solved => {
                    if exact && project && changed > 0 {
                        self.projected_qps += 1;
                    }
                    parts.staging.read(&parts.sol, &mut self.dx, &mut self.qp_point);
                    return Ok(exact && !project);
                }
                QpStatus::NotPositiveDefinite | QpStatus::NumericalTrouble | QpStatus::MaxIterations
                    if exact || delta < DELTA_MAX =>
                {
                    // A warm start shows a QP's indefiniteness at once (its barrier weights are
                    // the solution's), where a cold one's large weights (`μ0 = 1e8`) often carry
                    // it to a minimum: the same QP cold next, then the fall-backs. The warm
                    // start alone failed 17 of Table 3's full (paper) obstacle + band solves at
                    // k = 10 against 12 cold (`docs/ocp.md`, "Faster QPs").
                    if warm {
                        warm = false;
                    } else if exact && !project && self.hessian == SqpHessian::Projected {
                        project = true;
                    } else if exact {
                        exact = false;
                    } else {
                        delta = if delta == 0.0 { DELTA_FIRST } else { delta * 10.0 };
                    }
                }
                QpStatus::DeadlineHit => return Err(SolveStatus::DeadlineHit),
                QpStatus::PrimalInfeasible => return Err(SolveStatus::Infeasible),
                _ => return Err(SolveStatus::Failed),
            }
        }
    }

    /// The backtracking line search on the L1 merit function along `dx` (module docs); leaves
    /// the point it accepts in `trial_x`, `trial`, and returns its step length.
    fn line_search(&mut self) -> f64 {
        // The penalty of the merit function exceeds every row multiplier.
        let largest = self.qp_point.lambda.iter().fold(0.0f64, |a, l| a.max(l.abs()));
        self.nu = self.nu.max(1.1 * largest + 1e-6);
        let viol = self.violation(&self.at.g);
        let merit = self.at.f + self.nu * viol;
        let slope: f64 = self.at.grad.iter().zip(&self.dx).map(|(g, d)| g * d).sum::<f64>() - self.nu * viol;
        let mut alpha = 1.0;
        loop {
            self.trial_point(alpha);
            Self::evaluate(&mut self.ocp, &self.trial_x, &mut self.trial);
            if self.mode == SqpMode::Rti {
                return alpha;
            }
            let trial_merit = self.trial.f + self.nu * self.violation(&self.trial.g);
            // A slope at the rounding level of the merit (the QP's own residuals) is no descent
            // test: the step is taken whole. The level is relative, with an absolute floor of
            // 10 ε: the cost's terms are evaluated to about ε each, so a merit of 2.5e-5 (at
            // rest) cannot resolve a decrease of 6e-17, and the search halved a 1e-11 step down
            // to its shortest for 300 iterations at a dual error of 1.3e-8 (Table 3, no
            // obstacle, direct, the cold solve at t = 0). With the QP's positive definite
            // Hessian `slope ≤ -dᵀHd`, so a step this flat is also this short in the model.
            let noise = (1e-12 * merit.abs()).max(10.0 * f64::EPSILON);
            if trial_merit <= merit + ARMIJO * alpha * slope.min(0.0) || slope >= -noise || alpha <= MIN_STEP {
                if tracing() {
                    eprintln!("    line search: alpha {alpha:.2e} slope {slope:.2e} merit {merit:.6e}");
                }
                return alpha;
            }
            alpha *= 0.5;
        }
    }
}

/// The SQP as the controller's solver ([`crate::horizon`]).
impl<O: HorizonOcp + Nlp + Staged> OcpSolver<O> for SqpSolver<O> {
    fn build(ocp: O, settings: &OcpSettings) -> Result<Self> {
        Self::new(ocp, settings)
    }

    fn ocp(&self) -> &O {
        &self.ocp
    }

    fn ocp_mut(&mut self) -> &mut O {
        &mut self.ocp
    }

    fn point(&self) -> &Point {
        &self.point
    }

    fn ocp_and_point_mut(&mut self) -> (&O, &mut Point) {
        (&self.ocp, &mut self.point)
    }

    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        self.guarded(|s| s.run(warm, deadline))
    }

    fn prepares(&self) -> bool {
        self.mode == SqpMode::Rti
    }

    fn prepare(&mut self) {
        // A panic leaves nothing prepared; the next solve is then an unprepared one.
        let done = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.prepare_matrices()));
        if done.is_err() {
            self.prepared = false;
        }
    }

    fn solve_prepared(&mut self, deadline: Option<Instant>) -> SolveReport {
        self.guarded(|s| s.feedback(deadline))
    }
}

impl<O> SqpSolver<O> {
    /// `solve` with a panic in an evaluation ended as IPOPT's callback boundary ends it; the
    /// next solve starts again from the point, which a panic leaves finite or is refused.
    fn guarded(&mut self, solve: impl FnOnce(&mut Self) -> SolveReport) -> SolveReport {
        let start = Instant::now();
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| solve(self))) {
            Ok(report) => report,
            Err(_) => {
                self.prepared = false;
                report(SolveStatus::CallbackPanicked, 0, f64::NAN, start)
            }
        }
    }
}
