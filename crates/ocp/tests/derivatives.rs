//! Every derivative handed to IPOPT, against central finite differences at random points, for
//! both formulations; and IPOPT's own second-order derivative checker.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::derivatives::{
    check_against_central_differences, ipopt_checker_finds_no_error, random_spheres, random_v3, random_x,
};
use nalgebra::Vector3;
use nmpc_kinematics::Robot;
use nmpc_ocp::{Formulation, OcpSettings, Problem, Sphere};
use rand::{Rng, SeedableRng, rngs::StdRng};

fn problem(formulation: Formulation, rng: &mut StdRng) -> Problem {
    let settings = OcpSettings {
        formulation,
        // Three fine intervals and a coarse tail of two: every coefficient of the non-uniform
        // grid (the fine-to-coarse transition included) is checked.
        intervals: 3,
        tail_intervals: 2,
        tail_dt: 0.04,
        max_spheres: 3,
        ..OcpSettings::default()
    };
    let mut p = Problem::new(Robot::staubli_tx2_90(), settings).unwrap();
    let v3 = random_v3;
    let reference: Vec<_> = (0..5).map(|_| v3(rng, 0.6)).collect();
    let spheres = random_spheres(rng);
    p.set_instance(
        0.5,
        &v3(rng, 1.0),
        &[v3(rng, 1.0), v3(rng, 1.0)],
        &reference,
        &spheres,
        (-0.3, 0.2),
    )
    .unwrap();
    p
}

/// A point like those IPOPT visits: slow inputs, wrist points on the arm's forward kinematics
/// (so the objective has its working size and the forward differences of IPOPT's checker are not
/// swamped by rounding).
fn realistic_x(p: &Problem, rng: &mut StdRng) -> Vec<f64> {
    let mut x = random_x(p, rng);
    let k = p.intervals();
    let differential = p.settings().formulation == Formulation::Differential;
    let (nx, q_in_x) = if differential { (6, 3) } else { (3, 0) };
    for kappa in 0..=k {
        let at = kappa * (nx + 3);
        let q = Vector3::new(x[at + q_in_x], x[at + q_in_x + 1], x[at + q_in_x + 2]);
        if differential {
            let w = p.robot().wrist_point(&q);
            x[at..at + 3].copy_from_slice(w.as_slice());
        }
        if kappa < k {
            for i in 0..3 {
                x[at + nx + i] *= 0.3;
            }
        }
    }
    for v in &mut x[(k + 1) * nx + k * 3..] {
        *v = v.abs() * 1e-6;
    }
    x
}

/// Re-targets `p` so that its reference lies within a centimetre of the wrist points of `x`.
fn track_nearby(p: &mut Problem, x: &[f64], rng: &mut StdRng) {
    let k = p.intervals();
    let (nx, q_in_x) = if p.settings().formulation == Formulation::Differential {
        (6, 3)
    } else {
        (3, 0)
    };
    let q = |kappa: usize| {
        Vector3::new(
            x[kappa * (nx + 3) + q_in_x],
            x[kappa * (nx + 3) + q_in_x + 1],
            x[kappa * (nx + 3) + q_in_x + 2],
        )
    };
    let reference: Vec<_> = (1..=k)
        .map(|kappa| p.robot().wrist_point(&q(kappa)) + Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01)))
        .collect();
    let d = p.instance().clone();
    let spheres: Vec<Sphere> = d.spheres.iter().flatten().copied().collect();
    p.set_instance(d.t0, &q(0), &d.u_prev, &reference, &spheres, d.band)
        .unwrap();
}

#[test]
fn gradient_jacobian_and_hessian_match_central_differences() {
    let mut rng = StdRng::seed_from_u64(42);
    for formulation in [Formulation::Differential, Formulation::Direct] {
        for trial in 0..5 {
            let mut p = problem(formulation, &mut rng);
            let x = random_x(&p, &mut rng);
            check_against_central_differences(&mut p, &x, &mut rng, &format!("{formulation:?} trial {trial}"));
        }
    }
}

/// IPOPT runs with its default checker settings.
#[test]
fn ipopt_second_order_derivative_checker_finds_no_error() {
    let mut rng = StdRng::seed_from_u64(7);
    for formulation in [Formulation::Differential, Formulation::Direct] {
        let mut p = problem(formulation, &mut rng);
        let x0 = realistic_x(&p, &mut rng);
        track_nearby(&mut p, &x0, &mut rng);
        ipopt_checker_finds_no_error(p, &x0, &format!("derivative-test-{formulation:?}"));
    }
}
