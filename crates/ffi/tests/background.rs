//! Background mode in real time (one step every 4 ms of wall time, as a PLC calls it): how fast a
//! new goal takes effect, what set-ups in quick succession do to the hand-over, and what a stalled
//! solver thread does (a miss, a controlled stop, and the motion resumed to the same goal). Each
//! `step()` is run under a counting allocator: none of them allocates on the calling thread, also
//! in the cycles that stop the arm, take a re-planned set-up, or adopt a plan of a new set-up.
//!
//! Every test runs for both OCPs (`controller.nmpc`): the decomposed one with the default 30 ms
//! deadline, and the full 6-DOF one with a 50 ms deadline (its solves take about twice as long;
//! `docs/full.md`).
//!
//! The tests take turns (`REAL_TIME`): IPOPT solves hold one process-wide lock, so two real-time
//! tests at once would delay each other's solver threads.
#![allow(clippy::unwrap_used)] // helpers outside #[test] functions

mod common;
#[path = "../../ocp/tests/common/counting.rs"]
mod counting;

use common::*;
use nmpc_decomp::NmpcStatus::*;
use nmpc_decomp::*;
use nmpc_kinematics::Robot;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

const H: f64 = 0.004;

static REAL_TIME: Mutex<()> = Mutex::new(());

/// Solve failures that a report can carry.
const FAILED: u32 = NMPC_FLAG_DEADLINE_HIT | NMPC_FLAG_INFEASIBLE | NMPC_FLAG_SOLVER_FAILED;

/// The stops of the arm and what explains each. A stop is explained by a solve that failed since
/// the last adopted plan (its deadline, on a loaded machine), or by an injected stall; a stop
/// that nothing explains is a plan the hand-over lost. The failed solve may still be running when
/// the plan runs out: its report within `window` cycles after the stop began explains it too.
#[derive(Default)]
struct Stops {
    stops: usize,
    cycles: usize,
    /// Cycles at which an unexplained stop began.
    unexplained: Vec<usize>,
    /// Cycles that reported a failed solve.
    failures: usize,
    /// A solve failed since the last adopted plan.
    failed: bool,
    /// A cold solve was reported while the arm was stopped (the goal planned again from rest).
    cold_while_stopped: bool,
    stopped: bool,
    /// A stop not explained yet, and the cycle it began at.
    pending: Option<usize>,
    /// How long a report may follow the stop it explains, cycles.
    window: usize,
}

impl Stops {
    fn new(ocp: &Ocp) -> Self {
        Self {
            window: (ocp.deadline / H).ceil() as usize + 3,
            ..Self::default()
        }
    }

    fn record(&mut self, i: usize, info: &NmpcStepInfo, excused: bool) {
        if info.flags & FAILED != 0 {
            self.failed = true;
            self.failures += 1;
            self.pending = None;
        }
        if let Some(begun) = self.pending
            && i > begun + self.window
        {
            self.unexplained.push(begun);
            self.pending = None;
        }
        if info.flags & NMPC_FLAG_STOPPING != 0 {
            self.cycles += 1;
            if !self.stopped {
                self.stops += 1;
                if !self.failed && !excused {
                    self.pending = Some(i);
                }
            }
            self.stopped = true;
            self.cold_while_stopped |= info.flags & NMPC_FLAG_COLD_START != 0;
        } else {
            self.stopped = false;
        }
        if info.solved != 0 && info.flags & FAILED == 0 {
            self.failed = false;
        }
    }

    /// The unexplained stops, once the run is over.
    fn unexplained(&mut self) -> &[usize] {
        if let Some(begun) = self.pending.take() {
            self.unexplained.push(begun);
        }
        &self.unexplained
    }
}

/// An OCP the tests run: its name and its configuration in background mode.
struct Ocp {
    name: &'static str,
    config: &'static str,
    /// `controller.solve_deadline`, s.
    deadline: f64,
    /// Duration of the paper's motion, s.
    duration: f64,
    /// Longest time from a goal to the first command that moves, s: a lead, a solve at its
    /// deadline and a cycle for the decomposed OCP (30 ms deadline + 40 ms); the full OCP's
    /// first solve of a goal takes 5-15 IPOPT iterations of 4-8 ms, one more control horizon
    /// (measured: 64 ms in 10 of 10 goals, once 100 ms).
    goal_delay: f64,
}

const DECOMPOSED: Ocp = Ocp {
    name: "decomposed",
    config: "mode = \"background\"\n",
    deadline: 0.030,
    duration: DURATION,
    goal_delay: 0.070,
};

const FULL: Ocp = Ocp {
    name: "full",
    config: "mode = \"background\"\n[controller]\nnmpc = \"full\"\nsolve_deadline = 0.05\n[ocp]\nformulation = \"direct\"\n",
    deadline: 0.050,
    duration: 3.0,
    goal_delay: 0.130,
};

fn real_time() -> MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Sleeps until wall time `start + i·H`.
fn pace(start: Instant, i: usize) {
    let due = start + Duration::from_secs_f64(i as f64 * H);
    if let Some(d) = due.checked_duration_since(Instant::now()) {
        std::thread::sleep(d);
    }
}

/// Cycles a motion test may run on past its planned length until the goal is reached (20 s).
///
/// The motion tests are about the hand-over (no plan lost, the last set-up reached, the motion
/// resumed after a stop). How soon the goal is reached depends on whether IPOPT meets its deadline
/// on this shared machine: where it does not, every miss stops the arm and the goal is planned
/// again from rest (issue 17, item 1), and the motion ends later. CI, with IPOPT at 4-5 ms per
/// iteration, saw the full arm 489 mm short after 8 s with 15 stops; so a test runs on, paced,
/// until the tool is within its tolerance of the goal and prints how long that took. It fails
/// if that never happens within `SETTLE_CYCLES`, or on any stop no failed solve explains.
const SETTLE_CYCLES: usize = 5000;

/// Whether a motion test's run is over at cycle `i` of `planned`: past its planned length with the
/// tool within `tolerance` of `goal` (m), or out of `SETTLE_CYCLES`.
fn motion_over(ctl: &Ctl, i: usize, planned: usize, q: &[f64; 6], goal: [f64; 3], tolerance: f64) -> bool {
    i + 1 >= planned + SETTLE_CYCLES || (i + 1 >= planned && goal_error(ctl, q, goal) < tolerance)
}

fn a_goal_set_while_running_takes_effect_within_a_solve_and_a_control_horizon(ocp: &Ocp) {
    let _turn = real_time();
    let mut ctl = Ctl::new(ocp.config).unwrap();
    let q0 = start_q();
    // Per goal: cycles to the first command that moves, and the failed solves reported before it.
    let mut delays = Vec::new();
    let mut failures = Vec::new();
    // What the cycles after each goal reported, for the failure message.
    let mut traces = Vec::new();
    for run in 0..5 {
        let t_reset = run as f64 * 10.0;
        assert_reset(ctl.reset(t_reset, &q0), &ctl);
        let start = Instant::now();
        let mut failed = 0;
        // Hold still for 0.3 s (solves keep coming), then set a goal that starts at once (the
        // paper's 1.5 s motion), and find the first command that moves. A shortest-duration goal
        // runs at a limit and takes its first solve 13-15 iterations, close to the 30 ms deadline
        // on this machine (docs/c-api.md); this test is about the hand-over.
        for i in 0..200 {
            pace(start, i);
            let t = t_reset + i as f64 * H;
            if i == 75 {
                assert_eq!(ctl.goal(&tool_down(GOAL), t, ocp.duration), NMPC_OK, "{}", ctl.error());
            }
            let (s, cmd, info) = ctl.step(t, &q0);
            assert!(s.wrote_command(), "run {run}, cycle {i}: {s:?} {}", ctl.error());
            if i >= 75 && info.flags & FAILED != 0 {
                failed += 1;
            }
            if i >= 75 && (info.solved != 0 || info.flags != 0) {
                traces.push(format!(
                    "run {run} +{} ms: solved {} flags {:#x} status {} {} it {:.1} ms",
                    (i - 75) * 4,
                    info.solved,
                    info.flags,
                    info.solver_status,
                    info.iterations,
                    info.solve_seconds * 1e3
                ));
            }
            if cmd.iter().zip(&q0).any(|(a, b)| (a - b).abs() > 1e-9) {
                assert!(i >= 75, "moved before the goal");
                // The command for t + H is the first to move.
                delays.push((i - 75 + 1) as f64 * H);
                failures.push(failed);
                break;
            }
        }
    }
    println!(
        "{}: goal delays: {:?} ms, failed solves before each: {failures:?}",
        ocp.name,
        delays.iter().map(|d| (d * 1e3).round()).collect::<Vec<_>>()
    );
    assert_eq!(delays.len(), 5, "every goal moved the arm:\n{}", traces.join("\n"));
    // The design gives the decomposed OCP the solver's lead (36 ms) plus the solve of the new
    // goal (a few ms); `goal_delay` allows a solve at its deadline and a control horizon. A solve
    // that fails (its deadline, on a slow or loaded machine: CI saw IPOPT at 11 ms per iteration
    // on 2026-12-22, with the full OCP's goals failing 1-2 solves each) is followed by the next,
    // so each failed solve reported before the arm moves allows one more `goal_delay`. A lost
    // hand-over reports no failure and still fails the test.
    for (run, (&delay, &failed)) in delays.iter().zip(&failures).enumerate() {
        let allowed = ocp.goal_delay * (1 + failed) as f64;
        assert!(
            delay <= allowed + 1e-9,
            "goal {run} took {delay} s to take effect after {failed} failed solves (allowed {allowed} s):\n{}",
            traces.join("\n")
        );
    }
}

#[cfg(feature = "fault-injection")]
fn a_stalled_solver_stops_the_arm_and_the_motion_resumes_to_the_goal(ocp: &Ocp) {
    let _turn = real_time();
    counting::assert_counter_works();
    let mut ctl = Ctl::new(ocp.config).unwrap();
    let q0 = start_q();
    assert_reset(ctl.reset(0.0, &q0), &ctl);
    assert_eq!(ctl.goal(&tool_down(GOAL), T0, ocp.duration), NMPC_OK, "{}", ctl.error());
    let start = Instant::now();
    let mut q = q0;
    let mut commands = Vec::new();
    let mut stops = Stops::new(ocp);
    let mut first_stop = None;
    let mut cycles = 0;
    for i in 0..1500 + SETTLE_CYCLES {
        pace(start, i);
        let t = i as f64 * H;
        if i == 250 {
            // Mid-motion (1.0 s): the next solve starts 0.4 s late; the plan lasts 0.1 s.
            // SAFETY: the handle is live and used on this thread only.
            unsafe { &*ctl.0 }.stall_solver(0.4);
        }
        let ((s, cmd, info), allocations) = counting::counting(|| ctl.step(t, &q));
        assert_eq!(allocations, 0, "step {i} allocated");
        assert!(s.wrote_command(), "cycle {i}: {s:?}");
        if info.flags & NMPC_FLAG_STOPPING != 0 {
            assert_eq!(s, NMPC_DEGRADED);
            first_stop.get_or_insert(t);
        }
        // The stall (from the solve after cycle 250, 0.4 s) and the stop it causes.
        stops.record(i, &info, (250..400).contains(&i));
        q = cmd;
        commands.push(cmd);
        cycles = i + 1;
        if motion_over(&ctl, i, 1500, &q, GOAL, 1e-4) && !stops.stopped {
            break;
        }
    }
    let error = goal_error(&ctl, &q, GOAL);
    println!(
        "{}: first stop at {first_stop:?} s, {} stop(s), {} stopping cycles, {} cycles reporting a failed \
         solve, final error {:.4} mm after {:.2} s",
        ocp.name,
        stops.stops,
        stops.cycles,
        stops.failures,
        error * 1e3,
        cycles as f64 * H
    );
    assert!(stops.stops > 0, "the stall caused a miss");
    assert!(!stops.stopped, "the motion resumed after the stop");
    assert!(
        stops.unexplained().is_empty(),
        "stops nothing explains at cycles {:?}",
        stops.unexplained()
    );
    // The goal is planned again from the rest state (and solved cold from that reference) ...
    // (A solve cut by its deadline before the stop is carried over to the re-planned goal
    // instead, warm.)
    assert!(
        stops.cold_while_stopped || stops.failures > 0,
        "no cold solve from the rest state: the goal was not re-planned"
    );
    // ... so the catch-up costs no second miss, unless solves failed (a loaded machine).
    if stops.failures == 0 {
        assert_eq!(stops.stops, 1, "the motion resumed without further stops");
    }
    assert!(error < 1e-3, "final error {error} m: the goal was kept");
    check_limits(Robot::staubli_tx2_90().limits(), H, &q0, &commands).unwrap();
}

fn set_ups_in_quick_succession_while_moving_end_at_the_last_goal(ocp: &Ocp) {
    let _turn = real_time();
    // Reversing a motion takes 11-15 iterations, about 30 ms on this machine: some solves may hit
    // the 30 ms deadline and cause a miss. This test is about the hand-over: every stop must be
    // explained by a failed solve, and the last set-up must be the one reached.
    let mut ctl = Ctl::new(ocp.config).unwrap();
    let q0 = start_q();
    assert_reset(ctl.reset(0.0, &q0), &ctl);
    assert_eq!(
        ctl.goal(&tool_down(GOAL), 0.1, ocp.duration),
        NMPC_OK,
        "{}",
        ctl.error()
    );
    let away = NmpcSphere {
        center: [-1.5, 1.5, 1.0],
        velocity: [0.0; 3],
        radius: 0.1,
    };
    let last = [0.5, 0.1, -0.30];
    let start = Instant::now();
    let mut q = q0;
    let mut commands = Vec::new();
    let mut stops = Stops::new(ocp);
    // 8 s, and on until the last goal is reached (`SETTLE_CYCLES`): each shortest-duration goal
    // runs at a limit, and on a loaded machine its solves miss and the arm is recovered from rest
    // more than once.
    let mut cycles = 0;
    for i in 0..2000 + SETTLE_CYCLES {
        pace(start, i);
        let t = i as f64 * H;
        // Mid-motion, set-ups one or two cycles apart, each replacing the one before before a
        // plan for it can be adopted: a new goal, obstacles, another goal, a band, obstacles.
        match i {
            150 => assert_eq!(ctl.goal(&tool_down(START), t, 0.0), NMPC_OK, "{}", ctl.error()),
            151 => assert_eq!(ctl.obstacles(t, &[away]), NMPC_OK, "{}", ctl.error()),
            153 => assert_eq!(ctl.goal(&tool_down(last), t, 0.0), NMPC_OK, "{}", ctl.error()),
            154 => assert_eq!(ctl.band(-1.0, 2.0), NMPC_OK, "{}", ctl.error()),
            156 => assert_eq!(ctl.obstacles(t, &[away, away]), NMPC_OK, "{}", ctl.error()),
            _ => {}
        }
        let ((s, cmd, info), allocations) = counting::counting(|| ctl.step(t, &q));
        assert_eq!(allocations, 0, "step {i} allocated");
        assert!(s.wrote_command(), "cycle {i}: {s:?}");
        stops.record(i, &info, false);
        q = cmd;
        commands.push(cmd);
        cycles = i + 1;
        if motion_over(&ctl, i, 2000, &q, last, 1e-4) && !stops.stopped {
            break;
        }
    }
    let error = goal_error(&ctl, &q, last);
    println!(
        "{}: {} stop(s), {} stopping cycles, {} cycles reporting a failed solve, final error {:.4} mm after {:.2} s",
        ocp.name,
        stops.stops,
        stops.cycles,
        stops.failures,
        error * 1e3,
        cycles as f64 * H
    );
    assert!(
        stops.unexplained().is_empty(),
        "stops no failed solve explains (a plan lost in the hand-over) at cycles {:?}",
        stops.unexplained()
    );
    assert!(error < 1e-3, "final error {error} m from the last goal");
    check_limits(Robot::staubli_tx2_90().limits(), H, &q0, &commands).unwrap();
}

fn obstacles_re_sent_every_cycle_do_not_starve_the_plans(ocp: &Ocp) {
    // A camera-fed cell re-sends its obstacles every cycle: one fixed sphere beside the path and
    // one moving at constant velocity, each re-sent with its centre where it is now. Every call
    // used to make a new set-up, so no plan was ever adopted (1 in 1,000 cycles, issue 17,
    // item 2). Within `controller.obstacle_tolerance` they are the same set-up.
    let _turn = real_time();
    let mut ctl = Ctl::new(ocp.config).unwrap();
    let q0 = start_q();
    assert_reset(ctl.reset(0.0, &q0), &ctl);
    assert_eq!(ctl.goal(&tool_down(GOAL), T0, ocp.duration), NMPC_OK, "{}", ctl.error());
    let fixed = NmpcSphere {
        center: [0.9, -0.6, 0.2],
        velocity: [0.0; 3],
        radius: 0.05,
    };
    let v = [0.0, 0.02, 0.0];
    let moving_at = |t: f64| NmpcSphere {
        center: [-0.6, -0.8 + v[1] * t, 0.3],
        velocity: v,
        radius: 0.05,
    };
    // 6 s, and on until the goal is reached (`SETTLE_CYCLES`): the motion ends at 2 s (3.5 s for
    // the full OCP's slower one), and solves over the deadline next to the spheres stop the arm
    // now and then; each stop is recovered from rest (issue 17, item 1), which takes time on a
    // loaded machine (CI saw 65 mm left at 6 s).
    const CYCLES: usize = 1500;
    let start = Instant::now();
    let mut q = q0;
    let (mut adopted, mut failed, mut stopping, mut cycles) = (0, 0, 0, 0);
    for i in 0..CYCLES + SETTLE_CYCLES {
        pace(start, i);
        let t = i as f64 * H;
        assert_eq!(ctl.obstacles(t, &[fixed, moving_at(t)]), NMPC_OK, "{}", ctl.error());
        let (s, cmd, info) = ctl.step(t, &q);
        assert!(s.wrote_command(), "cycle {i}: {s:?}");
        if i < CYCLES {
            adopted += usize::from(info.solved != 0);
            failed += usize::from(info.flags & FAILED != 0);
        }
        let stopped = info.flags & NMPC_FLAG_STOPPING != 0;
        stopping += usize::from(stopped);
        q = cmd;
        cycles = i + 1;
        if motion_over(&ctl, i, CYCLES, &q, GOAL, 1e-3) && !stopped {
            break;
        }
    }
    let error = goal_error(&ctl, &q, GOAL);
    println!(
        "{}: re-sent obstacles: {adopted} plans adopted and {failed} failed solves in {CYCLES} cycles, {stopping} stopping cycles, final error {:.4} mm after {:.2} s",
        ocp.name,
        error * 1e3,
        cycles as f64 * H
    );
    // One solve per control horizon (40 ms = 10 cycles) when nothing starves them: 150. A
    // starved hand-over adopts none (1 plan in 1,000 cycles, issue 17): each re-send replaced
    // the set-up, and a solve that succeeds for a replaced set-up is not a failed solve. A solve
    // over its deadline is reported as failed, so a solver too slow for this machine shows as
    // failures, not as starvation: CI at 4-5 ms per IPOPT iteration adopted 77; on 2026-12-22,
    // at 11 ms per iteration, 28.
    assert!(
        adopted + failed >= 40,
        "{adopted} plans adopted and {failed} failed solves in {CYCLES} cycles"
    );
    assert!(error < 0.01, "final error {error} m");
}

#[test]
fn a_goal_set_while_running_takes_effect_within_a_solve_and_a_control_horizon_decomposed() {
    a_goal_set_while_running_takes_effect_within_a_solve_and_a_control_horizon(&DECOMPOSED);
}

#[test]
fn a_goal_set_while_running_takes_effect_within_a_solve_and_a_control_horizon_full() {
    a_goal_set_while_running_takes_effect_within_a_solve_and_a_control_horizon(&FULL);
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_stalled_solver_stops_the_arm_and_the_motion_resumes_to_the_goal_decomposed() {
    a_stalled_solver_stops_the_arm_and_the_motion_resumes_to_the_goal(&DECOMPOSED);
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_stalled_solver_stops_the_arm_and_the_motion_resumes_to_the_goal_full() {
    a_stalled_solver_stops_the_arm_and_the_motion_resumes_to_the_goal(&FULL);
}

#[test]
fn set_ups_in_quick_succession_while_moving_end_at_the_last_goal_decomposed() {
    set_ups_in_quick_succession_while_moving_end_at_the_last_goal(&DECOMPOSED);
}

#[test]
fn set_ups_in_quick_succession_while_moving_end_at_the_last_goal_full() {
    set_ups_in_quick_succession_while_moving_end_at_the_last_goal(&FULL);
}

#[test]
fn obstacles_re_sent_every_cycle_do_not_starve_the_plans_decomposed() {
    obstacles_re_sent_every_cycle_do_not_starve_the_plans(&DECOMPOSED);
}

#[test]
fn obstacles_re_sent_every_cycle_do_not_starve_the_plans_full() {
    obstacles_re_sent_every_cycle_do_not_starve_the_plans(&FULL);
}
