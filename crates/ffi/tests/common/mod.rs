//! Helpers of the C-API tests: a thin owner of a handle that calls the `extern "C"` functions
//! exactly as a C program would, the paper's motion, and the limit check of a command stream.

#![allow(dead_code)] // each test file uses a subset
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use nalgebra::{Matrix3, Vector3, Vector6};
use nmpc_decomp::*;
use nmpc_kinematics::{JointLimits, Robot, pose_from_parts};
use std::ffi::{CStr, CString};
use std::ptr;

/// Paper's start and goal tool positions (Section 4.2), tool pointing down.
pub const START: [f64; 3] = [0.110, -0.350, -0.405];
pub const GOAL: [f64; 3] = [0.780, 0.390, -0.405];
pub const T0: f64 = 0.5;
pub const DURATION: f64 = 1.5;

/// Row-major pose with `R = diag(-1, 1, -1)` at `p`.
pub fn tool_down(p: [f64; 3]) -> [f64; 16] {
    [
        -1.0, 0.0, 0.0, p[0], //
        0.0, 1.0, 0.0, p[1], //
        0.0, 0.0, -1.0, p[2], //
        0.0, 0.0, 0.0, 1.0,
    ]
}

/// The first IK solution of the start pose (the Rust tests' start: front/up/no-flip).
pub fn start_q() -> [f64; 6] {
    let robot = Robot::staubli_tx2_90();
    let pose = pose_from_parts(
        &Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
        &Vector3::from(START),
    )
    .unwrap();
    robot.inverse(&pose).unwrap().as_slice()[0].q.into()
}

/// An owned handle.
pub struct Ctl(pub *mut NmpcController);

// SAFETY: a handle may move between threads (not be shared); the tests move it, never share it.
unsafe impl Send for Ctl {}

impl Ctl {
    pub fn new(config: &str) -> Result<Self, (NmpcStatus, String)> {
        let text = CString::new(config).unwrap();
        let mut out = ptr::null_mut();
        // SAFETY: a valid string and out-pointer.
        let s = unsafe { nmpc_controller_new(text.as_ptr(), &mut out) };
        if s == NmpcStatus::NMPC_OK {
            assert!(!out.is_null());
            Ok(Self(out))
        } else {
            assert!(out.is_null(), "output written on failure");
            let mut message = [0 as std::ffi::c_char; 512];
            // SAFETY: a valid string and buffer.
            unsafe { nmpc_config_check(text.as_ptr(), message.as_mut_ptr(), message.len()) };
            // SAFETY: nmpc_config_check NUL-terminates.
            let m = unsafe { CStr::from_ptr(message.as_ptr()) }
                .to_string_lossy()
                .into_owned();
            Err((s, m))
        }
    }

    pub fn error(&self) -> String {
        // SAFETY: live handle; the string is valid until the next call.
        unsafe { CStr::from_ptr(nmpc_controller_last_error(self.0)) }
            .to_string_lossy()
            .into_owned()
    }

    pub fn reset(&mut self, t: f64, q: &[f64; 6]) -> NmpcStatus {
        // SAFETY: live handle, 6 doubles.
        unsafe { nmpc_controller_reset(self.0, t, q.as_ptr()) }
    }

    pub fn goal(&mut self, pose: &[f64; 16], t_start: f64, duration: f64) -> NmpcStatus {
        // SAFETY: live handle, 16 doubles.
        unsafe { nmpc_controller_set_goal(self.0, pose.as_ptr(), t_start, duration) }
    }

    pub fn obstacles(&mut self, t: f64, spheres: &[NmpcSphere]) -> NmpcStatus {
        // SAFETY: live handle, `len` spheres.
        unsafe { nmpc_controller_set_obstacles(self.0, t, spheres.as_ptr(), spheres.len()) }
    }

    pub fn band(&mut self, z_min: f64, z_max: f64) -> NmpcStatus {
        // SAFETY: live handle.
        unsafe { nmpc_controller_set_height_band(self.0, z_min, z_max) }
    }

    /// One step; the outputs start as NaN so that "untouched" is visible.
    pub fn step(&mut self, t: f64, q: &[f64; 6]) -> (NmpcStatus, [f64; 6], NmpcStepInfo) {
        let mut cmd = [f64::NAN; 6];
        let mut info = NmpcStepInfo {
            flags: u32::MAX,
            ..Default::default()
        };
        // SAFETY: live handle, 6 + 6 doubles, one info.
        let s = unsafe { nmpc_controller_step(self.0, t, q.as_ptr(), cmd.as_mut_ptr(), &mut info) };
        (s, cmd, info)
    }

    pub fn command(&mut self) -> [f64; 6] {
        let mut q = [f64::NAN; 6];
        // SAFETY: live handle, 6 doubles.
        assert_eq!(
            unsafe { nmpc_controller_command(self.0, q.as_mut_ptr()) },
            NmpcStatus::NMPC_OK
        );
        q
    }

    pub fn lead(&mut self) -> f64 {
        let mut s = f64::NAN;
        // SAFETY: live handle, one double.
        assert_eq!(unsafe { nmpc_controller_lead(self.0, &mut s) }, NmpcStatus::NMPC_OK);
        s
    }

    /// Waits (outside the timed cycle) until the plans reach `cycles` commands ahead, at most 5 s.
    pub fn wait_lead(&mut self, cycles: f64) {
        self.wait_lead_at_most(cycles, 5.0);
    }

    /// Waits (outside the timed cycle) until the plans reach `cycles` commands ahead, at most
    /// `seconds`: a caller whose cycles come on time whatever the solver thread does.
    pub fn wait_lead_at_most(&mut self, cycles: f64, seconds: f64) {
        let start = std::time::Instant::now();
        while self.lead() < cycles * 0.004 - 1e-9 && start.elapsed().as_secs_f64() < seconds {
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
    }

    pub fn fk(&self, q: &[f64; 6]) -> [f64; 16] {
        let mut pose = [f64::NAN; 16];
        // SAFETY: live handle, 6 + 16 doubles.
        assert_eq!(
            unsafe { nmpc_fk(self.0, q.as_ptr(), pose.as_mut_ptr()) },
            NmpcStatus::NMPC_OK
        );
        pose
    }
}

/// Plan reach the background tests wait for before a step, cycles: all but one cycle of the
/// fine horizon (100 ms). The steps then wait for the solver thread once per plan, right after
/// adopting one, which is where a real-time solver thread finds them (it predicts `lead`, 36 ms
/// with the defaults, 56 ms without a deadline, ahead), however fast the test steps.
#[allow(dead_code)]
pub const PACE: f64 = 24.0;

impl Drop for Ctl {
    fn drop(&mut self) {
        // SAFETY: the handle is live and freed once.
        unsafe { nmpc_controller_free(self.0) };
    }
}

/// Configuration text of the paper's set-up without a wall-clock deadline.
pub fn config(mode: &str) -> String {
    format!("mode = \"{mode}\"\n[controller]\nsolve_deadline = inf\n")
}

/// Tool position error of `q` against the goal position, m.
pub fn goal_error(ctl: &Ctl, q: &[f64; 6], goal: [f64; 3]) -> f64 {
    let pose = ctl.fk(q);
    let d = Vector3::new(pose[3] - goal[0], pose[7] - goal[1], pose[11] - goal[2]);
    d.norm()
}

/// Relative tolerance of the limit checks.
pub const LIMIT_RTOL: f64 = 1e-9;

/// Checks position bounds and, in backward differences at `h`, velocity, acceleration and jerk
/// limits of `commands`, preceded by rest at `q0`.
pub fn check_limits(limits: &JointLimits, h: f64, q0: &[f64; 6], commands: &[[f64; 6]]) -> Result<(), String> {
    let mut q: Vec<Vector6<f64>> = vec![Vector6::from(*q0); 3];
    q.extend(commands.iter().map(|c| Vector6::from(*c)));
    for k in 3..q.len() {
        let v = |i: usize| (q[i] - q[i - 1]) / h;
        let a = |i: usize| (v(i) - v(i - 1)) / h;
        let (vk, ak, jk) = (v(k), a(k), (a(k) - a(k - 1)) / h);
        for j in 0..6 {
            let c = q[k][j];
            if !c.is_finite() || c < limits.position_min[j] || c > limits.position_max[j] {
                return Err(format!("command {}: joint {j} at {c} outside the bounds", k - 3));
            }
            for (name, value, limit) in [
                ("velocity", vk[j], limits.velocity[j]),
                ("acceleration", ak[j], limits.acceleration[j]),
                ("jerk", jk[j], limits.jerk[j]),
            ] {
                if value.abs() > limit * (1.0 + LIMIT_RTOL) {
                    return Err(format!("command {}: joint {j} {name} {value} exceeds {limit}", k - 3));
                }
            }
        }
    }
    Ok(())
}

/// A reset that took effect: `NMPC_OK`, or in background mode `NMPC_NO_PLAN` (its first solve
/// failed, e.g. on a loaded machine; the solver thread goes on and `step()` holds the arm still
/// until a plan comes).
pub fn assert_reset(s: NmpcStatus, ctl: &Ctl) {
    assert!(
        matches!(s, NmpcStatus::NMPC_OK | NmpcStatus::NMPC_NO_PLAN),
        "reset: {s:?} {}",
        ctl.error()
    );
}
