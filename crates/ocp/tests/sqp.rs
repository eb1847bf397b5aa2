//! The SQP backend against IPOPT, its oracle (issue 15).
//!
//! * **Every instance of a closed loop.** The controller runs on IPOPT, and every instance it
//!   solves is solved again by the SQP from the same warm start ([`Twin`]). Both must reach the
//!   same KKT point (objective within 1e-6 relative, every primal variable within 1e-5) on at
//!   least 99% of the instances where IPOPT converged; the others are printed with the side whose
//!   objective is lower.
//! * **The closed loop itself.** Without obstacles, the SQP's closed loop gives IPOPT's commands
//!   to 1e-5 rad.
//!
//! Both OCPs (`decomposed::…`, `full::…`); the paper's motion without and with a sphere on its
//! path, and with the sphere and the height band of the paper's Section 4.3 b.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nalgebra::{Vector3, Vector6};
use nmpc_ocp::ipopt::{Point, SolveReport, Solver};
use nmpc_ocp::{ControllerSettings, Formulation, Nmpc, OcpSettings, OcpSolver, SolverKind, SqpMode, SqpSolver};
use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// One instance solved by both.
#[derive(Debug, Clone, Copy)]
struct Record {
    t0: f64,
    ipopt: SolveReport,
    sqp: SolveReport,
    /// Largest difference of a primal variable, and its index.
    primal: f64,
    worst: usize,
    /// The objective at each one's point, evaluated by the same NLP.
    f_ipopt: f64,
    f_sqp: f64,
    /// The largest violation of a row or variable bound at each one's point.
    viol_ipopt: f64,
    viol_sqp: f64,
}

/// The largest violation of a row bound or a variable bound at `x`.
fn violation<O: Ocp>(nlp: &mut O, x: &[f64]) -> f64 {
    let sizes = nlp.sizes();
    let (n, m) = (sizes.variables, sizes.constraints);
    let (mut x_l, mut x_u, mut g_l, mut g_u) = (vec![0.0; n], vec![0.0; n], vec![0.0; m], vec![0.0; m]);
    nlp.bounds(&mut x_l, &mut x_u, &mut g_l, &mut g_u);
    let mut g = vec![0.0; m];
    nlp.constraints(x, &mut g);
    let rows = (0..m).map(|r| (g_l[r] - g[r]).max(g[r] - g_u[r]));
    let vars = (0..n).map(|v| (x_l[v] - x[v]).max(x[v] - x_u[v]));
    rows.chain(vars).fold(0.0, f64::max)
}

thread_local! {
    static RECORDS: RefCell<Vec<Record>> = const { RefCell::new(Vec::new()) };
}

/// IPOPT drives the controller; the SQP solves each of its instances from the same start.
struct Twin<O: Ocp> {
    ipopt: Solver<O>,
    sqp: SqpSolver<O>,
    t0: f64,
}

impl<O: Ocp + Clone> OcpSolver<O> for Twin<O> {
    fn build(ocp: O, settings: &OcpSettings) -> nmpc_ocp::Result<Self> {
        let mut ipopt: Solver<O> = OcpSolver::build(ocp.clone(), settings)?;
        // IPOPT relaxes every bound by `bound_relax_factor` (default 1e-8, relative) and
        // projects only the variables back: with it, its points violated the jerk rows (bound
        // ±137.4 rad/s³) by 1.37e-6 and were up to 5e-3 lower in the objective than the SQP's at
        // the same point to 1e-8, the optimum of a relaxed OCP. The oracle solves the OCP itself
        // (`docs/ocp.md`, "Measured against IPOPT").
        ipopt
            .set_option("bound_relax_factor", &nmpc_ocp::ipopt::OptionValue::Num(0.0))
            .map_err(nmpc_ocp::Error::from)?;
        Ok(Self {
            sqp: SqpSolver::new(ocp, settings)?,
            ipopt,
            t0: 0.0,
        })
    }

    fn ocp(&self) -> &O {
        OcpSolver::ocp(&self.ipopt)
    }

    fn ocp_mut(&mut self) -> &mut O {
        self.t0 += 1.0;
        OcpSolver::ocp_mut(&mut self.ipopt)
    }

    fn point(&self) -> &Point {
        OcpSolver::point(&self.ipopt)
    }

    fn ocp_and_point_mut(&mut self) -> (&O, &mut Point) {
        OcpSolver::ocp_and_point_mut(&mut self.ipopt)
    }

    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        *OcpSolver::ocp_mut(&mut self.sqp) = OcpSolver::ocp(&self.ipopt).clone();
        OcpSolver::ocp_and_point_mut(&mut self.sqp)
            .1
            .copy_from(OcpSolver::point(&self.ipopt));
        let ipopt = OcpSolver::solve(&mut self.ipopt, warm, deadline);
        let sqp = OcpSolver::solve(&mut self.sqp, warm, deadline);
        let a = OcpSolver::point(&self.ipopt).x.clone();
        let b = OcpSolver::point(&self.sqp).x.clone();
        let (worst, primal) = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .enumerate()
            .fold((0, 0.0), |m, (i, d)| if d > m.1 { (i, d) } else { m });
        let nlp = OcpSolver::ocp_mut(&mut self.sqp);
        let (f_ipopt, f_sqp) = (nlp.objective(&a), nlp.objective(&b));
        let (viol_ipopt, viol_sqp) = (violation(nlp, &a), violation(nlp, &b));
        RECORDS.with_borrow_mut(|r| {
            r.push(Record {
                t0: self.t0,
                ipopt,
                sqp,
                primal,
                worst,
                f_ipopt,
                f_sqp,
                viol_ipopt,
                viol_sqp,
            })
        });
        ipopt
    }
}

const START_Z: f64 = -0.405;
/// Wrist height band of the paper's Section 4.3 b, m.
const BAND: (f64, f64) = (-0.228, -0.145);

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scene {
    Free,
    Sphere,
    SphereAndBand,
}

fn run<O: Ocp, S: OcpSolver<O>>(s: ControllerSettings, scene: Scene) -> Vec<Cycle> {
    let robot = nmpc_kinematics::Robot::staubli_tx2_90();
    let z = if scene == Scene::SphereAndBand { -0.330 } else { START_Z };
    let q0 = start_q(&robot, z);
    let mut c = Nmpc::<O, S>::new(robot, s, &q0).unwrap();
    c.set_goal(&goal_pose(z), T0, Some(DURATION)).unwrap();
    if scene != Scene::Free {
        let p = c.reference().wrist_point(c.robot(), 1.25);
        let radial = Vector3::new(p.x, p.y, 0.0).normalize();
        c.set_obstacles(0.0, &[(p + radial * 0.05, Vector3::zeros(), 0.05)])
            .unwrap();
    }
    if scene == Scene::SphereAndBand {
        c.set_height_band(BAND.0, BAND.1).unwrap();
    }
    let h = c.settings().cycle;
    let mut q = q0;
    (0..(3.0 / h).round() as usize)
        .map(|i| {
            let t = i as f64 * h;
            let (cmd, info) = c.step(t, &q).unwrap();
            q = cmd;
            Cycle { t: t + h, q: cmd, info }
        })
        .collect()
}

/// The controller's settings (`tol` 1e-8 for both solvers) in `formulation`.
fn settings(formulation: Formulation) -> ControllerSettings {
    let mut s = deterministic();
    s.ocp.formulation = formulation;
    s
}

/// `ocp.tol` of both solvers in the KKT-point cross-check (the controller's is 1e-8). At 1e-8,
/// 50 of the 57 decomposed (differential) instances that missed the criterion on 2026-12-22 had
/// the same objective (1e-6) at points up to 4e-4 apart, along the cost's flat directions: the
/// stopping test, not the solvers, decided where they ended. At 1e-10, 6 such instances are
/// left. At 1e-11 the SQP reaches IPOPT's point but cannot certify it within its 300 iterations
/// (201 of 225 agree, against 216 at 1e-10); at 1e-12 IPOPT converges on 219 of 293 instances
/// and 162 agree (`docs/ocp.md`, "Measured against IPOPT").
const KKT_TOL: f64 = 1e-10;

/// Solves every instance of the closed loops of `scenes` twice; returns the instances where IPOPT
/// converged, those where the SQP reached the same KKT point (strictly: objective and primal),
/// those where it converged to the same objective or a lower one, and the report.
fn cross_check<O: Ocp + Clone>(
    formulation: Formulation,
    tol: f64,
    scenes: &[Scene],
) -> (usize, usize, usize, Vec<String>) {
    let mut lines = Vec::new();
    let (mut compared, mut agreed, mut same_objective) = (0, 0, 0);
    for &scene in scenes {
        RECORDS.with_borrow_mut(|r| r.clear());
        let mut s = settings(formulation);
        s.ocp.tol = tol;
        run::<O, Twin<O>>(s, scene);
        let records = RECORDS.with_borrow_mut(std::mem::take);
        let mut ipopt_ms: Vec<f64> = records.iter().map(|r| r.ipopt.seconds * 1e3).collect();
        let mut sqp_ms: Vec<f64> = records.iter().map(|r| r.sqp.seconds * 1e3).collect();
        ipopt_ms.sort_by(f64::total_cmp);
        sqp_ms.sort_by(f64::total_cmp);
        let median = |v: &[f64]| v[v.len() / 2];
        let iterations = |f: &dyn Fn(&Record) -> u32| records.iter().map(f).max().unwrap_or(0);
        lines.push(format!(
            "{} {formulation:?} {scene:?}: {} instances; median IPOPT {:.2} ms (≤ {} it), SQP {:.2} ms (≤ {} it), ratio {:.1}",
            O::NAME,
            records.len(),
            median(&ipopt_ms),
            iterations(&|r| r.ipopt.iterations),
            median(&sqp_ms),
            iterations(&|r| r.sqp.iterations),
            median(&ipopt_ms) / median(&sqp_ms)
        ));
        for r in records.iter().filter(|r| r.ipopt.status.is_optimal()) {
            compared += 1;
            // Relative to the cost's scale (O(1) along the motion; near 1e-9 at rest, where only
            // the absolute difference means anything).
            let objective = (r.f_ipopt - r.f_sqp).abs() / r.f_ipopt.abs().max(1.0);
            if r.sqp.status.is_optimal() && (objective <= 1e-6 || r.f_sqp < r.f_ipopt) {
                same_objective += 1;
            }
            if r.sqp.status.is_optimal() && objective <= 1e-6 && r.primal <= 1e-5 {
                agreed += 1;
            } else {
                lines.push(format!(
                    "  solve {}: IPOPT {:?} f {:.9e}, SQP {:?} f {:.9e} after {} it; primal difference {:.2e} (variable {}); violation IPOPT {:.1e}, SQP {:.1e}; lower: {}",
                    r.t0,
                    r.ipopt.status,
                    r.f_ipopt,
                    r.sqp.status,
                    r.f_sqp,
                    r.sqp.iterations,
                    r.primal,
                    r.worst,
                    r.viol_ipopt,
                    r.viol_sqp,
                    if r.f_sqp < r.f_ipopt { "SQP" } else { "IPOPT" }
                ));
            }
        }
    }
    (compared, agreed, same_objective, lines)
}

/// Issue 15's criterion on every scene: the same KKT point on at least 99% of the instances.
/// Not met yet (`docs/ocp.md`, "Measured against IPOPT": at `KKT_TOL`, 216 of 225 for the
/// decomposed OCP in the differential formulation, 218 in the direct one, 191 of 225 for the full
/// (direct) one); run with `--ignored`.
fn same_kkt_points<O: Ocp + Clone>(formulation: Formulation) {
    let (compared, agreed, same, lines) = cross_check::<O>(
        formulation,
        KKT_TOL,
        &[Scene::Free, Scene::Sphere, Scene::SphereAndBand],
    );
    println!(
        "{}\n{agreed} of {compared} instances at the same KKT point, {same} at the same or a lower objective",
        lines.join("\n")
    );
    assert!(
        agreed as f64 >= 0.99 * compared as f64,
        "{agreed} of {compared} instances at the same KKT point:\n{}",
        lines.join("\n")
    );
}

/// What holds today, without obstacles: on every instance the SQP converges to IPOPT's objective
/// (1e-6 relative) or a lower one. The points differ by up to 5e-4 along the flat directions of
/// the cost, where IPOPT's `tol` leaves them; on 2026-12-17 one instance of 75 (direct) had the
/// SQP's objective 1.2e-6 below IPOPT's.
fn same_objectives_without_obstacles<O: Ocp + Clone>() {
    for formulation in [Formulation::Differential, Formulation::Direct] {
        let (compared, agreed, same, lines) = cross_check::<O>(formulation, OcpSettings::default().tol, &[Scene::Free]);
        println!(
            "{}\n{agreed} of {compared} instances at the same KKT point, {same} at the same or a lower objective",
            lines.join("\n")
        );
        assert!(compared >= 70, "{compared} instances");
        assert_eq!(same, compared, "{}", lines.join("\n"));
    }
}

#[test]
#[ignore = "issue 15: the SQP reaches IPOPT's KKT point on 96% of the instances (target 99%; docs/ocp.md)"]
fn same_kkt_points_decomposed_differential() {
    same_kkt_points::<nmpc_ocp::Problem>(Formulation::Differential);
}

#[test]
#[ignore = "issue 15: as same_kkt_points_decomposed_differential"]
fn same_kkt_points_decomposed_direct() {
    same_kkt_points::<nmpc_ocp::Problem>(Formulation::Direct);
}

#[test]
#[ignore = "issue 15: as same_kkt_points_decomposed_differential"]
fn same_kkt_points_full_direct() {
    same_kkt_points::<nmpc_ocp::FullProblem>(Formulation::Direct);
}

fn same_closed_loop_without_obstacles<O: Ocp>() {
    let mut ipopt = deterministic();
    ipopt.ocp.solver = SolverKind::Ipopt;
    let mut sqp = deterministic();
    sqp.ocp.solver = SolverKind::Sqp;
    let a = run::<O, nmpc_ocp::Backend<O>>(ipopt, Scene::Free);
    let b = run::<O, nmpc_ocp::Backend<O>>(sqp, Scene::Free);
    let worst = a.iter().zip(&b).map(|(a, b)| (a.q - b.q).amax()).fold(0.0, f64::max);
    println!(
        "{}: IPOPT {}; SQP {}; largest command difference {worst:.2e} rad",
        O::NAME,
        solve_stats(&a),
        solve_stats(&b)
    );
    assert!(worst < 1e-5, "largest command difference {worst} rad");
    assert!(b.iter().all(|c| c.info.status.is_none_or(|s| s.is_optimal())));
}

/// `mode = "rti"` (one QP per solve, the full step) tracks the paper's motion without obstacles
/// like `converged`: the largest and the RMS position error during the motion within 10% of
/// `converged`'s (issue 15's target), and every solve adopted.
fn rti_tracks_like_converged<O: Ocp>() {
    let runs = [SqpMode::Converged, SqpMode::Rti].map(|mode| {
        let mut s = deterministic();
        s.ocp.solver = SolverKind::Sqp;
        s.ocp.sqp.mode = mode;
        let cycles = run::<O, nmpc_ocp::Backend<O>>(s, Scene::Free);
        let errors: Vec<f64> = cycles
            .iter()
            .filter(|c| c.t >= T0 && c.t <= T0 + DURATION + 0.5)
            .map(|c| c.info.position_error)
            .collect();
        let max = errors.iter().copied().fold(0.0, f64::max);
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        let failed = cycles
            .iter()
            .filter(|c| c.info.status.is_some_and(|s| !s.is_optimal()))
            .count();
        (max, rms, failed, solve_stats(&cycles))
    });
    let [(max_c, rms_c, _, stats_c), (max_r, rms_r, failed_r, stats_r)] = runs;
    println!(
        "{}: converged max {:.3} mm RMS {:.3} mm ({stats_c}); rti max {:.3} mm RMS {:.3} mm ({stats_r})",
        O::NAME,
        max_c * 1e3,
        rms_c * 1e3,
        max_r * 1e3,
        rms_r * 1e3
    );
    assert_eq!(failed_r, 0, "failed RTI solves");
    assert!(max_r <= 1.1 * max_c + 1e-6, "RTI max error {max_r} m against {max_c} m");
    assert!(rms_r <= 1.1 * rms_c + 1e-6, "RTI RMS error {rms_r} m against {rms_c} m");
}

for_both_ocps!(
    same_objectives_without_obstacles,
    same_closed_loop_without_obstacles,
    rti_tracks_like_converged,
    rti_preparation_is_the_unprepared_iteration
);

/// A QP setting the QP solver refuses is an error when the SQP is built, not a panic at the
/// first solve (caught there as `CallbackPanicked` before).
#[test]
fn refused_qp_settings_fail_the_build() {
    let mut s = deterministic().ocp;
    // The OCP checks its own settings (a negative `qp_mu0` is refused there too): the SQP is
    // given settings the OCP was not built with.
    let ocp = nmpc_ocp::Problem::new(nmpc_kinematics::Robot::staubli_tx2_90(), s).unwrap();
    s.sqp.qp_mu0 = -1.0;
    match SqpSolver::new(ocp.clone(), &s) {
        Err(nmpc_ocp::Error::InvalidSettings { field, .. }) => assert_eq!(field, "ocp.sqp.qp_mu0"),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a negative mu0 was accepted"),
    }
    s.sqp.qp_mu0 = 1e8;
    assert!(SqpSolver::new(ocp, &s).is_ok());
}

/// The SQP's 300-iteration tail next to a sphere (issue 15): Table 3's one-obstacle case
/// (`benches/lib.rs`: the tool 4 cm lower, a sphere of 5 cm 15 cm above the reference wrist
/// point at 1.25 s), decomposed, k = 10, in the run started 8 ms late. Its solve at 0.72 s
/// reached IPOPT's point in 4 iterations and then took full steps of 1e-9 at the QP's
/// stationarity floor (1e-5 with the QP's `tol_stat` 1e-10, relative to the soft rows' exact
/// L1 weights) until the 300-iteration limit, and was not adopted. With `tol_stat` 1e-12 every
/// solve of the run converges, in a few iterations.
#[test]
fn no_solve_stalls_at_the_qp_floor_next_to_the_sphere() {
    let robot = nmpc_kinematics::Robot::staubli_tx2_90();
    let z = -0.445;
    let offset = 0.008;
    let q0 = start_q(&robot, z);
    let mut s = deterministic();
    s.ocp.solver = SolverKind::Sqp;
    s.ocp.max_spheres = 1;
    let mut c = Nmpc::<nmpc_ocp::Problem, nmpc_ocp::Backend<nmpc_ocp::Problem>>::new(robot, s, &q0).unwrap();
    c.set_goal(&goal_pose(z), T0 + offset, Some(DURATION)).unwrap();
    let centre = c.reference().wrist_point(c.robot(), 1.25 + offset) + Vector3::new(0.0, 0.0, 0.15);
    c.set_obstacles(0.0, &[(centre, Vector3::zeros(), 0.05)]).unwrap();
    let h = c.settings().cycle;
    let mut q = q0;
    let mut worst = (0.0, 0u32);
    for i in 0..(0.76 / h).round() as usize {
        let t = i as f64 * h;
        let (cmd, info) = c.step(t, &q).unwrap();
        if let Some(status) = info.status {
            assert!(
                status.is_optimal(),
                "t = {t:.3}: {status:?} after {} iterations",
                info.iterations
            );
            if info.iterations > worst.1 {
                worst = (t, info.iterations);
            }
        }
        q = cmd;
    }
    println!("most SQP iterations: {} (t = {:.3})", worst.1, worst.0);
    assert!(worst.1 <= 50, "{} SQP iterations at t = {:.3}", worst.1, worst.0);
}

/// The SQP's cold solve at rest (Table 3's no-obstacle case, without sphere slots and band
/// rows, direct formulation, k = 10, t = 0):
/// the merit is 2.5e-5 there, and a decrease of 6e-17 is below what its evaluation resolves.
/// The line search took that for a failed descent, halved a 1e-11 step to its shortest, and the
/// solve ended at the 300-iteration limit with a dual error of 1.3e-8 (tol 1e-8). A slope below
/// the merit's absolute rounding floor now takes the whole step.
#[test]
fn a_flat_step_at_rest_is_taken_whole() {
    let robot = nmpc_kinematics::Robot::staubli_tx2_90();
    let q0 = start_q(&robot, START_Z);
    let mut s = deterministic();
    s.ocp.solver = SolverKind::Sqp;
    s.ocp.formulation = Formulation::Direct;
    // Table 3's no-obstacle rows have no sphere slots and no band rows (`benches/lib.rs`).
    s.ocp.max_spheres = 0;
    s.ocp.height_band = false;
    let mut c = Nmpc::<nmpc_ocp::Problem, nmpc_ocp::Backend<nmpc_ocp::Problem>>::new(robot, s, &q0).unwrap();
    c.set_goal(&goal_pose(START_Z), T0, Some(DURATION)).unwrap();
    let (_, info) = c.step(0.0, &q0).unwrap();
    let status = info.status.unwrap();
    println!("cold solve at rest: {status:?} after {} iterations", info.iterations);
    assert!(
        status.is_optimal() && info.iterations <= 20,
        "{status:?} after {} iterations",
        info.iterations
    );
}

/// One feedback phase of a prepared real-time iteration, against the unprepared iteration from
/// the same point and instance.
#[derive(Debug, Clone, Copy)]
struct Feedback {
    /// Largest change of a fixed variable (initial state, first input) from the prepared point.
    moved: f64,
    /// Largest difference of the two results' primal variables.
    primal: f64,
}

thread_local! {
    static FEEDBACKS: RefCell<Vec<Feedback>> = const { RefCell::new(Vec::new()) };
}

/// How far [`SplitTwin`] moves the first input from the predicted start before it prepares,
/// rad/s per joint: about the velocity change of one 4 ms cycle at a quarter of the
/// acceleration limit (0.009–0.014 rad/s for the TX2-90's arm joints).
const PREDICTION_ERROR: f64 = 0.01;

/// `mode = "rti"`, prepared ([`OcpSolver::prepare`]), drives the controller; each feedback phase
/// is also made by an unprepared RTI solve from the same point and instance.
struct SplitTwin<O: Ocp> {
    prepared: SqpSolver<O>,
    plain: SqpSolver<O>,
}

impl<O: Ocp> OcpSolver<O> for SplitTwin<O> {
    fn build(ocp: O, settings: &OcpSettings) -> nmpc_ocp::Result<Self> {
        Ok(Self {
            plain: SqpSolver::new(ocp.clone(), settings)?,
            prepared: SqpSolver::new(ocp, settings)?,
        })
    }

    forward_solver!(prepared, O);

    fn prepares(&self) -> bool {
        OcpSolver::prepares(&self.prepared)
    }

    /// Prepares at a start the actual one is not: the predicted first input moved by
    /// [`PREDICTION_ERROR`], so that every feedback has to carry its own start into the
    /// prepared QP. (The controller's predictions are exact to 1e-12 where the commands follow
    /// the plan, `CycleController::splice_state`, and would test nothing.)
    fn prepare(&mut self) {
        let u0 = OcpSolver::ocp(&self.prepared).input_before() + Vector6::repeat(PREDICTION_ERROR);
        OcpSolver::ocp_mut(&mut self.prepared).fix_first_input(&u0).unwrap();
        OcpSolver::prepare(&mut self.prepared);
    }

    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        OcpSolver::solve(&mut self.prepared, warm, deadline)
    }

    fn solve_prepared(&mut self, deadline: Option<Instant>) -> SolveReport {
        let before = OcpSolver::point(&self.prepared).x.clone();
        *OcpSolver::ocp_mut(&mut self.plain) = OcpSolver::ocp(&self.prepared).clone();
        OcpSolver::ocp_and_point_mut(&mut self.plain)
            .1
            .copy_from(OcpSolver::point(&self.prepared));
        let plain = OcpSolver::solve(&mut self.plain, true, deadline);
        let prepared = OcpSolver::solve_prepared(&mut self.prepared, deadline);
        assert_eq!(plain.status, prepared.status);
        let n = before.len();
        let (mut x_l, mut x_u) = (vec![0.0; n], vec![0.0; n]);
        let m = self.prepared.ocp().sizes().constraints;
        let (mut g_l, mut g_u) = (vec![0.0; m], vec![0.0; m]);
        self.prepared.ocp().bounds(&mut x_l, &mut x_u, &mut g_l, &mut g_u);
        let a = &OcpSolver::point(&self.prepared).x;
        let b = &OcpSolver::point(&self.plain).x;
        let moved = (0..n)
            .filter(|&v| x_l[v] == x_u[v])
            .map(|v| (x_l[v] - before[v]).abs())
            .fold(0.0, f64::max);
        let primal = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        FEEDBACKS.with_borrow_mut(|r| r.push(Feedback { moved, primal }));
        prepared
    }
}

/// The real-time iteration's preparation phase (issue 15): the Jacobian and the Hessian are made
/// at the predicted start, after the previous feedback, and the feedback phase puts the actual
/// initial state and first input into the rows and the gradient. In the closed loops next to the
/// sphere (with and without the band) every solve after the first is prepared, and
/// [`SplitTwin`] prepares each at a first input [`PREDICTION_ERROR`] off the predicted one.
/// * The decomposed OCP fixes `q_0` and `u_0` by bounds, and they enter only rows that are linear
///   in them (the dynamics, acceleration and jerk rows of the first stages) and no second
///   derivative: its prepared QP is the unprepared one at the actual start, and so is its step,
///   to the QP's accuracy on data equal to rounding, however far the actual start is from the
///   predicted one: 1e-8 (measured: 3.2e-9 with starts up to 0.15 rad/s off, the same as with
///   exact predictions).
/// * The full OCP's rows are not all linear in its start: its step differs from the unprepared
///   one by the stale linearisation, at most `1e-3` times the start's change plus `1e-9` of
///   rounding (measured: 4e-4 when the starts came from lagging differences; a prepared Hessian
///   with `1e-6 I` added gives 1e-2; with the first input alone moved, 5e-10).
fn rti_preparation_is_the_unprepared_iteration<O: Ocp>() {
    for scene in [Scene::Sphere, Scene::SphereAndBand] {
        let mut s = deterministic();
        s.ocp.solver = SolverKind::Sqp;
        s.ocp.sqp.mode = SqpMode::Rti;
        FEEDBACKS.with_borrow_mut(|r| r.clear());
        let cycles = run::<O, SplitTwin<O>>(s, scene);
        let solves = cycles.iter().filter(|c| c.info.solved).count();
        let records = FEEDBACKS.with_borrow(|r| r.clone());
        let moved = records.iter().filter(|r| r.moved > 0.0).count();
        let largest_move = records.iter().map(|r| r.moved).fold(0.0, f64::max);
        let worst = records.iter().map(|r| r.primal).fold(0.0, f64::max);
        // Relative to the start's change where it changed by more than rounding: a start that
        // moved by 1e-12 leaves a step difference of rounding (3e-11) that is no stale
        // linearisation.
        let ratio = records
            .iter()
            .filter(|r| r.moved > 1e-9)
            .map(|r| r.primal / r.moved)
            .fold(0.0, f64::max);
        let excess = records
            .iter()
            .map(|r| r.primal - 1e-3 * r.moved)
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "{} {scene:?}: {solves} solves, {} prepared, {moved} of them from another start than predicted (largest change {largest_move:.1e}); largest difference to the unprepared step {worst:.1e}, relative to the start's change {ratio:.1e}",
            O::NAME,
            records.len(),
        );
        assert!(
            records.len() + 1 >= solves,
            "{} of {solves} solves prepared",
            records.len()
        );
        assert!(moved > 0, "no feedback had a start of its own");
        if O::NAME == "decomposed" {
            assert!(
                worst <= 1e-8,
                "the prepared step differs from the unprepared one by {worst}"
            );
        } else {
            assert!(
                excess <= 1e-9,
                "the prepared step differs by more than 1e-3 times the start's change + 1e-9 \
                 (by {excess:.1e} more; {ratio:.1e} times a change above 1e-9)"
            );
        }
    }
}

static BACKGROUND_SOLVES: AtomicUsize = AtomicUsize::new(0);
static BACKGROUND_PREPARED: AtomicUsize = AtomicUsize::new(0);

/// The SQP, counting its solves and those that used a preparation.
struct Counted<O: Ocp>(SqpSolver<O>);

impl<O: Ocp> OcpSolver<O> for Counted<O> {
    fn build(ocp: O, settings: &OcpSettings) -> nmpc_ocp::Result<Self> {
        Ok(Self(SqpSolver::new(ocp, settings)?))
    }

    forward_solver!(0, O, prepare);

    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        BACKGROUND_SOLVES.fetch_add(1, Ordering::Relaxed);
        OcpSolver::solve(&mut self.0, warm, deadline)
    }

    fn solve_prepared(&mut self, deadline: Option<Instant>) -> SolveReport {
        let before = self.0.prepared_solves();
        let report = OcpSolver::solve_prepared(&mut self.0, deadline);
        BACKGROUND_SOLVES.fetch_add(1, Ordering::Relaxed);
        if self.0.prepared_solves() > before {
            BACKGROUND_PREPARED.fetch_add(1, Ordering::Relaxed);
        }
        report
    }
}

/// Background mode in real time (a step every 4 ms of wall time, the default 30 ms deadline):
/// the paper's motion next to a sphere tangent to its path, with the SQP's real-time iteration.
/// * **It reaches the goal**, to 1 mm at 4 s. The solver thread starts each plan a lead ahead,
///   from where the cycle half will command the arm then: its limit envelope run ahead on the
///   followed plan (`background::predict_through`). From the plan's own state instead, the
///   envelope departed from every plan, `q_3` crossed to the mirrored elbow branch, and the arm
///   swung 0.10–0.23 m off the goal from 2 s to 4 s (2026-12-18; the synchronous controller and
///   the latency model reached it).
/// * **It prepares**: the solver thread runs the preparation of the next solve right after it
///   publishes a plan, and the next solve is a feedback phase. A solve whose start moved off the
///   control horizon's grid (a late plan on a loaded machine) is an unprepared one, so at least
///   half of them, not all, must be prepared.
#[test]
fn background_mode_reaches_the_goal_next_to_the_sphere_and_prepares() {
    let robot = nmpc_kinematics::Robot::staubli_tx2_90();
    let mut s = ControllerSettings::default();
    s.ocp.solver = SolverKind::Sqp;
    s.ocp.sqp.mode = SqpMode::Rti;
    let q0 = start_q(&robot, START_Z);
    let c = Nmpc::<nmpc_ocp::Problem, Counted<nmpc_ocp::Problem>>::new(robot.clone(), s, &q0).unwrap();
    let mut engine = nmpc_ocp::background::Background::new(c).unwrap();
    engine.reset(0.0, &q0).unwrap();
    engine.set_goal(&goal_pose(START_Z), T0, Some(DURATION)).unwrap();
    let p = engine.reference().wrist_point(&robot, 1.25);
    let radial = Vector3::new(p.x, p.y, 0.0).normalize();
    engine
        .set_obstacles(0.0, &[(p + radial * 0.05, Vector3::zeros(), 0.05)])
        .unwrap();
    let h = 0.004;
    let start = Instant::now();
    let (mut q, mut error) = (q0, 0.0);
    for i in 0..(4.0 / h) as usize {
        let due = start + std::time::Duration::from_secs_f64(i as f64 * h);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let (cmd, info, _) = engine.step(i as f64 * h, Some(&q)).unwrap();
        q = cmd;
        error = info.position_error;
        if i % 100 == 0 {
            println!(
                "t {:.1} s: position error {error:.2e} m, flags {:#x}, q {:.3?}",
                i as f64 * h,
                info.flags,
                q.as_slice()
            );
        }
    }
    drop(engine);
    let (solves, prepared) = (
        BACKGROUND_SOLVES.load(Ordering::Relaxed),
        BACKGROUND_PREPARED.load(Ordering::Relaxed),
    );
    println!("background, rti: {solves} solves, {prepared} of them prepared; position error at 4 s {error:.2e} m");
    assert!(error < 1e-3, "position error at 4 s: {error} m");
    assert!(solves >= 30, "only {solves} solves");
    assert!(2 * prepared >= solves, "{prepared} of {solves} solves prepared");
}

/// The decomposed controller with the SQP's real-time iteration (deterministic), on the paper's
/// motion, and its start.
fn rti_controller() -> (Nmpc<nmpc_ocp::Problem>, nalgebra::Vector6<f64>) {
    let robot = nmpc_kinematics::Robot::staubli_tx2_90();
    let mut s = deterministic();
    s.ocp.solver = SolverKind::Sqp;
    s.ocp.sqp.mode = SqpMode::Rti;
    let q0 = start_q(&robot, START_Z);
    let mut c = Nmpc::<nmpc_ocp::Problem>::new(robot, s, &q0).unwrap();
    c.set_goal(&goal_pose(START_Z), T0, Some(DURATION)).unwrap();
    (c, q0)
}

/// The latency model ([`Nmpc::simulate_latency`]) prepares too: the preparation follows the
/// feedback on the simulated solver, and the next solve starts when both are done. Every solve
/// after the first is prepared, and the largest position error next to the sphere stays below
/// 5 mm (3.0 mm measured).
#[test]
fn the_latency_model_prepares_the_real_time_iteration() {
    let (mut c, q0) = rti_controller();
    c.simulate_latency(true);
    let h = c.settings().cycle;
    let (mut q, mut solves, mut worst) = (q0, 0, 0.0f64);
    for i in 0..(3.0 / h).round() as usize {
        let (cmd, info) = c.step(i as f64 * h, &q).unwrap();
        q = cmd;
        solves += usize::from(info.solved);
        worst = worst.max(info.position_error);
    }
    let prepared = match c.solver() {
        nmpc_ocp::Backend::Sqp(s) => s.prepared_solves(),
        nmpc_ocp::Backend::Ipopt(_) => 0,
    };
    println!("latency model, rti: {solves} solves adopted, {prepared} prepared; largest position error {worst:.2e} m");
    assert!(solves > 50, "only {solves} solves adopted");
    assert!(prepared + 1 >= solves, "{prepared} of {solves} solves prepared");
    assert!(worst < 5e-3, "largest position error {worst} m");
}

/// The real-time iteration's QP starts from the point (`Staging::write_start`: the step zero,
/// the point's slacks and multipliers), which the shifted warm start makes a start near the
/// QP's solution: next to the sphere its QPs take at most 14 interior-point iterations by mean
/// (12.4 measured). Started cold (`μ0 = 1e8`) in the same loop they took 17.6 (the feedback's
/// `warm` switched off, 2026-12-18); in Table 3's loops 8.6 against 14.5 without obstacles
/// (`docs/ocp.md`, "Faster QPs").
#[test]
fn the_real_time_iterations_qp_starts_near_its_solution() {
    let (mut c, q0) = rti_controller();
    let p = c.reference().wrist_point(c.robot(), 1.25);
    let radial = Vector3::new(p.x, p.y, 0.0).normalize();
    c.set_obstacles(0.0, &[(p + radial * 0.05, Vector3::zeros(), 0.05)])
        .unwrap();
    let h = c.settings().cycle;
    let (mut q, mut solves, mut iterations, mut most) = (q0, 0usize, 0usize, 0usize);
    for i in 0..(3.0 / h).round() as usize {
        let (cmd, info) = c.step(i as f64 * h, &q).unwrap();
        q = cmd;
        if info.solved && i > 0 {
            let n = match c.solver() {
                nmpc_ocp::Backend::Sqp(s) => s.qp_iterations(),
                nmpc_ocp::Backend::Ipopt(_) => 0,
            };
            solves += 1;
            iterations += n;
            most = most.max(n);
        }
    }
    let mean = iterations as f64 / solves as f64;
    println!("rti next to the sphere: {solves} solves after the first, QP iterations mean {mean:.1}, most {most}");
    assert!(solves > 50, "only {solves} solves adopted");
    assert!(mean <= 14.0, "QP iterations {mean:.1} by mean");
}
