//! A counting global allocator for the allocation tests: it counts the Rust heap allocations
//! (and reallocations) made on the calling thread while [`counting`] runs a closure. IPOPT's and
//! MUMPS' own (C++/Fortran) allocations do not go through it; the C API's `examples/c/rt_step.c`
//! counts those with a malloc interposer.
//!
//! Include it with `#[path = ".../common/counting.rs"] mod counting;`: it installs the global
//! allocator of the test binary, so only the binaries that count allocations carry it (the C API's
//! tests include it from here too).

#![allow(dead_code)] // each test file uses a subset

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // Per thread, so that tests may run in parallel and other threads (a solver thread) are not
    // counted.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the allocator also runs while thread-locals are torn down.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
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

/// Runs `f` and returns its result with the number of heap allocations it made on this thread.
pub fn counting<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    (out, ALLOCATIONS.with(Cell::get) - before)
}

/// Self-check: the counter sees an allocation of this thread (else a count of 0 proves nothing).
pub fn assert_counter_works() {
    let (probe, n) = counting(|| std::hint::black_box(vec![1u8; 64]));
    assert!(n > 0 && probe.len() == 64, "the counting allocator saw no allocation");
}
