//! Scaling curves: median per-OCP solve time over the closed loop of the paper's motion (no
//! obstacle case) against the number of fine intervals `k` (5..50), and, at `k = 10`, against
//! the number of sphere slots (0..32; the spheres sit out of reach, so only their rows cost).
//! Prints the data as markdown tables and plots both curves to `docs/img/scaling_k.svg` and
//! `docs/img/scaling_spheres.svg`.
//!
//! `cargo bench -p nmpc-benches --bench scaling`
//!
//! The paper's full formulation is sampled at fewer points: one of its closed-loop runs takes
//! minutes at large `k`. The SQP backend's curves (`solver = "sqp"`, converged) are next to
//! IPOPT's for the decomposed OCP and the full (direct) one. One closed loop per point (62
//! solves, failed ones included): too few for a p99, which the report leaves out.

use nmpc_benches::{Case, Setup, Solver, closed_loop};
use nmpc_ocp::{ControllerMode, Formulation};

use nmpc_benches::Curve;

/// `SCALING_QUICK=1`: two points per curve (smoke run of `ci/bench.sh`).
fn quick() -> bool {
    std::env::var("SCALING_QUICK").is_ok_and(|v| v == "1")
}

type Line = (ControllerMode, Formulation, Solver, &'static [usize], &'static [usize]);

fn setups() -> [Line; 5] {
    const K_ALL: &[usize] = &[5, 10, 15, 20, 30, 40, 50];
    const S_ALL: &[usize] = &[0, 1, 2, 4, 8, 16, 32];
    const K_QUICK: &[usize] = &[5, 10];
    const S_QUICK: &[usize] = &[0, 8];
    if quick() {
        return [
            (
                ControllerMode::Decomposed,
                Formulation::Differential,
                Solver::Ipopt,
                K_QUICK,
                S_QUICK,
            ),
            (
                ControllerMode::Full,
                Formulation::Direct,
                Solver::Ipopt,
                K_QUICK,
                S_QUICK,
            ),
            (
                ControllerMode::Full,
                Formulation::Differential,
                Solver::Ipopt,
                K_QUICK,
                S_QUICK,
            ),
            (
                ControllerMode::Decomposed,
                Formulation::Differential,
                Solver::Sqp,
                K_QUICK,
                S_QUICK,
            ),
            (ControllerMode::Full, Formulation::Direct, Solver::Sqp, K_QUICK, S_QUICK),
        ];
    }
    [
        (
            ControllerMode::Decomposed,
            Formulation::Differential,
            Solver::Ipopt,
            K_ALL,
            S_ALL,
        ),
        (ControllerMode::Full, Formulation::Direct, Solver::Ipopt, K_ALL, S_ALL),
        (
            ControllerMode::Full,
            Formulation::Differential,
            Solver::Ipopt,
            &[5, 10, 20],
            &[0, 8, 32],
        ),
        (
            ControllerMode::Decomposed,
            Formulation::Differential,
            Solver::Sqp,
            K_ALL,
            S_ALL,
        ),
        (ControllerMode::Full, Formulation::Direct, Solver::Sqp, K_ALL, S_ALL),
    ]
}

fn measure(axis: &str, vary: impl Fn(&mut Setup, usize)) -> Vec<Curve> {
    println!("\n| controller | {axis} | solves | median [ms] | p99 [ms] | iterations median |");
    println!("|---|---|---|---|---|---|");
    let mut curves = Vec::new();
    for (mode, formulation, solver, ks, spheres) in setups() {
        let values = if axis == "k" { ks } else { spheres };
        let mut points = Vec::new();
        let mut name = String::new();
        for &v in values {
            let mut setup = Setup::table3(Case::NoObstacle, mode, formulation, 10).with_solver(solver);
            vary(&mut setup, v);
            name = format!("{}, {}", setup.name(), solver.name());
            let s = closed_loop(&setup);
            println!(
                "| {name} | {v} | {} | {:.2} | {} | {} |",
                s.count(),
                s.quantile(0.5) * 1e3,
                s.p99()
                    .map_or("– (< 300 samples)".into(), |p| format!("{:.2}", p * 1e3)),
                s.iterations_median()
            );
            points.push((v as f64, s.quantile(0.5) * 1e3));
            rows_json().push(format!(
                "{{\"axis\":\"{axis}\",\"controller\":\"{name}\",\"value\":{v},\"solves\":{},\"median_ms\":{:e},\"p99_ms\":{:e},\"iterations_median\":{}}}",
                s.count(),
                s.quantile(0.5) * 1e3,
                s.quantile(0.99) * 1e3,
                s.iterations_median()
            ));
        }
        curves.push((name, points));
    }
    curves
}

/// The measured points as JSON objects (written to `SCALING_JSON` at the end).
fn rows_json() -> std::sync::MutexGuard<'static, Vec<String>> {
    static ROWS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    ROWS.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn plot(path: &str, x_label: &str, curves: &[Curve]) -> Result<(), Box<dyn std::error::Error>> {
    nmpc_benches::plot_curves(path, x_label, "median solve time [ms]", 0.1, curves)
}

fn main() {
    // `SCALING_IMG_DIR` overrides the folder of the plots (smoke runs keep docs/img as it is).
    let dir = std::env::var("SCALING_IMG_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/img").to_string());
    let dir = dir.as_str();
    if let Err(e) = std::fs::create_dir_all(dir) {
        panic!("{dir}: {e}");
    }
    let by_k = measure("k", |s, v| s.k = v);
    let by_spheres = measure("spheres", |s, v| s.extra_spheres = v);
    for (file, label, curves) in [
        ("scaling_k.svg", "fine intervals k (tail of 5 x 0.1 s)", &by_k),
        ("scaling_spheres.svg", "sphere slots (k = 10)", &by_spheres),
    ] {
        let path = format!("{dir}/{file}");
        if let Err(e) = plot(&path, label, curves) {
            panic!("{path}: {e}");
        }
        println!("\nplotted {path}");
    }
    if let Ok(path) = std::env::var("SCALING_JSON")
        && let Err(e) = std::fs::write(&path, format!("[{}]\n", rows_json().join(",\n")))
    {
        panic!("{path}: {e}");
    }
}
