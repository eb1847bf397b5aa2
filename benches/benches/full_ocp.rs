//! Criterion benchmark of one warm re-solve of the full OCP (both formulations, Table 3 cases,
//! k = 10) at t = 1.0 s of the paper's motion: the full-system counterpart of `ocp`.
//!
//! `cargo bench -p nmpc-benches --bench full_ocp`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use nmpc_benches::{Case, paper_controller};
use nmpc_kinematics::Robot;
use nmpc_ocp::full::FullProblem;
use nmpc_ocp::ipopt::{OptionValue, Solver};
use nmpc_ocp::{Formulation, OcpSettings, Sphere};
use std::time::Duration;

/// The full OCP at t = 1.0 s of the paper's motion, converged once from the reference.
fn instance(case: Case, formulation: Formulation, k: usize) -> Option<Solver<FullProblem>> {
    let (c, _) = paper_controller(case, Formulation::Differential, k);
    let robot: Robot = c.robot().clone();
    let reference = c.reference();
    let (t, dt) = (1.0, 0.01);
    let settings = OcpSettings {
        formulation,
        intervals: k,
        max_spheres: usize::from(case != Case::NoObstacle),
        height_band: case == Case::ObstacleAndBand,
        ..OcpSettings::default()
    };
    let problem = FullProblem::new(robot.clone(), settings).unwrap_or_else(|e| panic!("problem: {e}"));
    let options = [
        ("tol", OptionValue::Num(1e-8)),
        ("nlp_scaling_method", OptionValue::Str("none".into())),
        ("min_refinement_steps", OptionValue::Int(0)),
        ("mumps_scaling", OptionValue::Int(0)),
    ];
    let mut solver = Solver::new(problem, &options).unwrap_or_else(|e| panic!("solver: {e}"));
    let tau = solver.nlp().stage_times().to_vec();
    let poses: Vec<_> = tau[1..]
        .iter()
        .map(|s| {
            let p = reference.tool_pose(&robot, t + s);
            (p.translation.vector, p.rotation)
        })
        .collect();
    let spheres: Vec<Sphere> = if case == Case::NoObstacle {
        Vec::new()
    } else {
        let center = reference.wrist_point(&robot, 1.25) + Vector3::new(0.0, 0.0, 0.15);
        vec![Sphere {
            center,
            velocity: Vector3::zeros(),
            radius: 0.05,
            time: 0.0,
        }]
    };
    let band = if case == Case::ObstacleAndBand {
        (-0.228, -0.145)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    };
    let u = |t: f64| reference.velocity(t);
    let set = solver.nlp_mut().set_instance(
        t,
        &reference.position(t),
        &[u(t - 0.005), u(t - 0.015)],
        &poses,
        &spheres,
        band,
    );
    if let Err(e) = set {
        panic!("instance: {e}");
    }
    let mut x = solver.point().x.clone();
    for (i, s) in tau.iter().enumerate() {
        let v = u(t + s + 0.5 * dt);
        solver
            .nlp()
            .write_guess(&mut x, i, &reference.position(t + s), (i < tau.len() - 1).then_some(&v));
    }
    solver.point_mut().x.copy_from_slice(&x);
    let first = solver.solve(None);
    if !first.status.is_optimal() {
        eprintln!(
            "{} {formulation:?} k={k}: no converged instance to re-solve from ({first:?})",
            case.name()
        );
        return None;
    }
    solver.set_warm_start(true);
    Some(solver)
}

fn full_ocp(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_ocp");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    for case in Case::ALL {
        for formulation in [Formulation::Differential, Formulation::Direct] {
            let Some(mut solver) = instance(case, formulation, 10) else {
                continue;
            };
            let start = solver.point().clone();
            g.bench_function(
                format!("warm re-solve at t = 1 s: {} {formulation:?} k=10", case.name()),
                |b| {
                    b.iter(|| {
                        solver.point_mut().copy_from(&start);
                        solver.solve(None)
                    })
                },
            );
        }
    }
    g.finish();
}

criterion_group!(benches, full_ocp);
criterion_main!(benches);
