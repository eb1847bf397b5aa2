//! Every derivative of the full OCP (`nmpc_ocp::full`) handed to IPOPT, against central finite
//! differences at random points, for both formulations; and IPOPT's own second-order derivative
//! checker.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::derivatives::{
    check_against_central_differences, ipopt_checker_finds_no_error, random_spheres, random_v3, random_x,
};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use nmpc_kinematics::Robot;
use nmpc_ocp::full::FullProblem as Problem;
use nmpc_ocp::{Formulation, OcpSettings, Sphere};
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
    let v6 = |rng: &mut StdRng, a: f64| Vector6::from_fn(|_, _| rng.random_range(-a..a));
    let pose = |rng: &mut StdRng| {
        let r = UnitQuaternion::from_scaled_axis(v3(rng, 3.0));
        (v3(rng, 0.6), r)
    };
    let reference: Vec<_> = (0..5).map(|_| pose(rng)).collect();
    let spheres = random_spheres(rng);
    p.set_instance(
        0.5,
        &v6(rng, 1.0),
        &[v6(rng, 1.0), v6(rng, 1.0)],
        &reference,
        &spheres,
        (-0.3, 0.2),
    )
    .unwrap();
    p
}

/// A point like those IPOPT visits: slow inputs, poses on the arm's forward kinematics (so the
/// objective has its working size and the forward differences of IPOPT's checker are not swamped
/// by rounding).
fn realistic_x(p: &Problem, rng: &mut StdRng) -> Vec<f64> {
    let mut x = random_x(p, rng);
    let k = p.intervals();
    let nx = if p.settings().formulation == Formulation::Differential {
        13
    } else {
        6
    };
    for kappa in 0..=k {
        let at = kappa * (nx + 6);
        let q = Vector6::from_column_slice(&x[at + nx - 6..at + nx]);
        let u = (kappa < k).then(|| Vector6::from_column_slice(&x[at + nx..at + nx + 6]) * 0.3);
        p.write_guess(&mut x, kappa, &q, u.as_ref());
    }
    for v in &mut x[(k + 1) * nx + k * 6..] {
        *v = v.abs() * 1e-6;
    }
    x
}

/// Re-targets `p` so that its reference lies within a centimetre and 0.01 rad of the poses of `x`.
fn track_nearby(p: &mut Problem, x: &[f64], rng: &mut StdRng) {
    let k = p.intervals();
    let nx = if p.settings().formulation == Formulation::Differential {
        13
    } else {
        6
    };
    let q = |kappa: usize| Vector6::from_column_slice(&x[kappa * (nx + 6) + nx - 6..kappa * (nx + 6) + nx]);
    let reference: Vec<_> = (1..=k)
        .map(|kappa| {
            let pose = p.robot().forward(&q(kappa));
            let dp = Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
            let dr = UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01)));
            (pose.translation.vector + dp, dr * pose.rotation)
        })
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
        for trial in 0..3 {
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
        ipopt_checker_finds_no_error(p, &x0, &format!("full-derivative-test-{formulation:?}"));
    }
}
