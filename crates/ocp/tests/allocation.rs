//! No heap allocation of ours per solve (issue 4): after warm-up, [`nmpc_ocp::Nmpc::step`] makes
//! no Rust heap allocation, also in the cycles that solve the OCP, for the decomposed and the
//! full OCP in both formulations. A counting global allocator sees every Rust allocation;
//! IPOPT's and MUMPS' own (C++/Fortran) allocations are not ours and not counted (the C API's
//! `examples/c/rt_step.c` counts those for `step()` in background mode). The SQP backend
//! (`[ocp] solver = "sqp"`) is checked the same way: its QP memory is sized by the first solve.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;
#[path = "common/counting.rs"]
mod counting;

use common::*;
use nalgebra::Vector3;
use nmpc_ocp::{Backend, Formulation, FullProblem, Nmpc, Problem, SolverKind, SqpHessian, SqpMode};

/// The paper's motion with one sphere near the path (slack rows in the OCP): warm-up for 0.2 s,
/// then every step counted until `until`.
fn run<O: Ocp>(formulation: Formulation, until: f64, min_solves: usize) {
    run_with::<O>(SolverKind::Ipopt, formulation, until, min_solves);
}

fn run_with<O: Ocp>(solver: SolverKind, formulation: Formulation, until: f64, min_solves: usize) {
    run_hessian::<O>(solver, SqpHessian::Exact, formulation, until, min_solves);
}

/// As [`run_with`] with the SQP's `hessian`; returns how many QPs were solved with a projected
/// Hessian during the counted steps (`SqpSolver::projected_qps`).
fn run_hessian<O: Ocp>(
    solver: SolverKind,
    hessian: SqpHessian,
    formulation: Formulation,
    until: f64,
    min_solves: usize,
) -> usize {
    run_sqp::<O>(solver, hessian, SqpMode::Converged, formulation, until, min_solves)[0]
}

/// As [`run_hessian`] in the SQP's `mode`; returns the projected QPs and the prepared solves
/// (`SqpSolver::prepared_solves`) of the counted steps.
fn run_sqp<O: Ocp>(
    solver: SolverKind,
    hessian: SqpHessian,
    mode: SqpMode,
    formulation: Formulation,
    until: f64,
    min_solves: usize,
) -> [usize; 2] {
    counting::assert_counter_works();

    let mut settings = deterministic();
    settings.ocp.formulation = formulation;
    settings.ocp.solver = solver;
    settings.ocp.sqp.hessian = hessian;
    settings.ocp.sqp.mode = mode;
    let (mut c, q0) = paper_controller_of::<O>(settings, -0.405);
    let robot = c.robot().clone();
    let p = c.reference().wrist_point(&robot, 1.25);
    let center = p + Vector3::new(p.x, p.y, 0.0).normalize() * 0.05;
    c.set_obstacles(0.0, &[(center, Vector3::zeros(), 0.05)]).unwrap();
    let label = format!("{} ({formulation:?}, {solver:?}, {hessian:?}, {mode:?})", O::NAME);
    let h = c.settings().cycle;
    let mut q = q0;
    let (mut solves, mut counted) = (0, 0);
    let mut projected_before = None;
    for i in 0..(until / h) as usize {
        let t = i as f64 * h;
        // Warm-up: the first solves size IPOPT's point and the adopted solution.
        let measure = t > 0.2;
        if measure && projected_before.is_none() {
            projected_before = Some(sqp_counts(&c));
        }
        let ((cmd, info), during) = counting::counting(|| c.step(t, &q).unwrap());
        q = cmd;
        if measure {
            counted += 1;
            solves += usize::from(info.solved);
            assert_eq!(
                during, 0,
                "{label}: step at t = {t:.3} s (solved: {}) allocated {during} times",
                info.solved
            );
        }
    }
    println!("{label}: {counted} steps measured, {solves} of them with an adopted solve: 0 Rust allocations");
    assert!(solves > min_solves, "{label}: only {solves} solves measured");
    let (now, before) = (sqp_counts(&c), projected_before.unwrap_or([0; 2]));
    [now[0] - before[0], now[1] - before[1]]
}

/// QPs the controller's SQP solver has solved with a projected Hessian, and its prepared solves
/// (0 for IPOPT).
fn sqp_counts<O: Ocp>(c: &Nmpc<O>) -> [usize; 2] {
    match c.solver() {
        Backend::Sqp(s) => [s.projected_qps(), s.prepared_solves()],
        Backend::Ipopt(_) => [0; 2],
    }
}

#[test]
fn steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run::<Problem>(Formulation::Differential, 2.5, 50);
}

#[test]
fn full_paper_formulation_steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run::<FullProblem>(Formulation::Differential, 2.0, 40);
}

#[test]
fn full_direct_formulation_steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run::<FullProblem>(Formulation::Direct, 2.0, 40);
}

#[test]
fn sqp_steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run_with::<Problem>(SolverKind::Sqp, Formulation::Differential, 2.5, 50);
    run_with::<Problem>(SolverKind::Sqp, Formulation::Direct, 2.5, 50);
}

#[test]
fn sqp_full_steps_and_solves_make_no_rust_allocation_after_warm_up() {
    run_with::<FullProblem>(SolverKind::Sqp, Formulation::Direct, 2.0, 40);
}

/// The stage-wise projection of the Hessian (`hessian = "projected"`) allocates nothing either:
/// its memory is sized with the QP's, and the scene makes it project during the counted steps.
/// The converged SQP projects only where a step curves down; since its QPs start from the point
/// (2026-12-18) this scene's converged solves no longer do, so the real-time iteration, which
/// projects every indefinite prepared Hessian, runs it too.
#[test]
fn sqp_projected_hessian_makes_no_rust_allocation_after_warm_up() {
    let mut projected = 0;
    for mode in [SqpMode::Converged, SqpMode::Rti] {
        for formulation in [Formulation::Differential, Formulation::Direct] {
            let n = run_sqp::<Problem>(SolverKind::Sqp, SqpHessian::Projected, mode, formulation, 2.5, 50)[0];
            println!("{mode:?}, {formulation:?}: {n} QPs with a projected Hessian");
            projected += n;
        }
    }
    println!("QPs with a projected Hessian during the counted steps: {projected}");
    assert!(
        projected > 0,
        "the scene never projected the Hessian after warm-up: the test would prove nothing"
    );
}

/// The real-time iteration (`mode = "rti"`) allocates nothing either, in its preparation phase
/// (after the command of a call that does not solve) and in its feedback phase; every counted
/// solve is a prepared one.
#[test]
fn sqp_rti_preparation_and_feedback_make_no_rust_allocation_after_warm_up() {
    for formulation in [Formulation::Differential, Formulation::Direct] {
        let [_, prepared] = run_sqp::<Problem>(SolverKind::Sqp, SqpHessian::Exact, SqpMode::Rti, formulation, 2.5, 50);
        println!("{formulation:?}: prepared solves during the counted steps: {prepared}");
        assert!(prepared > 50, "only {prepared} prepared solves counted");
    }
    let [_, prepared] = run_sqp::<FullProblem>(
        SolverKind::Sqp,
        SqpHessian::Exact,
        SqpMode::Rti,
        Formulation::Direct,
        2.0,
        40,
    );
    assert!(prepared > 40, "full: only {prepared} prepared solves counted");
}
