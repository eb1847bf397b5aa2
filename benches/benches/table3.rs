//! The paper's Table 3 in one run: per-OCP solve times over closed-loop runs of the paper's
//! motion for {decomposed, full (paper), full (direct)} × {differential, direct where it applies}
//! × {IPOPT, SQP, SQP (RTI)} × {no obstacle, one obstacle, obstacle + band} × {k = 10, 20}:
//! mean ± σ (as the paper reports), median, p99 (from ≥ 300 samples only), max, iterations, and
//! the ratio of each median to the decomposed (differential) one with IPOPT.
//!
//! `cargo bench -p nmpc-benches --bench table3 [-- FILTER]`
//!
//! With `TABLE3_JSON=path` it also writes every row with its samples (seconds, iterations,
//! failed) as JSON, for `benches/bench_report.py` (`bash ci/bench.sh`).
//!
//! Each row is [`runs`] deterministic closed loops of the paper's motion (ideal robot, no
//! wall-clock deadline, 2.5 s at the 4 ms cycle), each with its own start offset. Every solve is
//! one sample at its wall time, adopted or not: a failed solve is counted and marked.

use nmpc_benches::{Case, Setup, Solver, closed_loops, runs};
use nmpc_ocp::{ControllerMode, Formulation};

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let modes = [
        (ControllerMode::Decomposed, Formulation::Differential),
        (ControllerMode::Decomposed, Formulation::Direct),
        (ControllerMode::Full, Formulation::Differential),
        (ControllerMode::Full, Formulation::Direct),
    ];
    println!(
        "{} closed loops per row; every solve a sample, failed ones included; p99 from ≥ 300 samples only",
        runs()
    );
    println!(
        "| case | k | controller | solver | solves (failed) | mean ± σ [ms] | median [ms] | p99 [ms] | max [ms] | iterations median / max | median / decomposed (IPOPT) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut json = Vec::new();
    for case in Case::ALL {
        for k in [10, 20] {
            let mut reference = None;
            for (mode, formulation) in modes {
                for solver in Solver::ALL {
                    let setup = Setup::table3(case, mode, formulation, k).with_solver(solver);
                    let name = format!("{} k={k} {} {}", case.name(), setup.name(), solver.name());
                    if filter.as_ref().is_some_and(|f| !name.contains(f.as_str())) {
                        continue;
                    }
                    let s = closed_loops(&setup);
                    let base = *reference.get_or_insert(s.quantile(0.5));
                    println!(
                        "| {} | {k} | {} | {} | {} ({}) | {:.3} ± {:.3} | {:.3} | {} | {:.3} | {} / {} | {:.2} |",
                        case.name(),
                        setup.name(),
                        solver.name(),
                        s.count(),
                        s.failed(),
                        s.mean() * 1e3,
                        s.std_dev() * 1e3,
                        s.quantile(0.5) * 1e3,
                        s.p99().map_or("–".into(), |p| format!("{:.3}", p * 1e3)),
                        s.quantile(1.0) * 1e3,
                        s.iterations_median(),
                        s.iterations_max(),
                        s.quantile(0.5) / base
                    );
                    let list = |v: Vec<String>| format!("[{}]", v.join(","));
                    json.push(format!(
                        "{{\"case\":\"{}\",\"k\":{k},\"controller\":\"{}\",\"solver\":\"{}\",\"runs\":{},\"failed\":{},\"seconds\":{},\"iterations\":{},\"failed_mask\":{},\"preparation\":{}}}",
                        case.name(),
                        setup.name(),
                        solver.name(),
                        runs(),
                        s.failed(),
                        list(s.seconds().iter().map(|x| format!("{x:e}")).collect()),
                        list(s.iterations().iter().map(u32::to_string).collect()),
                        list(s.failed_mask().iter().map(|f| u8::from(*f).to_string()).collect()),
                        list(s.preparation().iter().map(|x| format!("{x:e}")).collect()),
                    ));
                }
            }
        }
    }
    if let Some(path) = std::env::var_os("TABLE3_JSON")
        && let Err(e) = std::fs::write(&path, format!("[{}]\n", json.join(",\n")))
    {
        panic!("{}: {e}", std::path::Path::new(&path).display());
    }
}
