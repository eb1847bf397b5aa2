//! `nmpc-eval`: runs scenario files in the closed-loop simulator and writes the paper-style
//! evaluation (CSV, figures, metrics, one-page HTML report).
//!
//! ```text
//! nmpc-eval                      # every scenario in ./scenarios, in real time, in both modes
//! nmpc-eval FILE_OR_FOLDER ...   # these scenario files, or every *.toml in these folders
//!           --out DIR            # output folder, default target/evaluation
//!           --modes M,N          # execution modes of the real-time runs, default
//!                                # synchronous,background (a scenario's own `mode` is
//!                                # replaced; the background runs are named NAME-background)
//!           --deterministic      # deadline off, solves take no time (reproducible figures,
//!                                # not real time); synchronous only
//!           --compare A,B        # scenarios also run by both full controllers, default
//!                                # 4.2-tracking,4.3a-fixed-obstacles-lower-bound
//!           --compare-direct C,D # scenarios also run by the direct full controller only,
//!                                # default none
//!           --no-comparison      # none
//! ```
//!
//! Exit status: 0 when every run passes, 1 when one collides, breaks a constraint, stops without a
//! plan or misses its goal, 2 when a scenario cannot be read or run (also by a full controller of
//! the comparison). The comparison (tracking accuracy, always deterministic) is informative and
//! does not change the status.

use clap::Parser;
use nmpc_ocp::ExecutionMode;
use nmpc_sim::comparison::{self, Comparison, Contender};
use nmpc_sim::scenario::Timing;
use nmpc_sim::{Evaluation, Scenario, report};
use std::path::PathBuf;
use std::process::ExitCode;

/// Runs scenarios of the decomposed NMPC in the closed-loop simulator, compares the tracking of
/// the full 6-DOF baselines on some of them, and writes the report.
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// Scenario files or folders of them (default: the `scenarios` folder).
    paths: Vec<PathBuf>,
    /// Output folder of the CSV files, figures and report.
    #[arg(long, default_value = "target/evaluation")]
    out: PathBuf,
    /// Scenarios (by name, among those run) that the full controllers run too.
    #[arg(long, value_delimiter = ',', default_values = comparison::DEFAULT_SCENARIOS)]
    compare: Vec<String>,
    /// Scenarios (by name, among those run) that the direct full controller runs too, but not
    /// the paper's full formulation.
    #[arg(long, value_delimiter = ',', default_values = comparison::DEFAULT_DIRECT_SCENARIOS)]
    compare_direct: Vec<String>,
    /// Runs no comparison.
    #[arg(long, conflicts_with_all = ["compare", "compare_direct"])]
    no_comparison: bool,
    /// Execution modes of the real-time runs.
    #[arg(long, value_delimiter = ',', default_values = ["synchronous", "background"], value_parser = parse_mode)]
    modes: Vec<ExecutionMode>,
    /// Deadline off and solves taking no time: reproducible figures, not real time (one
    /// synchronous run per scenario).
    #[arg(long, conflicts_with = "modes")]
    deterministic: bool,
}

fn parse_mode(s: &str) -> Result<ExecutionMode, String> {
    match s {
        "synchronous" => Ok(ExecutionMode::Synchronous),
        "background" => Ok(ExecutionMode::Background),
        other => Err(format!("{other:?}: expected synchronous or background")),
    }
}

/// The runs of one scenario file: one per mode in real time (the background one renamed), one
/// deterministic.
fn runs_of(s: Scenario, args: &Args) -> Vec<Scenario> {
    if args.deterministic {
        let mut s = s;
        s.timing = Timing::Deterministic;
        return vec![s];
    }
    if s.timing == Timing::Deterministic {
        return vec![s];
    }
    args.modes
        .iter()
        .map(|&mode| {
            let mut run = s.clone();
            run.config.mode = mode;
            if mode == ExecutionMode::Background {
                run.name = format!("{}-background", s.name);
                run.title = format!("{} (background mode)", s.title);
            }
            run
        })
        .collect()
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
            Ok(s) => scenarios.extend(s.into_iter().flat_map(|s| runs_of(s, &args))),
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
                let rt = e.metrics.real_time;
                println!(
                    "{} ({}; {} cycles, {} solves, {} misses, {} fallback cycles, {} stops, step() p99 {:.2} ms; {:.2} s)",
                    if e.metrics.passed() { "pass" } else { "FAIL" },
                    match (rt.timing, rt.mode) {
                        (Timing::Deterministic, _) => "deterministic",
                        (Timing::RealTime, ExecutionMode::Synchronous) => "real time, synchronous",
                        (Timing::RealTime, ExecutionMode::Background) => "real time, background",
                    },
                    e.trace.run.samples.len(),
                    e.metrics.solves.count,
                    e.metrics.solves.misses,
                    rt.fallback_cycles,
                    rt.stops,
                    rt.steps.p99 * 1e3,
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
    let mut selected: Vec<(&String, &[Contender])> = Vec::new();
    if !args.no_comparison {
        let direct: &[Contender] = &[Contender::Decomposed, Contender::FullDirect];
        selected.extend(args.compare.iter().map(|n| (n, &Contender::ALL[..])));
        selected.extend(
            args.compare_direct
                .iter()
                .filter(|n| !args.compare.contains(n))
                .map(|n| (n, direct)),
        );
    }
    let mut comparisons = Vec::new();
    for (name, contenders) in selected {
        let Some(done) = evaluations.iter().find(|e| &e.scenario.name == name) else {
            println!("comparison: {name} is not among the scenarios run, skipped");
            continue;
        };
        // Tracking accuracy of converged solves: deterministic for every contender (the full
        // paper formulation takes some 0.2 s per solve).
        let mut scenario = done.scenario.clone();
        scenario.timing = Timing::Deterministic;
        scenario.config.mode = ExecutionMode::Synchronous;
        let reuse = (done.scenario.timing == Timing::Deterministic).then_some(done);
        let run = Comparison::run(&scenario, reuse, contenders, |k, e| match e {
            None => {
                print!("[comparison] {name}, {} ... ", k.label());
                let _ = std::io::Write::flush(&mut std::io::stdout());
            }
            Some(e) => println!(
                "{} ({} solves, {:.2} s)",
                if e.metrics.passed() { "pass" } else { "FAIL" },
                e.metrics.solves.count,
                e.trace.run.wall_seconds
            ),
        });
        match run {
            Ok(c) => comparisons.push(c),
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
    if !comparisons.is_empty() {
        println!(
            "Tracking comparison (informative; deterministic: deadline off, solves take no time; solve times of this run):\n\n{}",
            comparison::markdown_table(&comparisons)
        );
    }
    let index = match report::write(&args.out, &evaluations, &comparisons, &command.join(" ")) {
        Ok(index) => index,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let passed = evaluations.iter().filter(|e| e.metrics.passed()).count();
    let timing = if args.deterministic {
        "deterministic: deadline off, solves take no time"
    } else {
        "real time"
    };
    println!("{passed} of {total} runs pass ({timing})");
    println!("report: {}", index.display());
    if passed == total {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
