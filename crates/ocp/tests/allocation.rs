//! No heap allocation of ours per solve (issue 4): after warm-up, [`nmpc_ocp::Controller::step`]
//! makes no Rust heap allocation, also in the cycles that solve the OCP. A counting global
//! allocator sees every Rust allocation; IPOPT's and MUMPS' own (C++/Fortran) allocations are
//! not ours and not counted (the C API's `examples/c/rt_step.c` counts those for `step()` in
//! background mode).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nalgebra::Vector3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: forwards to the system allocator; the counter has no effect on the memory handed out.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_and_solves_make_no_rust_allocation_after_warm_up() {
    // Self-check: the counter sees an allocation of this thread.
    COUNTING.with(|f| f.set(true));
    let probe = std::hint::black_box(vec![1u8; 64]);
    COUNTING.with(|f| f.set(false));
    assert!(ALLOCATIONS.load(Ordering::Relaxed) > 0 && probe.len() == 64);
    ALLOCATIONS.store(0, Ordering::Relaxed);

    let (mut c, q0) = paper_controller(deterministic(), -0.405);
    let robot = c.robot().clone();
    let p = c.reference().wrist_point(&robot, 1.25);
    let center = p + Vector3::new(p.x, p.y, 0.0).normalize() * 0.05;
    c.set_obstacles(0.0, &[(center, Vector3::zeros(), 0.05)]).unwrap();
    let h = c.settings().cycle;
    let mut q = q0;
    let (mut solves, mut counted) = (0, 0);
    for i in 0..(2.5 / h) as usize {
        let t = i as f64 * h;
        // Warm-up: the first solves size IPOPT's point and the adopted solution.
        let measure = t > 0.2;
        COUNTING.with(|f| f.set(measure));
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let (cmd, info) = c.step(t, &q).unwrap();
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        COUNTING.with(|f| f.set(false));
        q = cmd;
        if measure {
            counted += 1;
            solves += usize::from(info.solved);
            assert_eq!(
                during, 0,
                "step at t = {t:.3} s (solved: {}) allocated {during} times",
                info.solved
            );
        }
    }
    println!("{counted} steps measured, {solves} of them with an adopted solve: 0 Rust allocations");
    assert!(solves > 50, "only {solves} solves measured");
}
