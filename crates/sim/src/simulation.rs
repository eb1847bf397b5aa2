//! The closed loop: a joint-position-controlled arm stepped at the robot cycle `h` (default
//! 4 ms), driven by the controller through its public API exactly as a user drives it. The
//! controller is the scenario's [`ControllerMode`](nmpc_ocp::ControllerMode) (`controller.nmpc`),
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

use crate::error::{Error, Result};
use crate::noise::MeasurementNoise;
use crate::scenario::{ObstacleUpdates, Scenario};
use crate::servo::JointServo;
use nalgebra::Vector6;
use nmpc_ocp::StepInfo;
use std::time::Instant;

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
    let settings = scenario.config.controller.clone();
    let h = settings.cycle;
    let q0 = scenario.start;
    let mut c = scenario
        .controller_mode
        .build(scenario.config.robot.clone(), settings, &q0)
        .map_err(controller_error)?;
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
        if scenario.obstacle_updates == ObstacleUpdates::EveryCycle && i > 0 && !scenario.obstacles.is_empty() {
            c.set_obstacles(t, &scenario.obstacles_at(t))
                .map_err(controller_error)?;
        }
        let q = servo.position();
        let measured = noise.as_mut().map_or(q, |n| n.measure(&q));
        let (command, info) = c.step(t, &measured).map_err(controller_error)?;
        let q = servo.step(&command);
        let t = t + h;
        samples.push(Sample {
            t,
            command,
            q,
            reference: c.reference().position(t),
            info,
        });
    }
    Ok(Run {
        q0,
        samples,
        motion_end,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}
