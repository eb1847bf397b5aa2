//! Closed loop of the full 6-DOF NMPC (both formulations) with an ideal joint-position-controlled
//! robot (measured = commanded): the paper's motion of Section 4.2 without obstacles, run through
//! [`AnyController`], the simulator's switch.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::{DURATION, T0, check_limits, deterministic, flag_names, goal_pose, start_q};
use nalgebra::Vector6;
use nmpc_kinematics::Robot;
use nmpc_ocp::{AnyController, ControllerMode, Formulation, StepInfo, flags};

fn run(formulation: Formulation) {
    let robot = Robot::staubli_tx2_90();
    let z = -0.405;
    let q0 = start_q(&robot, z);
    let mut settings = deterministic();
    settings.ocp.formulation = formulation;
    let mut c = AnyController::new(ControllerMode::Full, robot.clone(), settings, &q0).unwrap();
    c.set_goal(&goal_pose(z), T0, Some(DURATION)).unwrap();
    let h = c.settings().cycle;
    let mut q = q0;
    let mut cycles: Vec<(f64, Vector6<f64>, StepInfo)> = Vec::new();
    for i in 0..(2.5 / h).round() as usize {
        let t = i as f64 * h;
        let (cmd, info) = c.step(t, &q).unwrap();
        q = cmd;
        cycles.push((t + h, cmd, info));
    }
    let during = cycles
        .iter()
        .filter(|c| (0.5..=2.0).contains(&c.0))
        .map(|c| c.2.position_error)
        .fold(0.0, f64::max);
    let last = cycles[cycles.len() - 1].2;
    let solves: Vec<_> = cycles.iter().filter(|c| c.2.solved).map(|c| c.2).collect();
    let mut ms: Vec<f64> = solves.iter().map(|s| s.solve_seconds * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    println!(
        "{formulation:?}: {} solves, median {:.1} ms, max {:.1} ms; error during {:.3} mm, final {:.4} mm, orientation {:.2e}",
        ms.len(),
        ms[ms.len() / 2],
        ms[ms.len() - 1],
        during * 1e3,
        last.position_error * 1e3,
        last.orientation_error
    );
    let bad: Vec<_> = cycles[1..]
        .iter()
        .filter(|c| c.2.flags & !flags::LIMITED != 0)
        .take(5)
        .map(|c| format!("t = {:.3}: {}", c.0, flag_names(c.2.flags)))
        .collect();
    assert!(bad.is_empty(), "{bad:?}");
    let commands: Vec<_> = cycles.iter().map(|c| c.1).collect();
    let use_ = check_limits(robot.limits(), h, &q0, &commands).unwrap();
    println!("limit use {use_:?}");
    assert!(during <= 5e-3, "tracking error {during} m");
    assert!(last.position_error <= 1e-4, "final error {} m", last.position_error);
    assert!(
        last.orientation_error <= 1e-3,
        "final orientation error {}",
        last.orientation_error
    );
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_paper_formulation() {
    run(Formulation::Differential);
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_direct_formulation() {
    run(Formulation::Direct);
}
