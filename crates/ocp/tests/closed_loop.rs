//! Closed loop with an ideal joint-position-controlled robot (measured = commanded): the paper's
//! motion of Section 4.2 without obstacles, tracked by the one controller over either OCP (the
//! decomposed and the full 6-DOF one), in both formulations.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nalgebra::Vector6;
use nmpc_kinematics::Robot;
use nmpc_ocp::{Formulation, FullProblem, Nmpc, Problem, SolverKind, SqpMode, flags};

/// The largest tool position error while the paper's motion runs (0.5–2 s), m.
fn error_during_motion(cycles: &[Cycle]) -> f64 {
    cycles
        .iter()
        .filter(|c| (0.5..=2.0).contains(&c.t))
        .map(|c| c.info.position_error)
        .fold(0.0, f64::max)
}

fn run<O: Ocp>(formulation: Formulation) {
    let mut settings = deterministic();
    settings.ocp.formulation = formulation;
    let (mut c, q0) = paper_controller_of::<O>(settings, -0.405);
    let robot = c.robot().clone();
    let h = c.settings().cycle;
    let cycles = run_ideal(&mut c, &q0, 2.5, |_, _, _| {});
    let label = format!("{} ({formulation:?})", O::NAME);
    let during = error_during_motion(&cycles);
    let last = cycles[cycles.len() - 1].info;
    println!("{label}: {}", solve_stats(&cycles));
    println!(
        "{label}: max error during {:.3} mm, final {:.4} mm, orientation {:.2e}",
        during * 1e3,
        last.position_error * 1e3,
        last.orientation_error
    );
    // Nothing but the first, cold solve may raise a flag; the envelope may smooth the joins
    // between solutions (LIMITED), which is what it is for.
    let limited = cycles.iter().filter(|c| c.info.flags & flags::LIMITED != 0).count();
    println!("{label}: envelope limited {limited} of {} cycles", cycles.len());
    let bad: Vec<_> = cycles[1..]
        .iter()
        .filter(|c| c.info.flags & !flags::LIMITED != 0)
        .take(5)
        .map(|c| format!("t = {:.3}: {}", c.t, flag_names(c.info.flags)))
        .collect();
    assert!(bad.is_empty(), "{label}: {bad:?}");
    let commands: Vec<_> = cycles.iter().map(|c| c.q).collect();
    let use_ = check_limits(robot.limits(), h, &q0, &commands).unwrap();
    println!("{label}: limit use {use_:?}");
    assert!(during <= 5e-3, "{label}: tracking error {during} m");
    assert!(
        last.position_error <= 1e-4,
        "{label}: final error {} m",
        last.position_error
    );
    assert!(
        last.orientation_error <= 1e-3,
        "{label}: final orientation error {}",
        last.orientation_error
    );
}

#[test]
fn paper_motion_is_tracked_by_the_decomposed_controller() {
    run::<Problem>(Formulation::Differential);
}

#[test]
fn paper_motion_is_tracked_by_the_decomposed_controller_direct_formulation() {
    run::<Problem>(Formulation::Direct);
}

/// A solve every robot cycle (control horizon = cycle = `dt` = 4 ms, 25 fine intervals), with the
/// SQP's real-time iteration. Each solve fixes its first input to continue the command; before
/// `CycleController::splice_state` it continued the command stream's backward differences, which
/// lag the motion by a cycle in the acceleration, so every solve gave back what the last cycle
/// gained: the arm stayed within 2 mrad of its start and 1.01 m off the path (measured,
/// `docs/ocp.md`, "Re-solving every robot cycle").
#[test]
fn paper_motion_is_tracked_when_every_cycle_solves() {
    let mut settings = deterministic();
    settings.control_horizon = settings.cycle;
    settings.ocp.dt = settings.cycle;
    settings.ocp.intervals = 25;
    settings.ocp.solver = SolverKind::Sqp;
    settings.ocp.sqp.mode = SqpMode::Rti;
    let (mut c, q0) = paper_controller_of::<Problem>(settings, -0.405);
    let robot = c.robot().clone();
    let h = c.settings().cycle;
    let cycles = run_ideal(&mut c, &q0, 2.5, |_, _, _| {});
    let solves = cycles.iter().filter(|c| c.info.solved).count();
    let during = error_during_motion(&cycles);
    let last = cycles[cycles.len() - 1].info;
    println!(
        "every cycle: {solves} solves in {} cycles, max error during {:.3} mm, final {:.4} mm",
        cycles.len(),
        during * 1e3,
        last.position_error * 1e3
    );
    assert!(solves + 1 >= cycles.len(), "{solves} solves in {} cycles", cycles.len());
    let commands: Vec<_> = cycles.iter().map(|c| c.q).collect();
    check_limits(robot.limits(), h, &q0, &commands).unwrap();
    assert!(during <= 5e-3, "tracking error {during} m");
    assert!(last.position_error <= 1e-4, "final error {} m", last.position_error);
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_paper_formulation() {
    run::<FullProblem>(Formulation::Differential);
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_direct_formulation() {
    run::<FullProblem>(Formulation::Direct);
}

/// The calls of a cell's cycle jitter; the commands still go out one per robot cycle. Called up
/// to ±20 % of a cycle off its slot, the controller gives the very command stream of the calls
/// on the grid (issue 17: read at the jittered times, the plan gave the envelope a stream with
/// the jitter's acceleration and jerk in it; cut there, the arm hovered 5-12 mm off a goal for
/// seconds, in `ci/soak.sh`). A call more than half a cycle off starts the grid again.
fn jittered_calls_give_the_commands_of_the_grid<O: Ocp>() {
    let (mut grid, q0) = paper_controller_of::<O>(deterministic(), -0.405);
    let on_grid = run_ideal(&mut grid, &q0, 2.2, |_, _, _| {});
    let (mut c, _) = paper_controller_of::<O>(deterministic(), -0.405);
    let h = c.settings().cycle;
    let mut q = q0;
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    for (i, expected) in on_grid.iter().enumerate() {
        // xorshift: a jitter in [-0.2, 0.2) cycles.
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let jitter = ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4;
        let t = (i as f64 + if i == 0 { 0.0 } else { jitter }) * h;
        let (cmd, info) = c.step(t, &q).unwrap();
        assert!(
            (cmd - expected.q).amax() <= 1e-12,
            "{}: cycle {i} (called {jitter:+.2} cycles off): the command differs by {:.3e} rad",
            O::NAME,
            (cmd - expected.q).amax()
        );
        assert_eq!(info.flags, expected.info.flags, "{}: cycle {i}", O::NAME);
        q = cmd;
    }
    // A call 0.6 cycles late is a new grid: its command is for its own time plus a cycle.
    let state = c.state();
    let (cmd, _) = c.step(state.t + 0.6 * h, &q).unwrap();
    let slot = c.state().t;
    assert!((slot - (state.t + 1.6 * h)).abs() <= 1e-12, "{}: slot {slot}", O::NAME);
    assert!(cmd.iter().all(|x| x.is_finite()));
}

for_both_ocps!(jittered_calls_give_the_commands_of_the_grid);

/// The goal the 10⁶-cycle background soak missed (issue 17; `ci/soak.c` seed 1, cycle 862,050):
/// a turn of the wrist in the shortest time within the limits. With eq. (13) evaluated at the
/// envelope's output, `q4` and `q6` swung ±0.2 rad at their acceleration limits for the whole
/// 8 s window and the tool ended 15 mm off (reproduced deterministically); with eq. (13) on its
/// own state (`orientation.rs`) the wrist settles.
#[test]
fn wrist_settles_after_the_soak_goal_of_issue_17() {
    let robot = Robot::staubli_tx2_90();
    let q0 = Vector6::new(-1.175312, -0.188282, 1.306421, 0.476262, 0.738365, 0.941044);
    let q_goal = Vector6::new(-0.753045, -0.315451, 1.636667, -0.439541, 0.566523, -0.836463);
    let goal = robot.forward(&q_goal);
    let mut c = Nmpc::<Problem>::new(robot.clone(), deterministic(), &q0).unwrap();
    c.set_goal(&goal, 0.0, None).unwrap();
    let cycles = run_ideal(&mut c, &q0, 8.0, |_, _, _| {});
    let last = cycles[cycles.len() - 1];
    let (position, orientation) = pose_errors(&robot, &last.q, &goal);
    let swinging = cycles[cycles.len() - 250..]
        .windows(2)
        .map(|w| (w[1].q - w[0].q).amax() / c.settings().cycle)
        .fold(0.0, f64::max);
    println!(
        "after 8 s: {:.4} mm, {orientation:.2e} rad, fastest joint in the last second {swinging:.2e} rad/s",
        position * 1e3
    );
    assert!(
        position < 1e-4 && orientation < 1e-3,
        "{position} m, {orientation} rad off"
    );
    assert!(swinging < 1e-3, "still moving at {swinging} rad/s");
}
