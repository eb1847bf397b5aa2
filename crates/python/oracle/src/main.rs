//! `nmpc-sim-metrics SCENARIO.toml [--deterministic]`: runs one scenario in the Rust simulator
//! (`nmpc_sim::Evaluation`, what `nmpc-eval` runs) and prints its metrics as `key value`, one a
//! line, floats in Rust's shortest round-trip form, for the Python package's test
//! (`crates/python/tests/test_simulate.py`), which compares `nmpc_decomp.simulate` with them to
//! 1e-9. Left out: the solve times and what is judged by them (deadline misses), which are wall
//! time even in a deterministic run.
//!
//! Exit status: 0 after a run (whatever its verdict), 2 when the scenario cannot be read or run.

use nmpc_sim::metrics::{Clearance, Violations};
use nmpc_sim::scenario::Timing;
use nmpc_sim::{Evaluation, Scenario};
use std::process::ExitCode;

fn float(key: &str, v: f64) {
    println!("{key} {v:?}");
}

fn violations(key: &str, v: &Violations) {
    println!("{key}.count {}", v.count);
    float(&format!("{key}.worst"), v.worst);
}

fn clearance(key: &str, c: &Option<Clearance>) {
    match c {
        None => println!("{key} None"),
        Some(c) => {
            float(&format!("{key}.value"), c.value);
            float(&format!("{key}.t"), c.t);
            println!("{key}.obstacle {}", c.obstacle);
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.iter().find(|a| !a.starts_with("--")) else {
        eprintln!("usage: nmpc-sim-metrics SCENARIO.toml [--deterministic]");
        return ExitCode::from(2);
    };
    let mut scenario = match Scenario::from_file(path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if args.iter().any(|a| a == "--deterministic") {
        scenario.timing = Timing::Deterministic;
    }
    let e = match Evaluation::run(&scenario) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let m = &e.metrics;
    println!("cycles {}", e.trace.run.samples.len());
    println!("passed {}", m.passed());
    float("position_error_max", m.position_error_max);
    float("position_error_rms", m.position_error_rms);
    float("position_error_final", m.position_error_final);
    float("orientation_error_max", m.orientation_error_max);
    float("orientation_error_final", m.orientation_error_final);
    clearance("wrist_clearance", &m.wrist_clearance);
    clearance("tool_clearance", &m.tool_clearance);
    violations("joint_positions", &m.joint_positions);
    violations("joint_rates", &m.joint_rates);
    float("limit_use.velocity", m.limit_use.velocity);
    float("limit_use.acceleration", m.limit_use.acceleration);
    float("limit_use.jerk", m.limit_use.jerk);
    violations("band", &m.band);
    violations("spheres", &m.spheres);
    violations("collisions", &m.collisions);
    float("wrist_z_max", m.wrist_z_max);
    match m.arrival_time {
        None => println!("arrival_time None"),
        Some(t) => float("arrival_time", t),
    }
    let s = &m.solves;
    println!("solves.count {}", s.count);
    println!("solves.failed {}", s.failed);
    float("solves.iterations_mean", s.iterations_mean);
    println!("solves.iterations_max {}", s.iterations_max);
    println!("stopping_cycles {}", m.stopping_cycles);
    let rt = &m.real_time;
    println!("real_time.fallback_cycles {}", rt.fallback_cycles);
    println!("real_time.stops {}", rt.stops);
    println!("real_time.stop_cycles {}", rt.stop_cycles);
    float("real_time.worst_reaction", rt.worst_reaction);
    ExitCode::SUCCESS
}
