//! Background mode in real time (one step every 4 ms of wall time, as a PLC calls it): how fast a
//! new goal takes effect, and what a stalled solver thread does (a miss, a controlled stop, and
//! the motion resumed to the same goal).
#![allow(clippy::unwrap_used)] // helpers outside #[test] functions

mod common;

use common::*;
use nmpc_decomp::NmpcStatus::*;
use nmpc_decomp::*;
use nmpc_kinematics::Robot;
use std::time::{Duration, Instant};

const H: f64 = 0.004;

/// Sleeps until wall time `start + i·H`.
fn pace(start: Instant, i: usize) {
    let due = start + Duration::from_secs_f64(i as f64 * H);
    if let Some(d) = due.checked_duration_since(Instant::now()) {
        std::thread::sleep(d);
    }
}

#[test]
fn a_goal_set_while_running_takes_effect_within_a_solve_and_a_control_horizon() {
    let mut ctl = Ctl::new("mode = \"background\"\n").unwrap();
    let q0 = start_q();
    let mut delays = Vec::new();
    for run in 0..5 {
        let t_reset = run as f64 * 10.0;
        assert_eq!(ctl.reset(t_reset, &q0), NMPC_OK, "{}", ctl.error());
        let start = Instant::now();
        // Hold still for 0.3 s (solves keep coming), then set a goal that starts at once, and
        // find the first command that moves.
        for i in 0..200 {
            pace(start, i);
            let t = t_reset + i as f64 * H;
            if i == 75 {
                assert_eq!(ctl.goal(&tool_down(GOAL), t, 0.0), NMPC_OK, "{}", ctl.error());
            }
            let (s, cmd, _) = ctl.step(t, &q0);
            assert!(s.wrote_command(), "run {run}, cycle {i}: {s:?} {}", ctl.error());
            if cmd.iter().zip(&q0).any(|(a, b)| (a - b).abs() > 1e-9) {
                assert!(i >= 75, "moved before the goal");
                // The command for t + H is the first to move.
                delays.push((i - 75 + 1) as f64 * H);
                break;
            }
        }
    }
    println!(
        "goal delays: {:?} ms",
        delays.iter().map(|d| (d * 1e3).round()).collect::<Vec<_>>()
    );
    assert_eq!(delays.len(), 5, "every goal moved the arm");
    let worst = delays.iter().copied().fold(0.0, f64::max);
    // One solve at the deadline (30 ms) + one control horizon (40 ms); the design gives the
    // solver's lead (36 ms) plus the solve of the new goal (a few ms).
    assert!(worst <= 0.070 + 1e-9, "a goal took {worst} s to take effect");
}

#[test]
fn a_stalled_solver_stops_the_arm_and_the_motion_resumes_to_the_goal() {
    let mut ctl = Ctl::new("mode = \"background\"\n").unwrap();
    let q0 = start_q();
    assert_eq!(ctl.reset(0.0, &q0), NMPC_OK, "{}", ctl.error());
    assert_eq!(ctl.goal(&tool_down(GOAL), T0, DURATION), NMPC_OK, "{}", ctl.error());
    let start = Instant::now();
    let mut q = q0;
    let mut commands = Vec::new();
    let (mut stopping, mut stops, mut resumed, mut first_stop) = (0, 0, false, None);
    for i in 0..1500 {
        pace(start, i);
        let t = i as f64 * H;
        if i == 250 {
            // Mid-motion (1.0 s): the next solve starts 0.4 s late; the plan lasts 0.1 s.
            // SAFETY: the handle is live and used on this thread only.
            unsafe { &*ctl.0 }.stall_solver(0.4);
        }
        let (s, cmd, info) = ctl.step(t, &q);
        assert!(s.wrote_command(), "cycle {i}: {s:?}");
        if info.flags & NMPC_FLAG_STOPPING != 0 {
            assert_eq!(s, NMPC_DEGRADED);
            if stopping == 0 || resumed {
                stops += 1;
                resumed = false;
            }
            stopping += 1;
            first_stop.get_or_insert(t);
        } else if stopping > 0 {
            resumed = true;
        }
        q = cmd;
        commands.push(cmd);
    }
    let error = goal_error(&ctl, &q, GOAL);
    println!(
        "first stop at {:?} s, {stops} stops, {stopping} stopping cycles, final error {:.4} mm",
        first_stop,
        error * 1e3
    );
    assert!(stopping > 0, "the stall caused a miss");
    assert!(resumed, "the motion resumed after the stop");
    assert!(error < 1e-3, "final error {error} m: the goal was kept");
    check_limits(Robot::staubli_tx2_90().limits(), H, &q0, &commands).unwrap();
}
