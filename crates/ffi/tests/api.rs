//! The C API called as C calls it: the paper's motion in both modes, and the input, pointer and
//! panic discipline of every entry point.
#![allow(clippy::unwrap_used)] // helpers outside #[test] functions

mod common;

use common::*;
use nmpc_decomp::NmpcStatus::*;
use nmpc_decomp::*;
use nmpc_kinematics::Robot;
use std::ffi::CStr;
use std::ptr;

/// Runs the paper's motion until 3.5 s; returns the commands and the statuses.
fn paper_motion(ctl: &mut Ctl, background: bool) -> (Vec<[f64; 6]>, Vec<NmpcStatus>) {
    let q0 = start_q();
    assert_reset(ctl.reset(0.0, &q0), ctl);
    assert_eq!(ctl.goal(&tool_down(GOAL), T0, DURATION), NMPC_OK, "{}", ctl.error());
    let mut q = q0;
    let (mut commands, mut statuses) = (Vec::new(), Vec::new());
    for i in 0..875 {
        if background {
            // Give the solver thread the time a real cycle would (outside the call).
            ctl.wait_lead(PACE);
        }
        let (s, cmd, info) = ctl.step(i as f64 * 0.004, &q);
        assert!(s.wrote_command(), "cycle {i}: {s:?} {}", ctl.error());
        assert_ne!(info.flags, u32::MAX, "info written");
        q = cmd;
        commands.push(cmd);
        statuses.push(s);
    }
    (commands, statuses)
}

fn assert_paper_motion(mode: &str) {
    let mut ctl = Ctl::new(&config(mode)).unwrap();
    let (commands, statuses) = paper_motion(&mut ctl, mode == "background");
    let last = commands[commands.len() - 1];
    let error = goal_error(&ctl, &last, GOAL);
    println!("{mode}: final error {:.4} mm", error * 1e3);
    assert!(error < 1e-3, "{mode}: final error {error} m");
    let degraded = statuses.iter().filter(|s| **s == NMPC_DEGRADED).count();
    assert_eq!(degraded, 0, "{mode}: {degraded} degraded cycles");
    let robot = Robot::staubli_tx2_90();
    check_limits(robot.limits(), 0.004, &start_q(), &commands).unwrap();
}

#[test]
fn paper_motion_synchronous() {
    assert_paper_motion("synchronous");
}

#[test]
fn paper_motion_background() {
    assert_paper_motion("background");
}

#[test]
fn both_modes_track_the_paper_motion_alike() {
    // The modes run the same two halves, but the background solver starts each OCP from the
    // state predicted off the followed plan (not the envelope's) and a lead earlier, so the
    // streams are not bit-equal: both reach the goal to < 1 mm (above), and they stay within
    // 5 mrad of each other along the way (measured: a few 1e-4 rad).
    let mut sync = Ctl::new(&config("synchronous")).unwrap();
    let mut back = Ctl::new(&config("background")).unwrap();
    let (a, _) = paper_motion(&mut sync, false);
    let (b, _) = paper_motion(&mut back, true);
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    println!("streams differ by at most {worst:.3e} rad");
    assert!(worst < 5e-3, "streams differ by {worst} rad");
    let (ea, eb) = (
        goal_error(&sync, &a[a.len() - 1], GOAL),
        goal_error(&back, &b[b.len() - 1], GOAL),
    );
    assert!(ea < 1e-3 && eb < 1e-3, "final errors {ea} m, {eb} m");
}

#[test]
fn null_pointers_are_refused() {
    let mut ctl = Ctl::new("").unwrap();
    let q = start_q();
    let mut cmd = [0.0; 6];
    let pose = tool_down(GOAL);
    // SAFETY: every pointer is NULL or valid; NULL is what is tested.
    unsafe {
        assert_eq!(nmpc_controller_new(ptr::null(), ptr::null_mut()), NMPC_ERR_NULL);
        assert_eq!(nmpc_controller_reset(ptr::null_mut(), 0.0, q.as_ptr()), NMPC_ERR_NULL);
        assert_eq!(nmpc_controller_reset(ctl.0, 0.0, ptr::null()), NMPC_ERR_NULL);
        assert!(ctl.error().contains("q is NULL"));
        assert_eq!(ctl.reset(0.0, &q), NMPC_OK);
        assert_eq!(ctl.error(), "");
        let step = |a: *const f64, b: *mut f64| nmpc_controller_step(ctl.0, 0.0, a, b, ptr::null_mut());
        assert_eq!(step(ptr::null(), cmd.as_mut_ptr()), NMPC_ERR_NULL);
        assert_eq!(step(q.as_ptr(), ptr::null_mut()), NMPC_ERR_NULL);
        assert_eq!(nmpc_controller_set_goal(ctl.0, ptr::null(), 0.0, 1.0), NMPC_ERR_NULL);
        assert_eq!(
            nmpc_controller_set_goal(ptr::null_mut(), pose.as_ptr(), 0.0, 1.0),
            NMPC_ERR_NULL
        );
        assert_eq!(nmpc_controller_set_obstacles(ctl.0, 0.0, ptr::null(), 1), NMPC_ERR_NULL);
        assert_eq!(nmpc_controller_set_obstacles(ctl.0, 0.0, ptr::null(), 0), NMPC_OK);
        assert_eq!(nmpc_controller_command(ctl.0, ptr::null_mut()), NMPC_ERR_NULL);
        assert_eq!(nmpc_fk(ctl.0, q.as_ptr(), ptr::null_mut()), NMPC_ERR_NULL);
        assert_eq!(nmpc_fk(ptr::null(), q.as_ptr(), cmd.as_mut_ptr()), NMPC_ERR_NULL);
        let mut n = 99usize;
        assert_eq!(nmpc_ik(ctl.0, pose.as_ptr(), ptr::null_mut(), &mut n), NMPC_ERR_NULL);
        assert_eq!(n, 99);
        assert!(!nmpc_controller_last_error(ptr::null()).is_null());
        nmpc_controller_free(ptr::null_mut());
    }
    // Statuses have distinct static texts; an unknown value is defined.
    for s in [NMPC_OK as i32, NMPC_NO_PLAN as i32, 12, -1, i32::MAX] {
        // SAFETY: static strings.
        let text = unsafe { CStr::from_ptr(nmpc_status_str(s)) }.to_str().unwrap();
        assert!(!text.is_empty());
        if !(0..=11).contains(&s) {
            assert_eq!(text, "unknown status");
        }
    }
}

#[test]
fn non_finite_input_leaves_outputs_untouched() {
    for mode in ["synchronous", "background"] {
        let mut ctl = Ctl::new(&config(mode)).unwrap();
        let q0 = start_q();
        let (s, cmd, _) = ctl.step(0.0, &q0);
        assert_eq!((s, cmd[0].is_nan()), (NMPC_ERR_NOT_RESET, true));
        let mut bad = q0;
        bad[2] = f64::NAN;
        assert_eq!(ctl.reset(0.0, &bad), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.reset(f64::INFINITY, &q0), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.reset(0.0, &[10.0; 6]), NMPC_ERR_INVALID_INPUT, "outside the bounds");
        assert_eq!(ctl.reset(0.0, &q0), NMPC_OK);
        assert_eq!(ctl.goal(&tool_down(GOAL), 0.0, DURATION), NMPC_OK, "{}", ctl.error());
        let mut pose = tool_down(GOAL);
        pose[5] = f64::NAN;
        assert_eq!(ctl.goal(&pose, 0.0, 1.0), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.goal(&tool_down(GOAL), f64::NAN, 1.0), NMPC_ERR_INVALID_INPUT);
        let mut skew = tool_down(GOAL);
        skew[1] = 0.3; // not a rotation
        assert_eq!(ctl.goal(&skew, 0.0, 1.0), NMPC_ERR_INVALID_INPUT);
        assert!(ctl.error().contains("orthonormal"), "{}", ctl.error());
        assert_eq!(ctl.goal(&tool_down([3.0, 0.0, 0.0]), 0.0, 1.0), NMPC_ERR_UNREACHABLE);
        assert_eq!(ctl.goal(&tool_down(GOAL), 0.0, 0.01), NMPC_ERR_PLANNER, "too short");
        let sphere = |r: f64, c: f64| NmpcSphere {
            center: [c, 0.0, 0.0],
            velocity: [0.0; 3],
            radius: r,
        };
        assert_eq!(ctl.obstacles(0.0, &[sphere(-1.0, 0.5)]), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.obstacles(0.0, &[sphere(0.1, f64::NAN)]), NMPC_ERR_INVALID_INPUT);
        assert_eq!(
            ctl.obstacles(0.0, &[sphere(0.1, 2.0); 9]),
            NMPC_ERR_INVALID_INPUT,
            "8 slots"
        );
        assert_eq!(ctl.obstacles(f64::NAN, &[]), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.band(0.0, -1.0), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.band(f64::NAN, 1.0), NMPC_ERR_INVALID_INPUT);
        assert_eq!(ctl.band(f64::NEG_INFINITY, f64::INFINITY), NMPC_OK);

        // Move a little, then a NaN time changes nothing and a NaN measurement advances the
        // stream without writing outputs.
        let mut q = q0;
        let mut stream = Vec::new();
        for i in 0..150 {
            if mode == "background" {
                ctl.wait_lead(PACE);
            }
            let t = i as f64 * 0.004;
            let (s, cmd, info) = if i % 7 == 3 {
                let before = ctl.command();
                let (s, cmd, info) = ctl.step(f64::NAN, &q);
                assert_eq!(s, NMPC_ERR_INVALID_INPUT);
                assert_eq!(ctl.command(), before, "a NaN time changes nothing");
                assert!(cmd[0].is_nan() && info.flags == u32::MAX, "outputs untouched");
                let mut nan = q;
                nan[i % 6] = f64::NAN;
                let (s, cmd, info) = ctl.step(t, &nan);
                assert_eq!(s, NMPC_ERR_INVALID_INPUT, "{}", ctl.error());
                assert!(ctl.error().contains("ignored"));
                assert!(cmd[0].is_nan() && info.flags == u32::MAX, "outputs untouched");
                (NMPC_OK, ctl.command(), info)
            } else {
                ctl.step(t, &q)
            };
            assert!(
                s.wrote_command(),
                "{mode} cycle {i}: {s:?} {} {}",
                info.flags,
                ctl.error()
            );
            stream.push(cmd);
            q = cmd;
        }
        let moved = (0..6).map(|j| (q[j] - q0[j]).abs()).fold(0.0, f64::max);
        assert!(moved > 0.05, "{mode}: the arm moves ({moved} rad)");
        check_limits(Robot::staubli_tx2_90().limits(), 0.004, &q0, &stream).unwrap();
        // Time may not go back.
        let (s, cmd, _) = ctl.step(0.1, &q);
        assert_eq!((s, cmd[0].is_nan()), (NMPC_ERR_INVALID_INPUT, true), "{mode}");
    }
}

#[cfg(feature = "fault-injection")]
#[test]
fn a_panic_poisons_the_handle_until_reset() {
    let mut ctl = Ctl::new(&config("synchronous")).unwrap();
    let q0 = start_q();
    assert_eq!(ctl.reset(0.0, &q0), NMPC_OK);
    inject_panic();
    let (s, cmd, _) = ctl.step(0.0, &q0);
    assert_eq!(s, NMPC_ERR_INTERNAL);
    assert!(cmd[0].is_nan());
    assert!(ctl.error().contains("injected panic"), "{}", ctl.error());
    assert_eq!(ctl.step(0.0, &q0).0, NMPC_ERR_POISONED);
    assert_eq!(ctl.goal(&tool_down(GOAL), 0.5, 1.5), NMPC_ERR_POISONED);
    assert_eq!(ctl.reset(0.0, &q0), NMPC_OK);
    assert_eq!(ctl.step(0.0, &q0).0, NMPC_OK);
}

#[test]
fn a_huge_finite_solve_deadline_is_no_deadline() {
    // 1e20 s used to pass validation and then panic in `Instant` arithmetic on every solve,
    // poisoning the handle (issue 17, item 4).
    for mode in ["synchronous", "background"] {
        let text = format!("mode = \"{mode}\"\n[controller]\nsolve_deadline = 1e20\n");
        let mut ctl = Ctl::new(&text).unwrap();
        let (commands, statuses) = paper_motion(&mut ctl, mode == "background");
        assert!(statuses.iter().all(|s| *s == NMPC_OK), "{mode}: {statuses:?}");
        let error = goal_error(&ctl, &commands[commands.len() - 1], GOAL);
        assert!(error < 1e-3, "{mode}: final error {error} m");
    }
}

#[test]
fn a_reset_without_a_plan_says_so() {
    // One IPOPT iteration cannot solve the first OCP: background reset used to return NMPC_OK
    // after the failed first solve (or its 5 s timeout) with no plan (issue 17, item 9).
    let text = "mode = \"background\"\n[controller]\nsolve_deadline = inf\n[ocp]\nmax_iter = 1\n";
    let mut ctl = Ctl::new(text).unwrap();
    let q0 = start_q();
    assert_eq!(ctl.reset(0.0, &q0), NMPC_NO_PLAN, "{}", ctl.error());
    assert!(ctl.error().contains("no plan"), "{}", ctl.error());
    // The handle is reset: step() holds the arm still.
    let (s, cmd, _) = ctl.step(0.0, &q0);
    assert!(s.wrote_command(), "{s:?}");
    assert!(cmd.iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-12), "{cmd:?}");
    // Synchronous mode solves in step(), not in reset.
    let mut sync = Ctl::new(&text.replace("background", "synchronous")).unwrap();
    assert_eq!(sync.reset(0.0, &q0), NMPC_OK);
    // And a solvable set-up in background mode has its plan.
    let mut ok = Ctl::new(&config("background")).unwrap();
    assert_eq!(ok.reset(0.0, &q0), NMPC_OK, "{}", ok.error());
}

#[test]
fn configuration_errors_name_the_key() {
    let cases = [
        ("[ocp]\nintervalls = 3", "intervalls"),
        ("mode = \"sometimes\"", "sometimes"),
        ("[controller]\ncycle = -1.0", "controller.cycle"),
        ("[robot]\nfile = \"missing.toml\"", "missing.toml"),
        ("not toml at all", "expected"),
        ("[controller]\nnmpc = \"fully\"", "fully"),
    ];
    for (text, key) in cases {
        match Ctl::new(text) {
            Err((s, message)) => {
                assert_eq!(s, NMPC_ERR_CONFIG, "{text}");
                assert!(message.contains(key), "{text}: {message}");
            }
            Ok(_) => panic!("{text} accepted"),
        }
    }
    let paper = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/paper.toml");
    let path = std::ffi::CString::new(paper).unwrap();
    let mut out = ptr::null_mut();
    // SAFETY: valid strings and out-pointer.
    assert_eq!(
        unsafe { nmpc_controller_new_from_file(path.as_ptr(), &mut out) },
        NMPC_OK
    );
    let ctl = Ctl(out);
    let mut mode = 7;
    // SAFETY: live handle, one out value.
    assert_eq!(unsafe { nmpc_controller_mode(ctl.0, &mut mode) }, NMPC_OK);
    assert_eq!(mode, NMPC_MODE_SYNCHRONOUS);
}

#[test]
fn ik_branches_reproduce_the_pose() {
    let ctl = Ctl::new("").unwrap();
    let pose = tool_down(START);
    let mut solutions = [f64::NAN; 48];
    let mut n = 0usize;
    // SAFETY: live handle, 16 + 48 doubles, one count.
    let s = unsafe { nmpc_ik(ctl.0, pose.as_ptr(), solutions.as_mut_ptr(), &mut n) };
    assert_eq!((s, n), (NMPC_OK, 8));
    for k in 0..n {
        let q: [f64; 6] = solutions[6 * k..6 * k + 6].try_into().unwrap();
        assert!(
            q.iter()
                .all(|a| *a > -std::f64::consts::PI && *a <= std::f64::consts::PI)
        );
        let back = ctl.fk(&q);
        let worst = back.iter().zip(&pose).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "branch {k}: {worst}");
    }
    assert_eq!(&solutions[..6], &start_q(), "the first branch is the Rust tests' start");
    let far = tool_down([3.0, 0.0, 0.0]);
    let mut n = 42;
    // SAFETY: as above.
    let s = unsafe { nmpc_ik(ctl.0, far.as_ptr(), solutions.as_mut_ptr(), &mut n) };
    assert_eq!((s, n), (NMPC_ERR_UNREACHABLE, 42));
}

#[test]
fn two_handles_on_two_threads() {
    // IPOPT + MUMPS is not reentrant: the solves of both handles are serialised process-wide,
    // and each still tracks its own motion (the second one mirrored in y). In background mode
    // the two solver threads take turns as well.
    for mode in ["synchronous", "background"] {
        let run = |goal: [f64; 3]| {
            std::thread::spawn(move || {
                let mut ctl = Ctl::new(&config(mode)).unwrap();
                let q0 = start_q();
                assert_eq!(ctl.reset(0.0, &q0), NMPC_OK);
                assert_eq!(ctl.goal(&tool_down(goal), T0, DURATION), NMPC_OK, "{}", ctl.error());
                let mut q = q0;
                let mut statuses = Vec::new();
                for i in 0..875 {
                    if mode == "background" {
                        ctl.wait_lead(PACE);
                    }
                    let (s, cmd, _) = ctl.step(i as f64 * 0.004, &q);
                    statuses.push(s);
                    q = cmd;
                }
                (goal_error(&ctl, &q, goal), statuses)
            })
        };
        let a = run(GOAL);
        let b = run([0.600, -0.450, -0.405]);
        for (error, statuses) in [a.join().unwrap(), b.join().unwrap()] {
            assert!(error < 1e-3, "{mode}: final error {error} m");
            assert!(statuses.iter().all(|s| *s == NMPC_OK), "{mode}: {statuses:?}");
        }
    }
}
