//! The opaque handle behind `NmpcController *`: the controller in its execution mode, the last
//! error message, and the poison flag of the panic boundary.

use crate::status::{NmpcStatus, runtime_status};
use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_kinematics::Robot;
use nmpc_ocp::background::{Background, Failure, Miss};
use nmpc_ocp::{
    Config, Controller, ControllerMode, DynController, ExecutionMode, FullController, HorizonOcp, Nmpc, OcpSolver,
    StepInfo, flags,
};
#[cfg(feature = "fault-injection")]
use std::cell::Cell;
use std::ffi::{CStr, c_char};
use std::fmt::{self, Write};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Capacity of the error message, bytes (longer messages are truncated).
const MESSAGE_CAPACITY: usize = 1024;

/// A NUL-terminated message in a fixed buffer: setting it never allocates.
pub struct Message {
    buf: [u8; MESSAGE_CAPACITY],
    len: usize,
}

impl Default for Message {
    fn default() -> Self {
        Self {
            buf: [0; MESSAGE_CAPACITY],
            len: 0,
        }
    }
}

impl Message {
    /// Empties the message.
    pub fn clear(&mut self) {
        self.len = 0;
        self.buf[0] = 0;
    }

    /// Replaces the message with `text` (truncated at a character boundary).
    pub fn set(&mut self, text: fmt::Arguments<'_>) {
        self.clear();
        // The writer truncates instead of failing, so the result is always Ok.
        let _ = self.write_fmt(text);
    }

    /// The message as a C string.
    pub fn as_c_str(&self) -> &CStr {
        CStr::from_bytes_until_nul(&self.buf).unwrap_or(c"")
    }

    /// Copies the message into a caller's buffer of `len` bytes (NUL-terminated, truncated).
    ///
    /// # Safety
    /// `out` must be valid for writes of `len` bytes.
    pub unsafe fn copy_to(&self, out: *mut c_char, len: usize) {
        if out.is_null() || len == 0 {
            return;
        }
        let n = self.len.min(len - 1);
        // SAFETY: the caller guarantees `len` writable bytes at `out`; `n < len`.
        unsafe {
            std::ptr::copy_nonoverlapping(self.buf.as_ptr().cast::<c_char>(), out, n);
            *out.add(n) = 0;
        }
    }
}

impl Write for Message {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = MESSAGE_CAPACITY - 1 - self.len;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        self.buf[self.len] = 0;
        Ok(())
    }
}

/// The controller in its execution mode, over the OCP of `controller.nmpc`.
enum Engine {
    Synchronous(Box<dyn DynController>),
    Background(Box<Background>),
}

impl Engine {
    /// `controller` in `mode`.
    fn new<O: HorizonOcp, S: OcpSolver<O>>(
        controller: Nmpc<O, S>,
        mode: ExecutionMode,
    ) -> Result<Self, nmpc_ocp::Error> {
        Ok(match mode {
            ExecutionMode::Synchronous => Self::Synchronous(Box::new(controller)),
            ExecutionMode::Background => Self::Background(Box::new(Background::new(controller)?)),
        })
    }
}

/// A failed call: its status and the message for `nmpc_controller_last_error`.
pub struct Fail {
    /// The status returned.
    pub status: NmpcStatus,
    /// The message, formatted only into the handle's fixed buffer.
    pub message: Detail,
}

/// The message of a failure. The variants the cycle can produce (a static text, a NULL or
/// non-finite argument, a controller error) hold no heap data and are formatted straight into
/// the handle's fixed buffer, so a cell that feeds NaN or NULL for a while does not hit the
/// allocator in `step()` (`tests/error_paths.rs`). Set-up calls may carry a formatted `Text`.
pub enum Detail {
    /// A fixed text.
    Static(&'static str),
    /// `what` is NULL.
    Null(&'static str),
    /// `what` is not finite.
    NotFinite(&'static str),
    /// A controller error.
    Ocp(nmpc_ocp::Error),
    /// A formatted text (set-up paths only).
    Text(String),
}

impl fmt::Display for Detail {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Static(s) => f.write_str(s),
            Self::Null(what) => write!(f, "{what} is NULL"),
            Self::NotFinite(what) => write!(f, "{what} is not finite (NaN or inf)"),
            Self::Ocp(e) => write!(f, "{e}"),
            Self::Text(s) => f.write_str(s),
        }
    }
}

impl From<&'static str> for Detail {
    fn from(s: &'static str) -> Self {
        Self::Static(s)
    }
}

impl From<String> for Detail {
    fn from(s: String) -> Self {
        Self::Text(s)
    }
}

impl Fail {
    /// A failure with a message.
    pub fn new(status: NmpcStatus, message: impl Into<Detail>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }
}

impl From<nmpc_ocp::Error> for Fail {
    fn from(e: nmpc_ocp::Error) -> Self {
        Self::new(runtime_status(&e), Detail::Ocp(e))
    }
}

impl From<Failure> for Fail {
    fn from(f: Failure) -> Self {
        match f {
            Failure::Ocp(e) => e.into(),
            Failure::Internal(m) => Self::new(NmpcStatus::NMPC_ERR_INTERNAL, m),
        }
    }
}

/// How a caller of [`NmpcController::step`] names the measurement and the command reader, for
/// the notes of a step.
#[derive(Debug, Clone, Copy)]
pub struct StepNames {
    /// The measurement argument, e.g. `q_measured`.
    pub measurement: &'static str,
    /// Where the advanced command is read, e.g. `nmpc_controller_command`.
    pub command: &'static str,
}

/// What a step produced.
pub struct Stepped {
    /// The command for `t + cycle`.
    pub q: Vector6<f64>,
    /// The report.
    pub info: StepInfo,
    /// The measurement was not finite and was ignored: the command advanced, but the call
    /// returns NMPC_ERR_INVALID_INPUT without writing outputs.
    pub measurement_ignored: bool,
    /// Background mode only: the solver thread faulted (the arm is being stopped).
    pub faulted: bool,
}

/// An opaque controller handle. Create with `nmpc_controller_new`, destroy with
/// `nmpc_controller_free`.
pub struct NmpcController {
    robot: Robot,
    cycle: f64,
    mode: ExecutionMode,
    engine: Engine,
    error: Message,
    poisoned: bool,
    was_reset: bool,
}

#[cfg(feature = "fault-injection")]
thread_local! {
    static PANIC_NEXT: Cell<bool> = const { Cell::new(false) };
}

/// Makes the next guarded call on this thread panic inside its boundary (for tests of the panic
/// discipline; not part of the C API; feature `fault-injection`).
#[cfg(feature = "fault-injection")]
#[doc(hidden)]
pub fn inject_panic() {
    PANIC_NEXT.with(|p| p.set(true));
}

impl NmpcController {
    /// A controller from a parsed configuration, at rest at `q = 0` (clamped into the bounds),
    /// not yet reset.
    ///
    /// # Errors
    /// As [`Controller::new`].
    pub fn new(config: Config) -> Result<Self, nmpc_ocp::Error> {
        let Config {
            robot,
            controller,
            mode,
            nmpc,
        } = config;
        let lim = robot.limits();
        let q0 = Vector6::from_fn(|i, _| 0.0_f64.clamp(lim.position_min[i], lim.position_max[i]));
        let cycle = controller.cycle;
        let engine = match nmpc {
            ControllerMode::Decomposed => Engine::new(Controller::new(robot.clone(), controller, &q0)?, mode)?,
            ControllerMode::Full => Engine::new(FullController::new(robot.clone(), controller, &q0)?, mode)?,
        };
        Ok(Self {
            robot,
            cycle,
            mode,
            engine,
            error: Message::default(),
            poisoned: false,
            was_reset: false,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The robot cycle, s.
    pub fn cycle(&self) -> f64 {
        self.cycle
    }

    /// The execution mode.
    pub fn mode(&self) -> ExecutionMode {
        self.mode
    }

    /// The last error message ("" after a successful call).
    pub fn last_error(&self) -> &CStr {
        self.error.as_c_str()
    }

    /// Runs `f` inside the panic boundary: clears the message, refuses a poisoned handle
    /// (unless `reset`), records a failure's message, and turns a panic into
    /// NMPC_ERR_INTERNAL and a poisoned handle.
    pub fn guard(&mut self, reset: bool, f: impl FnOnce(&mut Self) -> Result<NmpcStatus, Fail>) -> NmpcStatus {
        self.error.clear();
        if self.poisoned && !reset {
            self.error.set(format_args!(
                "the controller is poisoned by an earlier internal error: reset it"
            ));
            return NmpcStatus::NMPC_ERR_POISONED;
        }
        let result = catch_unwind(AssertUnwindSafe(|| {
            #[cfg(feature = "fault-injection")]
            if PANIC_NEXT.with(|p| p.replace(false)) {
                panic!("injected panic");
            }
            f(self)
        }));
        match result {
            Ok(Ok(status)) => {
                if reset && matches!(status, NmpcStatus::NMPC_OK | NmpcStatus::NMPC_NO_PLAN) {
                    self.poisoned = false;
                }
                status
            }
            Ok(Err(fail)) => {
                self.error.set(format_args!("{}", fail.message));
                fail.status
            }
            Err(payload) => {
                self.poisoned = true;
                let what = payload
                    .downcast_ref::<&str>()
                    .copied()
                    .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
                    .unwrap_or("unknown");
                self.error.set(format_args!("internal error (panic: {what})"));
                NmpcStatus::NMPC_ERR_INTERNAL
            }
        }
    }

    /// Sets the message of a call that succeeded with a remark (e.g. an ignored measurement).
    pub fn note(&mut self, text: fmt::Arguments<'_>) {
        self.error.set(text);
    }

    /// At rest at `q` at time `t`.
    ///
    /// # Errors
    /// As [`Controller::reset`].
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<NmpcStatus, Fail> {
        let planned = match &mut self.engine {
            Engine::Synchronous(c) => {
                c.reset(t, q)?;
                true
            }
            Engine::Background(b) => b.reset(t, q)?,
        };
        self.was_reset = true;
        if planned {
            Ok(NmpcStatus::NMPC_OK)
        } else {
            self.note(format_args!(
                "reset took effect, but the solver thread made no plan (its first solve failed or \
                 none came within 5 s): step() holds the arm still until one comes"
            ));
            Ok(NmpcStatus::NMPC_NO_PLAN)
        }
    }

    fn require_reset(&self) -> Result<(), Fail> {
        if self.was_reset {
            Ok(())
        } else {
            Err(Fail::new(
                NmpcStatus::NMPC_ERR_NOT_RESET,
                "call nmpc_controller_reset with the robot's joints first",
            ))
        }
    }

    /// Plans a motion to `goal`.
    ///
    /// # Errors
    /// As [`Controller::set_goal`]; NMPC_ERR_NOT_RESET.
    pub fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<(), Fail> {
        self.require_reset()?;
        match &mut self.engine {
            Engine::Synchronous(c) => c.set_goal(goal, t_start, duration)?,
            Engine::Background(b) => b.set_goal(goal, t_start, duration)?,
        }
        Ok(())
    }

    /// Replaces the obstacles.
    ///
    /// # Errors
    /// As [`Controller::set_obstacles`].
    pub fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<(), Fail> {
        match &mut self.engine {
            Engine::Synchronous(c) => c.set_obstacles(t, spheres)?,
            Engine::Background(b) => b.set_obstacles(t, spheres)?,
        }
        Ok(())
    }

    /// Sets the wrist height band.
    ///
    /// # Errors
    /// As [`Controller::set_height_band`].
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<(), Fail> {
        match &mut self.engine {
            Engine::Synchronous(c) => c.set_height_band(z_min, z_max)?,
            Engine::Background(b) => b.set_height_band(z_min, z_max)?,
        }
        Ok(())
    }

    /// The last command.
    pub fn command(&self) -> Vector6<f64> {
        match &self.engine {
            Engine::Synchronous(c) => c.command(),
            Engine::Background(b) => b.command(),
        }
    }

    /// Background mode: how far the plans reach beyond the last command, s (0 in synchronous
    /// mode).
    pub fn lead(&mut self) -> f64 {
        match &mut self.engine {
            Engine::Synchronous(_) => 0.0,
            Engine::Background(b) => b.lead(),
        }
    }

    /// Background mode: the solver thread sleeps `seconds` before its next solve (for tests of
    /// a stalled solver; not part of the C API; feature `fault-injection`). No effect in
    /// synchronous mode.
    #[cfg(feature = "fault-injection")]
    #[doc(hidden)]
    pub fn stall_solver(&self, seconds: f64) {
        if let Engine::Background(b) = &self.engine {
            b.stall_next_solve(seconds);
        }
    }

    /// One cycle. A non-finite measurement is ignored (the command stream continues as if it
    /// had matched the command), and reported in `Stepped::measurement_ignored`. That, and a
    /// fault of the solver thread, leave a note in the last error that names the caller's
    /// measurement and command reader as `names` gives them (the C ABI's and Python's).
    ///
    /// # Errors
    /// NMPC_ERR_NOT_RESET; as [`Controller::step`] for a non-finite or decreasing `t` (nothing
    /// changes then).
    pub fn step(&mut self, t: f64, q_measured: &Vector6<f64>, names: &StepNames) -> Result<Stepped, Fail> {
        let stepped = self.step_quietly(t, q_measured)?;
        if stepped.measurement_ignored {
            self.note(format_args!(
                "{} is not finite: ignored; the command advanced ({})",
                names.measurement, names.command
            ));
        } else if stepped.faulted {
            self.note(format_args!(
                "the solver thread caught a panic: the arm is being stopped; reset the controller"
            ));
        }
        Ok(stepped)
    }

    fn step_quietly(&mut self, t: f64, q_measured: &Vector6<f64>) -> Result<Stepped, Fail> {
        self.require_reset()?;
        if !t.is_finite() {
            return Err(Fail::new(
                NmpcStatus::NMPC_ERR_INVALID_INPUT,
                "t is not finite; nothing changed",
            ));
        }
        let valid = q_measured.iter().all(|v| v.is_finite());
        match &mut self.engine {
            Engine::Synchronous(c) => {
                let q = if valid { *q_measured } else { c.command() };
                let (q, info) = c.step(t, &q)?;
                Ok(Stepped {
                    q,
                    info,
                    measurement_ignored: !valid,
                    faulted: false,
                })
            }
            Engine::Background(b) => {
                let (q, info, miss) = b
                    .step(t, valid.then_some(q_measured))
                    .map_err(|_| Fail::new(NmpcStatus::NMPC_ERR_INVALID_INPUT, "t is before the last step"))?;
                Ok(Stepped {
                    q,
                    info,
                    measurement_ignored: !valid,
                    faulted: miss == Miss::Faulted,
                })
            }
        }
    }
}

/// Whether a report counts as DEGRADED: the command came from a fallback.
pub fn degraded(info: &StepInfo) -> bool {
    info.flags & (flags::FALLBACK | flags::STOPPING) != 0
}
