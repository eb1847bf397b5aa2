//! The C ABI of nmpc-decomp: `libnmpc_decomp.so` / `libnmpc_decomp.a` and
//! `include/nmpc_decomp.h` (generated from this crate by cbindgen).
//!
//! This crate only translates C types and calls the Rust API of `nmpc-ocp`; it owns no control
//! logic. Its discipline, at every entry point:
//!
//! * a panic boundary: a caught panic returns `NMPC_ERR_INTERNAL` and poisons the handle until
//!   `nmpc_controller_reset` succeeds;
//! * every pointer is checked (`NMPC_ERR_NULL`); NaN or inf in any input gives
//!   `NMPC_ERR_INVALID_INPUT`;
//! * outputs are written only when the call returns `NMPC_OK` or `NMPC_DEGRADED`;
//! * a status code's number is never reused.
//!
//! Poses are row-major 4x4 homogeneous matrices (`double[16]`, metres) of the tool frame in the
//! world frame {w}; joint vectors are `double[6]`, radians. See `docs/c-api.md`.
//!
//! Threads: a handle may be moved between threads but must not be used by two threads at once;
//! separate handles may run on separate threads. IPOPT 3.11.9 with MUMPS is not reentrant, so all
//! solves of the process are serialised by one lock (in `nmpc_ocp::ipopt`).

mod handle;
pub mod status;
pub mod types;

#[cfg(feature = "fault-injection")]
pub use handle::inject_panic;
pub use handle::{NmpcController, StepNames};
pub use status::NmpcStatus;
pub use types::{NmpcSphere, NmpcStepInfo};

use handle::{Detail, Fail, degraded};
use nalgebra::{Matrix4, Vector6};
use nmpc_kinematics::pose_from_matrix;
use nmpc_ocp::{Config, ExecutionMode, flags};
use status::{NmpcStatus::*, kinematics_status, setup_status};
use std::ffi::{CStr, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

/// Major version of the library (semantic versioning: the ABI changes only with it).
pub const NMPC_VERSION_MAJOR: u32 = 0;
/// Minor version of the library.
pub const NMPC_VERSION_MINOR: u32 = 1;
/// Patch version of the library.
pub const NMPC_VERSION_PATCH: u32 = 0;

/// Flag: the command comes from an older solution; the latest solve was not adopted.
pub const NMPC_FLAG_FALLBACK: u32 = 1;
/// Flag: the latest solve hit its wall-clock deadline.
pub const NMPC_FLAG_DEADLINE_HIT: u32 = 2;
/// Flag: the latest solve found the problem infeasible.
pub const NMPC_FLAG_INFEASIBLE: u32 = 4;
/// Flag: a sphere constraint of the adopted solution is violated (its slack is active).
pub const NMPC_FLAG_SOFT_CONSTRAINT: u32 = 8;
/// Flag: no valid solution covers this cycle; the arm is being stopped.
pub const NMPC_FLAG_STOPPING: u32 = 16;
/// Flag: the limit envelope changed the requested command by more than 1e-4 rad.
pub const NMPC_FLAG_LIMITED: u32 = 32;
/// Flag: the latest solve started cold (from the reference).
pub const NMPC_FLAG_COLD_START: u32 = 64;
/// Flag: the latest solve failed otherwise (iteration limit, numerical trouble).
pub const NMPC_FLAG_SOLVER_FAILED: u32 = 128;
/// Flag: the measured joints deviate from the command by more than the tolerance.
pub const NMPC_FLAG_DEVIATION: u32 = 256;

/// Maximum number of inverse-kinematics solutions written by `nmpc_ik`.
pub const NMPC_IK_MAX_SOLUTIONS: usize = 8;

// The C flags are the Rust flags.
const _: () = {
    assert!(NMPC_FLAG_FALLBACK == flags::FALLBACK);
    assert!(NMPC_FLAG_DEADLINE_HIT == flags::DEADLINE_HIT);
    assert!(NMPC_FLAG_INFEASIBLE == flags::INFEASIBLE);
    assert!(NMPC_FLAG_SOFT_CONSTRAINT == flags::SOFT_CONSTRAINT);
    assert!(NMPC_FLAG_STOPPING == flags::STOPPING);
    assert!(NMPC_FLAG_LIMITED == flags::LIMITED);
    assert!(NMPC_FLAG_COLD_START == flags::COLD_START);
    assert!(NMPC_FLAG_SOLVER_FAILED == flags::SOLVER_FAILED);
    assert!(NMPC_FLAG_DEVIATION == flags::DEVIATION);
};

/// The value of one `NMPC_MODE_*` (see `nmpc_controller_mode`).
pub type NmpcMode = u32;
/// Mode: the OCP is solved inside `nmpc_controller_step` when due (deterministic).
pub const NMPC_MODE_SYNCHRONOUS: NmpcMode = 0;
/// Mode: a solver thread solves from the latest state; `nmpc_controller_step` only follows its
/// plans and never waits for it.
pub const NMPC_MODE_BACKGROUND: NmpcMode = 1;

/// An `NmpcStatus` as C passes it: any integer.
pub type NmpcStatusValue = i32;

const VERSION: &CStr = match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
    Ok(v) => v,
    Err(_) => c"unknown",
};

/// Runs `f` inside a panic boundary for calls without a handle.
fn boundary(f: impl FnOnce() -> NmpcStatus) -> NmpcStatus {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(NMPC_ERR_INTERNAL)
}

/// # Safety
/// `p` is NULL or valid for reads of `N` doubles.
unsafe fn read<const N: usize>(p: *const f64) -> Option<[f64; N]> {
    // SAFETY: non-NULL `p` is valid for `N` reads (caller).
    (!p.is_null()).then(|| unsafe { std::ptr::read_unaligned(p.cast::<[f64; N]>()) })
}

/// # Safety
/// `p` is valid for writes of `N` doubles.
unsafe fn write<const N: usize>(p: *mut f64, values: &[f64; N]) {
    // SAFETY: `p` is valid for `N` writes (caller).
    unsafe { std::ptr::write_unaligned(p.cast::<[f64; N]>(), *values) }
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn not_finite(what: &'static str) -> Fail {
    Fail::new(NMPC_ERR_INVALID_INPUT, Detail::NotFinite(what))
}

fn null(what: &'static str) -> Fail {
    Fail::new(NMPC_ERR_NULL, Detail::Null(what))
}

/// Parses a configuration given as C text (NULL or "" = the paper's defaults).
///
/// # Safety
/// `text` is NULL or a NUL-terminated string.
unsafe fn parse_config(text: *const c_char) -> Result<Config, Fail> {
    if text.is_null() {
        return Ok(Config::default());
    }
    // SAFETY: a NUL-terminated string (caller).
    let text = unsafe { CStr::from_ptr(text) };
    let text = text
        .to_str()
        .map_err(|_| Fail::new(NMPC_ERR_CONFIG, "the configuration is not UTF-8"))?;
    Config::from_toml(text, Path::new(".")).map_err(|e| Fail::new(setup_status(&e), e.to_string()))
}

fn build(config: Result<Config, Fail>, out: *mut *mut NmpcController) -> Result<(), Fail> {
    let controller = NmpcController::new(config?).map_err(|e| Fail::new(setup_status(&e), e.to_string()))?;
    // SAFETY: `out` was checked non-NULL by the callers and is valid for a write.
    unsafe { *out = Box::into_raw(Box::new(controller)) };
    Ok(())
}

/// The library version, `"MAJOR.MINOR.PATCH"`: a static string, never freed.
///
/// Thread-safe.
#[unsafe(no_mangle)]
pub extern "C" fn nmpc_version() -> *const c_char {
    VERSION.as_ptr()
}

/// A static description of `status`: never NULL, never freed ("unknown status" for a value
/// that is not a status).
///
/// Thread-safe.
///
/// The header declares the parameter as `NmpcStatus`; it is read as an integer here, so that
/// any value a C caller passes is defined behaviour.
#[unsafe(no_mangle)]
pub extern "C" fn nmpc_status_str(status: NmpcStatusValue) -> *const c_char {
    usize::try_from(status)
        .ok()
        .and_then(|i| status::ALL.get(i))
        .map_or(c"unknown status", |s| s.text())
        .as_ptr()
}

/// Checks a configuration (TOML text; NULL or "" = the paper's defaults) without building a
/// controller, and writes the error message (NUL-terminated, truncated to `message_len` bytes;
/// "" on success) to `message`, which may be NULL.
///
/// Returns NMPC_OK or NMPC_ERR_CONFIG. Relative robot file paths resolve against the current
/// directory. Thread-safe.
///
/// # Safety
/// `config_toml` is NULL or a NUL-terminated string; `message` is NULL or valid for writes of
/// `message_len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_config_check(
    config_toml: *const c_char,
    message: *mut c_char,
    message_len: usize,
) -> NmpcStatus {
    boundary(|| {
        // SAFETY: forwarded from the caller.
        let result = unsafe { parse_config(config_toml) };
        let mut text = handle::Message::default();
        let status = match result {
            Ok(_) => NMPC_OK,
            Err(fail) => {
                text.set(format_args!("{}", fail.message));
                fail.status
            }
        };
        // SAFETY: forwarded from the caller.
        unsafe { text.copy_to(message, message_len) };
        status
    })
}

/// Creates a controller from a TOML configuration (`config_toml`; NULL or "" = the paper's
/// defaults: the Staubli TX2-90, synchronous mode) and writes it to `*out`.
///
/// The format is the one of the Rust API and the simulator (`nmpc_ocp::config`); relative robot
/// file paths resolve against the current directory. On failure `*out` is untouched; call
/// `nmpc_config_check` for the message. The new controller is at rest at q = 0 (clamped into
/// the joint bounds) and must be reset with the robot's joints before the first step.
///
/// Ownership: the caller owns `*out` and frees it with `nmpc_controller_free`. Background mode
/// starts a solver thread here. Thread-safe (separate handles are independent).
///
/// # Safety
/// `config_toml` is NULL or a NUL-terminated string; `out` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_new(config_toml: *const c_char, out: *mut *mut NmpcController) -> NmpcStatus {
    boundary(|| {
        if out.is_null() {
            return NMPC_ERR_NULL;
        }
        // SAFETY: forwarded from the caller.
        let config = unsafe { parse_config(config_toml) };
        build(config, out).map_or_else(|f| f.status, |()| NMPC_OK)
    })
}

/// Creates a controller from a TOML configuration file at `path`; relative robot file paths
/// resolve against the file's folder. Otherwise as `nmpc_controller_new`.
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `out` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_new_from_file(
    path: *const c_char,
    out: *mut *mut NmpcController,
) -> NmpcStatus {
    boundary(|| {
        if out.is_null() || path.is_null() {
            return NMPC_ERR_NULL;
        }
        // SAFETY: a NUL-terminated string (caller).
        let path = unsafe { CStr::from_ptr(path) };
        let config = match path.to_str() {
            Ok(p) => Config::from_file(p).map_err(|e| Fail::new(setup_status(&e), e.to_string())),
            Err(_) => Err(Fail::new(NMPC_ERR_INVALID_INPUT, "path is not UTF-8")),
        };
        build(config, out).map_or_else(|f| f.status, |()| NMPC_OK)
    })
}

/// Destroys a controller (NULL is fine). In background mode, joins the solver thread (waits for
/// a running solve to end). The pointer is invalid afterwards.
///
/// # Safety
/// `ctl` is NULL or a pointer from `nmpc_controller_new*` not yet freed, not in use by another
/// thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_free(ctl: *mut NmpcController) {
    if ctl.is_null() {
        return;
    }
    // SAFETY: a live pointer from `Box::into_raw` (caller), freed once.
    let controller = unsafe { Box::from_raw(ctl) };
    // A panic while dropping cannot be reported; it must not cross the boundary.
    let _ = catch_unwind(AssertUnwindSafe(move || drop(controller)));
}

/// The message of the last failed call on `ctl` ("" after a successful call; a remark after a
/// call that succeeded partly). Owned by the handle: valid until the next call on `ctl`. Never
/// NULL (`ctl == NULL` gives a static message).
///
/// # Safety
/// `ctl` is NULL or a live handle that no other thread is using during the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_last_error(ctl: *const NmpcController) -> *const c_char {
    // SAFETY: NULL or a live handle (caller).
    match unsafe { ctl.as_ref() } {
        None => c"the controller is NULL".as_ptr(),
        Some(c) => c.last_error().as_ptr(),
    }
}

/// # Safety
/// `ctl` is NULL or a live handle used by no other thread.
unsafe fn with(
    ctl: *mut NmpcController,
    reset: bool,
    f: impl FnOnce(&mut NmpcController) -> Result<NmpcStatus, Fail>,
) -> NmpcStatus {
    // SAFETY: NULL or a live, unshared handle (caller).
    match unsafe { ctl.as_mut() } {
        None => NMPC_ERR_NULL,
        Some(c) => c.guard(reset, f),
    }
}

/// Puts the controller at rest at `q` (radians, inside the joint bounds) at time `t` (s):
/// forgets the goal, the solutions and the warm starts; keeps the obstacles and the height band.
/// Clears the poison of an earlier NMPC_ERR_INTERNAL. In background mode it waits until the
/// solver thread has made the first plan (one cold solve, a few ms; at most 5 s); call it before
/// the cycle runs.
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (NaN, or q outside the bounds);
/// background mode: NMPC_NO_PLAN when the reset took effect but the first solve failed or no
/// plan came within 5 s (`step()` then holds the arm still until one comes).
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread; `q` is NULL or points to 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_reset(ctl: *mut NmpcController, t: f64, q: *const f64) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, true, |c| {
            let q = read::<6>(q).ok_or_else(|| null("q"))?;
            if !t.is_finite() || !finite(&q) {
                return Err(not_finite("reset state"));
            }
            c.reset(t, &Vector6::from(q))
        })
    }
}

/// Plans a motion of the tool to `pose` (row-major 4x4, {w}, metres) from the current command
/// state, starting at `t_start` (s), taking `duration` s (`duration <= 0`: the shortest within
/// the limits). Replaces the current goal; on failure the current reference is kept.
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (NaN, not a rigid transform),
/// NMPC_ERR_UNREACHABLE, NMPC_ERR_PLANNER (e.g. the duration is too short), NMPC_ERR_NOT_RESET.
/// Background mode: plans on the caller's thread from the current command and does not wait for
/// the solver thread; the goal takes effect with its next plan (about 40 ms, docs/c-api.md).
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread; `pose` is NULL or points to 16
/// doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_set_goal(
    ctl: *mut NmpcController,
    pose: *const f64,
    t_start: f64,
    duration: f64,
) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            let pose = read::<16>(pose).ok_or_else(|| null("pose"))?;
            if !t_start.is_finite() || duration.is_nan() || duration == f64::INFINITY {
                return Err(not_finite("goal time"));
            }
            let goal = pose_from_matrix(&Matrix4::from_row_slice(&pose))
                .map_err(|e| Fail::new(kinematics_status(&e), format!("goal pose: {e}")))?;
            let duration = (duration > 0.0).then_some(duration);
            c.set_goal(&goal, t_start, duration)?;
            Ok(NMPC_OK)
        })
    }
}

/// Replaces the obstacle set with `n` spheres (centres valid at time `t`, s). `spheres` may be
/// NULL when `n == 0` (no obstacles). The set is unchanged on failure.
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (NaN, negative radius, a centre
/// coordinate, speed component or radius beyond ±1e3 (m, m/s), more spheres than
/// `ocp.max_spheres`). Background mode: does not wait for the solver thread; the set takes
/// effect with its next plan.
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread; `spheres` is NULL or points to `n`
/// spheres.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_set_obstacles(
    ctl: *mut NmpcController,
    t: f64,
    spheres: *const NmpcSphere,
    n: usize,
) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            if spheres.is_null() && n > 0 {
                return Err(null("spheres"));
            }
            // A count no configuration can hold is refused before the pointer is read.
            if n > 64 {
                return Err(Fail::new(NMPC_ERR_INVALID_INPUT, format!("{n} obstacles: at most 64")));
            }
            let list: Vec<_> = (0..n)
                .map(|i| std::ptr::read_unaligned(spheres.add(i)).to_rust())
                .collect();
            c.set_obstacles(t, &list)?;
            Ok(NMPC_OK)
        })
    }
}

/// Sets the wrist height band `z_min <= p_z <= z_max` (m, {w}); pass `-INFINITY`/`INFINITY` for
/// no bound.
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (NaN, `z_min > z_max`, a finite
/// bound beyond ±1e3 m, or a finite bound when the configuration has `ocp.height_band =
/// false`).
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_set_height_band(
    ctl: *mut NmpcController,
    z_min: f64,
    z_max: f64,
) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            c.set_height_band(z_min, z_max)?;
            Ok(NMPC_OK)
        })
    }
}

/// One robot cycle at time `t` (s, non-decreasing, one cycle apart) with the measured joints
/// `q_measured`: writes the joint command for `t + cycle` to `q_command` and, if `info` is not
/// NULL, the report.
///
/// The commands are on a grid one cycle apart. A call within half a cycle of its slot (the time
/// of the last command) is taken as that slot, so the jitter of the calls does not reach the
/// command stream; a call further off (skipped cycles) starts the grid again at its `t`.
///
/// Every command keeps the joint position bounds and the velocity, acceleration and jerk limits
/// in discrete differences at the cycle.
///
/// Returns:
/// * NMPC_OK, or NMPC_DEGRADED (a command was written, from a fallback: see `info->flags`);
/// * NMPC_ERR_INVALID_INPUT, outputs untouched: `t` not finite or earlier than the last step
///   (nothing changed), or `q_measured` not finite. For a bad measurement the cycle still
///   advances: the measurement is ignored (commands never depend on it, only the DEVIATION
///   check does) and the command for this cycle, which continues the limit-respecting stream, is
///   read with `nmpc_controller_command`. Do not hold the previous command instead: mid-motion
///   that breaks the acceleration limit;
/// * NMPC_ERR_NULL, NMPC_ERR_NOT_RESET, NMPC_ERR_POISONED, NMPC_ERR_INTERNAL.
///
/// Background mode: never blocks and never allocates (after the first cycles).
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread; `q_measured` and `q_command` are
/// NULL or point to 6 doubles; `info` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_step(
    ctl: *mut NmpcController,
    t: f64,
    q_measured: *const f64,
    q_command: *mut f64,
    info: *mut NmpcStepInfo,
) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            let q_measured = read::<6>(q_measured).ok_or_else(|| null("q_measured"))?;
            if q_command.is_null() {
                return Err(null("q_command"));
            }
            let names = StepNames {
                measurement: "q_measured",
                command: "nmpc_controller_command",
            };
            let stepped = c.step(t, &Vector6::from(q_measured), &names)?;
            if stepped.measurement_ignored {
                return Ok(NMPC_ERR_INVALID_INPUT);
            }
            write::<6>(q_command, &stepped.q.into());
            if !info.is_null() {
                std::ptr::write_unaligned(info, stepped.info.into());
            }
            Ok(if degraded(&stepped.info) {
                NMPC_DEGRADED
            } else {
                NMPC_OK
            })
        })
    }
}

/// Writes the last command (radians) to `q`: after a step, the command for the next cycle;
/// after a reset, the rest position.
///
/// Returns NMPC_OK or NMPC_ERR_NULL (also NMPC_ERR_POISONED).
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread; `q` is NULL or points to 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_command(ctl: *mut NmpcController, q: *mut f64) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            if q.is_null() {
                return Err(null("q"));
            }
            write::<6>(q, &c.command().into());
            Ok(NMPC_OK)
        })
    }
}

/// Writes the robot cycle of the configuration (s) to `seconds`.
///
/// # Safety
/// `ctl` is NULL or a live handle that no other thread is using during the call (not even a
/// `step`); `seconds` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_cycle(ctl: *const NmpcController, seconds: *mut f64) -> NmpcStatus {
    boundary(|| {
        // SAFETY: NULL or a live handle (caller).
        match (unsafe { ctl.as_ref() }, seconds.is_null()) {
            (Some(c), false) => {
                // SAFETY: non-NULL and valid for a write (caller).
                unsafe { *seconds = c.cycle() };
                NMPC_OK
            }
            _ => NMPC_ERR_NULL,
        }
    })
}

/// Writes the execution mode (`NMPC_MODE_*`) to `mode`.
///
/// # Safety
/// `ctl` is NULL or a live handle that no other thread is using during the call (not even a
/// `step`); `mode` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_mode(ctl: *const NmpcController, mode: *mut NmpcMode) -> NmpcStatus {
    boundary(|| {
        // SAFETY: NULL or a live handle (caller).
        match (unsafe { ctl.as_ref() }, mode.is_null()) {
            (Some(c), false) => {
                let m = match c.mode() {
                    ExecutionMode::Synchronous => NMPC_MODE_SYNCHRONOUS,
                    ExecutionMode::Background => NMPC_MODE_BACKGROUND,
                };
                // SAFETY: non-NULL and valid for a write (caller).
                unsafe { *mode = m };
                NMPC_OK
            }
            _ => NMPC_ERR_NULL,
        }
    })
}

/// Writes how far the plans reach beyond the last command (s) to `seconds`: the time the arm can
/// go on without a new plan (background mode), 0 in synchronous mode. A value near 0 in
/// background mode means a miss is imminent.
/// Lock-free; may be called from the cycle.
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread; `seconds` is NULL or valid for a
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_controller_lead(ctl: *mut NmpcController, seconds: *mut f64) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            if seconds.is_null() {
                return Err(null("seconds"));
            }
            *seconds = c.lead();
            Ok(NMPC_OK)
        })
    }
}

/// Forward kinematics of the controller's robot: writes the tool pose at joints `q` (radians)
/// to `pose` (row-major 4x4, {w}, metres).
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (NaN). Does not change the controller;
/// do not call it concurrently with another call on the same handle.
///
/// # Safety
/// `ctl` is NULL or a live handle; `q` is NULL or points to 6 doubles; `pose` is NULL or points
/// to 16 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_fk(ctl: *const NmpcController, q: *const f64, pose: *mut f64) -> NmpcStatus {
    boundary(|| {
        // SAFETY: NULL or a live handle (caller).
        let Some(c) = (unsafe { ctl.as_ref() }) else {
            return NMPC_ERR_NULL;
        };
        // SAFETY: NULL or 6 readable doubles (caller).
        let Some(q) = (unsafe { read::<6>(q) }) else {
            return NMPC_ERR_NULL;
        };
        if pose.is_null() {
            return NMPC_ERR_NULL;
        }
        if !finite(&q) {
            return NMPC_ERR_INVALID_INPUT;
        }
        let h = c.robot().forward(&Vector6::from(q)).to_homogeneous();
        let row_major: [f64; 16] = std::array::from_fn(|i| h[(i / 4, i % 4)]);
        // SAFETY: non-NULL, 16 writable doubles (caller).
        unsafe { write::<16>(pose, &row_major) };
        NMPC_OK
    })
}

/// Inverse kinematics of the controller's robot: writes every real solution for the tool pose
/// `pose` (row-major 4x4, {w}, metres): up to 8, each angle in (-pi, pi], also those outside
/// the joint bounds: to `solutions` (6 doubles each, solution-major) and their count to `*n`.
/// The order is the library's branch order (shoulder, elbow, wrist).
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (NaN, not a rigid transform),
/// NMPC_ERR_UNREACHABLE (no solution; outputs untouched).
///
/// # Safety
/// `ctl` is NULL or a live handle; `pose` is NULL or points to 16 doubles; `solutions` is NULL
/// or points to 48 doubles; `n` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_ik(
    ctl: *const NmpcController,
    pose: *const f64,
    solutions: *mut f64,
    n: *mut usize,
) -> NmpcStatus {
    boundary(|| {
        // SAFETY: NULL or a live handle (caller).
        let Some(c) = (unsafe { ctl.as_ref() }) else {
            return NMPC_ERR_NULL;
        };
        // SAFETY: NULL or 16 readable doubles (caller).
        let Some(pose) = (unsafe { read::<16>(pose) }) else {
            return NMPC_ERR_NULL;
        };
        if solutions.is_null() || n.is_null() {
            return NMPC_ERR_NULL;
        }
        let goal = match pose_from_matrix(&Matrix4::from_row_slice(&pose)) {
            Ok(g) => g,
            Err(e) => return kinematics_status(&e),
        };
        match c.robot().inverse(&goal) {
            Ok(all) => {
                for (k, s) in all.iter().take(NMPC_IK_MAX_SOLUTIONS).enumerate() {
                    // SAFETY: `solutions` holds 48 doubles (caller); `k < 8`.
                    unsafe { write::<6>(solutions.add(6 * k), &s.q.into()) };
                }
                // SAFETY: non-NULL, valid for a write (caller).
                unsafe { *n = all.len().min(NMPC_IK_MAX_SOLUTIONS) };
                NMPC_OK
            }
            Err(e) => kinematics_status(&e),
        }
    })
}

/// Test hook (not part of the C API; only in a library built with the cargo feature
/// `fault-injection`, declared when `NMPC_FAULT_INJECTION` is defined): in background mode the
/// solver thread sleeps `seconds` before its next solve, a stalled solver. No effect in
/// synchronous mode. For `ci/soak.sh`.
///
/// Returns NMPC_OK, NMPC_ERR_NULL, NMPC_ERR_INVALID_INPUT (negative or not finite).
///
/// # Safety
/// `ctl` is NULL or a live handle used by no other thread.
#[cfg(feature = "fault-injection")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_test_stall_solver(ctl: *mut NmpcController, seconds: f64) -> NmpcStatus {
    // SAFETY: forwarded from the caller.
    unsafe {
        with(ctl, false, |c| {
            if !(seconds.is_finite() && seconds >= 0.0) {
                return Err(Fail::new(NMPC_ERR_INVALID_INPUT, "seconds must be finite and >= 0"));
            }
            c.stall_solver(seconds);
            Ok(NMPC_OK)
        })
    }
}
