//! The derivative checks shared by `tests/derivatives.rs` (decomposed OCP) and
//! `tests/full_derivatives.rs` (full OCP): every derivative handed to IPOPT against central finite
//! differences, and IPOPT's own second-order derivative checker.

use nalgebra::Vector3;
use nmpc_ocp::Sphere;
use nmpc_ocp::ipopt::{Nlp, OptionValue, Solver};
use rand::{Rng, rngs::StdRng};

/// Step of the central differences.
pub const H: f64 = 1e-6;

/// A vector with components uniform in `(-a, a)`.
pub fn random_v3(rng: &mut StdRng, a: f64) -> Vector3<f64> {
    Vector3::from_fn(|_, _| rng.random_range(-a..a))
}

/// Two spheres of an OCP instance: one moving (centre valid at 0.3 s), one fixed.
pub fn random_spheres(rng: &mut StdRng) -> [Sphere; 2] {
    [
        Sphere {
            center: random_v3(rng, 0.5),
            velocity: random_v3(rng, 0.1),
            radius: 0.05,
            time: 0.3,
        },
        Sphere {
            center: random_v3(rng, 0.5),
            velocity: Vector3::zeros(),
            radius: 0.1,
            time: 0.0,
        },
    ]
}

/// A random point: every variable in ±1.5 (the functions are smooth everywhere, so any point will
/// do).
pub fn random_x(p: &impl Nlp, rng: &mut StdRng) -> Vec<f64> {
    (0..p.sizes().variables).map(|_| rng.random_range(-1.5..1.5)).collect()
}

/// `|a - b| / max(scale, 1) < 1e-6`.
pub fn assert_close(a: f64, b: f64, scale: f64, what: &str) {
    let err = (a - b).abs() / scale.max(1.0);
    assert!(
        err < 1e-6,
        "{what}: analytic {a:e} vs central difference {b:e} (rel. error {err:e})"
    );
}

/// The constraint Jacobian at `x` as a dense matrix (rows × variables).
pub fn dense_jacobian(p: &mut impl Nlp, x: &[f64]) -> Vec<Vec<f64>> {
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

/// `σ ∇f + Σ λ_r ∇g_r` at `x`.
pub fn lagrangian_gradient(p: &mut impl Nlp, x: &[f64], sigma: f64, lambda: &[f64]) -> Vec<f64> {
    let s = p.sizes();
    let mut g = vec![0.0; s.variables];
    p.gradient(x, &mut g);
    let jac = dense_jacobian(p, x);
    (0..s.variables)
        .map(|c| sigma * g[c] + (0..s.constraints).map(|r| lambda[r] * jac[r][c]).sum::<f64>())
        .collect()
}

/// Checks at `x` every gradient entry, every entry of the dense constraint Jacobian (structural
/// zeros included) and of the Lagrangian Hessian (random `σ`, `λ`; against central differences
/// of the Lagrangian's gradient) against central differences; `what` labels the failures.
pub fn check_against_central_differences(p: &mut impl Nlp, x: &[f64], rng: &mut StdRng, what: &str) {
    let s = p.sizes();
    let what = |w: &str| format!("{what}: {w}");

    // Gradient.
    let mut grad = vec![0.0; s.variables];
    p.gradient(x, &mut grad);
    let scale = grad.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for c in 0..s.variables {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[c] += H;
        xm[c] -= H;
        let fd = (p.objective(&xp) - p.objective(&xm)) / (2.0 * H);
        assert_close(grad[c], fd, scale, &what(&format!("df/dx[{c}]")));
    }

    // Constraint Jacobian, every entry (structural zeros included).
    let jac = dense_jacobian(p, x);
    let scale = jac.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for c in 0..s.variables {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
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
    p.hessian_values(x, sigma, &lambda, &mut vals);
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
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[c] += H;
        xm[c] -= H;
        let (gp, gm) = (
            lagrangian_gradient(p, &xp, sigma, &lambda),
            lagrangian_gradient(p, &xm, sigma, &lambda),
        );
        for r in 0..s.variables {
            let fd = (gp[r] - gm[r]) / (2.0 * H);
            assert_close(hess[r][c], fd, scale, &what(&format!("d2L/dx[{r}]dx[{c}]")));
        }
    }
}

/// Runs IPOPT's second-order derivative checker at `x0` with its default settings and asserts
/// that it ran both checks and found no error; `name` labels the log file and the failures.
pub fn ipopt_checker_finds_no_error<P: Nlp>(p: P, x0: &[f64], name: &str) {
    let path = std::env::temp_dir().join(format!("nmpc-{name}-{}.txt", std::process::id()));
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
    solver.point_mut().x.copy_from_slice(x0);
    let _ = solver.solve(None);
    drop(solver);
    let log = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    assert!(
        log.contains("Starting derivative checker for first derivatives"),
        "{name}: no first-order check:\n{log}"
    );
    assert!(
        log.contains("Starting derivative checker for second derivatives"),
        "{name}: no second-order check:\n{log}"
    );
    assert!(
        log.contains("No errors detected by derivative checker"),
        "{name}: derivative checker reports errors:\n{}",
        log.lines()
            .filter(|l| l.contains('*'))
            .take(40)
            .collect::<Vec<_>>()
            .join("\n")
    );
}
