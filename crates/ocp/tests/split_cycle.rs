//! The controller split (issue 5): the cycle half run on its own, fed by plans that the solve
//! half makes elsewhere, as the C API's background mode does. After warm-up,
//! [`nmpc_ocp::CycleController::step`] makes no Rust heap allocation, also in the cycles that
//! adopt a plan and that stop after the plans run out; and the cycle half alone, fed every
//! control horizon, reaches the paper's goal like the synchronous controller. For both OCPs.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;
#[path = "common/counting.rs"]
mod counting;

use common::*;
use nmpc_ocp::{Budget, CycleController, FullProblem, Problem};

#[test]
fn the_cycle_half_makes_no_rust_allocation_and_reaches_the_goal() {
    run::<Problem>();
}

#[test]
fn the_cycle_half_of_the_full_controller_makes_no_rust_allocation_and_reaches_the_goal() {
    run::<FullProblem>();
}

fn run<O: Ocp>() {
    counting::assert_counter_works();

    // The solve half: a synchronous controller used only through solve_from.
    let (mut solver, q0) = paper_controller_of::<O>(deterministic(), -0.405);
    let robot = solver.robot().clone();
    let settings = solver.settings().clone();
    let mut cycle = CycleController::new(robot.clone(), settings.clone(), &q0, O::WRIST).unwrap();
    let goal = goal_pose(-0.405);
    cycle.reset(0.0, &q0).unwrap();
    solver.reset(0.0, &q0).unwrap();
    solver.set_goal(&goal, 0.5, Some(1.5)).unwrap();
    // Hand the cycle half the same set-up (the epoch the solves are stamped with).
    cycle.stage(solver.setup().clone());
    let mut plan = solver.empty_plan();
    let h = settings.cycle;
    let mut q = q0;
    let (mut adopted, mut counted, mut stopping) = (0, 0, 0);
    for i in 0..(3.0 / h) as usize {
        let t = i as f64 * h;
        // The solve half every control horizon from the cycle half's state; none after 2.6 s,
        // so that the last plan runs out and the cycle half stops the arm.
        if i % 10 == 0 && t < 2.6 {
            let state = cycle.state();
            let (ok, _) = solver.solve_from(&state, &mut plan, Budget::Deadline);
            assert!(ok, "{}: solve at {t} s", O::NAME);
        }
        let measure = t > 0.2;
        let ((cmd, info), during) = counting::counting(|| cycle.step(t, &q, Some(&plan)).unwrap());
        q = cmd;
        if measure {
            counted += 1;
            adopted += usize::from(info.solved);
            stopping += usize::from(info.flags & nmpc_ocp::flags::STOPPING != 0);
            assert_eq!(
                during, 0,
                "step at t = {t:.3} s (adopted: {}) allocated {during} times",
                info.solved
            );
        }
        if t < 2.5 {
            assert!(
                info.flags & nmpc_ocp::flags::STOPPING == 0,
                "no miss while fed, t = {t}"
            );
        }
    }
    let (position, _) = pose_errors(&robot, &q, &goal);
    println!(
        "{}: {counted} steps measured, {adopted} adopted plans, {stopping} stopping: 0 Rust allocations; \
         final error {:.4} mm",
        O::NAME,
        position * 1e3
    );
    assert!(adopted > 50, "only {adopted} plans adopted");
    assert!(stopping > 0, "the last plan ran out");
    assert!(position < 1e-3, "final error {position} m");
}
