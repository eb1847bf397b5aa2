//! The full 6-DOF NMPC of the paper's Section 4.1, the baseline of Table 3: one OCP over all six
//! joints that tracks the tool position and orientation, with the decomposed OCP's grid, limits,
//! obstacle and height-band constraints and IPOPT options.
//!
//! * [`model`](mod@model): eq. (4) integrated by RK4, the pose outputs of a stage (generic over
//!   the scalar, for forward-mode AD);
//! * [`problem`]: the discretised OCP, both formulations ([`crate::Formulation`]): the paper's
//!   states `[p_e, ξ, q]`, and the direct `q` with the pose by forward kinematics;
//! * [`derivatives`]: its exact gradient, Jacobian and Lagrangian Hessian;
//! * [`FullController`]: the receding-horizon loop around it, the one of the decomposed OCP
//!   ([`crate::nmpc::Nmpc`]) with all six joints planned and no orientation controller.

pub mod derivatives;
pub mod model;
pub mod problem;

pub use problem::{FullInstance, FullProblem, orientation_weight};

use crate::nmpc::Nmpc;
use serde::{Deserialize, Serialize};

/// The full 6-DOF NMPC by IPOPT: [`Nmpc`] over [`FullProblem`].
pub type FullController = Nmpc<FullProblem>;

/// Which NMPC runs the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerMode {
    /// The paper's method: the OCP (10) for `q_m` and the orientation controller (13) for `q_o`
    /// ([`crate::Controller`]).
    #[default]
    Decomposed,
    /// The full 6-DOF OCP ([`FullController`]); `ocp.formulation` picks the paper's full system
    /// (`differential`: states `[p_e, ξ, q]`) or the direct one (states `q`).
    Full,
}
