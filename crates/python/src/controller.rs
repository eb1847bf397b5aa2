//! `Controller`: the receding-horizon controller of the C ABI (`nmpc_decomp::NmpcController`, in
//! either execution mode, over either OCP) called once per robot cycle, and `StepInfo`, the
//! report of one step (the fields and flags of `NmpcStepInfo`).
//!
//! Each call goes through the handle's panic boundary (`NmpcController::guard`), as the C entry
//! points do: a caught panic poisons the handle (`RuntimeError` until a successful `reset`), and
//! the message is the one `nmpc_controller_last_error` would give. The GIL is released for every
//! call that may solve (`reset`, `set_goal`, `set_obstacles`, `set_height_band`, `step`), so a
//! Python thread runs beside the solve. The handle sits behind a mutex: two Python threads on
//! one `Controller` take turns instead of breaking the C ABI's one-thread rule.

use crate::convert::{Source, array1, status_error, vector};
use crate::robot::Robot;
use nalgebra::{Vector3, Vector6};
use nmpc_decomp::NmpcStatus::{self, NMPC_DEGRADED, NMPC_ERR_INVALID_INPUT, NMPC_NO_PLAN, NMPC_OK};
use nmpc_decomp::status::setup_status;
use nmpc_decomp::{NmpcController, StepNames};
use nmpc_ocp::{Config, ExecutionMode, flags};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PySequence};
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

/// The flags of `NmpcStepInfo.flags` (`nmpc_ocp::flags`): name and bit.
pub const FLAGS: [(&str, u32); 9] = [
    ("fallback", flags::FALLBACK),
    ("deadline_hit", flags::DEADLINE_HIT),
    ("infeasible", flags::INFEASIBLE),
    ("soft_constraint", flags::SOFT_CONSTRAINT),
    ("stopping", flags::STOPPING),
    ("limited", flags::LIMITED),
    ("cold_start", flags::COLD_START),
    ("solver_failed", flags::SOLVER_FAILED),
    ("deviation", flags::DEVIATION),
];

/// A parsed configuration from a source; relative robot files resolve against the current
/// directory (text, dict) or the file's folder, as in the C ABI.
///
/// # Errors
/// `ValueError` (or `RuntimeError` for the solver) with the library's message.
pub fn config(source: Source) -> PyResult<Config> {
    let here = Path::new(".");
    match source {
        Source::Default => Ok(Config::default()),
        Source::Text(text) => Config::from_toml(&text, here),
        Source::File(path) => Config::from_file(path),
        Source::Table(table) => Config::from_table(table, here),
    }
    .map_err(|e| status_error(setup_status(&e), e.to_string()))
}

/// What one step did: the fields of the C ABI's `NmpcStepInfo`, and its flags as booleans.
#[pyclass(module = "nmpc_decomp", frozen, get_all)]
#[derive(Debug, Clone)]
pub struct StepInfo {
    /// An OCP solve finished and was adopted for this cycle.
    solved: bool,
    /// Wall time of the last finished OCP solve, s (0 before the first).
    solve_seconds: f64,
    /// Solver iterations of that solve.
    iterations: u32,
    /// IPOPT's return status (`ApplicationReturnStatus`) of that solve.
    solver_status: i32,
    /// Distance from the commanded wrist point to the nearest widened sphere, m; negative
    /// inside; `inf` without obstacles.
    min_clearance: f64,
    /// Tool position of the command vs. the reference at the command's time, m.
    position_error: f64,
    /// Norm of the quaternion error vector of eq. (11), command vs. reference.
    orientation_error: f64,
    /// Bit set of the `FLAG_*` constants.
    flags: u32,
    /// Background mode: the solver thread caught a panic and the arm is being stopped (reset
    /// the controller).
    solver_faulted: bool,
}

impl StepInfo {
    fn new(info: &nmpc_ocp::StepInfo, solver_faulted: bool) -> Self {
        let c = nmpc_decomp::NmpcStepInfo::from(*info);
        Self {
            solved: c.solved != 0,
            solve_seconds: c.solve_seconds,
            iterations: c.iterations,
            solver_status: c.solver_status,
            min_clearance: c.min_clearance,
            position_error: c.position_error,
            orientation_error: c.orientation_error,
            flags: c.flags,
            solver_faulted,
        }
    }

    fn has(&self, bit: u32) -> bool {
        self.flags & bit != 0
    }
}

#[pymethods]
impl StepInfo {
    /// The command came from a fallback (`FLAG_FALLBACK` or `FLAG_STOPPING`): the C ABI's
    /// `NMPC_DEGRADED`.
    #[getter]
    fn degraded(&self) -> bool {
        self.has(flags::FALLBACK | flags::STOPPING)
    }
    /// The latest solve was not adopted; an older solution is executed.
    #[getter]
    fn fallback(&self) -> bool {
        self.has(flags::FALLBACK)
    }
    /// The latest solve hit its wall-clock deadline.
    #[getter]
    fn deadline_hit(&self) -> bool {
        self.has(flags::DEADLINE_HIT)
    }
    /// The latest solve found the problem infeasible.
    #[getter]
    fn infeasible(&self) -> bool {
        self.has(flags::INFEASIBLE)
    }
    /// A sphere constraint of the adopted solution is violated (slack active).
    #[getter]
    fn soft_constraint(&self) -> bool {
        self.has(flags::SOFT_CONSTRAINT)
    }
    /// No solution covers this cycle; the arm is being stopped.
    #[getter]
    fn stopping(&self) -> bool {
        self.has(flags::STOPPING)
    }
    /// The limit envelope changed the requested command by more than 1e-4 rad.
    #[getter]
    fn limited(&self) -> bool {
        self.has(flags::LIMITED)
    }
    /// The latest solve started cold (from the reference).
    #[getter]
    fn cold_start(&self) -> bool {
        self.has(flags::COLD_START)
    }
    /// The latest solve failed otherwise (iteration limit, numerical trouble).
    #[getter]
    fn solver_failed(&self) -> bool {
        self.has(flags::SOLVER_FAILED)
    }
    /// The measured joints deviate from the command by more than `controller.deviation_tolerance`.
    #[getter]
    fn deviation(&self) -> bool {
        self.has(flags::DEVIATION)
    }
    /// The names of the raised flags, in bit order.
    fn flag_names(&self) -> Vec<&'static str> {
        FLAGS
            .iter()
            .filter(|(_, bit)| self.has(*bit))
            .map(|(n, _)| *n)
            .collect()
    }
    /// The fields as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("solved", self.solved)?;
        d.set_item("solve_seconds", self.solve_seconds)?;
        d.set_item("iterations", self.iterations)?;
        d.set_item("solver_status", self.solver_status)?;
        d.set_item("min_clearance", self.min_clearance)?;
        d.set_item("position_error", self.position_error)?;
        d.set_item("orientation_error", self.orientation_error)?;
        d.set_item("flags", self.flags)?;
        d.set_item("solver_faulted", self.solver_faulted)?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "StepInfo(solved={}, solve_seconds={:.6}, iterations={}, solver_status={}, min_clearance={}, \
             position_error={:.3e}, orientation_error={:.3e}, flags={} {:?})",
            if self.solved { "True" } else { "False" },
            self.solve_seconds,
            self.iterations,
            self.solver_status,
            self.min_clearance,
            self.position_error,
            self.orientation_error,
            self.flags,
            self.flag_names()
        )
    }
}

/// The decomposed NMPC (or the full 6-DOF baseline), called once per robot cycle.
#[pyclass(module = "nmpc_decomp")]
pub struct Controller {
    handle: Mutex<NmpcController>,
    robot: nmpc_kinematics::Robot,
    cycle: f64,
    mode: ExecutionMode,
}

/// The outcome of a guarded call: its status, or the exception with the handle's message.
fn outcome(c: &NmpcController, status: NmpcStatus) -> Result<NmpcStatus, (NmpcStatus, String)> {
    if matches!(status, NMPC_OK | NMPC_DEGRADED | NMPC_NO_PLAN) {
        Ok(status)
    } else {
        Err((status, c.last_error().to_string_lossy().into_owned()))
    }
}

fn raise<T>(r: Result<T, (NmpcStatus, String)>) -> PyResult<T> {
    r.map_err(|(status, message)| status_error(status, message))
}

fn not_finite(what: &str) -> PyErr {
    PyValueError::new_err(format!("{what} is not finite (NaN or inf)"))
}

/// One sphere: `(center, radius)`, `(center, velocity, radius)` or a dict with `center`,
/// `radius` and optionally `velocity`.
fn sphere(item: &Bound<'_, PyAny>, i: usize) -> PyResult<(Vector3<f64>, Vector3<f64>, f64)> {
    let what = |field: &str| format!("obstacles[{i}].{field}");
    let number = |v: Bound<'_, PyAny>, field: &str| -> PyResult<f64> {
        v.extract::<f64>()
            .map_err(|_| PyValueError::new_err(format!("{}: not a number", what(field))))
    };
    if let Ok(d) = item.downcast::<PyDict>() {
        let get = |k: &str| {
            d.get_item(k)?
                .ok_or_else(|| PyValueError::new_err(format!("{}: missing", what(k))))
        };
        let center = vector::<3>(&get("center")?, &what("center"))?;
        let velocity = match d.get_item("velocity")? {
            Some(v) => vector::<3>(&v, &what("velocity"))?,
            None => Vector3::zeros(),
        };
        return Ok((center, velocity, number(get("radius")?, "radius")?));
    }
    let parts = item
        .downcast::<PySequence>()
        .map_err(|_| PyValueError::new_err(format!("obstacles[{i}]: expected (center, velocity, radius) or a dict")))?;
    match parts.len()? {
        2 => Ok((
            vector::<3>(&parts.get_item(0)?, &what("center"))?,
            Vector3::zeros(),
            number(parts.get_item(1)?, "radius")?,
        )),
        3 => Ok((
            vector::<3>(&parts.get_item(0)?, &what("center"))?,
            vector::<3>(&parts.get_item(1)?, &what("velocity"))?,
            number(parts.get_item(2)?, "radius")?,
        )),
        n => Err(PyValueError::new_err(format!(
            "obstacles[{i}]: expected (center, velocity, radius), got {n} items"
        ))),
    }
}

impl Controller {
    fn lock(&self) -> MutexGuard<'_, NmpcController> {
        // A panic is caught inside the handle's boundary, so the lock is not poisoned by one; if
        // it were, the handle's own poison flag still guards it.
        self.handle.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl Controller {
    /// A controller from a configuration: `None` (the paper's set-up), TOML text, a path to a
    /// TOML file (`str` ending in `.toml`, or an `os.PathLike`), or a dict of the same keys.
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let config = self::config(Source::extract(config)?)?;
        let robot = config.robot.clone();
        let cycle = config.controller.cycle;
        let mode = config.mode;
        let handle = py
            .allow_threads(|| NmpcController::new(config))
            .map_err(|e| status_error(setup_status(&e), e.to_string()))?;
        Ok(Self {
            handle: Mutex::new(handle),
            robot,
            cycle,
            mode,
        })
    }

    /// The robot cycle, s.
    #[getter]
    fn cycle(&self) -> f64 {
        self.cycle
    }

    /// The execution mode: `"synchronous"` or `"background"`.
    #[getter]
    fn mode(&self) -> &'static str {
        match self.mode {
            ExecutionMode::Synchronous => "synchronous",
            ExecutionMode::Background => "background",
        }
    }

    /// The controller's robot (a copy).
    #[getter]
    fn robot(&self) -> Robot {
        Robot::from(self.robot.clone())
    }

    /// At rest at `q` (6 joints, rad, inside the bounds) at time `t` (s). Returns `True`, or
    /// `False` in background mode when the reset took effect but the solver thread made no plan
    /// yet (`step` holds the arm still until one comes).
    fn reset(&self, py: Python<'_>, t: f64, q: &Bound<'_, PyAny>) -> PyResult<bool> {
        let q: Vector6<f64> = vector::<6>(q, "q")?;
        if !t.is_finite() || q.iter().any(|v| !v.is_finite()) {
            return Err(not_finite("reset state"));
        }
        let status = raise(py.allow_threads(|| {
            let mut c = self.lock();
            let status = c.guard(true, |c| c.reset(t, &q));
            outcome(&c, status)
        }))?;
        Ok(status != NMPC_NO_PLAN)
    }

    /// Plans a motion of the tool to `pose` (4x4 homogeneous, world frame {w}, m) from the
    /// current command, starting at `t_start` (s), lasting `duration` s (`None`: the shortest
    /// within the limits).
    #[pyo3(signature = (pose, t_start, duration = None))]
    fn set_goal(&self, py: Python<'_>, pose: &Bound<'_, PyAny>, t_start: f64, duration: Option<f64>) -> PyResult<()> {
        let goal = crate::convert::pose(pose, "goal pose")?;
        if !t_start.is_finite() || duration.is_some_and(|d| !d.is_finite()) {
            return Err(not_finite("goal time"));
        }
        let duration = duration.filter(|d| *d > 0.0);
        raise(py.allow_threads(|| {
            let mut c = self.lock();
            let status = c.guard(false, |c| c.set_goal(&goal, t_start, duration).map(|()| NMPC_OK));
            outcome(&c, status)
        }))?;
        Ok(())
    }

    /// Replaces the obstacles: a sequence of spheres, each `(center, velocity, radius)`,
    /// `(center, radius)` or a dict with those keys (m, m/s; centres at time `t`, s).
    fn set_obstacles(&self, py: Python<'_>, t: f64, obstacles: &Bound<'_, PyAny>) -> PyResult<()> {
        let list = obstacles
            .try_iter()
            .map_err(|_| PyValueError::new_err("obstacles: expected a sequence of spheres"))?
            .enumerate()
            .map(|(i, item)| sphere(&item?, i))
            .collect::<PyResult<Vec<_>>>()?;
        raise(py.allow_threads(|| {
            let mut c = self.lock();
            let status = c.guard(false, |c| c.set_obstacles(t, &list).map(|()| NMPC_OK));
            outcome(&c, status)
        }))?;
        Ok(())
    }

    /// Sets the wrist height band `z_min <= p_z <= z_max` (m, {w}); `-inf`/`inf` for no bound.
    #[pyo3(signature = (z_min = f64::NEG_INFINITY, z_max = f64::INFINITY))]
    fn set_height_band(&self, py: Python<'_>, z_min: f64, z_max: f64) -> PyResult<()> {
        raise(py.allow_threads(|| {
            let mut c = self.lock();
            let status = c.guard(false, |c| c.set_height_band(z_min, z_max).map(|()| NMPC_OK));
            outcome(&c, status)
        }))?;
        Ok(())
    }

    /// One robot cycle at time `t` (s) with the measured joints `q` (rad): returns the joint
    /// command for `t + cycle` and the step's `StepInfo`.
    ///
    /// A non-finite measurement raises `ValueError`, but the cycle advances, as in the C ABI: the
    /// measurement is ignored, and `command()` gives this cycle's command.
    fn step<'py>(&self, py: Python<'py>, t: f64, q: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, StepInfo)> {
        let q: Vector6<f64> = vector::<6>(q, "q")?;
        let (command, info) = raise(py.allow_threads(|| {
            let mut c = self.lock();
            let mut out = None;
            let status = c.guard(false, |c| {
                let names = StepNames {
                    measurement: "q (the measurement)",
                    command: "Controller.command()",
                };
                let s = c.step(t, &q, &names)?;
                if s.measurement_ignored {
                    return Ok(NMPC_ERR_INVALID_INPUT);
                }
                out = Some((s.q, StepInfo::new(&s.info, s.faulted)));
                Ok(NMPC_OK)
            });
            outcome(&c, status)?;
            out.ok_or((
                nmpc_decomp::NmpcStatus::NMPC_ERR_INTERNAL,
                "step wrote no command".into(),
            ))
        }))?;
        Ok((array1(py, command.iter().copied())?, info))
    }

    /// The last command (rad): after a step, the command for the next cycle; after a reset,
    /// the rest position.
    fn command<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let q = raise({
            let mut c = self.lock();
            let mut q = Vector6::zeros();
            let status = c.guard(false, |c| {
                q = c.command();
                Ok(NMPC_OK)
            });
            outcome(&c, status).map(|_| q)
        })?;
        array1(py, q.iter().copied())
    }

    /// Background mode: how far the plans reach beyond the last command, s (0 in synchronous
    /// mode).
    fn lead(&self) -> f64 {
        self.lock().lead()
    }

    /// Forward kinematics of the controller's robot: the 4x4 tool pose at `q`.
    fn fk<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Robot::fk_of(&self.robot, py, q)
    }

    /// Inverse kinematics of the controller's robot: every real branch (see `Robot.ik`).
    fn ik(&self, pose: &Bound<'_, PyAny>) -> PyResult<Vec<crate::robot::IkSolution>> {
        Robot::ik_of(&self.robot, pose)
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(robot={:?}, mode={:?}, cycle={})",
            self.robot.name(),
            self.mode(),
            self.cycle
        )
    }
}
