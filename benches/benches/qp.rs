//! The QP solver `nmpc-qp` (issue 14): solve-time distributions on the decomposed OCP's QP
//! (nx = 12, nu = 3, N = 15, 2–4 soft rows per stage) against Clarabel on the same QPs, warm
//! starts, and the scaling with the horizon N and the state size nx. Every solve is a sample at
//! its wall time, whatever its status (the statuses are counted); p99 comes from at least 300
//! samples per row.
//!
//! `cargo bench -p nmpc-benches --bench qp` prints markdown tables; `QP_JSON=path` writes the
//! rows for `benches/bench_report.py`, `QP_IMG_DIR=dir` the curves (`qp_n.svg`, `qp_nx.svg`),
//! `QP_QUICK=1` is a smoke run with few samples.

#[path = "../../crates/qp/tests/common/mod.rs"]
mod common;

use std::time::Instant;

use clarabel::solver::IPSolver;
use common::decomposed::{decomposed_qp, decomposed_qp_grid};
use common::{Shape, clarabel_solver, random_qp};
use nmpc_benches::{Curve, plot_curves};
use nmpc_qp::{OcpQp, Settings, Solution, Status, WarmStart, Workspace, solve};

fn quick() -> bool {
    std::env::var("QP_QUICK").is_ok_and(|v| v == "1")
}

/// One row: wall times in seconds, iterations, and the statuses that were not `Solved`.
#[derive(Default)]
struct Row {
    name: String,
    seconds: Vec<f64>,
    iterations: Vec<usize>,
    unsolved: usize,
}

impl Row {
    fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            ..Self::default()
        }
    }

    fn push(&mut self, seconds: f64, iterations: usize, solved: bool) {
        self.seconds.push(seconds);
        self.iterations.push(iterations);
        if !solved {
            self.unsolved += 1;
        }
    }

    fn quantile(&self, p: f64) -> f64 {
        let mut s = self.seconds.clone();
        s.sort_by(f64::total_cmp);
        if s.is_empty() {
            return f64::NAN;
        }
        let i = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
        s[i]
    }

    fn median_iterations(&self) -> usize {
        let mut s = self.iterations.clone();
        s.sort_unstable();
        s.get(s.len() / 2).copied().unwrap_or(0)
    }

    fn json(&self) -> String {
        format!(
            "{{\"name\":\"{}\",\"count\":{},\"unsolved\":{},\"median\":{:e},\"p99\":{:e},\"max\":{:e},\"iterations_median\":{}}}",
            self.name,
            self.seconds.len(),
            self.unsolved,
            self.quantile(0.5),
            self.quantile(0.99),
            self.quantile(1.0),
            self.median_iterations()
        )
    }

    fn md(&self) -> String {
        format!(
            "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {} |",
            self.name,
            self.seconds.len(),
            self.unsolved,
            self.quantile(0.5) * 1e6,
            self.quantile(0.99) * 1e6,
            self.quantile(1.0) * 1e6,
            self.median_iterations()
        )
    }
}

fn header() {
    println!("| row | samples | not solved | median [µs] | p99 [µs] | max [µs] | iterations (median) |");
    println!("|---|---|---|---|---|---|---|");
}

fn ours(row: &mut Row, qp: &OcpQp, repeats: usize) {
    let mut ws = Workspace::new(qp.dims(), Settings::default()).expect("settings");
    let mut sol = Solution::new(qp.dims());
    for _ in 0..repeats {
        let t = Instant::now();
        let status = solve(&mut ws, qp, &mut sol);
        row.push(
            t.elapsed().as_secs_f64(),
            ws.info().iterations,
            status == Status::Solved,
        );
    }
}

fn clarabel(row: &mut Row, qp: &OcpQp, repeats: usize) {
    // Set up once (symbolic analysis included there); each sample is one `solve`.
    let (mut solver, _) = clarabel_solver(qp, 1e-8);
    for _ in 0..repeats {
        let t = Instant::now();
        solver.solve();
        let s = t.elapsed().as_secs_f64();
        let st = solver.solution.status;
        row.push(
            s,
            solver.solution.iterations as usize,
            st == clarabel::solver::SolverStatus::Solved,
        );
    }
}

fn main() {
    let q = quick();
    let (seeds, repeats) = if q { (10, 2) } else { (100, 4) };
    let mut rows: Vec<Row> = Vec::new();
    let mut ratios = Vec::new();
    println!("## nmpc-qp on the decomposed OCP's QP (N = 15, nx = 12, nu = 3)\n");
    header();
    for spheres in 1..=3 {
        let mut a = Row::new(format!("ours, {} soft rows", spheres + 1));
        let mut b = Row::new(format!("Clarabel, {} soft rows", spheres + 1));
        for seed in 0..seeds {
            let qp = decomposed_qp(spheres, seed);
            ours(&mut a, &qp, repeats);
            clarabel(&mut b, &qp, repeats.min(3));
        }
        println!("{}\n{}", a.md(), b.md());
        ratios.push((spheres + 1, b.quantile(0.5) / a.quantile(0.5)));
        rows.push(a);
        rows.push(b);
    }
    println!();
    for (s, r) in &ratios {
        println!("Clarabel / ours by median, {s} soft rows: {r:.1}");
    }

    // Warm starts along a sequence of QPs (each the next linearisation).
    println!("\n## Warm starts (decomposed QP, 3 soft rows, each QP started from the previous one's solution)\n");
    header();
    let mut warm_rows = Vec::new();
    for warm in [
        WarmStart::None,
        WarmStart::Primal,
        WarmStart::Dual,
        WarmStart::PrimalDual,
    ] {
        let mut row = Row::new(format!("{warm:?}"));
        let mut prev = decomposed_qp(2, 0);
        let mut ws = Workspace::new(prev.dims(), Settings::default()).expect("settings");
        let mut sol = Solution::new(prev.dims());
        ws.set_settings(Settings::default()).expect("settings");
        solve(&mut ws, &prev, &mut sol);
        ws.set_settings(Settings {
            warm_start: warm,
            ..Settings::default()
        })
        .expect("settings");
        for seed in 1..=(seeds * repeats as u64) {
            let qp = decomposed_qp(2, seed % 97);
            let t = Instant::now();
            let status = solve(&mut ws, &qp, &mut sol);
            row.push(
                t.elapsed().as_secs_f64(),
                ws.info().iterations,
                status == Status::Solved,
            );
            prev = qp;
        }
        let _ = prev;
        println!("{}", row.md());
        warm_rows.push(row);
    }

    // Scaling with N (the decomposed structure on a fine grid of N intervals) and with nx.
    let ns: &[usize] = if q { &[5, 10, 100] } else { &[5, 10, 20, 50, 100] };
    let nxs: &[usize] = if q { &[3, 12] } else { &[3, 6, 12, 18, 25] };
    let (sseeds, srep) = if q { (5, 2) } else { (20, 10) };
    println!("\n## Scaling with the horizon N (decomposed structure, 3 soft rows, 10 ms grid)\n");
    header();
    let mut by_n = Vec::new();
    let mut curve_ours = Vec::new();
    let mut curve_iter = Vec::new();
    let mut curve_cl = Vec::new();
    for &n in ns {
        let mut a = Row::new(format!("ours, N = {n}"));
        let mut b = Row::new(format!("Clarabel, N = {n}"));
        for seed in 0..sseeds {
            let qp = decomposed_qp_grid(2, n, 0, seed);
            ours(&mut a, &qp, srep);
            clarabel(&mut b, &qp, 1);
        }
        println!("{}\n{}", a.md(), b.md());
        let per_iter = a.quantile(0.5) / a.median_iterations().max(1) as f64;
        curve_ours.push((n as f64, a.quantile(0.5) * 1e6));
        curve_iter.push((n as f64, per_iter * 1e6));
        curve_cl.push((n as f64, b.quantile(0.5) * 1e6));
        by_n.push(a);
        by_n.push(b);
    }
    let med = |n: usize| {
        by_n.iter()
            .find(|r| r.name == format!("ours, N = {n}"))
            .map_or(f64::NAN, |r| r.quantile(0.5))
    };
    let linear = med(100) / med(10);
    println!("\nt(N = 100) / t(N = 10) by median: {linear:.2} (target ≤ 12)");

    println!("\n## Scaling with the state size nx (random OCP-QPs, N = 15, nu = 3, 6 general rows)\n");
    header();
    let mut by_nx = Vec::new();
    let mut nx_ours = Vec::new();
    let mut nx_cl = Vec::new();
    for &nx in nxs {
        let mut a = Row::new(format!("ours, nx = {nx}"));
        let mut b = Row::new(format!("Clarabel, nx = {nx}"));
        for seed in 0..sseeds {
            let qp = random_qp(
                &Shape {
                    n: 15,
                    nx: Some(nx),
                    nu: Some(3),
                    free_x0: false,
                    ng: 6,
                    ..Shape::default()
                },
                seed,
            );
            ours(&mut a, &qp, srep);
            clarabel(&mut b, &qp, 1);
        }
        println!("{}\n{}", a.md(), b.md());
        nx_ours.push((nx as f64, a.quantile(0.5) * 1e6));
        nx_cl.push((nx as f64, b.quantile(0.5) * 1e6));
        by_nx.push(a);
        by_nx.push(b);
    }

    if let Some(dir) = std::env::var_os("QP_IMG_DIR") {
        let dir = std::path::PathBuf::from(dir);
        let n_curves: Vec<Curve> = vec![
            ("nmpc-qp".into(), curve_ours),
            ("nmpc-qp, per iteration".into(), curve_iter),
            ("Clarabel".into(), curve_cl),
        ];
        let nx_curves: Vec<Curve> = vec![("nmpc-qp".into(), nx_ours), ("Clarabel".into(), nx_cl)];
        for (file, label, curves) in [
            ("qp_n.svg", "horizon N (decomposed QP, 10 ms grid)", &n_curves),
            ("qp_nx.svg", "state size nx (random QPs, N = 15)", &nx_curves),
        ] {
            let path = dir.join(file);
            if let Err(e) = plot_curves(&path.to_string_lossy(), label, "median solve time [µs]", 1.0, curves) {
                eprintln!("plot {}: {e}", path.display());
            }
        }
    }
    if let Some(path) = std::env::var_os("QP_JSON") {
        let j = |rs: &[Row]| rs.iter().map(Row::json).collect::<Vec<_>>().join(",\n");
        let text = format!(
            "{{\"decomposed\":[{}],\n\"warm\":[{}],\n\"horizon\":[{}],\n\"states\":[{}],\n\"linear_ratio\":{:e}}}\n",
            j(&rows),
            j(&warm_rows),
            j(&by_n),
            j(&by_nx),
            linear
        );
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("QP_JSON: {e}");
        }
    }
}
