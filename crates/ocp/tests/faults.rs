//! Closed loop with an ideal joint-position-controlled robot under faults (issue 4, failure
//! handling): a sphere that appears around the wrist, non-finite measurements, and a wall-clock
//! deadline no solve can meet. In every case the controller must not panic, and the command
//! stream the robot executes must stay within every joint limit. Every test runs for both OCPs
//! (`decomposed::…`, `full::…`).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nalgebra::{Vector3, Vector6};
use nmpc_ocp::{Budget, CommandState, ControllerSettings, CycleController, Error, flags};
use nmpc_planner::Planner;

const Z: f64 = -0.405;
const T_END: f64 = 3.5;

/// Time of the spawned sphere, s, and its radius, m (widened by 0.25 m to 0.35 m).
const T_SPAWN: f64 = 1.0;
const SPAWN_RADIUS: f64 = 0.1;
/// How long after the spawn the wrist must have gained clearance, s.
const T_ESCAPE: f64 = 0.5;

fn sphere_spawned_around_the_wrist_is_left_or_the_arm_stops<O: Ocp>() {
    let (mut c, q0) = paper_controller_of::<O>(deterministic(), Z);
    let robot = c.robot().clone();
    let widened = SPAWN_RADIUS + robot.wrist_reach();
    let h = c.settings().cycle;
    let mut center = None;
    let cycles = run_ideal(&mut c, &q0, T_END, |c, t, _| {
        if center.is_none() && t >= T_SPAWN - 1e-9 {
            let p = c.robot().wrist_point(&arm(&c.command()));
            c.set_obstacles(t, &[(p, Vector3::zeros(), SPAWN_RADIUS)]).unwrap();
            center = Some(p);
        }
    });
    let center = center.unwrap();
    let clearance = |k: &Cycle| (robot.wrist_point(&arm(&k.q)) - center).norm() - widened;
    let after: Vec<&Cycle> = cycles.iter().filter(|k| k.t > T_SPAWN + 1e-9).collect();
    let at_spawn = clearance(after[0]);
    let later = after
        .iter()
        .find(|k| k.t >= T_SPAWN + T_ESCAPE - 1e-9)
        .map(|k| clearance(k))
        .unwrap();
    let soft = after
        .iter()
        .filter(|k| k.info.flags & flags::SOFT_CONSTRAINT != 0)
        .count();
    let stopping = after.iter().filter(|k| k.info.flags & flags::STOPPING != 0).count();
    let commands: Vec<_> = cycles.iter().map(|k| k.q).collect();
    let use_ = check_limits(robot.limits(), h, &q0, &commands);
    let reported_vs_own = after
        .iter()
        .map(|k| (k.info.min_clearance - clearance(k)).abs())
        .fold(0.0, f64::max);
    let (p_err, o_err) = pose_errors(&robot, &cycles.last().unwrap().q, &goal_pose(Z));
    let mut flag_counts = std::collections::BTreeMap::new();
    for k in &after {
        *flag_counts.entry(flag_names(k.info.flags)).or_insert(0) += 1;
    }
    println!(
        "[spawn] centre {:.4?} at t = {T_SPAWN} s, widened radius {widened:.3} m",
        center.as_slice()
    );
    println!(
        "[spawn] clearance at spawn {:.2} mm, {T_ESCAPE} s later {:.2} mm, min after spawn {:.2} mm",
        at_spawn * 1e3,
        later * 1e3,
        after.iter().map(|k| clearance(k)).fold(f64::INFINITY, f64::min) * 1e3
    );
    println!(
        "[spawn] SOFT cycles {soft}, STOPPING cycles {stopping}, |reported - own clearance| max {reported_vs_own:.2e} m"
    );
    println!(
        "[spawn] at t = {T_END} s: tool position error {:.3} mm, orientation error {:.2e}",
        p_err * 1e3,
        o_err
    );
    println!("[spawn] limit use {use_:?}");
    println!("[spawn] flags after the spawn (cycles): {flag_counts:?}");

    assert!(
        at_spawn < 0.0,
        "the sphere must contain the wrist at the spawn: {at_spawn} m"
    );
    assert!(use_.is_ok(), "{use_:?}");
    assert!(soft > 0, "SOFT_CONSTRAINT never reported after the spawn");
    assert!(reported_vs_own <= 1e-9, "reported clearance off by {reported_vs_own} m");
    assert!(
        later > at_spawn || stopping > 0,
        "the wrist neither moved away (clearance {at_spawn} m -> {later} m) nor stopped"
    );
}

/// Feeds a non-finite measurement at each of `faults` (time, value) and returns the stream the
/// robot executes (the previous command held in a faulty cycle) and the controller's own stream.
fn run_with_bad_measurements<O: Ocp>(faults: &[(f64, f64)], label: &str) {
    let (mut c, q0) = paper_controller_of::<O>(deterministic(), Z);
    let robot = c.robot().clone();
    let h = c.settings().cycle;
    let n = (T_END / h).round() as usize;
    let mut q = q0;
    let mut executed = Vec::with_capacity(n);
    let mut emitted = Vec::with_capacity(n);
    let mut rejected = 0;
    for i in 0..n {
        let t = i as f64 * h;
        let fault = faults.iter().find(|(tf, _)| (tf - t).abs() < 0.5 * h);
        let measured = match fault {
            Some((_, bad)) => {
                let mut m = q;
                m[1] = *bad;
                m
            }
            None => q,
        };
        match c.step(t, &measured) {
            Ok((cmd, _)) => {
                assert!(fault.is_none(), "t = {t}: a non-finite measurement was accepted");
                q = cmd;
                emitted.push(cmd);
            }
            Err(e) => {
                assert!(fault.is_some(), "t = {t}: valid step failed: {e}");
                assert!(matches!(e, Error::NotFinite { .. }), "t = {t}: {e:?}");
                assert_eq!(c.command(), q, "t = {t}: the error changed the command state");
                rejected += 1;
                // The robot holds the previous command.
            }
        }
        executed.push(q);
    }
    let speed_at_fault: Vec<f64> = faults
        .iter()
        .map(|(tf, _)| {
            let i = (tf / h).round() as usize;
            let a = if i >= 2 { executed[i - 2] } else { q0 };
            let b = if i >= 1 { executed[i - 1] } else { q0 };
            ((b - a) / h).amax()
        })
        .collect();
    let own = check_limits(robot.limits(), h, &q0, &emitted);
    let robot_side = check_limits(robot.limits(), h, &q0, &executed);
    let (p_err, o_err) = pose_errors(&robot, &q, &goal_pose(Z));
    println!("[{label}] {rejected} measurements rejected; joint speed before each fault {speed_at_fault:.3?} rad/s");
    println!("[{label}] controller stream (faulty cycles skipped): {own:?}");
    println!("[{label}] executed stream (previous command held): {robot_side:?}");
    println!(
        "[{label}] at t = {T_END} s: tool position error {:.4} mm, orientation error {:.2e}",
        p_err * 1e3,
        o_err
    );
    assert_eq!(rejected, faults.len());
    let mut failures = Vec::new();
    if let Err(e) = own {
        failures.push(format!("controller stream: {e}"));
    }
    // Holding a command while the arm moves is itself a velocity step of v / h, which no later
    // command can undo: the executed stream can keep the limits only when the arm is at rest at
    // the fault. Mid-motion the controller's own stream must keep them, and it must recover.
    // (docs/ocp.md, "Invalid input"; the C API's hold-or-extrapolate rule is issue 5's.)
    let at_rest = speed_at_fault.iter().all(|v| *v < 1e-9);
    if let (Err(e), true) = (robot_side, at_rest) {
        failures.push(format!("executed stream: {e}"));
    }
    if p_err > 1e-3 {
        failures.push(format!("tool position error {p_err} m at {T_END} s"));
    }
    if o_err > 1e-3 {
        failures.push(format!("orientation error {o_err} at {T_END} s"));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn non_finite_measurement_at_rest_is_rejected<O: Ocp>() {
    run_with_bad_measurements::<O>(&[(0.2, f64::NAN), (0.3, f64::INFINITY)], "bad input at rest");
}

fn non_finite_measurement_mid_motion_is_rejected<O: Ocp>() {
    run_with_bad_measurements::<O>(&[(1.0, f64::NAN), (1.5, f64::NEG_INFINITY)], "bad input mid-motion");
}

fn impossible_deadline_stops_within_the_limits<O: Ocp>() {
    let settings = ControllerSettings {
        solve_deadline: 1e-6,
        ..ControllerSettings::default()
    };
    let (mut c, q0) = paper_controller_of::<O>(settings, Z);
    let robot = c.robot().clone();
    let h = c.settings().cycle;
    let cycles = run_ideal(&mut c, &q0, T_END, |_, _, _| {});
    let commands: Vec<Vector6<f64>> = cycles.iter().map(|k| k.q).collect();
    let use_ = check_limits(robot.limits(), h, &q0, &commands);
    let count = |f: u32| cycles.iter().filter(|k| k.info.flags & f != 0).count();
    let adopted = cycles.iter().filter(|k| k.info.solved).count();
    let tail = &commands[commands.len() - 50..];
    let tail_spread = tail.iter().map(|q| (q - tail[0]).amax()).fold(0.0, f64::max);
    let travelled = commands.iter().map(|q| (q - q0).amax()).fold(0.0, f64::max);
    println!(
        "[deadline] adopted solves {adopted}; cycles with FALLBACK {}, DEADLINE_HIT {}, STOPPING {} of {}",
        count(flags::FALLBACK),
        count(flags::DEADLINE_HIT),
        count(flags::STOPPING),
        cycles.len()
    );
    println!(
        "[deadline] largest excursion from q0 {travelled:.3e} rad; spread of the last 50 commands {tail_spread:.1e} rad"
    );
    println!("[deadline] limit use {use_:?}");
    assert!(use_.is_ok(), "{use_:?}");
    assert!(count(flags::DEADLINE_HIT) > 0, "DEADLINE_HIT never reported");
    assert!(count(flags::STOPPING) > 0, "STOPPING never reported");
    // FALLBACK means "from an older solution"; with no solve ever adopted there is none.
    if adopted > 0 {
        assert!(
            count(flags::FALLBACK) > 0,
            "solves were adopted but FALLBACK never reported"
        );
    }
    assert!(
        tail.iter().all(|q| q == &tail[0]),
        "not at rest: last 50 commands spread {tail_spread} rad"
    );
}

fn a_miss_mid_motion_resumes_to_the_goal_after_a_re_plan_from_rest<O: Ocp>() {
    // The two halves, as the C API's background mode runs them: no solve from 1.0 s to 1.8 s (a
    // stalled solver thread), so the plan runs out and the arm stops; at rest, the goal is
    // planned again from there, and the motion resumes without a second stop.
    let (mut solver, q0) = paper_controller_of::<O>(deterministic(), Z);
    let robot = solver.robot().clone();
    let settings = solver.settings().clone();
    let planner = Planner::new(robot.clone(), settings.planner).unwrap();
    let mut cycle = CycleController::new(robot.clone(), settings.clone(), &q0, O::WRIST).unwrap();
    let goal = goal_pose(Z);
    cycle.reset(0.0, &q0).unwrap();
    solver.reset(0.0, &q0).unwrap();
    solver.set_goal(&goal, T0, Some(DURATION)).unwrap();
    cycle.stage(solver.setup().clone());
    let mut plan = solver.empty_plan();
    let h = settings.cycle;
    let (mut q, mut commands) = (q0, Vec::new());
    let (mut stops, mut stopping, mut replanned) = (0, false, false);
    for i in 0..(T_END / h) as usize {
        let t = i as f64 * h;
        let state = CommandState { t, ..cycle.state() };
        let stopped = state.plan == 0 && !state.covered && state.is_at_rest();
        if stopped && let Some(reference) = cycle.setup().replanned_from_rest(&planner, &state) {
            let mut setup = cycle.newest_setup().clone();
            setup.reference = reference;
            setup.epoch += 1;
            solver.install(setup.clone());
            solver.forget();
            cycle.stage(setup);
            replanned = true;
        }
        let stalled = (1.0..1.8).contains(&t);
        if !stalled && (i % 10 == 0 || stopped) {
            solver.solve_from(&state, &mut plan, Budget::Deadline);
        }
        let (cmd, info) = cycle.step(t, &q, Some(&plan)).unwrap();
        let now_stopping = info.flags & flags::STOPPING != 0;
        stops += usize::from(now_stopping && !stopping);
        stopping = now_stopping;
        q = cmd;
        commands.push(cmd);
    }
    let (position, _) = pose_errors(&robot, &q, &goal);
    println!(
        "[miss] {stops} stop(s), re-planned {replanned}, final error {:.4} mm",
        position * 1e3
    );
    assert!(replanned, "the goal was planned again from rest");
    assert_eq!(stops, 1, "one stop, then the motion resumed");
    assert!(position < 1e-3, "final error {position} m");
    check_limits(robot.limits(), h, &q0, &commands).unwrap();
}

/// Finite inputs far outside any robot cell. The C ABI's fuzzer (CI of `4e0a3b7`, 2026-12-22)
/// found that a height band from 3.5e154 m to 2.6e182 m was accepted, and that the next solve
/// crashed IPOPT 3.11.9 with a segmentation fault in `TNLPAdapter::FinalizeSolution`. A band
/// edge, an obstacle's centre or radius beyond `MAX_GEOMETRY` (m), or its speed beyond it (m/s),
/// is refused with nothing changed, and the controller goes on solving within the limits.
fn absurd_finite_geometry_is_refused<O: Ocp>() {
    let (mut c, q0) = paper_controller_of::<O>(ControllerSettings::default(), Z);
    let big = 2.0 * nmpc_ocp::MAX_GEOMETRY;
    for (lo, hi) in [
        (3.506_353_917_229_808e154, 2.584_442_034_322_347_4e182),
        (-0.3, big),
        (-big, f64::INFINITY),
    ] {
        let e = c.set_height_band(lo, hi);
        assert!(matches!(e, Err(Error::OutOfRange { .. })), "band [{lo}, {hi}]: {e:?}");
    }
    let sphere = |center: Vector3<f64>, velocity: Vector3<f64>, radius: f64| (center, velocity, radius);
    for (center, velocity, radius) in [
        sphere(Vector3::new(big, 0.0, 0.0), Vector3::zeros(), 0.1),
        sphere(Vector3::new(0.5, 0.0, 0.0), Vector3::new(0.0, 0.0, -big), 0.1),
        sphere(Vector3::new(0.5, 0.0, 0.0), Vector3::zeros(), big),
        sphere(Vector3::new(1e200, 0.0, 0.0), Vector3::new(1e300, 0.0, 0.0), 1e150),
    ] {
        let e = c.set_obstacles(0.0, &[(center, velocity, radius)]);
        assert!(
            matches!(e, Err(Error::OutOfRange { .. })),
            "sphere {center:?} {velocity:?} {radius}: {e:?}"
        );
    }
    // Large but meaningful values are still taken.
    c.set_height_band(-nmpc_ocp::MAX_GEOMETRY, nmpc_ocp::MAX_GEOMETRY)
        .unwrap();
    let robot = c.robot().clone();
    let h = c.settings().cycle;
    let cycles = run_ideal(&mut c, &q0, 0.6, |_, _, _| {});
    let commands: Vec<Vector6<f64>> = cycles.iter().map(|k| k.q).collect();
    check_limits(robot.limits(), h, &q0, &commands).unwrap();
    assert!(cycles.iter().any(|k| k.info.solved), "no solve adopted");
}

for_both_ocps!(
    sphere_spawned_around_the_wrist_is_left_or_the_arm_stops,
    non_finite_measurement_at_rest_is_rejected,
    non_finite_measurement_mid_motion_is_rejected,
    impossible_deadline_stops_within_the_limits,
    a_miss_mid_motion_resumes_to_the_goal_after_a_re_plan_from_rest,
    absurd_finite_geometry_is_refused,
);
