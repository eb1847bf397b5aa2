//! The closed loop: a joint-position-controlled arm stepped at the robot cycle `h` (default
//! 4 ms), driven by the controller through its public API exactly as a user drives it. The
//! controller is the scenario's [`ControllerMode`] (`controller.nmpc`),
//! built by [`ControllerMode::build`](nmpc_ocp::ControllerMode::build): the decomposed NMPC or a
//! full 6-DOF baseline, one [`Nmpc`](nmpc_ocp::Nmpc) type over either OCP.
//!
//! At `t = 0` the controller is built at rest at the start configuration, given the height band,
//! the obstacles and the goal (`set_goal(goal, t_start, duration)`). Then, for every cycle
//! `t = i h`:
//!
//! 1. with `obstacle_updates = "every_cycle"`, `set_obstacles(t, …)` with the centres at `t`
//!    and their velocities (the controller predicts their motion over its horizon);
//! 2. the measurement is the servo's joint position, plus noise when configured;
//! 3. `step(t, measured)` returns the command for `t + h`;
//! 4. the servo holds the command over the cycle and gives the joint position at `t + h`.
//!
//! Everything the metrics, plots and CSV need is recorded per cycle, at `t + h`.
//!
//! **Timing** ([`Timing`]). In real time (the default) the configured deadline is on and a
//! solve costs its wall time:
//!
//! * `mode = "synchronous"`: the solve runs inside `step()`, and its wall time `w` is charged to
//!   the simulated clock ([`Nmpc::simulate_latency`](nmpc_ocp::Nmpc::simulate_latency)): a
//!   solve started at `t` is used from the first command due at or after `t + w`; meanwhile the
//!   robot gets its commands every cycle from the plan it had (or is stopped when that runs out),
//!   and no other solve starts. This is a cell whose solve never blocks its cycle (what the
//!   synchronous mode would be with the solve off the real-time thread), with no prediction
//!   beyond the cycle: a solve starts after the step at `t`, from the state its command leaves.
//! * `mode = "background"`: the C ABI's own engine ([`Background`]), its solver thread and all,
//!   with `step(t)` called at `t` of wall time after the start (a paced loop). The simulated
//!   clock is the wall clock, so the engine is not modelled but run: what it does on this machine
//!   under this load is what the run shows.
//!
//! In deterministic timing the deadline is off and a solve's result is used in the step that ran
//! it (synchronous, whatever `mode` says).

use crate::error::{Error, Result};
use crate::noise::MeasurementNoise;
use crate::scenario::{ObstacleUpdates, Scenario, Timing};
use crate::servo::JointServo;
use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_ocp::background::{Background, Failure};
use nmpc_ocp::{Controller, ControllerMode, DynController, ExecutionMode, FullController, Reference, StepInfo};
use std::time::{Duration, Instant};

/// One cycle of a run, at time `t`.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// The command the controller sent for `t`.
    pub command: Vector6<f64>,
    /// The simulated arm's joints at `t` (behind the servo).
    pub q: Vector6<f64>,
    /// The reference joints at `t`.
    pub reference: Vector6<f64>,
    /// The controller's report of the step that produced the command.
    pub info: StepInfo,
    /// When the state that the followed plan was solved from was current, s (`-inf` before the
    /// first plan): the command's information is this old.
    pub data_time: f64,
    /// Wall time of the `step()` call that produced the command, s: in synchronous mode the
    /// solve inside it included (and any RTI preparation it runs: [`crate::metrics`]), in
    /// background mode the non-blocking call alone (the loop's pacing sleep is not counted).
    pub step_seconds: f64,
}

/// A finished run of one scenario.
#[derive(Debug, Clone)]
pub struct Run {
    /// The start configuration (at rest at `t = 0`).
    pub q0: Vector6<f64>,
    /// One sample per cycle, `t = h, 2h, …, end_time`.
    pub samples: Vec<Sample>,
    /// End of the planned motion, `t1`, s.
    pub motion_end: f64,
    /// Wall time of the whole run, s.
    pub wall_seconds: f64,
    /// The timing it ran with.
    pub timing: Timing,
    /// The execution mode it ran in (synchronous in deterministic timing).
    pub mode: ExecutionMode,
}

/// The controller as the loop drives it: in line (synchronous), or the background engine.
enum Driver {
    /// The controller, and how long before its plans' start their information was current (a
    /// cycle with the latency model: a solve after the step at `t` starts at `t + h`).
    Inline(Box<dyn DynController>, f64),
    Background {
        engine: Box<Background>,
        /// The wall time of `t = 0`.
        start: Instant,
    },
}

fn failure(f: Failure) -> nmpc_ocp::Error {
    match f {
        Failure::Ocp(e) => e,
        other => nmpc_ocp::Error::Config(format!("background engine: {other:?}")),
    }
}

impl Driver {
    fn new(scenario: &Scenario, mode: ExecutionMode) -> nmpc_ocp::Result<Self> {
        let robot = scenario.config.robot.clone();
        let settings = scenario.controller_settings();
        let q0 = scenario.start;
        Ok(match mode {
            ExecutionMode::Synchronous => {
                let latency = scenario.timing == Timing::RealTime;
                let lag = if latency { settings.cycle } else { 0.0 };
                let mut c = scenario.controller_mode.build(robot, settings, &q0)?;
                c.simulate_latency(latency);
                Self::Inline(c, lag)
            }
            ExecutionMode::Background => {
                let mut engine = Box::new(match scenario.controller_mode {
                    ControllerMode::Decomposed => Background::new(Controller::new(robot, settings, &q0)?)?,
                    ControllerMode::Full => Background::new(FullController::new(robot, settings, &q0)?)?,
                });
                engine.reset(0.0, &q0).map_err(failure)?;
                Self::Background {
                    engine,
                    start: Instant::now(),
                }
            }
        })
    }

    fn set_height_band(&mut self, z_min: f64, z_max: f64) -> nmpc_ocp::Result<()> {
        match self {
            Self::Inline(c, _) => c.set_height_band(z_min, z_max),
            Self::Background { engine, .. } => engine.set_height_band(z_min, z_max).map_err(failure),
        }
    }

    fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> nmpc_ocp::Result<()> {
        match self {
            Self::Inline(c, _) => c.set_obstacles(t, spheres),
            Self::Background { engine, .. } => engine.set_obstacles(t, spheres).map_err(failure),
        }
    }

    fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> nmpc_ocp::Result<()> {
        match self {
            Self::Inline(c, _) => c.set_goal(goal, t_start, duration),
            Self::Background { engine, start } => {
                engine.set_goal(goal, t_start, duration).map_err(failure)?;
                // The clock starts once the set-up is made, as a cell's motion does.
                *start = Instant::now();
                Ok(())
            }
        }
    }

    fn reference(&self) -> &Reference {
        match self {
            Self::Inline(c, _) => c.reference(),
            Self::Background { engine, .. } => engine.reference(),
        }
    }

    /// Waits until `t` of wall time in background mode, as a cell's cycle comes on its clock;
    /// the synchronous controller runs on the simulated clock and does not wait.
    fn pace(&self, t: f64) {
        if let Self::Background { start, .. } = self {
            let due = *start + Duration::from_secs_f64(t);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }

    /// One cycle at `t`. Returns the command, the report, the command's data time and the wall
    /// time of the `step()` call.
    fn step(&mut self, t: f64, measured: &Vector6<f64>) -> nmpc_ocp::Result<(Vector6<f64>, StepInfo, f64, f64)> {
        match self {
            Self::Inline(c, lag) => {
                let called = Instant::now();
                let (q, info) = c.step(t, measured)?;
                let step_seconds = called.elapsed().as_secs_f64();
                let data_time = c.prediction().map_or(f64::NEG_INFINITY, |(t0, _)| t0 - *lag);
                Ok((q, info, data_time, step_seconds))
            }
            Self::Background { engine, .. } => {
                let called = Instant::now();
                let (q, info, _) = engine.step(t, Some(measured))?;
                let step_seconds = called.elapsed().as_secs_f64();
                let data_time = engine
                    .plan_start()
                    .map_or(f64::NEG_INFINITY, |t0| t0 - engine.solve_lead());
                Ok((q, info, data_time, step_seconds))
            }
        }
    }
}

/// Runs `scenario` to its end time.
///
/// # Errors
/// [`Error::Controller`] when the controller refuses the set-up (settings, an unreachable goal,
/// obstacles) or a step.
pub fn run(scenario: &Scenario) -> Result<Run> {
    let started = Instant::now();
    let controller_error = |source| Error::Controller {
        file: scenario.source.clone(),
        source,
    };
    let h = scenario.config.controller.cycle;
    let q0 = scenario.start;
    let mode = match scenario.timing {
        Timing::RealTime => scenario.config.mode,
        Timing::Deterministic => ExecutionMode::Synchronous,
    };
    let mut c = Driver::new(scenario, mode).map_err(controller_error)?;
    let (z_min, z_max) = scenario.height_band;
    c.set_height_band(z_min, z_max).map_err(controller_error)?;
    c.set_obstacles(0.0, &scenario.obstacles_at(0.0))
        .map_err(controller_error)?;
    let goal = &scenario.goal;
    c.set_goal(&goal.pose, goal.t_start, goal.duration)
        .map_err(controller_error)?;
    let motion_end = c.reference().end_time();

    let mut servo = JointServo::new(scenario.servo, &q0, h);
    let mut noise = scenario.noise.map(MeasurementNoise::new);
    let cycles = (scenario.end_time / h).round() as usize;
    let mut samples = Vec::with_capacity(cycles);
    for i in 0..cycles {
        let t = i as f64 * h;
        // The cycle's obstacles are sent at its time, then its step() is called.
        c.pace(t);
        if scenario.obstacle_updates == ObstacleUpdates::EveryCycle && i > 0 && !scenario.obstacles.is_empty() {
            c.set_obstacles(t, &scenario.obstacles_at(t))
                .map_err(controller_error)?;
        }
        let q = servo.position();
        let measured = noise.as_mut().map_or(q, |n| n.measure(&q));
        let (command, info, data_time, step_seconds) = c.step(t, &measured).map_err(controller_error)?;
        let q = servo.step(&command);
        let t = t + h;
        samples.push(Sample {
            t,
            command,
            q,
            reference: c.reference().position(t),
            info,
            data_time,
            step_seconds,
        });
    }
    Ok(Run {
        q0,
        samples,
        motion_end,
        wall_seconds: started.elapsed().as_secs_f64(),
        timing: scenario.timing,
        mode,
    })
}
