//! Exports the exact OCP instances of the paper's closed-loop motion, with our IPOPT solutions and
//! solve times, for the CasADi peer in `benches/peer/` (issue 7).
//!
//! `cargo bench -p nmpc-benches --bench peer_instances [FILTER]` writes one JSON file per
//! Table-3 case, formulation and `k` into `target/peer/` (`PEER_OUT` overrides the folder), then
//! prints a summary table of our solve times. Each solve is repeated from the same start point
//! and timed as the fastest of `PEER_REPEAT` (default 3) runs, so that the load of a shared
//! machine distorts the comparison less; the peer does the same.
//!
//! For every run the [`Controller`] drives the paper's motion in closed loop (ideal robot, 2.5 s,
//! as `closed_loop_solve_times`). Its own solve times are recorded. Every time it solves, a
//! *shadow* [`Problem`] with the same settings and the same IPOPT options is set up from the
//! controller's command state exactly as `Controller::solve` does it (inputs before the horizon
//! from the B-spline relations, fixed `u_0`, reference sampled at the stage times, the case's
//! sphere and band), warm-started from its own previous solution shifted in time (cold from the
//! reference the first time), and solved. The file holds, per solve: the instance, the bounds
//! and the starting primal-dual point handed to IPOPT, the solution, IPOPT's objective, and our
//! objective and constraints evaluated at the start and at the solution through the public
//! [`Nlp`] methods, so the peer can check its model before it checks its optimum.
//!
//! Our SQP backend (`solver = "sqp"`, `mode = "converged"`, [`SqpSolver`]) solves every
//! decomposed instance too (issue 15): a second shadow solver of its own, whose problem is a copy
//! of the IPOPT shadow's with the same instance, started from the same primal-dual point (its
//! multipliers only when IPOPT's start is warm), timed the same way (the fastest of `PEER_REPEAT`
//! runs that took the first run's number of iterations: its merit penalty is kept across solves,
//! so a repeat can take another path). Its status, iterations, objective and primal-dual
//! solution are in the instance's `sqp` member. The full OCP's instances get it only with
//! `PEER_FULL_SQP=1`.

use nalgebra::{Vector3, Vector6};
use nmpc_benches::{Case, Setup, controller, motion_seconds, paper_controller};
use nmpc_kinematics::{Robot, split};
use nmpc_ocp::full::FullProblem;
use nmpc_ocp::ipopt::{Nlp, OptionValue, Point, SolveStatus, Solver};
use nmpc_ocp::sqp::{SqpSolver, Staged};
use nmpc_ocp::{
    ControllerMode, Formulation, HorizonOcp, OcpSettings, OcpSolver, Problem, Reference, SolverKind, Sphere, SqpMode,
};
use std::fmt::Write as _;
use std::path::PathBuf;

/// A JSON number; non-finite values as Python's `json` tokens (`Infinity`, `NaN`).
fn num(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "Infinity".into() } else { "-Infinity".into() }
    } else {
        format!("{v:e}")
    }
}

/// A JSON array of numbers.
fn arr<'a>(v: impl IntoIterator<Item = &'a f64>) -> String {
    let items: Vec<String> = v.into_iter().map(|x| num(*x)).collect();
    format!("[{}]", items.join(","))
}

/// A JSON array of 3-vectors.
fn arr3(v: &[Vector3<f64>]) -> String {
    let items: Vec<String> = v.iter().map(|x| arr(x.iter())).collect();
    format!("[{}]", items.join(","))
}

/// A JSON string (the names written here need no escaping).
fn string(s: &str) -> String {
    format!("\"{s}\"")
}

/// The IPOPT options of `Controller::new` (which keeps them private), in the same order.
/// The controller's own IPOPT options.
fn ipopt_options(s: &OcpSettings) -> Vec<(&'static str, OptionValue)> {
    nmpc_ocp::solver_options(s)
}

/// The options as JSON, for the peer to copy.
fn options_json(options: &[(&str, OptionValue)]) -> String {
    let items: Vec<String> = options
        .iter()
        .map(|(k, v)| {
            let v = match v {
                OptionValue::Num(x) => num(*x),
                OptionValue::Int(i) => i.to_string(),
                OptionValue::Str(s) => string(s),
            };
            format!("{}:{v}", string(k))
        })
        .collect();
    format!("{{{}}}", items.join(","))
}

/// The robot data the OCP uses: DH rows, base, limits of the arm joints, widening.
fn robot_json(robot: &Robot) -> String {
    let rows: Vec<String> = robot
        .dh()
        .iter()
        .map(|r| {
            format!(
                "{{\"a\":{},\"alpha\":{},\"d\":{},\"theta_offset\":{},\"direction\":{}}}",
                num(r.a),
                num(r.alpha),
                num(r.d),
                num(r.theta_offset),
                num(r.direction)
            )
        })
        .collect();
    let base = robot.base();
    let q = base.rotation.quaternion();
    let lim = robot.limits();
    format!(
        "{{\"name\":{},\"dh\":[{}],\"base_translation\":{},\"base_quaternion_wxyz\":{},\
         \"position_min\":{},\"position_max\":{},\"velocity\":{},\"acceleration\":{},\"jerk\":{},\
         \"wrist_reach\":{},\"tool_translation\":{},\"tool_quaternion_wxyz\":{}}}",
        string(robot.name()),
        rows.join(","),
        arr(base.translation.vector.iter()),
        arr([q.w, q.i, q.j, q.k].iter()),
        arr(lim.position_min.iter()),
        arr(lim.position_max.iter()),
        arr(lim.velocity.iter()),
        arr(lim.acceleration.iter()),
        arr(lim.jerk.iter()),
        num(robot.wrist_reach()),
        arr(robot.tool().translation.vector.iter()),
        {
            let t = robot.tool().rotation.quaternion();
            arr([t.w, t.i, t.j, t.k].iter())
        }
    )
}

fn settings_json(s: &OcpSettings) -> String {
    format!(
        "{{\"formulation\":{},\"dt\":{},\"intervals\":{},\"tail_intervals\":{},\"tail_dt\":{},\
         \"elbow_margin\":{},\"mu_u\":{},\"mu_qdd\":{},\"mu_p\":{},\"max_spheres\":{},\"height_band\":{},\
         \"sphere_penalty\":{},\"band_penalty\":{},\"sphere_decay\":{},\"tol\":{},\"max_iter\":{}}}",
        string(match s.formulation {
            Formulation::Differential => "differential",
            Formulation::Direct => "direct",
        }),
        num(s.dt),
        s.intervals,
        s.tail_intervals,
        num(s.tail_dt),
        num(s.elbow_margin),
        num(s.weights.mu_u),
        num(s.weights.mu_qdd),
        num(s.weights.mu_p),
        s.max_spheres,
        s.height_band,
        num(s.sphere_penalty),
        num(s.band_penalty),
        num(s.sphere_decay),
        num(s.tol),
        s.max_iter
    )
}

/// Solve-time statistics in ms: mean, σ, median, p99 (nearest rank), max.
fn stats(seconds: &[f64]) -> (f64, f64, f64, f64, f64) {
    let n = seconds.len().max(1) as f64;
    let mean = seconds.iter().sum::<f64>() / n;
    let sd = (seconds.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n).sqrt();
    let mut s = seconds.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let i = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len().max(1)) - 1;
        s.get(i).copied().unwrap_or(f64::NAN)
    };
    (mean * 1e3, sd * 1e3, q(0.5) * 1e3, q(0.99) * 1e3, q(1.0) * 1e3)
}

/// One exported solve.
struct Export {
    json: String,
    seconds: f64,
    iterations: u32,
    converged: bool,
}

/// What the export needs from an OCP beyond [`Nlp`]: its instance as JSON and its slacks.
trait Shadow: Nlp {
    /// `t0`, `q0`, `u_prev`, `first_input`, `reference` (and `reference_xi` for the full OCP),
    /// `spheres`, `band`, `elbow_interval`: the JSON members without braces.
    fn instance_json(&self, spheres: &[Sphere]) -> String;
    /// The largest slack of `x`.
    fn slack(&self, x: &[f64]) -> f64;
}

/// The sphere entries of an instance, with the widened radius.
fn spheres_json(spheres: &[Sphere], widening: f64) -> String {
    let items: Vec<String> = spheres
        .iter()
        .map(|s| {
            format!(
                "{{\"center\":{},\"velocity\":{},\"radius\":{},\"time\":{},\"widened_radius\":{}}}",
                arr(s.center.iter()),
                arr(s.velocity.iter()),
                num(s.radius),
                num(s.time),
                num(s.radius + widening)
            )
        })
        .collect();
    items.join(",")
}

impl Shadow for Problem {
    fn instance_json(&self, spheres: &[Sphere]) -> String {
        let d = self.instance();
        let robot = self.robot();
        let (elbow_lo, elbow_hi) = robot.elbow_interval(d.q0[2]);
        let first = d.first_input.map_or("null".to_string(), |u| arr(u.iter()));
        format!(
            "\"t0\":{},\"q0\":{},\"u_prev\":{},\"first_input\":{first},\"reference\":{},\
             \"spheres\":[{}],\"band\":{},\"elbow_interval\":{}",
            num(d.t0),
            arr(d.q0.iter()),
            arr3(&d.u_prev),
            arr3(&d.reference),
            spheres_json(spheres, robot.wrist_reach()),
            arr([d.band.0, d.band.1].iter()),
            arr([elbow_lo, elbow_hi].iter()),
        )
    }
    fn slack(&self, x: &[f64]) -> f64 {
        self.max_slack(x)
    }
}

impl Shadow for FullProblem {
    fn instance_json(&self, spheres: &[Sphere]) -> String {
        let d = self.instance();
        let robot = self.robot();
        let (elbow_lo, elbow_hi) = robot.elbow_interval(d.q0[2]);
        let first = d.first_input.map_or("null".to_string(), |u| arr(u.iter()));
        let vec6 = |v: &[Vector6<f64>]| format!("[{}]", v.iter().map(|x| arr(x.iter())).collect::<Vec<_>>().join(","));
        let points: Vec<Vector3<f64>> = d.reference.iter().map(|(p, _)| *p).collect();
        let xi: Vec<String> = d
            .reference
            .iter()
            .map(|(_, r)| arr([r.w, r.i, r.j, r.k].iter()))
            .collect();
        format!(
            "\"t0\":{},\"q0\":{},\"u_prev\":{},\"first_input\":{first},\"reference\":{},\
             \"reference_xi\":[{}],\"spheres\":[{}],\"band\":{},\"elbow_interval\":{}",
            num(d.t0),
            arr(d.q0.iter()),
            vec6(&d.u_prev),
            arr3(&points),
            xi.join(","),
            spheres_json(spheres, robot.wrist_reach()),
            arr([d.band.0, d.band.1].iter()),
            arr([elbow_lo, elbow_hi].iter()),
        )
    }
    fn slack(&self, x: &[f64]) -> f64 {
        self.max_slack(x)
    }
}

/// The instance, bounds, start point, solution and our evaluations at start and solution.
fn solve_and_export<P: Shadow>(
    solver: &mut Solver<P>,
    index: usize,
    warm: bool,
    spheres: &[Sphere],
    repeat: usize,
    extra: &str,
) -> Export {
    let sizes = solver.sizes();
    let (n, m) = (sizes.variables, sizes.constraints);
    let (mut x_l, mut x_u, mut g_l, mut g_u) = (vec![0.0; n], vec![0.0; n], vec![0.0; m], vec![0.0; m]);
    solver.nlp().bounds(&mut x_l, &mut x_u, &mut g_l, &mut g_u);
    let start = solver.point().clone();
    let mut g0 = vec![0.0; m];
    let f0 = solver.nlp_mut().objective(&start.x);
    solver.nlp_mut().constraints(&start.x, &mut g0);
    solver.set_warm_start(warm);
    let report = solver.solve(None);
    let sol = solver.point().clone();
    // The same solve again from the same point: the fastest of `repeat` is the time (the machine
    // is shared; the peer does the same).
    let mut seconds = report.seconds;
    for _ in 1..repeat {
        solver.point_mut().copy_from(&start);
        solver.set_warm_start(warm);
        let again = solver.solve(None);
        assert_eq!(
            again.iterations, report.iterations,
            "a repeated solve took another path"
        );
        seconds = seconds.min(again.seconds);
    }
    solver.point_mut().copy_from(&sol);
    let mut g1 = vec![0.0; m];
    let f1 = solver.nlp_mut().objective(&sol.x);
    solver.nlp_mut().constraints(&sol.x, &mut g1);
    let problem = solver.nlp();
    let status = format!("{:?}", report.status);
    let mut json = String::new();
    let _ = write!(
        json,
        "{{\"index\":{index},{},\"warm\":{warm},\
         \"x_l\":{},\"x_u\":{},\"g_l\":{},\"g_u\":{},\
         \"x0\":{},\"z_l0\":{},\"z_u0\":{},\"lambda0\":{},\"f_x0\":{},\"g_x0\":{},\
         \"status\":{},\"ipopt_status\":{},\"iterations\":{},\"seconds\":{},\"seconds_first\":{},\"objective\":{},\
         \"x\":{},\"z_l\":{},\"z_u\":{},\"lambda\":{},\"f_x\":{},\"g_x\":{},\"max_slack\":{}{extra}}}",
        problem.instance_json(spheres),
        arr(&x_l),
        arr(&x_u),
        arr(&g_l),
        arr(&g_u),
        arr(&start.x),
        arr(&start.z_l),
        arr(&start.z_u),
        arr(&start.lambda),
        num(f0),
        arr(&g0),
        string(&status),
        report.ipopt_status,
        report.iterations,
        num(seconds),
        num(report.seconds),
        num(report.objective),
        arr(&sol.x),
        arr(&sol.z_l),
        arr(&sol.z_u),
        arr(&sol.lambda),
        num(f1),
        arr(&g1),
        num(problem.slack(&sol.x))
    );
    Export {
        json,
        seconds,
        iterations: report.iterations,
        converged: matches!(report.status, SolveStatus::Converged | SolveStatus::Acceptable),
    }
}

/// The settings of the SQP shadow: the controller's OCP settings with the converged SQP.
fn sqp_settings(ocp: &OcpSettings) -> OcpSettings {
    let mut s = *ocp;
    s.solver = SolverKind::Sqp;
    s.sqp.mode = SqpMode::Converged;
    s
}

/// Our SQP on the instance the IPOPT shadow is about to solve: `problem` (a copy of it, with its
/// instance), from `start`, `repeat` times. Returns the instance's `sqp` JSON member (with the
/// leading comma), the solve time and whether it converged.
fn sqp_solve<P: Shadow + HorizonOcp + Staged + Clone>(
    sqp: &mut SqpSolver<P>,
    problem: &P,
    start: &Point,
    warm: bool,
    repeat: usize,
) -> (String, f64, bool) {
    *OcpSolver::ocp_mut(sqp) = problem.clone();
    OcpSolver::ocp_and_point_mut(sqp).1.copy_from(start);
    let report = OcpSolver::solve(sqp, warm, None);
    let sol = OcpSolver::point(sqp).clone();
    let qp_iterations = sqp.qp_iterations();
    // The fastest of the repeats that took the same number of iterations (the merit penalty is
    // kept across solves, so a repeat can take another path; counted in `repeats_other_path`).
    let (mut seconds, mut other_path) = (report.seconds, 0usize);
    for _ in 1..repeat {
        OcpSolver::ocp_and_point_mut(sqp).1.copy_from(start);
        let again = OcpSolver::solve(sqp, warm, None);
        if again.iterations == report.iterations {
            seconds = seconds.min(again.seconds);
        } else {
            other_path += 1;
        }
    }
    OcpSolver::ocp_and_point_mut(sqp).1.copy_from(&sol);
    let converged = matches!(report.status, SolveStatus::Converged | SolveStatus::Acceptable);
    let json = format!(
        ",\"sqp\":{{\"status\":{},\"converged\":{converged},\"iterations\":{},\"qp_iterations\":{qp_iterations},\
         \"seconds\":{},\"seconds_first\":{},\"repeats_other_path\":{other_path},\"objective\":{},\
         \"x\":{},\"z_l\":{},\"z_u\":{},\"lambda\":{},\"max_slack\":{}}}",
        string(&format!("{:?}", report.status)),
        report.iterations,
        num(seconds),
        num(report.seconds),
        num(report.objective),
        arr(&sol.x),
        arr(&sol.z_l),
        arr(&sol.z_u),
        arr(&sol.lambda),
        num(problem.slack(&sol.x)),
    );
    (json, seconds, converged)
}

/// The instance's `sqp` member (empty without an SQP shadow): [`sqp_solve`] on the instance the
/// IPOPT shadow `solver` is about to solve, from its start, counted in `summary`.
fn sqp_member<P: Shadow + HorizonOcp + Staged + Clone>(
    sqp: Option<&mut SqpSolver<P>>,
    solver: &Solver<P>,
    warm: bool,
    repeat: usize,
    summary: &mut Summary,
) -> String {
    let Some(sqp) = sqp else {
        return String::new();
    };
    let start = solver.point().clone();
    let (json, seconds, converged) = sqp_solve(sqp, solver.nlp(), &start, warm, repeat);
    summary.sqp.push(seconds);
    summary.sqp_failed += usize::from(!converged);
    json
}

/// The spheres and band of a case, as `paper_controller` sets them.
fn case_scene(case: Case, reference: &Reference, robot: &Robot) -> (Vec<Sphere>, (f64, f64)) {
    let spheres = if case == Case::NoObstacle {
        Vec::new()
    } else {
        vec![Sphere {
            center: reference.wrist_point(robot, 1.25) + Vector3::new(0.0, 0.0, 0.15),
            velocity: Vector3::zeros(),
            radius: 0.05,
            time: 0.0,
        }]
    };
    let band = if case == Case::ObstacleAndBand {
        (-0.228, -0.145)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    };
    (spheres, band)
}

/// Summary of one run for the table.
struct Summary {
    controller: Vec<f64>,
    shadow: Vec<f64>,
    shadow_iterations: Vec<u32>,
    failed: usize,
    /// The SQP shadow's solve times (empty without it) and its solves that did not converge.
    sqp: Vec<f64>,
    sqp_failed: usize,
}

/// Runs one closed loop with its shadow problem and writes its JSON file.
fn run(case: Case, formulation: Formulation, k: usize, out: &std::path::Path, repeat: usize) -> Summary {
    let (mut c, mut q) = paper_controller(case, formulation, k);
    let robot = c.robot().clone();
    let settings = c.settings().clone();
    let ocp = settings.ocp;
    let options = ipopt_options(&ocp);
    let problem = match Problem::new(robot.clone(), ocp) {
        Ok(p) => p,
        Err(e) => panic!("problem: {e}"),
    };
    let mut sqp = match SqpSolver::new(problem.clone(), &sqp_settings(&ocp)) {
        Ok(s) => Some(s),
        Err(e) => panic!("SQP solver: {e}"),
    };
    let mut solver = match Solver::new(problem, &options) {
        Ok(s) => s,
        Err(e) => panic!("solver: {e}"),
    };
    let (spheres, band) = case_scene(case, c.reference(), &robot);
    let cycle = settings.cycle;
    let dt = ocp.dt;
    let k_all = solver.nlp().intervals();
    let mut reference = vec![Vector3::zeros(); k_all];
    let mut previous: Option<(f64, Point)> = None;
    let mut items = Vec::new();
    let mut summary = Summary {
        controller: Vec::new(),
        shadow: Vec::new(),
        shadow_iterations: Vec::new(),
        failed: 0,
        sqp: Vec::new(),
        sqp_failed: 0,
    };
    for i in 0..(motion_seconds() / cycle).round() as usize {
        let t = i as f64 * cycle;
        let command = c.command();
        // The state the controller's solve in this step starts from (`Nmpc::splice_state`).
        let start = c.splice_state();
        let (cmd, info) = match c.step(t, &q) {
            Ok(r) => r,
            Err(e) => panic!("step: {e}"),
        };
        if info.solved {
            summary.controller.push(info.solve_seconds);
            // The shadow instance, as `Controller::solve` builds it from the command state.
            let (q0, _) = split(&command);
            let (v, a) = (split(&start.v).0, split(&start.a).0);
            let u1 = v - a * (0.5 * dt);
            let u_prev = [u1, u1 - a * dt];
            let tau = solver.nlp().stage_times().to_vec();
            for (r, tau) in reference.iter_mut().zip(&tau[1..]) {
                *r = c.reference().wrist_point(&robot, t + tau);
            }
            let set = solver
                .nlp_mut()
                .set_instance(t, &q0, &u_prev, &reference, &spheres, band)
                .and_then(|()| solver.nlp_mut().fix_first_input(&(u1 + a * dt)));
            if let Err(e) = set {
                panic!("instance: {e}");
            }
            let warm = match &previous {
                Some((t_prev, good)) => {
                    let shift = ((t - t_prev) / dt).round().max(0.0) as usize;
                    let mut target = std::mem::replace(solver.point_mut(), Point::empty());
                    solver.nlp().shift_point(good, &mut target, shift);
                    *solver.point_mut() = target;
                    true
                }
                None => {
                    let mut point = std::mem::replace(solver.point_mut(), Point::empty());
                    solver.nlp().cold_guess(c.reference(), t, &q0, &mut point);
                    *solver.point_mut() = point;
                    false
                }
            };
            let extra = sqp_member(sqp.as_mut(), &solver, warm, repeat, &mut summary);
            let e = solve_and_export(&mut solver, items.len(), warm, &spheres, repeat, &extra);
            summary.shadow.push(e.seconds);
            summary.shadow_iterations.push(e.iterations);
            if e.converged {
                previous = Some((t, solver.point().clone()));
            } else {
                summary.failed += 1;
                previous = None;
            }
            items.push(e.json);
        }
        q = cmd;
    }
    let problem = solver.nlp();
    let header = Header {
        settings: problem.settings(),
        robot: problem.robot(),
        stage_times: problem.stage_times(),
        cost_scale: problem.cost_scale(),
        variables: problem.variables(),
        rows: problem.constraint_rows(),
        orientation_weight: None,
    };
    write_file(
        out,
        "decomposed",
        case,
        formulation,
        k,
        repeat,
        &options,
        &header,
        &summary,
        &items,
    );
    summary
}

/// What the file of a run says about its OCP.
struct Header<'a> {
    settings: &'a OcpSettings,
    robot: &'a Robot,
    stage_times: &'a [f64],
    cost_scale: f64,
    variables: usize,
    rows: usize,
    orientation_weight: Option<f64>,
}

/// Writes the JSON file of one run: `[full_]<case>_<formulation>_k<k>.json`.
#[allow(clippy::too_many_arguments)]
fn write_file(
    out: &std::path::Path,
    mode: &str,
    case: Case,
    formulation: Formulation,
    k: usize,
    repeat: usize,
    options: &[(&str, OptionValue)],
    h: &Header<'_>,
    summary: &Summary,
    items: &[String],
) {
    let form = match formulation {
        Formulation::Differential => "differential",
        Formulation::Direct => "direct",
    };
    let slug = match case {
        Case::NoObstacle => "no_obstacle",
        Case::OneObstacle => "one_obstacle",
        Case::ObstacleAndBand => "obstacle_band",
    };
    let json = format!(
        "{{\"mode\":{},\"case\":{},\"case_slug\":{},\"formulation\":{},\"k\":{k},\"settings\":{},\"robot\":{},\
         \"ipopt_options\":{},\"stage_times\":{},\"cost_scale\":{},\"orientation_weight\":{},\"variables\":{},\
         \"constraint_rows\":{},\"repeat\":{repeat},\"controller_seconds\":{},\"instances\":[{}]}}",
        string(mode),
        string(case.name()),
        string(slug),
        string(form),
        settings_json(h.settings),
        robot_json(h.robot),
        options_json(options),
        arr(h.stage_times),
        num(h.cost_scale),
        h.orientation_weight.map_or("null".to_string(), num),
        h.variables,
        h.rows,
        arr(&summary.controller),
        items.join(",\n")
    );
    let prefix = if mode == "full" { "full_" } else { "" };
    let path = out.join(format!("{prefix}{slug}_{form}_k{k}.json"));
    if let Err(e) = std::fs::write(&path, json) {
        panic!("write {}: {e}", path.display());
    }
}

/// [`run`] for the full OCP: the [`nmpc_ocp::FullController`] in closed loop, a shadow
/// [`FullProblem`] set up as the controller's solve half does it.
fn run_full(case: Case, formulation: Formulation, k: usize, out: &std::path::Path, repeat: usize) -> Summary {
    let (mut c, mut q) = controller::<FullProblem>(&Setup::table3(case, ControllerMode::Full, formulation, k));
    let robot = c.robot().clone();
    let settings = c.settings().clone();
    let ocp = settings.ocp;
    let options = ipopt_options(&ocp);
    let problem = match FullProblem::new(robot.clone(), ocp) {
        Ok(p) => p,
        Err(e) => panic!("problem: {e}"),
    };
    // The SQP shadow of the full OCP only when asked for: a closed loop of it takes minutes.
    let mut sqp = if std::env::var("PEER_FULL_SQP").is_ok_and(|v| v == "1") {
        match SqpSolver::new(problem.clone(), &sqp_settings(&ocp)) {
            Ok(s) => Some(s),
            Err(e) => panic!("SQP solver: {e}"),
        }
    } else {
        None
    };
    let mut solver = match Solver::new(problem, &options) {
        Ok(s) => s,
        Err(e) => panic!("solver: {e}"),
    };
    let (spheres, band) = case_scene(case, c.reference(), &robot);
    let (cycle, dt) = (settings.cycle, ocp.dt);
    let k_all = solver.nlp().intervals();
    let mut reference = vec![(Vector3::zeros(), nalgebra::UnitQuaternion::identity()); k_all];
    let mut previous: Option<(f64, Point)> = None;
    let mut items = Vec::new();
    let mut summary = Summary {
        controller: Vec::new(),
        shadow: Vec::new(),
        shadow_iterations: Vec::new(),
        failed: 0,
        sqp: Vec::new(),
        sqp_failed: 0,
    };
    for i in 0..(motion_seconds() / cycle).round() as usize {
        let t = i as f64 * cycle;
        let q0 = c.command();
        let start = c.splice_state();
        let (cmd, info) = match c.step(t, &q) {
            Ok(r) => r,
            Err(e) => panic!("step: {e}"),
        };
        if info.solved {
            summary.controller.push(info.solve_seconds);
            let (v, a) = (start.v, start.a);
            let u1 = v - a * (0.5 * dt);
            let u_prev = [u1, u1 - a * dt];
            let tau = solver.nlp().stage_times().to_vec();
            for (r, tau) in reference.iter_mut().zip(&tau[1..]) {
                let pose = c.reference().tool_pose(&robot, t + tau);
                *r = (pose.translation.vector, pose.rotation);
            }
            let set = solver
                .nlp_mut()
                .set_instance(t, &q0, &u_prev, &reference, &spheres, band)
                .and_then(|()| solver.nlp_mut().fix_first_input(&(u1 + a * dt)));
            if let Err(e) = set {
                panic!("instance: {e}");
            }
            let mut point = std::mem::replace(solver.point_mut(), Point::empty());
            let warm = match &previous {
                Some((t_prev, good)) => {
                    let shift = ((t - t_prev) / dt).round().max(0.0) as usize;
                    solver.nlp().shift_point(good, &mut point, shift);
                    true
                }
                None => {
                    solver.nlp().cold_guess(c.reference(), t, &q0, &mut point);
                    false
                }
            };
            *solver.point_mut() = point;
            let extra = sqp_member(sqp.as_mut(), &solver, warm, repeat, &mut summary);
            let e = solve_and_export(&mut solver, items.len(), warm, &spheres, repeat, &extra);
            summary.shadow.push(e.seconds);
            summary.shadow_iterations.push(e.iterations);
            if e.converged {
                previous = Some((t, solver.point().clone()));
            } else {
                summary.failed += 1;
                previous = None;
            }
            items.push(e.json);
        }
        q = cmd;
    }
    let problem = solver.nlp();
    let header = Header {
        settings: problem.settings(),
        robot: problem.robot(),
        stage_times: problem.stage_times(),
        cost_scale: problem.cost_scale(),
        variables: problem.variables(),
        rows: problem.constraint_rows(),
        orientation_weight: Some(problem.orientation_weight()),
    };
    write_file(
        out,
        "full",
        case,
        formulation,
        k,
        repeat,
        &options,
        &header,
        &summary,
        &items,
    );
    summary
}

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let out = std::env::var_os("PEER_OUT").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/peer"),
        PathBuf::from,
    );
    if let Err(e) = std::fs::create_dir_all(&out) {
        panic!("create {}: {e}", out.display());
    }
    let repeat = std::env::var("PEER_REPEAT")
        .ok()
        .and_then(|r| r.parse::<usize>().ok())
        .unwrap_or(3)
        .max(1);
    let out = out.canonicalize().unwrap_or(out);

    let full_repeat = std::env::var("PEER_FULL_REPEAT")
        .ok()
        .and_then(|r| r.parse::<usize>().ok())
        .unwrap_or(1)
        .max(1);
    println!(
        "exporting to {} (each solve timed as the fastest of {repeat}, {full_repeat} for the full OCP)",
        out.display()
    );
    println!(
        "| OCP | case | formulation | k | solves | controller mean ± σ [ms] | controller median / p99 / max [ms] | \
         shadow mean ± σ [ms] | shadow median / p99 / max [ms] | shadow iterations median / max | failed | \
         SQP shadow median / max [ms] | SQP failed |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for mode in [ControllerMode::Decomposed, ControllerMode::Full] {
        for case in Case::ALL {
            for formulation in [Formulation::Differential, Formulation::Direct] {
                for k in [10, 20] {
                    let label = if mode == ControllerMode::Full {
                        "full"
                    } else {
                        "decomposed"
                    };
                    let name = format!("{label} {} {formulation:?} k={k}", case.name());
                    if filter.as_ref().is_some_and(|f| !name.contains(f.as_str())) {
                        continue;
                    }
                    let s = if mode == ControllerMode::Full {
                        run_full(case, formulation, k, &out, full_repeat)
                    } else {
                        run(case, formulation, k, &out, repeat)
                    };
                    let (cm, cs, cmed, c99, cmax) = stats(&s.controller);
                    let (sm, ss, smed, s99, smax) = stats(&s.shadow);
                    let mut it = s.shadow_iterations.clone();
                    it.sort_unstable();
                    let sqp = if s.sqp.is_empty() {
                        "– | –".to_string()
                    } else {
                        let (_, _, qmed, _, qmax) = stats(&s.sqp);
                        format!("{qmed:.2} / {qmax:.2} | {}", s.sqp_failed)
                    };
                    println!(
                        "| {label} | {} | {formulation:?} | {k} | {} | {cm:.2} ± {cs:.2} | {cmed:.2} / {c99:.2} / {cmax:.2} | \
                         {sm:.2} ± {ss:.2} | {smed:.2} / {s99:.2} / {smax:.2} | {} / {} | {} | {sqp} |",
                        case.name(),
                        s.shadow.len(),
                        it.get(it.len() / 2).copied().unwrap_or(0),
                        it.last().copied().unwrap_or(0),
                        s.failed
                    );
                }
            }
        }
    }
}
