//! Closed loop with an ideal joint-position-controlled robot (measured = commanded): the paper's
//! motion of Section 4.2 without obstacles, tracked by the one controller over either OCP (the
//! decomposed and the full 6-DOF one), in both formulations.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nmpc_ocp::{Formulation, FullProblem, Problem, flags};

fn run<O: Ocp>(formulation: Formulation) {
    let mut settings = deterministic();
    settings.ocp.formulation = formulation;
    let (mut c, q0) = paper_controller_of::<O>(settings, -0.405);
    let robot = c.robot().clone();
    let h = c.settings().cycle;
    let cycles = run_ideal(&mut c, &q0, 2.5, |_, _, _| {});
    let label = format!("{} ({formulation:?})", O::NAME);
    let during = cycles
        .iter()
        .filter(|c| (0.5..=2.0).contains(&c.t))
        .map(|c| c.info.position_error)
        .fold(0.0, f64::max);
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

#[test]
fn paper_motion_is_tracked_by_the_full_system_paper_formulation() {
    run::<FullProblem>(Formulation::Differential);
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_direct_formulation() {
    run::<FullProblem>(Formulation::Direct);
}
