//! Diagnostics: one closed loop of a Table 3 row with the SQP's iteration trace in a time window.
//!
//! `cargo run --release -p nmpc-benches --example table3_probe -- [--projected | --rti | --ipopt] CASE K MODE START [T_FROM T_TO]`
//!
//! CASE: `none`, `one`, `band`; MODE: `decomposed`, `direct`, `full`, `full-direct`; START: the
//! run's start offset (`Setup::start`). Prints every solve; traces SQP iterations of the solves
//! from `T_FROM` to `T_TO` (s; default none) on stderr. `--projected`: `hessian = "projected"`; `--rti`: `mode = "rti"`; `--ipopt`: the IPOPT backend.
#![allow(clippy::unwrap_used, missing_docs)]

use nmpc_benches::{Case, Setup, Solver, any_controller};
use nmpc_ocp::{ControllerMode, Formulation, flags};

fn main() {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let projected = all.iter().any(|a| a == "--projected");
    let rti = all.iter().any(|a| a == "--rti");
    let ipopt = all.iter().any(|a| a == "--ipopt");
    let a: Vec<String> = all.into_iter().filter(|a| !a.starts_with("--")).collect();
    let case = match a[0].as_str() {
        "none" => Case::NoObstacle,
        "one" => Case::OneObstacle,
        _ => Case::ObstacleAndBand,
    };
    let k: usize = a[1].parse().unwrap();
    let (mode, formulation) = match a[2].as_str() {
        "decomposed" => (ControllerMode::Decomposed, Formulation::Differential),
        "direct" => (ControllerMode::Decomposed, Formulation::Direct),
        "full" => (ControllerMode::Full, Formulation::Differential),
        _ => (ControllerMode::Full, Formulation::Direct),
    };
    let start: usize = a[3].parse().unwrap();
    let from: f64 = a.get(4).map_or(f64::INFINITY, |s| s.parse().unwrap());
    let to: f64 = a.get(5).map_or(f64::INFINITY, |s| s.parse().unwrap());
    let setup = Setup {
        start,
        ..Setup::table3(case, mode, formulation, k).with_solver(if ipopt {
            Solver::Ipopt
        } else if projected {
            Solver::SqpProjected
        } else if rti {
            Solver::SqpRti
        } else {
            Solver::Sqp
        })
    };
    let (mut c, mut q) = any_controller(&setup);
    let h = c.settings().cycle;
    let not_adopted = flags::SOLVER_FAILED | flags::INFEASIBLE | flags::DEADLINE_HIT;
    for i in 0..(2.5 / h).round() as usize {
        let t = i as f64 * h;
        nmpc_ocp::sqp::set_trace(t >= from && t <= to);
        let (cmd, info) = c.step(t, &q).unwrap();
        if info.solved || info.flags & not_adopted != 0 {
            println!(
                "t {t:.3} solved {} iterations {} ms {:.3} flags {:#x}",
                info.solved,
                info.iterations,
                info.solve_seconds * 1e3,
                info.flags
            );
        }
        q = cmd;
    }
}
