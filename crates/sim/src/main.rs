//! `nmpc-eval`: runs scenario files in the closed-loop simulator and writes the paper-style
//! evaluation (CSV, figures, metrics, one-page HTML report).
//!
//! ```text
//! nmpc-eval                      # every scenario in ./scenarios
//! nmpc-eval FILE_OR_FOLDER ...   # these scenario files, or every *.toml in these folders
//!           --out DIR            # output folder, default target/evaluation
//! ```
//!
//! Exit status: 0 when every scenario passes, 1 when one collides, breaks a constraint or misses
//! its goal, 2 when a scenario cannot be read or run.

use clap::Parser;
use nmpc_sim::{Evaluation, Scenario, report};
use std::path::PathBuf;
use std::process::ExitCode;

/// Runs scenarios of the decomposed NMPC in the closed-loop simulator and writes the report.
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// Scenario files or folders of them (default: the `scenarios` folder).
    paths: Vec<PathBuf>,
    /// Output folder of the CSV files, figures and report.
    #[arg(long, default_value = "target/evaluation")]
    out: PathBuf,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let paths = if args.paths.is_empty() {
        let local = PathBuf::from("scenarios");
        if local.is_dir() {
            vec![local]
        } else {
            vec![PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios"))]
        }
    } else {
        args.paths.clone()
    };
    let mut scenarios = Vec::new();
    for p in &paths {
        match Scenario::load(p) {
            Ok(s) => scenarios.extend(s),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let total = scenarios.len();
    let mut evaluations = Vec::with_capacity(total);
    for (i, s) in scenarios.iter().enumerate() {
        print!("[{}/{total}] {} ... ", i + 1, s.name);
        let _ = std::io::Write::flush(&mut std::io::stdout());
        match Evaluation::run(s) {
            Ok(e) => {
                println!(
                    "{} ({} cycles, {} solves, {:.2} s)",
                    if e.metrics.passed() { "pass" } else { "FAIL" },
                    e.trace.run.samples.len(),
                    e.metrics.solves.count,
                    e.trace.run.wall_seconds
                );
                evaluations.push(e);
            }
            Err(e) => {
                println!("error");
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let command: Vec<String> = std::iter::once("nmpc-eval".to_string())
        .chain(std::env::args().skip(1))
        .collect();
    println!("\n{}", report::text_summary(&evaluations));
    let index = match report::write(&args.out, &evaluations, &command.join(" ")) {
        Ok(index) => index,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let passed = evaluations.iter().filter(|e| e.metrics.passed()).count();
    println!("{passed} of {total} scenarios pass");
    println!("report: {}", index.display());
    if passed == total {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
