//! No heap allocation of ours per solve for the full 6-DOF NMPC: after warm-up,
//! [`nmpc_ocp::FullController::step`] makes no Rust heap allocation, also in the cycles that solve
//! the full OCP, in both formulations. As in `tests/allocation.rs`, a counting global allocator
//! sees every Rust allocation; IPOPT's and MUMPS' own (C++/Fortran) allocations are not ours and
//! not counted.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nalgebra::Vector3;
use nmpc_kinematics::Robot;
use nmpc_ocp::{Formulation, FullController};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // Per thread, so that the two tests may run in parallel.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

fn counted() -> usize {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: forwards to the system allocator; the counter has no effect on the memory handed out.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The paper's motion with one sphere near the path (slack rows in the OCP), 2 s: warm-up for
/// 0.2 s, then every step counted.
fn run(formulation: Formulation) {
    // Self-check: the counter sees an allocation of this thread.
    COUNTING.with(|f| f.set(true));
    let probe = std::hint::black_box(vec![1u8; 64]);
    COUNTING.with(|f| f.set(false));
    assert!(counted() > 0 && probe.len() == 64);
    ALLOCATIONS.with(|n| n.set(0));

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
        COUNTING.with(|f| f.set(measure));
        let before = counted();
        let (cmd, info) = c.step(t, &q).unwrap();
        let during = counted() - before;
        COUNTING.with(|f| f.set(false));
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
