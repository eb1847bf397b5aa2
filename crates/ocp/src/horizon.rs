//! The OCP and its solver as the receding-horizon controller sees them: the two traits that make
//! one controller ([`crate::nmpc::Nmpc`]) serve the decomposed OCP (10) and the full 6-DOF one,
//! solved by IPOPT or by any other solver behind [`OcpSolver`].
//!
//! **The OCP** ([`HorizonOcp`]) is one discretised problem on the receding horizon: its stage
//! times, the instance of one solve (the command state at the start, the two inputs before the
//! horizon, the sampled reference, the obstacles, the band), the first input fixed to continue the
//! executed command, the shift of a primal-dual point by whole stages, the cold guess from the
//! reference, and the solution read back as joints and inputs on the grid. Joint vectors are
//! always six long: the decomposed OCP reads the arm joints `q_m` off them and writes zeros for the
//! wrist joints, which its [`Wrist`] law (eq. (13)) commands instead.
//!
//! **The solver** ([`OcpSolver`]) owns the OCP and one primal-dual [`Point`]: the controller writes
//! the instance into the OCP and the warm start (or the cold guess) into the point, and asks for a
//! solve by a deadline. The report says how it ended, after how many iterations and how long.
//! IPOPT ([`crate::ipopt::Solver`], options [`crate::solver_options`]) is the first
//! implementation.

use crate::cycle::Wrist;
use crate::error::Result;
use crate::ipopt::{Point, SolveReport};
use crate::problem::Sphere;
use crate::reference::Reference;
use crate::settings::OcpSettings;
use nalgebra::Vector6;
use nmpc_kinematics::Robot;
use std::time::Instant;

/// A discretised OCP on the receding horizon (module docs).
pub trait HorizonOcp: Send + Sized + 'static {
    /// How the joints the OCP does not plan are commanded.
    const WRIST: Wrist;
    /// What the reference gives one stage: the wrist point (decomposed) or the tool pose (full).
    type Target: Copy + Send + 'static;

    /// The OCP of `robot` with `settings`.
    ///
    /// # Errors
    /// [`crate::Error::InvalidSettings`].
    fn build(robot: Robot, settings: OcpSettings) -> Result<Self>;
    /// The robot.
    fn robot(&self) -> &Robot;
    /// Stage times relative to the start, `τ_0 = 0, …, τ_k` (fine grid, then the coarse tail).
    fn stage_times(&self) -> &[f64];
    /// A placeholder target (the buffer's initial value).
    fn blank_target() -> Self::Target;
    /// The reference's target at time `t`.
    fn target(robot: &Robot, reference: &Reference, t: f64) -> Self::Target;
    /// Replaces the data of the next solve: start time, joints at the start, the two inputs
    /// before the horizon (`u_{-1}`, `u_{-2}`), the targets of stages `1..=k`, the obstacles and
    /// the band.
    ///
    /// # Errors
    /// [`crate::Error::NotFinite`], [`crate::Error::TooManyObstacles`],
    /// [`crate::Error::InvalidObstacle`].
    fn set_instance(
        &mut self,
        t0: f64,
        q0: &Vector6<f64>,
        u_prev: &[Vector6<f64>; 2],
        targets: &[Self::Target],
        spheres: &[Sphere],
        band: (f64, f64),
    ) -> Result<()>;
    /// Fixes the first input `u_0` (clamped into the velocity bounds) until the next instance.
    ///
    /// # Errors
    /// [`crate::Error::NotFinite`].
    fn fix_first_input(&mut self, u0: &Vector6<f64>) -> Result<()>;
    /// Writes `src` shifted by `shift` fine stages into `dst` (the warm start).
    fn shift_point(&self, src: &Point, dst: &mut Point, shift: usize);
    /// Writes the cold guess from `reference` at `t`, shifted to start at `q0`, into `point`.
    fn cold_guess(&self, reference: &Reference, t: f64, q0: &Vector6<f64>, point: &mut Point);
    /// Reads the predicted joints `q_κ` (`k + 1`) and inputs `u_κ` (`k`) out of `x`.
    fn read_solution(&self, x: &[f64], q: &mut [Vector6<f64>], u: &mut [Vector6<f64>]);
    /// The largest sphere or band slack in `x`; 0 without slacks.
    fn max_slack(&self, x: &[f64]) -> f64;
    /// `u_{-1}` of the current instance, the input before the horizon.
    fn input_before(&self) -> Vector6<f64>;
}

/// A solver of a [`HorizonOcp`] (module docs).
pub trait OcpSolver<O: HorizonOcp>: Send + Sized + 'static {
    /// A solver for `ocp` with the tolerances and caps of `settings`.
    ///
    /// # Errors
    /// [`crate::Error::Solver`] when the solver refuses the problem or an option.
    fn build(ocp: O, settings: &OcpSettings) -> Result<Self>;
    /// The OCP.
    fn ocp(&self) -> &O;
    /// The OCP, to set its instance.
    fn ocp_mut(&mut self) -> &mut O;
    /// The primal-dual point: the result of the last solve.
    fn point(&self) -> &Point;
    /// The OCP and the point, to write the initial guess of the next solve.
    fn ocp_and_point_mut(&mut self) -> (&O, &mut Point);
    /// Solves the current instance from the point, by `deadline` (none: no deadline). `warm`:
    /// the point's multipliers are a warm start worth keeping (else only its primal part is).
    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport;
    /// Whether the solver splits a solve into a preparation and a feedback phase (the SQP's
    /// real-time iteration); the default, false, makes [`prepare`](Self::prepare) a no-op.
    fn prepares(&self) -> bool {
        false
    }
    /// The preparation phase: everything of the next solve that does not need its initial
    /// state, done at the point for the current (predicted) instance. The next
    /// [`solve_prepared`](Self::solve_prepared) uses it; any other solve drops it.
    fn prepare(&mut self) {}
    /// The feedback phase: solves the current instance, which differs from the prepared one in
    /// its data but not in the point, by `deadline`. Without a preparation it is a warm
    /// [`solve`](Self::solve).
    fn solve_prepared(&mut self, deadline: Option<Instant>) -> SolveReport {
        self.solve(true, deadline)
    }
}
