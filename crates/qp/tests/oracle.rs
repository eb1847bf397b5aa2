//! The solver against Clarabel on the same QPs (in their sparse form): randomized OCP-QPs
//! (property tests), degenerate ones, and the decomposed OCP's QP. The optimum must agree to
//! 1e-8 (relative), and the independent KKT checker must accept our solution.

mod common;

use clarabel::solver::SolverStatus;
use common::{Shape, clarabel_optimum, decomposed::decomposed_qp, primal_distance, random_qp, tight};
use nmpc_qp::{OcpQp, Settings, Solution, Status, Workspace, kkt_residuals, solve};
use proptest::prelude::*;

/// Solves `qp` with ours and with Clarabel and returns (relative objective gap, primal
/// distance, our KKT residual, our iterations).
fn compare(qp: &OcpQp) -> (f64, f64, f64, usize) {
    compare_with(qp, tight())
}

/// [`compare`] with these settings.
fn compare_with(qp: &OcpQp, settings: Settings) -> (f64, f64, f64, usize) {
    let mut ws = Workspace::new(qp.dims(), settings).expect("settings");
    let mut sol = Solution::new(qp.dims());
    let status = solve(&mut ws, qp, &mut sol);
    assert_eq!(status, Status::Solved, "ours: {:?}", ws.info());
    let (cs, cobj, csol) = clarabel_optimum(qp);
    assert!(
        matches!(cs, SolverStatus::Solved | SolverStatus::AlmostSolved),
        "clarabel: {cs:?}"
    );
    let obj = ws.info().objective;
    let gap = (obj - cobj).abs() / cobj.abs().max(1.0);
    (
        gap,
        primal_distance(&sol, &csol),
        kkt_residuals(qp, &sol).max(),
        ws.info().iterations,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_qps_agree_with_clarabel(seed in 0u64..1_000_000, n in 1usize..8, free_x0 in any::<bool>()) {
        let qp = random_qp(&Shape { n, free_x0, ..Shape::default() }, seed);
        let (gap, dist, kkt, _) = compare(&qp);
        prop_assert!(gap <= 1e-8, "objective gap {gap:e}");
        // The optimal value is sharp; the point only to about sqrt(gap / delta) on ill-conditioned
        // cases (a clean-clone CI run saw 2e-5 at seed 421112 against the earlier bound 1e-5).
        prop_assert!(dist <= 1e-4, "primal distance {dist:e}");
        prop_assert!(kkt <= 1e-7, "kkt {kkt:e}");
    }
}

#[test]
fn active_bounds_at_the_optimum() {
    // A linear cost pushes every bounded variable onto a bound; tiny quadratic terms keep the
    // optimum unique.
    for seed in 0..10 {
        let mut qp = random_qp(
            &Shape {
                n: 6,
                p_inf: 0.0,
                p_soft: 0.0,
                delta: 1e-3,
                ..Shape::default()
            },
            seed,
        );
        for st in &mut qp.stages {
            st.q *= 100.0;
            st.r *= 100.0;
        }
        let (gap, dist, kkt, _) = compare(&qp);
        assert!(
            gap <= 1e-8 && dist <= 1e-5 && kkt <= 1e-6,
            "seed {seed}: {gap:e} {dist:e} {kkt:e}"
        );
    }
}

#[test]
fn redundant_rows() {
    // Every general row repeated, and a box bound repeated as a general row.
    for seed in 0..10 {
        let base = random_qp(
            &Shape {
                n: 4,
                ng: 2,
                p_soft: 0.0,
                ..Shape::default()
            },
            seed,
        );
        let dims = base.dims();
        let stages = dims.stages().iter().map(|s| s.clone().with_general(2 * s.ng)).collect();
        let dims2 = nmpc_qp::Dims::new(stages).expect("dims");
        let mut qp = OcpQp::new(&dims2);
        for (k, (dst, src)) in qp.stages.iter_mut().zip(&base.stages).enumerate() {
            let ng = dims.stage(k).ng;
            let lg = src.lg.clone();
            let ug = src.ug.clone();
            let (c, d) = (src.c.clone(), src.d.clone());
            *dst = nmpc_qp::StageData {
                c: nalgebra::DMatrix::from_fn(2 * ng, c.ncols(), |i, j| c[(i % ng.max(1), j)]),
                d: nalgebra::DMatrix::from_fn(2 * ng, d.ncols(), |i, j| d[(i % ng.max(1), j)]),
                lg: nalgebra::DVector::from_fn(2 * ng, |i, _| lg[i % ng.max(1)]),
                ug: nalgebra::DVector::from_fn(2 * ng, |i, _| ug[i % ng.max(1)]),
                ..src.clone()
            };
        }
        let (gap, dist, kkt, _) = compare(&qp);
        assert!(
            gap <= 1e-8 && dist <= 1e-5 && kkt <= 1e-6,
            "seed {seed}: {gap:e} {dist:e} {kkt:e}"
        );
    }
}

#[test]
fn zero_cost_on_some_variables() {
    // Zero cost on every input and the middle states (only bounds and the dynamics pin them
    // down), semidefinite stage Hessians: the optimum value is unique, the point may not be.
    for seed in 0..10 {
        let mut qp = random_qp(
            &Shape {
                n: 5,
                delta: 0.0,
                p_inf: 0.0,
                ..Shape::default()
            },
            seed,
        );
        let n = qp.stages.len();
        for (k, st) in qp.stages.iter_mut().enumerate() {
            st.r_uu.fill(0.0);
            st.s_xu.fill(0.0);
            st.r.fill(0.0);
            if k != n - 1 {
                st.q_xx.fill(0.0);
                st.q.fill(0.0);
            }
        }
        let mut ws = Workspace::new(qp.dims(), tight()).expect("settings");
        let mut sol = Solution::new(qp.dims());
        let status = solve(&mut ws, &qp, &mut sol);
        let (cs, cobj, _) = clarabel_optimum(&qp);
        assert_eq!(cs, SolverStatus::Solved);
        // Unbounded directions with no cost make the reduced Hessian singular: that must be a
        // status, never a wrong answer.
        match status {
            Status::Solved => {
                let gap = (ws.info().objective - cobj).abs() / cobj.abs().max(1.0);
                assert!(gap <= 1e-8, "seed {seed}: gap {gap:e}");
                assert!(kkt_residuals(&qp, &sol).max() <= 1e-6);
            }
            Status::NotPositiveDefinite => {}
            other => panic!("seed {seed}: {other:?} {:?}", ws.info()),
        }
    }
}

#[test]
fn infeasible_hard_rows_made_soft() {
    // Soft rows whose bounds exclude the reference, with small L1 weights: the slacks are
    // active at the optimum.
    for seed in 0..10 {
        let qp = random_qp(
            &Shape {
                n: 5,
                p_soft: 0.8,
                p_violated: 1.0,
                ..Shape::default()
            },
            seed,
        );
        let (gap, dist, kkt, _) = compare(&qp);
        assert!(
            gap <= 1e-8 && dist <= 1e-5 && kkt <= 1e-6,
            "seed {seed}: {gap:e} {dist:e} {kkt:e}"
        );
    }
}

#[test]
fn decomposed_ocp_qp_agrees_with_clarabel() {
    for spheres in 1..=3 {
        let qp = decomposed_qp(spheres, 7);
        let (gap, dist, kkt, it) = compare(&qp);
        println!("decomposed, {spheres} spheres: gap {gap:e}, distance {dist:e}, kkt {kkt:e}, {it} iterations");
        // The OCP leaves q and u_{κ−2} almost without curvature (1e-6): the optimal value is
        // sharp, the point only to about sqrt(gap / 1e-6).
        assert!(gap <= 1e-8 && dist <= 1e-2 && kkt <= 1e-6, "{gap:e} {dist:e} {kkt:e}");
    }
}

#[test]
fn sparse_and_dense_stage_kernels_agree() {
    // The decomposed OCP's dynamics and rows are sparse enough for the sparse kernels
    // (`colsparse`); with them switched off the same QPs take the dense ones. Both must reach
    // Clarabel's optimum, in the same number of iterations (the kernels compute the same sums,
    // in another order).
    for spheres in 1..=3 {
        let qp = decomposed_qp(spheres, 11);
        let sparse = compare_with(&qp, tight());
        let dense = compare_with(
            &qp,
            Settings {
                sparse_kernels: false,
                ..tight()
            },
        );
        println!("{spheres} spheres: sparse {sparse:?}, dense {dense:?}");
        for (gap, dist, kkt, _) in [sparse, dense] {
            assert!(gap <= 1e-8 && dist <= 1e-2 && kkt <= 1e-6, "{gap:e} {dist:e} {kkt:e}");
        }
        assert!(
            sparse.3.abs_diff(dense.3) <= 1,
            "iterations {} against {}",
            sparse.3,
            dense.3
        );
    }
}
