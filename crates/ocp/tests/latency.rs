//! The latency model of the real-time simulation ([`Nmpc::simulate_latency`], issue 16): a solve
//! started in the step at `t` (from the state at `t + h` that step's command leaves) that took
//! `w` of wall time is used from the first command due at or after `t + w`, the arm follows the
//! plan it had meanwhile, and a solve over its deadline is never adopted (with or without the
//! latency model).
//!
//! The solver here is IPOPT behind a wrapper that reports a fixed wall time for every solve, so
//! that the solves take an exact time on the simulated clock whatever the machine's load.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nmpc_ocp::ipopt::{SolveReport, Solver};
use nmpc_ocp::{HorizonOcp, Nmpc, OcpSettings, OcpSolver, Problem, Result, flags};
use std::time::Instant;

/// IPOPT, with every solve reported to take `MS` milliseconds.
struct Slow<const MS: u64>(Solver<Problem>);

impl<const MS: u64> OcpSolver<Problem> for Slow<MS> {
    fn build(ocp: Problem, settings: &OcpSettings) -> Result<Self> {
        Ok(Self(OcpSolver::build(ocp, settings)?))
    }
    forward_solver!(0, Problem);
    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        let mut report = OcpSolver::solve(&mut self.0, warm, deadline);
        report.seconds = MS as f64 * 1e-3;
        report
    }
}

fn slow_controller<const MS: u64>(solve_deadline: f64) -> (Nmpc<Problem, Slow<MS>>, nalgebra::Vector6<f64>) {
    let robot = nmpc_kinematics::Robot::staubli_tx2_90();
    let q0 = start_q(&robot, -0.405);
    let settings = nmpc_ocp::ControllerSettings {
        solve_deadline,
        ..deterministic()
    };
    let mut c = Nmpc::<Problem, Slow<MS>>::new(robot, settings, &q0).unwrap();
    c.set_goal(&goal_pose(-0.405), T0, Some(DURATION)).unwrap();
    (c, q0)
}

/// Solves of 41 ms against a 40 ms control horizon: each plan is used from
/// the first command due at or after its start plus its wall time, not before and not later;
/// the commands in between come from the plan before, and the goal is still reached. (A plan
/// covers 100 ms, so the next one, started on its arrival, comes in time while `2 w` stays
/// under 100 ms; a longer solve stops the arm, which the count below reports.)
#[test]
fn a_solve_longer_than_the_control_horizon_leaves_the_arm_on_the_previous_plan_for_that_long() {
    let (mut c, q0) = slow_controller::<41>(f64::INFINITY);
    c.simulate_latency(true);
    let h = c.settings().cycle;
    let mut q = q0;
    let mut adopted = 0;
    let mut stopping = 0;
    let mut last_t0 = f64::NEG_INFINITY;
    for i in 0..(3.5 / h).round() as usize {
        let t = i as f64 * h;
        let (cmd, info) = c.step(t, &q).unwrap();
        q = cmd;
        let t_command = t + h;
        let (t0, _) = c.prediction().unwrap_or((f64::NEG_INFINITY, &[]));
        if info.solved {
            adopted += 1;
            // The solve ran in the step at t0 - h (its plan starts at the state of t0).
            let ready = t0 - h + info.solve_seconds;
            assert_eq!(info.solve_seconds, 0.041);
            assert!(
                t_command >= ready - 1e-9 && t_command - h < ready - 1e-9,
                "plan of t0 = {t0:.3} s (w = {:.1} ms) used from the command at {t_command:.3} s, \
                 not from the first at or after {ready:.4} s",
                info.solve_seconds * 1e3
            );
            assert!(t0 > last_t0, "a newer solve");
            last_t0 = t0;
        } else if i > 0 {
            // Between adoptions the arm follows the plan it had: the one of `last_t0`.
            assert_eq!(t0, last_t0, "cycle {i}: the followed plan changed without an adoption");
        }
        stopping += usize::from(adopted > 0 && info.flags & flags::STOPPING != 0);
    }
    // 3.5 s at one solve per 11 cycles: the solve of the step at t is busy until t + 41 ms, so
    // the next starts in the step at t + 44 ms; its result is in time for the command of
    // t + 44 ms (made in the step at t + 40 ms). The next plan always arrives before the last
    // one's 100 ms run out.
    assert_eq!(stopping, 0, "stopping cycles after the first plan");
    assert!((78..=80).contains(&adopted), "{adopted} plans adopted");
    let (p, o) = pose_errors(c.robot(), &q, &goal_pose(-0.405));
    assert!(p <= 1e-4 && o <= 1e-3, "final errors {p} m, {o}");
}

/// Every solve takes 35 ms against a 30 ms deadline: however it ended (converged, for IPOPT),
/// it is late, and no plan is ever adopted, with the latency model on or off. The arm holds
/// still at its start, and every report says DEADLINE_HIT.
#[test]
fn a_solve_over_the_deadline_is_never_adopted() {
    for latency in [false, true] {
        let (mut c, q0) = slow_controller::<35>(0.030);
        c.simulate_latency(latency);
        let h = c.settings().cycle;
        let mut q = q0;
        let cycles = (1.0 / h).round() as usize;
        let mut hits = 0;
        for i in 0..cycles {
            let (cmd, info) = c.step(i as f64 * h, &q).unwrap();
            q = cmd;
            assert!(!info.solved, "latency {latency}: cycle {i} adopted a late plan");
            hits += usize::from(info.flags & flags::DEADLINE_HIT != 0);
        }
        // Without the model every step tries a solve and reports it; with it, a report arrives
        // with the first command due at or after its solve's end (one per 8 cycles: 35 ms on
        // the 4 ms grid, and the next solve starts in the step the report arrives in).
        if latency {
            assert_eq!(hits, cycles / 8, "{hits} of {cycles}");
        } else {
            assert_eq!(hits, cycles);
        }
        assert!(
            (q - q0).amax() <= 1e-12,
            "latency {latency}: the arm moved without a plan"
        );
        assert_eq!(c.prediction(), None);
    }
}

/// The controller with the wrapper and the latency model off is the ordinary one: the wrapper
/// itself changes nothing (the control for the two tests above).
#[test]
fn the_wrapper_alone_changes_nothing() {
    let (mut slow, q0) = slow_controller::<0>(f64::INFINITY);
    // Reporting 0 s changes nothing either without the latency model.
    let (mut plain, _) = paper_controller(deterministic(), -0.405);
    let h = plain.settings().cycle;
    let (mut a, mut b) = (q0, q0);
    for i in 0..(1.0 / h).round() as usize {
        let t = i as f64 * h;
        a = slow.step(t, &a).unwrap().0;
        b = plain.step(t, &b).unwrap().0;
        assert_eq!(a, b, "cycle {i}");
    }
    let _ = <Problem as HorizonOcp>::WRIST;
}
