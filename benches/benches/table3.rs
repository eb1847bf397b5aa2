//! The paper's Table 3 in one run: per-OCP solve times over closed-loop runs of the paper's
//! motion for {decomposed, full (paper), full (direct)} × {differential, direct where it applies}
//! × {no obstacle, one obstacle, obstacle + band} × {k = 10, 20}: mean ± σ (as the paper reports),
//! median, p99, max, iterations, and the ratio of each mean to the decomposed (differential) one.
//!
//! `cargo bench -p nmpc-benches --bench table3 [-- FILTER]`
//!
//! With `TABLE3_JSON=path` it also writes every row with its samples (seconds, iterations) as
//! JSON, for `benches/bench_report.py` (`bash ci/bench.sh`).
//!
//! Each run is the deterministic closed loop of the paper's motion with an ideal robot (no
//! wall-clock deadline), 2.5 s at the 4 ms cycle; every adopted solve is one sample.

use nmpc_benches::{Case, Setup, closed_loop};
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
        "| case | k | controller | solves (failed) | mean ± σ [ms] | median [ms] | p99 [ms] | max [ms] | iterations median / max | mean / decomposed |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut json = Vec::new();
    for case in Case::ALL {
        for k in [10, 20] {
            let mut reference = None;
            for (mode, formulation) in modes {
                let setup = Setup::table3(case, mode, formulation, k);
                let name = format!("{} k={k} {}", case.name(), setup.name());
                if filter.as_ref().is_some_and(|f| !name.contains(f.as_str())) {
                    continue;
                }
                let s = closed_loop(&setup);
                let base = *reference.get_or_insert(s.mean());
                println!(
                    "| {} | {k} | {} | {} ({}) | {:.2} ± {:.2} | {:.2} | {:.2} | {:.2} | {} / {} | {:.1} |",
                    case.name(),
                    setup.name(),
                    s.count(),
                    s.failed(),
                    s.mean() * 1e3,
                    s.std_dev() * 1e3,
                    s.quantile(0.5) * 1e3,
                    s.quantile(0.99) * 1e3,
                    s.quantile(1.0) * 1e3,
                    s.iterations_median(),
                    s.iterations_max(),
                    s.mean() / base
                );
                let list = |v: Vec<String>| format!("[{}]", v.join(","));
                json.push(format!(
                    "{{\"case\":\"{}\",\"k\":{k},\"controller\":\"{}\",\"failed\":{},\"seconds\":{},\"iterations\":{}}}",
                    case.name(),
                    setup.name(),
                    s.failed(),
                    list(s.seconds().iter().map(|x| format!("{x:e}")).collect()),
                    list(s.iterations().iter().map(u32::to_string).collect()),
                ));
            }
        }
    }
    if let Some(path) = std::env::var_os("TABLE3_JSON")
        && let Err(e) = std::fs::write(&path, format!("[{}]\n", json.join(",\n")))
    {
        panic!("{}: {e}", std::path::Path::new(&path).display());
    }
}
