//! Diagnostics: the QP solver's time per interior-point iteration on the decomposed OCP's QP,
//! with the sparse stage kernels and with the dense ones, taking turns.
//!
//! `cargo run --release -p nmpc-benches --example qp_kernels_probe -- [SAMPLES [sparse|dense]]`
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../../crates/qp/tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::decomposed::decomposed_qp;
use nmpc_qp::{Settings, Solution, Workspace, solve};

fn main() {
    let samples: usize = std::env::args().nth(1).map_or(300, |s| s.parse().unwrap());
    // A second argument `sparse` or `dense` runs only those kernels (for a profile).
    let only = std::env::args().nth(2).map(|s| s == "sparse");
    let mut per_it = [Vec::new(), Vec::new()];
    let mut its = [0usize; 2];
    for s in 0..samples {
        let qp = decomposed_qp(1 + s % 3, s as u64);
        for (i, sparse) in [true, false].into_iter().enumerate() {
            if only.is_some_and(|o| o != sparse) {
                continue;
            }
            let settings = Settings {
                sparse_kernels: sparse,
                ..Settings::default()
            };
            let mut ws = Workspace::new(qp.dims(), settings).unwrap();
            let mut sol = Solution::new(qp.dims());
            let t = Instant::now();
            solve(&mut ws, &qp, &mut sol);
            let e = t.elapsed().as_secs_f64();
            let n = ws.info().iterations.max(1);
            its[i] += n;
            per_it[i].push(e / n as f64);
        }
    }
    if only.is_some() {
        return;
    }
    for (i, name) in ["sparse", "dense"].iter().enumerate() {
        per_it[i].sort_by(f64::total_cmp);
        println!(
            "{name}: median {:.2} us per iteration, {} iterations in all",
            per_it[i][samples / 2] * 1e6,
            its[i]
        );
    }
    println!(
        "dense / sparse by median: {:.2}",
        per_it[1][samples / 2] / per_it[0][samples / 2]
    );
}
