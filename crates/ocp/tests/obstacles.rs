//! Closed loop with an ideal joint-position-controlled robot and obstacles (issue 4): one static
//! sphere on the path of the paper's motion, alone and with the wrist height band (10g) of the
//! paper's Section 4.3 b. Both tests run for both OCPs (`decomposed::…`, `full::…`).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nalgebra::Vector3;
use nmpc_kinematics::Robot;
use nmpc_ocp::{ControllerSettings, Nmpc, SolverKind, SqpMode, flags};

/// Radius of the obstacle, m (widened by the wrist reach, 0.25 m, to 0.30 m).
const RADIUS: f64 = 0.05;
/// The obstacle sits on the reference wrist path at this time, s (mid-motion, full speed).
const T_ON_PATH: f64 = 1.25;
/// Horizontal offset of its centre away from the robot's base axis, m: the reference passes on
/// the base side of the centre, so the detour has a preferred side, inward, where the arm can
/// reach (outward, 0.3 m further, is beyond the wrist's reach) and the height band allows it.
const OUTWARD: f64 = 0.05;
/// Wrist height band of the paper's Section 4.3 b, m.
const BAND: (f64, f64) = (-0.228, -0.145);
/// Tolerance on the recomputed clearance and on the band, m.
const GEOMETRY_TOL: f64 = 1e-6;
/// Time at which the goal must be reached, s.
const T_END: f64 = 3.5;

/// The sphere centre: the reference wrist point at [`T_ON_PATH`], moved [`OUTWARD`] radially.
fn sphere_center<O: Ocp>(c: &Nmpc<O>) -> Vector3<f64> {
    let p = c.reference().wrist_point(c.robot(), T_ON_PATH);
    let radial = Vector3::new(p.x, p.y, 0.0).normalize();
    p + radial * OUTWARD
}

struct Outcome {
    cycles: Vec<common::Cycle>,
    center: Vector3<f64>,
    q0: nalgebra::Vector6<f64>,
    robot: Robot,
    /// Smallest distance of the reference wrist path to the widened sphere, m (negative: the
    /// reference passes through it).
    reference_clearance: f64,
    /// Own clearance |wrist(q_cmd) - c| - (r + reach) per cycle, m.
    clearance: Vec<f64>,
}

fn scenario<O: Ocp>(z: f64, band: Option<(f64, f64)>) -> Outcome {
    scenario_with::<O>(deterministic(), z, band)
}

fn scenario_with<O: Ocp>(settings: ControllerSettings, z: f64, band: Option<(f64, f64)>) -> Outcome {
    let (mut c, q0) = paper_controller_of::<O>(settings, z);
    let robot = c.robot().clone();
    let center = sphere_center(&c);
    let widened = RADIUS + robot.wrist_reach();
    c.set_obstacles(0.0, &[(center, Vector3::zeros(), RADIUS)]).unwrap();
    if let Some((lo, hi)) = band {
        c.set_height_band(lo, hi).unwrap();
    }
    let reference_clearance = (0..=2000)
        .map(|i| T0 + DURATION * i as f64 / 2000.0)
        .map(|t| (c.reference().wrist_point(&robot, t) - center).norm() - widened)
        .fold(f64::INFINITY, f64::min);
    let cycles = run_ideal(&mut c, &q0, T_END, |_, _, _| {});
    let clearance = cycles
        .iter()
        .map(|k| (robot.wrist_point(&arm(&k.q)) - center).norm() - widened)
        .collect();
    Outcome {
        cycles,
        center,
        q0,
        robot,
        reference_clearance,
        clearance,
    }
}

/// The checks both scenarios share: clearance at every cycle, limits, no stop, goal reached.
fn check_common(o: &Outcome, z: f64, label: &str) -> Vec<String> {
    let limits = o.robot.limits();
    let h = deterministic().cycle;
    let commands: Vec<_> = o.cycles.iter().map(|k| k.q).collect();
    let use_ = check_limits(limits, h, &o.q0, &commands);
    let (worst_i, worst) = o
        .clearance
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let reported = o
        .cycles
        .iter()
        .map(|k| k.info.min_clearance)
        .fold(f64::INFINITY, f64::min);
    let last = o.cycles.last().unwrap();
    let (p_err, o_err) = pose_errors(&o.robot, &last.q, &goal_pose(z));
    let mut flag_counts = std::collections::BTreeMap::new();
    for k in &o.cycles {
        if k.info.flags != 0 {
            *flag_counts.entry(flag_names(k.info.flags)).or_insert(0) += 1;
        }
    }
    println!(
        "[{label}] sphere centre {:.4?}, widened radius {:.3} m",
        o.center.as_slice(),
        RADIUS + 0.25
    );
    println!(
        "[{label}] reference wrist path clearance {:.1} mm (negative: through the sphere)",
        o.reference_clearance * 1e3
    );
    println!(
        "[{label}] min clearance of the commands: recomputed {:.4} mm at t = {:.3} s, reported {:.4} mm",
        worst * 1e3,
        o.cycles[worst_i].t,
        reported * 1e3
    );
    println!(
        "[{label}] at t = {T_END} s: tool position error {:.4} mm, orientation error {:.2e}",
        p_err * 1e3,
        o_err
    );
    println!("[{label}] limit use {use_:?}");
    println!("[{label}] flags (cycles): {flag_counts:?}");
    println!("[{label}] {}", solve_stats(&o.cycles));

    // The scenario must force a real detour, or it tests nothing.
    assert!(
        o.reference_clearance < -0.1,
        "reference clearance {} m",
        o.reference_clearance
    );
    let entered: Vec<_> = o
        .cycles
        .iter()
        .zip(&o.clearance)
        .filter(|(k, d)| **d < -GEOMETRY_TOL || k.info.min_clearance < 0.0)
        .map(|(k, d)| (k.t, *d, k.info.min_clearance, flag_names(k.info.flags)))
        .take(3)
        .collect();
    let stopping: Vec<_> = o
        .cycles
        .iter()
        .filter(|k| k.info.flags & flags::STOPPING != 0)
        .map(|k| k.t)
        .take(3)
        .collect();
    let mut failures = Vec::new();
    if !entered.is_empty() {
        failures.push(format!("wrist inside the widened sphere, first cycles: {entered:?}"));
    }
    if !stopping.is_empty() {
        failures.push(format!("STOPPING at {stopping:?}"));
    }
    if let Err(e) = &use_ {
        failures.push(e.clone());
    }
    if p_err > 1e-3 {
        failures.push(format!("tool position error {p_err} m at {T_END} s"));
    }
    if o_err > 1e-3 {
        failures.push(format!("orientation error {o_err} at {T_END} s"));
    }
    failures
}

fn static_sphere_on_the_path_is_avoided<O: Ocp>() {
    let z = -0.405;
    let o = scenario::<O>(z, None);
    let failures = check_common(&o, z, "sphere");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn height_band_is_held_with_the_sphere<O: Ocp>() {
    band_and_sphere_hold::<O>(deterministic(), "band");
}

fn band_and_sphere_hold<O: Ocp>(settings: ControllerSettings, label: &str) {
    // The paper's Section 4.3 b runs the motion 40 mm lower, which puts the start wrist point
    // inside the band.
    let z = -0.445;
    let robot = Robot::staubli_tx2_90();
    let start = robot.wrist_point(&arm(&start_q(&robot, z)));
    assert!(
        (BAND.0..=BAND.1).contains(&start.z),
        "start wrist z {} outside the band",
        start.z
    );
    let o = scenario_with::<O>(settings, z, Some(BAND));
    let band_violation = |k: &common::Cycle| {
        let w = o.robot.wrist_point(&arm(&k.q)).z;
        (BAND.0 - w).max(w - BAND.1)
    };
    let (worst_t, worst) = o
        .cycles
        .iter()
        .map(|k| (k.t, band_violation(k)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    println!(
        "[{label}] start wrist z {:.4} m; max band violation {:.4} mm at t = {worst_t:.3} s (negative: inside)",
        start.z,
        worst * 1e3
    );
    let outside: Vec<_> = o
        .cycles
        .iter()
        .filter(|k| band_violation(k) > GEOMETRY_TOL)
        .map(|k| (k.t, o.robot.wrist_point(&arm(&k.q)).z, flag_names(k.info.flags)))
        .take(5)
        .collect();
    let mut failures = check_common(&o, z, label);
    if !outside.is_empty() {
        failures.push(format!("wrist outside the height band, first cycles: {outside:?}"));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

for_both_ocps!(
    static_sphere_on_the_path_is_avoided,
    height_band_is_held_with_the_sphere,
);

/// The sphere and the band with a solve every other robot cycle (control horizon 8 ms, the
/// default 10 ms grid), the real-time iteration. A plan that rides a jerk limit meets it only to
/// the solver's tolerance; before the envelope followed such a target at the limit
/// (`NEAR_MISS` in `envelope.rs`), its tracking rule threw the command off the plan at nearly
/// every splice, the solves started from the lagging differences, and the arm left the plan
/// (`docs/ocp.md`, "Re-solving every robot cycle with obstacles").
#[test]
fn band_and_sphere_hold_when_every_other_cycle_solves() {
    let mut settings = deterministic();
    settings.control_horizon = 2.0 * settings.cycle;
    settings.ocp.solver = SolverKind::Sqp;
    settings.ocp.sqp.mode = SqpMode::Rti;
    band_and_sphere_hold::<nmpc_ocp::Problem>(settings, "band, every other cycle");
}

/// Issue 17, item 1, in synchronous mode: the sphere on the path with the real 30 ms deadline.
/// Solves next to it need more than the deadline; before the fix each cut solve counted towards
/// `max_failures`, which forced cold starts, slower still: 12 solves adopted in 8 s, the arm
/// stopped for good 0.998 m from its goal (measured, same run as the 193 below). A cut solve is
/// now carried over and does not count, so the arm gets going and reaches the goal (measured: 193
/// adopted, at the goal after 2.3 s; with a 15 ms deadline after 7.2 s). Decomposed only: the full
/// OCP's solves take several times the deadline on these machines (`docs/full.md`).
#[test]
fn the_real_deadline_next_to_the_sphere_still_reaches_the_goal() {
    let settings = nmpc_ocp::ControllerSettings::default();
    assert_eq!(settings.solve_deadline, 0.030);
    let z = -0.405;
    let (mut c, q0) = paper_controller_of::<nmpc_ocp::Problem>(settings, z);
    let robot = c.robot().clone();
    let center = sphere_center(&c);
    c.set_obstacles(0.0, &[(center, Vector3::zeros(), RADIUS)]).unwrap();
    let cycles = run_ideal(&mut c, &q0, 10.0, |_, _, _| {});
    let count = |f: u32| cycles.iter().filter(|k| k.info.flags & f != 0).count();
    let adopted = cycles.iter().filter(|k| k.info.solved).count();
    let at_goal = cycles
        .iter()
        .find(|k| pose_errors(&robot, &k.q, &goal_pose(z)).0 < 1e-3)
        .map(|k| k.t);
    let (p_err, _) = pose_errors(&robot, &cycles.last().unwrap().q, &goal_pose(z));
    println!(
        "[real deadline] adopted {adopted}, DEADLINE_HIT {}, STOPPING {}, COLD {} of {} cycles; at the goal from {at_goal:?} s; final error {:.4} mm",
        count(flags::DEADLINE_HIT),
        count(flags::STOPPING),
        count(flags::COLD_START),
        cycles.len(),
        p_err * 1e3
    );
    let commands: Vec<_> = cycles.iter().map(|k| k.q).collect();
    check_limits(robot.limits(), deterministic().cycle, &q0, &commands).unwrap();
    let clearance = cycles
        .iter()
        .map(|k| (robot.wrist_point(&arm(&k.q)) - center).norm() - (RADIUS + robot.wrist_reach()))
        .fold(f64::INFINITY, f64::min);
    assert!(
        clearance >= -GEOMETRY_TOL,
        "the wrist entered the sphere: {clearance} m"
    );
    assert!(p_err < 1e-3, "final error {p_err} m");
}
