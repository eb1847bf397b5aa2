//! `simulate()`: one scenario through the closed-loop simulator (`nmpc_sim::Evaluation`, the
//! code `nmpc-eval` runs), returned as a `Result` with the time series as NumPy arrays, the
//! metrics and the verdict.

use crate::convert::{Source, array1, rows, status_error, typed1};
use nalgebra::Vector6;
use nmpc_decomp::status::{runtime_status, setup_status};
use nmpc_ocp::ExecutionMode;
use nmpc_sim::metrics::{Clearance, Violations};
use nmpc_sim::scenario::Timing;
use nmpc_sim::{Evaluation, Metrics, Scenario};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::Path;

/// The exception of a simulator error, with its message.
fn sim_error(e: nmpc_sim::Error) -> PyErr {
    let message = e.to_string();
    match &e {
        nmpc_sim::Error::Read { .. } | nmpc_sim::Error::Write { .. } => PyOSError::new_err(message),
        nmpc_sim::Error::Parse { .. } | nmpc_sim::Error::Invalid { .. } => PyValueError::new_err(message),
        nmpc_sim::Error::Controller { source, .. } => {
            let status = match source {
                nmpc_ocp::Error::Config(_) | nmpc_ocp::Error::InvalidSettings { .. } => setup_status(source),
                other => runtime_status(other),
            };
            status_error(status, message)
        }
        _ => PyRuntimeError::new_err(message),
    }
}

/// A finished simulation: the scenario's time series (one row per robot cycle, at `t`), its
/// metrics and its verdict.
#[pyclass(module = "nmpc_decomp", name = "Result", frozen, get_all)]
pub struct SimulationResult {
    /// The scenario's name.
    name: String,
    /// Its title.
    title: String,
    /// The file it was read from (`<text>` for a dict).
    source: String,
    /// `"real time"` or `"deterministic"`.
    timing: &'static str,
    /// `"synchronous"` or `"background"`: the mode the run used.
    mode: &'static str,
    /// The run passed: no collision, no constraint broken, no stop without a plan, the goal
    /// reached.
    passed: bool,
    /// `"pass"` or `"FAIL"`, as in the report.
    verdict: &'static str,
    /// Why it failed; empty when it passed.
    failures: Vec<String>,
    /// Every metric of the run (`nmpc_sim::Metrics`), as nested dicts.
    metrics: Py<PyDict>,
    /// Start configuration, rad (6).
    q0: PyObject,
    /// End of the planned motion, s.
    motion_end: f64,
    /// Wall time of the run, s.
    wall_seconds: f64,
    /// Time, s (n).
    t: PyObject,
    /// The command sent for `t`, rad (n, 6).
    q_cmd: PyObject,
    /// The simulated arm's joints at `t`, rad (n, 6).
    q: PyObject,
    /// The reference joints at `t`, rad (n, 6).
    q_ref: PyObject,
    /// Tool position of the simulated arm, m (n, 3).
    tool: PyObject,
    /// Reference tool position, m (n, 3).
    tool_ref: PyObject,
    /// Wrist point of the simulated arm, m (n, 3).
    wrist: PyObject,
    /// Reference wrist point, m (n, 3).
    wrist_ref: PyObject,
    /// Tool position error, reference minus arm, m (n, 3).
    position_error: PyObject,
    /// Orientation error `e~` of eq. (11), reference vs. arm (n, 3).
    orientation_error: PyObject,
    /// Tool position error against the goal, m (n).
    goal_position_error: PyObject,
    /// Wrist point to the nearest widened sphere, m (n; `inf` without obstacles).
    wrist_clearance: PyObject,
    /// Tool tip to the nearest physical sphere, m (n).
    tool_clearance: PyObject,
    /// A solve was adopted in the step (n, bool).
    solved: PyObject,
    /// Wall time of the last finished solve, s (n).
    solve_seconds: PyObject,
    /// Its iterations (n).
    iterations: PyObject,
    /// The step's flags (`FLAG_*`, n).
    flags: PyObject,
    /// When the state the followed plan was solved from was current, s (n; `-inf` before the
    /// first plan).
    data_time: PyObject,
}

#[pymethods]
impl SimulationResult {
    fn __repr__(&self) -> String {
        format!(
            "Result(name={:?}, verdict={:?}, timing={:?}, mode={:?}, failures={:?})",
            self.name, self.verdict, self.timing, self.mode, self.failures
        )
    }
}

fn violations<'py>(py: Python<'py>, v: &Violations) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("count", v.count)?;
    d.set_item("worst", v.worst)?;
    Ok(d)
}

fn clearance<'py>(py: Python<'py>, c: &Option<Clearance>) -> PyResult<Option<Bound<'py, PyDict>>> {
    c.as_ref()
        .map(|c| {
            let d = PyDict::new(py);
            d.set_item("value", c.value)?;
            d.set_item("t", c.t)?;
            d.set_item("obstacle", &c.obstacle)?;
            Ok(d)
        })
        .transpose()
}

fn mode_name(mode: ExecutionMode) -> &'static str {
    match mode {
        ExecutionMode::Synchronous => "synchronous",
        ExecutionMode::Background => "background",
    }
}

fn timing_name(timing: Timing) -> &'static str {
    match timing {
        Timing::RealTime => "real time",
        Timing::Deterministic => "deterministic",
    }
}

/// `nmpc_sim::Metrics` as nested dicts, field by field.
fn metrics<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("position_error_max", m.position_error_max)?;
    d.set_item("position_error_rms", m.position_error_rms)?;
    d.set_item("position_error_final", m.position_error_final)?;
    d.set_item("orientation_error_max", m.orientation_error_max)?;
    d.set_item("orientation_error_final", m.orientation_error_final)?;
    d.set_item("wrist_clearance", clearance(py, &m.wrist_clearance)?)?;
    d.set_item("tool_clearance", clearance(py, &m.tool_clearance)?)?;
    d.set_item("joint_positions", violations(py, &m.joint_positions)?)?;
    d.set_item("joint_rates", violations(py, &m.joint_rates)?)?;
    let limit_use = PyDict::new(py);
    limit_use.set_item("velocity", m.limit_use.velocity)?;
    limit_use.set_item("acceleration", m.limit_use.acceleration)?;
    limit_use.set_item("jerk", m.limit_use.jerk)?;
    d.set_item("limit_use", limit_use)?;
    d.set_item("band", violations(py, &m.band)?)?;
    d.set_item("spheres", violations(py, &m.spheres)?)?;
    d.set_item("collisions", violations(py, &m.collisions)?)?;
    d.set_item("wrist_z_max", m.wrist_z_max)?;
    d.set_item("arrival_time", m.arrival_time)?;
    let s = &m.solves;
    let solves = PyDict::new(py);
    solves.set_item("count", s.count)?;
    solves.set_item("failed", s.failed)?;
    solves.set_item("mean", s.mean)?;
    solves.set_item("std_dev", s.std_dev)?;
    solves.set_item("median", s.median)?;
    solves.set_item("p99", s.p99)?;
    solves.set_item("max", s.max)?;
    solves.set_item("deadline", s.deadline)?;
    solves.set_item("misses", s.misses)?;
    solves.set_item("iterations_mean", s.iterations_mean)?;
    solves.set_item("iterations_max", s.iterations_max)?;
    d.set_item("solves", solves)?;
    d.set_item("stopping_cycles", m.stopping_cycles)?;
    let rt = &m.real_time;
    let real_time = PyDict::new(py);
    real_time.set_item("timing", timing_name(rt.timing))?;
    real_time.set_item("mode", mode_name(rt.mode))?;
    real_time.set_item("fallback_cycles", rt.fallback_cycles)?;
    real_time.set_item("stops", rt.stops)?;
    real_time.set_item("stop_cycles", rt.stop_cycles)?;
    real_time.set_item("worst_reaction", rt.worst_reaction)?;
    d.set_item("real_time", real_time)?;
    Ok(d)
}

fn result(py: Python<'_>, e: &Evaluation) -> PyResult<SimulationResult> {
    let run = &e.trace.run;
    let samples = &run.samples;
    let rows_of = &e.trace.rows;
    let joints =
        |f: fn(&nmpc_sim::simulation::Sample) -> Vector6<f64>| rows(py, samples.iter().map(f)).map(Bound::unbind);
    let vec3 =
        |f: fn(&nmpc_sim::trace::Row) -> nalgebra::Vector3<f64>| rows(py, rows_of.iter().map(f)).map(Bound::unbind);
    let scalar = |f: fn(&nmpc_sim::trace::Row) -> f64| array1(py, rows_of.iter().map(f)).map(Bound::unbind);
    let per_sample = |f: fn(&nmpc_sim::simulation::Sample) -> f64| array1(py, samples.iter().map(f)).map(Bound::unbind);
    let failures = e.metrics.failures();
    Ok(SimulationResult {
        name: e.scenario.name.clone(),
        title: e.scenario.title.clone(),
        source: e.scenario.source.clone(),
        timing: timing_name(run.timing),
        mode: mode_name(run.mode),
        passed: failures.is_empty(),
        verdict: if failures.is_empty() { "pass" } else { "FAIL" },
        failures,
        metrics: metrics(py, &e.metrics)?.unbind(),
        q0: array1(py, run.q0.iter().copied())?.unbind(),
        motion_end: run.motion_end,
        wall_seconds: run.wall_seconds,
        t: per_sample(|s| s.t)?,
        q_cmd: joints(|s| s.command)?,
        q: joints(|s| s.q)?,
        q_ref: joints(|s| s.reference)?,
        tool: vec3(|r| r.tool)?,
        tool_ref: vec3(|r| r.tool_reference)?,
        wrist: vec3(|r| r.wrist)?,
        wrist_ref: vec3(|r| r.wrist_reference)?,
        position_error: vec3(|r| r.position_error)?,
        orientation_error: vec3(|r| r.orientation_error)?,
        goal_position_error: scalar(|r| r.goal_position_error)?,
        wrist_clearance: scalar(|r| r.wrist_clearance)?,
        tool_clearance: scalar(|r| r.tool_clearance)?,
        solved: typed1(py, samples.iter().map(|s| s.info.solved).collect(), "bool")?.unbind(),
        solve_seconds: per_sample(|s| s.info.solve_seconds)?,
        iterations: typed1(py, samples.iter().map(|s| s.info.iterations).collect(), "uint32")?.unbind(),
        flags: typed1(py, samples.iter().map(|s| s.info.flags).collect(), "uint32")?.unbind(),
        data_time: per_sample(|s| s.data_time)?,
    })
}

/// Runs one scenario in the closed-loop simulator, as `nmpc-eval` runs it.
///
/// `scenario`: a scenario file (`str` or `os.PathLike`), its TOML text, or a dict of the same
/// keys (`docs/scenarios.md`; relative paths resolve against the file's folder, or the current
/// directory). `deterministic=True` switches the deadline off and lets solves take no time, as
/// `nmpc-eval --deterministic` does; `mode` (`"synchronous"` or `"background"`) replaces the
/// configuration's execution mode of a real-time run. The GIL is released during the run.
#[pyfunction]
#[pyo3(signature = (scenario, *, deterministic = false, mode = None))]
pub fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    deterministic: bool,
    mode: Option<&str>,
) -> PyResult<SimulationResult> {
    let here = Path::new(".");
    let mut s = match Source::extract(Some(scenario))? {
        Source::Default => return Err(PyValueError::new_err("scenario: None is not a scenario")),
        Source::File(path) => Scenario::from_file(path),
        Source::Text(text) => Scenario::from_toml(&text, here),
        Source::Table(table) => {
            let text = toml::to_string(&table).map_err(|e| PyValueError::new_err(format!("scenario: {e}")))?;
            Scenario::from_toml(&text, here)
        }
    }
    .map_err(sim_error)?;
    if deterministic {
        s.timing = Timing::Deterministic;
    }
    match mode {
        None => {}
        Some("synchronous") => s.config.mode = ExecutionMode::Synchronous,
        Some("background") => s.config.mode = ExecutionMode::Background,
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "mode: {other:?}: expected \"synchronous\" or \"background\""
            )));
        }
    }
    let evaluation = py.allow_threads(|| Evaluation::run(&s)).map_err(sim_error)?;
    result(py, &evaluation)
}
