//! The decomposed NMPC of Reinhold, Baumann, Meurer (2023), Sections 3.2–3.3: the OCP (10) for
//! the arm joints `q_m`, solved by IPOPT with exact derivatives on a receding horizon, coupled
//! with the Jacobian-transpose orientation controller (13) for the wrist joints `q_o`.
//!
//! * [`problem`]: the discretised OCP (10a)–(10g), both formulations;
//! * [`derivatives`]: its exact gradient, Jacobian and Hessian;
//! * [`ipopt`]: a panic-safe, allocation-free binding of IPOPT;
//! * [`envelope`]: the limit envelope every command passes at the robot cycle;
//! * [`orientation`]: the Jacobian-transpose controller, eqs. (11)–(13);
//! * [`reference`](mod@reference): what the NMPC tracks (a plan, a user trajectory, or a hold);
//! * [`horizon`]: the OCP and its solver as the controller sees them ([`HorizonOcp`],
//!   [`OcpSolver`]);
//! * [`nmpc`]: the one receding-horizon controller [`Nmpc`] over either OCP (the Rust API;
//!   [`Controller`] for the decomposed one): solve when due, then
//!   [`cycle`]: the [`CycleController`] that follows the adopted [`Plan`] every robot cycle;
//! * [`background`]: the background execution mode, the solve half on a solver thread and a
//!   `step()` that never waits (the C ABI's `mode = "background"`, and the simulator's);
//! * [`full`]: the full 6-DOF OCP of Table 3's baselines ([`FullController`] is [`Nmpc`] over
//!   it) and the [`ControllerMode`] switch;
//! * [`sqp`]: the structure-exploiting SQP on `nmpc-qp`, the other solver ([`backend`] picks
//!   one by `[ocp] solver`);
//! * [`settings`], [`error`].
#![deny(missing_docs)]

pub mod backend;
pub mod background;
pub mod config;
pub mod cycle;
pub mod derivatives;
pub mod envelope;
pub mod error;
pub mod full;
pub mod horizon;
pub mod ipopt;
pub mod nmpc;
pub mod orientation;
pub mod problem;
pub mod reference;
pub mod settings;
pub mod sqp;

pub use backend::Backend;
pub use config::{Config, ExecutionMode};
pub use cycle::{CommandState, CycleController, Plan, Setup, Wrist};
pub use error::{Error, Result};
pub use full::{ControllerMode, FullController, FullProblem};
pub use horizon::{HorizonOcp, OcpSolver};
pub use ipopt::solver_options;
pub use nmpc::{Budget, Controller, ControllerSettings, DynController, Nmpc, StepInfo, flags};
pub use orientation::OrientationController;
pub use problem::{Instance, MAX_GEOMETRY, Problem, Sphere};
pub use reference::{Reference, SampledTrajectory};
pub use settings::{Formulation, OcpSettings, SolverKind, SqpHessian, SqpMode, SqpSettings, Weights};
pub use sqp::SqpSolver;
