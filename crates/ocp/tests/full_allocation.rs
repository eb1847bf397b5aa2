//! No heap allocation of ours per solve for the full 6-DOF NMPC: after warm-up,
//! [`nmpc_ocp::FullController::step`] makes no Rust heap allocation, also in the cycles that solve
//! the full OCP, in both formulations. As in `tests/allocation.rs`, a counting global allocator
//! sees every Rust allocation; IPOPT's and MUMPS' own (C++/Fortran) allocations are not ours and
//! not counted.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;
#[path = "common/counting.rs"]
mod counting;

use common::*;
use nalgebra::Vector3;
use nmpc_kinematics::Robot;
use nmpc_ocp::{Formulation, FullController};

/// The paper's motion with one sphere near the path (slack rows in the OCP), 2 s: warm-up for
/// 0.2 s, then every step counted.
fn run(formulation: Formulation) {
    counting::assert_counter_works();

    let robot = Robot::staubli_tx2_90();
    let z = -0.405;
    let q0 = start_q(&robot, z);
    let mut settings = deterministic();
    settings.ocp.formulation = formulation;
    let mut c = FullController::new(robot.clone(), settings, &q0).unwrap();
    c.set_goal(&goal_pose(z), T0, Some(DURATION)).unwrap();
    let p = c.reference().wrist_point(&robot, 1.25);
    let center = p + Vector3::new(p.x, p.y, 0.0).normalize() * 0.05;
    c.set_obstacles(0.0, &[(center, Vector3::zeros(), 0.05)]).unwrap();
    let h = c.settings().cycle;
    let mut q = q0;
    let (mut solves, mut steps) = (0, 0);
    for i in 0..(2.0 / h) as usize {
        let t = i as f64 * h;
        // Warm-up: the first solves size IPOPT's point and the adopted solution.
        let measure = t > 0.2;
        let ((cmd, info), during) = counting::counting(|| c.step(t, &q).unwrap());
        q = cmd;
        if measure {
            steps += 1;
            solves += usize::from(info.solved);
            assert_eq!(
                during, 0,
                "{formulation:?}: step at t = {t:.3} s (solved: {}) allocated {during} times",
                info.solved
            );
        }
    }
    println!("{formulation:?}: {steps} steps measured, {solves} of them with an adopted solve: 0 Rust allocations");
    assert!(solves > 40, "{formulation:?}: only {solves} solves measured");
}

#[test]
fn full_paper_formulation_steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run(Formulation::Differential);
}

#[test]
fn full_direct_formulation_steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run(Formulation::Direct);
}
