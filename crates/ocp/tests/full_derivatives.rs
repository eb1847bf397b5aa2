//! Every derivative of the full OCP (`nmpc_ocp::full`) handed to IPOPT, against central finite
//! differences at random points, for both formulations; and IPOPT's own second-order derivative
//! checker.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use nmpc_kinematics::Robot;
use nmpc_ocp::full::FullProblem as Problem;
use nmpc_ocp::ipopt::{Nlp, OptionValue, Solver};
use nmpc_ocp::{Formulation, OcpSettings, Sphere};
use rand::{Rng, SeedableRng, rngs::StdRng};

const H: f64 = 1e-6;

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
    let v3 = |rng: &mut StdRng, a: f64| Vector3::from_fn(|_, _| rng.random_range(-a..a));
    let v6 = |rng: &mut StdRng, a: f64| Vector6::from_fn(|_, _| rng.random_range(-a..a));
    let pose = |rng: &mut StdRng| {
        let r = UnitQuaternion::from_scaled_axis(v3(rng, 3.0));
        (v3(rng, 0.6), r)
    };
    let reference: Vec<_> = (0..5).map(|_| pose(rng)).collect();
    let spheres = [
        Sphere {
            center: v3(rng, 0.5),
            velocity: v3(rng, 0.1),
            radius: 0.05,
            time: 0.3,
        },
        Sphere {
            center: v3(rng, 0.5),
            velocity: Vector3::zeros(),
            radius: 0.1,
            time: 0.0,
        },
    ];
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

/// A random point: joints in ±1.5 rad, speeds in ±2 rad/s, wrist points and slacks near their
/// values (the functions are smooth everywhere, so any point will do).
fn random_x(p: &Problem, rng: &mut StdRng) -> Vec<f64> {
    (0..p.variables()).map(|_| rng.random_range(-1.5..1.5)).collect()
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

fn assert_close(a: f64, b: f64, scale: f64, what: &str) {
    let err = (a - b).abs() / scale.max(1.0);
    assert!(
        err < 1e-6,
        "{what}: analytic {a:e} vs central difference {b:e} (rel. error {err:e})"
    );
}

fn dense_jacobian(p: &mut Problem, x: &[f64]) -> Vec<Vec<f64>> {
    let s = p.sizes();
    let (mut rows, mut cols, mut vals) = (
        vec![0; s.jacobian_nonzeros],
        vec![0; s.jacobian_nonzeros],
        vec![0.0; s.jacobian_nonzeros],
    );
    p.jacobian_structure(&mut rows, &mut cols);
    p.jacobian_values(x, &mut vals);
    let mut dense = vec![vec![0.0; s.variables]; s.constraints];
    for n in 0..vals.len() {
        dense[rows[n] as usize][cols[n] as usize] += vals[n];
    }
    dense
}

fn lagrangian_gradient(p: &mut Problem, x: &[f64], sigma: f64, lambda: &[f64]) -> Vec<f64> {
    let s = p.sizes();
    let mut g = vec![0.0; s.variables];
    p.gradient(x, &mut g);
    let jac = dense_jacobian(p, x);
    (0..s.variables)
        .map(|c| sigma * g[c] + (0..s.constraints).map(|r| lambda[r] * jac[r][c]).sum::<f64>())
        .collect()
}

#[test]
fn gradient_jacobian_and_hessian_match_central_differences() {
    let mut rng = StdRng::seed_from_u64(42);
    for formulation in [Formulation::Differential, Formulation::Direct] {
        for trial in 0..3 {
            let mut p = problem(formulation, &mut rng);
            let x = random_x(&p, &mut rng);
            let s = p.sizes();
            let what = |w: &str| format!("{formulation:?} trial {trial}: {w}");

            // Gradient.
            let mut grad = vec![0.0; s.variables];
            p.gradient(&x, &mut grad);
            let scale = grad.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for c in 0..s.variables {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += H;
                xm[c] -= H;
                let fd = (p.objective(&xp) - p.objective(&xm)) / (2.0 * H);
                assert_close(grad[c], fd, scale, &what(&format!("df/dx[{c}]")));
            }

            // Constraint Jacobian, every entry (structural zeros included).
            let jac = dense_jacobian(&mut p, &x);
            let scale = jac.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for c in 0..s.variables {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += H;
                xm[c] -= H;
                let (mut gp, mut gm) = (vec![0.0; s.constraints], vec![0.0; s.constraints]);
                p.constraints(&xp, &mut gp);
                p.constraints(&xm, &mut gm);
                for r in 0..s.constraints {
                    let fd = (gp[r] - gm[r]) / (2.0 * H);
                    assert_close(jac[r][c], fd, scale, &what(&format!("dg[{r}]/dx[{c}]")));
                }
            }

            // Lagrangian Hessian: against central differences of the Lagrangian's gradient.
            let sigma = rng.random_range(0.5..2.0);
            let lambda: Vec<f64> = (0..s.constraints).map(|_| rng.random_range(-1.0..1.0)).collect();
            let (mut rows, mut cols, mut vals) = (
                vec![0; s.hessian_nonzeros],
                vec![0; s.hessian_nonzeros],
                vec![0.0; s.hessian_nonzeros],
            );
            p.hessian_structure(&mut rows, &mut cols);
            p.hessian_values(&x, sigma, &lambda, &mut vals);
            let mut hess = vec![vec![0.0; s.variables]; s.variables];
            for n in 0..vals.len() {
                let (r, c) = (rows[n] as usize, cols[n] as usize);
                assert!(r >= c, "Hessian entry ({r}, {c}) is not in the lower triangle");
                hess[r][c] += vals[n];
                if r != c {
                    hess[c][r] += vals[n];
                }
            }
            let scale = hess.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for c in 0..s.variables {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += H;
                xm[c] -= H;
                let (gp, gm) = (
                    lagrangian_gradient(&mut p, &xp, sigma, &lambda),
                    lagrangian_gradient(&mut p, &xm, sigma, &lambda),
                );
                for r in 0..s.variables {
                    let fd = (gp[r] - gm[r]) / (2.0 * H);
                    assert_close(hess[r][c], fd, scale, &what(&format!("d2L/dx[{r}]dx[{c}]")));
                }
            }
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
        let path = std::env::temp_dir().join(format!(
            "nmpc-full-derivative-test-{formulation:?}-{}.txt",
            std::process::id()
        ));
        let mut solver = Solver::new(
            p,
            &[
                ("derivative_test", OptionValue::Str("second-order".into())),
                // IPOPT's defaults (perturbation 1e-8, tol 1e-4): its checker uses forward
                // differences, whose error on the 1e4-curvature acceleration term is O(h).
                // Check at our point, not at a random one up to 10 away from it.
                ("point_perturbation_radius", OptionValue::Num(0.0)),
                ("max_iter", OptionValue::Int(0)),
            ],
        )
        .unwrap();
        solver.open_output_file(&path, 4).unwrap();
        solver.point_mut().x.copy_from_slice(&x0);
        let _ = solver.solve(None);
        drop(solver);
        let log = std::fs::read_to_string(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        assert!(
            log.contains("Starting derivative checker for first derivatives"),
            "{formulation:?}: no first-order check:\n{log}"
        );
        assert!(
            log.contains("Starting derivative checker for second derivatives"),
            "{formulation:?}: no second-order check:\n{log}"
        );
        assert!(
            log.contains("No errors detected by derivative checker"),
            "{formulation:?}: derivative checker reports errors:\n{}",
            log.lines()
                .filter(|l| l.contains('*'))
                .take(40)
                .collect::<Vec<_>>()
                .join("\n")
        );
    }
}
