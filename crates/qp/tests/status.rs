//! Every outcome is a status: solved, iteration limit, deadline, primal infeasible, not positive
//! definite, invalid data (which leaves the solution unchanged). Also: exact L1 penalties, warm
//! starts, and two workspaces solving on two threads at once.

mod common;

use std::time::Duration;

use common::{Shape, clarabel_optimum, decomposed::decomposed_qp, random_qp, tight};
use nmpc_qp::{Dims, OcpQp, Settings, Solution, StageDims, Status, WarmStart, Workspace, kkt_residuals, solve};

fn solved(qp: &OcpQp, settings: Settings) -> (Status, Workspace, Solution) {
    let mut ws = Workspace::new(qp.dims(), settings).expect("settings");
    let mut sol = Solution::new(qp.dims());
    let status = solve(&mut ws, qp, &mut sol);
    (status, ws, sol)
}

/// x1 = x0 + u0, x0 = 0 (folded), |u0| ≤ 1, x1 ≥ 5: no point satisfies it.
fn infeasible() -> OcpQp {
    let dims = Dims::new(vec![
        StageDims::new(0, 1).with_all_box_u(),
        StageDims::new(1, 0).with_box_x(&[0]),
    ])
    .expect("dims");
    let mut qp = OcpQp::new(&dims);
    qp.stages[0].b[(0, 0)] = 1.0;
    qp.stages[0].r_uu[(0, 0)] = 1.0;
    qp.stages[0].lbu[0] = -1.0;
    qp.stages[0].ubu[0] = 1.0;
    qp.stages[1].q_xx[(0, 0)] = 1.0;
    qp.stages[1].lbx[0] = 5.0;
    qp
}

#[test]
fn infeasible_hard_rows_are_reported() {
    let (status, ws, sol) = solved(&infeasible(), Settings::default());
    assert_eq!(status, Status::PrimalInfeasible, "{:?}", ws.info());
    assert!(sol.x[1][0].is_finite() && sol.u[0][0].is_finite());
}

#[test]
fn the_same_rows_soft_are_solved_with_their_slack() {
    let base = infeasible();
    let dims = Dims::new(vec![
        StageDims::new(0, 1).with_all_box_u(),
        StageDims::new(1, 0).with_box_x(&[0]).with_soft(&[0]),
    ])
    .expect("dims");
    let mut qp = OcpQp::new(&dims);
    for (d, s) in qp.stages.iter_mut().zip(&base.stages) {
        let (zl, zu, zl2, zu2) = (d.zl.clone(), d.zu.clone(), d.zl2.clone(), d.zu2.clone());
        *d = nmpc_qp::StageData {
            zl,
            zu,
            zl2,
            zu2,
            ..s.clone()
        };
    }
    qp.stages[1].zl[0] = 100.0;
    let (status, _, sol) = solved(&qp, Settings::default());
    assert_eq!(status, Status::Solved);
    // u0 = 1 at its bound, x1 = 1, the lower slack 4.
    assert!((sol.u[0][0] - 1.0).abs() < 1e-7);
    assert!((sol.sl[1][0] - 4.0).abs() < 1e-7);
}

#[test]
fn an_indefinite_reduced_hessian_is_reported() {
    // Negative curvature on a free input: unbounded below.
    let mut qp = random_qp(
        &Shape {
            n: 3,
            ..Shape::default()
        },
        5,
    );
    let dims = Dims::new(vec![StageDims::new(1, 1), StageDims::new(1, 0)]).expect("dims");
    let mut q2 = OcpQp::new(&dims);
    q2.stages[0].q_xx[(0, 0)] = 1.0;
    q2.stages[0].r_uu[(0, 0)] = -1.0;
    q2.stages[0].a[(0, 0)] = 1.0;
    q2.stages[1].q_xx[(0, 0)] = 1.0;
    let (status, ws, _) = solved(&q2, Settings::default());
    assert_eq!(status, Status::NotPositiveDefinite, "{:?}", ws.info());
    // The same through a random QP: one stage's R made negative definite.
    let nu = qp.dims().stage(1).nu;
    if nu > 0 {
        qp.stages[1].r_uu = -nalgebra::DMatrix::identity(nu, nu) * 1e3;
        qp.stages[1].lbu.fill(f64::NEG_INFINITY);
        qp.stages[1].ubu.fill(f64::INFINITY);
        let (status, _, _) = solved(&qp, Settings::default());
        assert_ne!(status, Status::Solved);
    }
}

#[test]
fn non_finite_data_changes_nothing() {
    let qp0 = random_qp(&Shape::default(), 3);
    let mut ws = Workspace::new(qp0.dims(), Settings::default()).expect("settings");
    let mut sol = Solution::new(qp0.dims());
    assert_eq!(solve(&mut ws, &qp0, &mut sol), Status::Solved);
    let before = sol.clone();
    for poison in [f64::NAN, f64::INFINITY] {
        let mut qp = qp0.clone();
        qp.stages[1].q[0] = poison;
        assert_eq!(solve(&mut ws, &qp, &mut sol), Status::InvalidData);
        assert_eq!(sol, before);
        let mut qp = qp0.clone();
        if !qp.stages[0].lbu.is_empty() {
            qp.stages[0].lbu[0] = f64::NAN;
            assert_eq!(solve(&mut ws, &qp, &mut sol), Status::InvalidData);
        }
    }
    // A bound of the wrong side, a negative slack weight.
    let mut qp = qp0.clone();
    if !qp.stages[0].ubu.is_empty() {
        qp.stages[0].ubu[0] = f64::NEG_INFINITY;
        assert_eq!(solve(&mut ws, &qp, &mut sol), Status::InvalidData);
    }
    // A warm start from a poisoned solution.
    ws.set_settings(Settings {
        warm_start: WarmStart::Primal,
        ..Settings::default()
    })
    .expect("settings");
    let mut bad = before.clone();
    bad.x[1][0] = f64::NAN;
    assert_eq!(solve(&mut ws, &qp0, &mut bad), Status::InvalidData);
    // A QP of other dimensions.
    let other = random_qp(
        &Shape {
            n: 2,
            ..Shape::default()
        },
        4,
    );
    assert_eq!(solve(&mut ws, &other, &mut sol), Status::InvalidData);
    assert_eq!(sol, before);
    assert_eq!(ws.info().status, Status::InvalidData);
}

#[test]
fn iteration_cap_and_deadline() {
    let qp = decomposed_qp(2, 1);
    let (status, ws, sol) = solved(
        &qp,
        Settings {
            max_iter: 2,
            ..Settings::default()
        },
    );
    assert_eq!(status, Status::MaxIterations);
    assert_eq!(ws.info().iterations, 2);
    assert!(sol.x.iter().all(|x| x.iter().all(|v| v.is_finite())));
    let (status, ws, _) = solved(
        &qp,
        Settings {
            time_limit: Some(Duration::ZERO),
            ..Settings::default()
        },
    );
    assert_eq!(status, Status::DeadlineHit);
    assert_eq!(ws.info().iterations, 0);
    assert!(
        Settings {
            tau: 1.0,
            ..Settings::default()
        }
        .validate()
        .is_err()
    );
    assert!(
        Workspace::new(
            qp.dims(),
            Settings {
                mu0: f64::NAN,
                ..Settings::default()
            }
        )
        .is_err()
    );
}

#[test]
fn exact_l1_penalties_keep_the_slacks_at_zero() {
    // Solve the hard QP, then make every row soft with an L1 weight above its multiplier: the
    // optimum is the same and every slack is zero.
    for seed in 0..10 {
        let hard = random_qp(
            &Shape {
                n: 5,
                p_soft: 0.0,
                ..Shape::default()
            },
            seed,
        );
        let (status, _, hsol) = solved(&hard, Settings::default());
        assert_eq!(status, Status::Solved);
        let lam_max = hsol
            .lam_lb
            .iter()
            .chain(&hsol.lam_ub)
            .fold(0.0f64, |m, v| m.max(v.amax()));
        let stages = hard
            .dims()
            .stages()
            .iter()
            .map(|s| {
                let all: Vec<usize> = (0..s.nc()).collect();
                s.clone().with_soft(&all)
            })
            .collect();
        let dims = Dims::new(stages).expect("dims");
        let mut soft = OcpQp::new(&dims);
        for (d, s) in soft.stages.iter_mut().zip(&hard.stages) {
            let nc = d.zl.len();
            let w = nalgebra::DVector::from_element(nc, 2.0 * lam_max + 1.0);
            *d = nmpc_qp::StageData {
                zl: w.clone(),
                zu: w,
                zl2: nalgebra::DVector::zeros(nc),
                zu2: nalgebra::DVector::zeros(nc),
                ..s.clone()
            };
        }
        let (status, ws, ssol) = solved(&soft, tight());
        assert_eq!(status, Status::Solved, "seed {seed}: {:?}", ws.info());
        let slack_max = ssol.sl.iter().chain(&ssol.su).fold(0.0f64, |m, v| m.max(v.amax()));
        assert!(slack_max < 1e-7, "seed {seed}: slack {slack_max:e}");
        let (_, cobj, _) = clarabel_optimum(&hard);
        let gap = (ws.info().objective - cobj).abs() / cobj.abs().max(1.0);
        assert!(gap <= 1e-8, "seed {seed}: objective gap {gap:e}, slack {slack_max:e}");
    }
}

#[test]
fn warm_starts_reach_the_same_optimum() {
    // A perturbed QP from the previous solution, as an SQP or MPC would solve it.
    let qp0 = decomposed_qp(2, 3);
    let qp1 = decomposed_qp(2, 4);
    for warm in [
        WarmStart::None,
        WarmStart::Primal,
        WarmStart::Dual,
        WarmStart::PrimalDual,
    ] {
        let (_, _, sol0) = solved(&qp0, Settings::default());
        let mut ws = Workspace::new(
            qp1.dims(),
            Settings {
                warm_start: warm,
                ..Settings::default()
            },
        )
        .expect("settings");
        let mut sol = sol0.clone();
        assert_eq!(solve(&mut ws, &qp1, &mut sol), Status::Solved, "{warm:?}");
        assert!(kkt_residuals(&qp1, &sol).max() < 1e-5, "{warm:?}");
        println!("{warm:?}: {} iterations", ws.info().iterations);
    }
}

#[test]
fn two_workspaces_solve_on_two_threads() {
    let qp = decomposed_qp(3, 9);
    let (_, _, want) = solved(&qp, Settings::default());
    let handles: Vec<_> = (0..2)
        .map(|_| {
            let qp = qp.clone();
            std::thread::spawn(move || {
                let (status, _, sol) = solved(&qp, Settings::default());
                (status, sol)
            })
        })
        .collect();
    for h in handles {
        let (status, sol) = h.join().expect("thread");
        assert_eq!(status, Status::Solved);
        assert_eq!(sol, want, "a solve is a function of its inputs");
    }
}
