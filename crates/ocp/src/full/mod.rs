//! The full 6-DOF NMPC of the paper's Section 4.1, the baseline of Table 3: one OCP over all six
//! joints that tracks the tool position and orientation, with the decomposed OCP's grid, limits,
//! obstacle and height-band constraints and IPOPT options.
//!
//! * [`model`](mod@model): eq. (4) integrated by RK4, the pose outputs of a stage (generic over
//!   the scalar, for forward-mode AD);
//! * [`problem`]: the discretised OCP, both formulations ([`crate::Formulation`]): the paper's
//!   states `[p_e, ξ, q]`, and the direct `q` with the pose by forward kinematics;
//! * [`derivatives`]: its exact gradient, Jacobian and Lagrangian Hessian.

pub mod model;

pub mod derivatives;
pub mod problem;

pub use problem::{FullInstance, FullProblem, orientation_weight};
