//! The full 6-DOF NMPC of the paper's Section 4.1, the baseline of Table 3: one OCP over all six
//! joints that tracks the tool position and orientation, with the decomposed OCP's grid, limits,
//! obstacle and height-band constraints and IPOPT options.
//!
//! * [`model`](mod@model): eq. (4) integrated by RK4, the pose outputs of a stage (generic over
//!   the scalar, for forward-mode AD);
//! * [`problem`]: the discretised OCP, both formulations ([`crate::Formulation`]): the paper's
//!   states `[p_e, ξ, q]`, and the direct `q` with the pose by forward kinematics;
//! * [`derivatives`]: its exact gradient, Jacobian and Lagrangian Hessian;
//! * [`controller`]: [`FullController`], the receding-horizon loop around it;
//! * [`AnyController`]: one type for every mode ([`ControllerMode`]), for the simulator and the
//!   benchmarks.

pub mod controller;
pub mod derivatives;
pub mod model;
pub mod problem;

pub use controller::FullController;
pub use problem::{FullInstance, FullProblem, orientation_weight};

use crate::error::Result;
use crate::nmpc::{Controller, ControllerSettings, StepInfo};
use crate::reference::{Reference, SampledTrajectory};
use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_kinematics::Robot;
use serde::{Deserialize, Serialize};

/// Which NMPC runs the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerMode {
    /// The paper's method: the OCP (10) for `q_m` and the orientation controller (13) for `q_o`
    /// ([`Controller`]).
    #[default]
    Decomposed,
    /// The full 6-DOF OCP ([`FullController`]); `ocp.formulation` picks the paper's full system
    /// (`differential`: states `[p_e, ξ, q]`) or the direct one (states `q`).
    Full,
}

/// A controller of any [`ControllerMode`], with the API of [`Controller`].
#[allow(clippy::large_enum_variant)] // one per robot, built once
pub enum AnyController {
    /// [`ControllerMode::Decomposed`].
    Decomposed(Controller),
    /// [`ControllerMode::Full`].
    Full(FullController),
}

/// Calls the same method on whichever controller it is.
macro_rules! each {
    ($self:ident, $c:ident => $e:expr) => {
        match $self {
            AnyController::Decomposed($c) => $e,
            AnyController::Full($c) => $e,
        }
    };
}

impl AnyController {
    /// A controller of `mode` for `robot`, at rest at `q`, time 0.
    ///
    /// # Errors
    /// As [`Controller::new`].
    pub fn new(mode: ControllerMode, robot: Robot, settings: ControllerSettings, q: &Vector6<f64>) -> Result<Self> {
        Ok(match mode {
            ControllerMode::Decomposed => Self::Decomposed(Controller::new(robot, settings, q)?),
            ControllerMode::Full => Self::Full(FullController::new(robot, settings, q)?),
        })
    }

    /// The mode.
    pub fn mode(&self) -> ControllerMode {
        match self {
            Self::Decomposed(_) => ControllerMode::Decomposed,
            Self::Full(_) => ControllerMode::Full,
        }
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        each!(self, c => c.robot())
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        each!(self, c => c.settings())
    }

    /// The last command.
    pub fn command(&self) -> Vector6<f64> {
        each!(self, c => c.command())
    }

    /// The reference being tracked.
    pub fn reference(&self) -> &Reference {
        each!(self, c => c.reference())
    }

    /// As [`Controller::reset`].
    ///
    /// # Errors
    /// As [`Controller::reset`].
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<()> {
        each!(self, c => c.reset(t, q))
    }

    /// As [`Controller::set_goal`].
    ///
    /// # Errors
    /// As [`Controller::set_goal`].
    pub fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<()> {
        each!(self, c => c.set_goal(goal, t_start, duration))
    }

    /// As [`Controller::set_reference`].
    pub fn set_reference(&mut self, reference: SampledTrajectory) {
        each!(self, c => c.set_reference(reference))
    }

    /// As [`Controller::set_obstacles`].
    ///
    /// # Errors
    /// As [`Controller::set_obstacles`].
    pub fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<()> {
        each!(self, c => c.set_obstacles(t, spheres))
    }

    /// As [`Controller::set_height_band`].
    ///
    /// # Errors
    /// As [`Controller::set_height_band`].
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<()> {
        each!(self, c => c.set_height_band(z_min, z_max))
    }

    /// As [`Controller::step`].
    ///
    /// # Errors
    /// As [`Controller::step`].
    pub fn step(&mut self, t: f64, q_measured: &Vector6<f64>) -> Result<(Vector6<f64>, StepInfo)> {
        each!(self, c => c.step(t, q_measured))
    }
}
