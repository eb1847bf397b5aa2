//! The NMPC loop of Section 3.2 coupled with the orientation controller of Section 3.3: the Rust
//! controller API that the C ABI and the simulator wrap.
//!
//! **One controller for both OCPs.** [`Nmpc<O, S>`](Nmpc) is generic over the OCP `O`
//! ([`HorizonOcp`]: the decomposed OCP (10), [`Controller`], or the full 6-DOF one,
//! [`FullController`]) and the solver `S` behind it ([`OcpSolver`]; IPOPT by default). Everything
//! below is the same code for every combination; what differs lives in the OCP (what a stage's
//! target is, how the joint vectors map to its variables) and in its [`Wrist`] law: eq. (13) for
//! the decomposed OCP, none for the full one, whose plan commands all six joints. Callers that
//! pick the OCP at run time hold a `Box<dyn DynController>` ([`ControllerMode::build`]).
//!
//! Every robot cycle (`cycle`, default 4 ms), [`Controller::step`] returns the joint command for
//! the end of the cycle:
//!
//! 1. when the control horizon is due (default every 4 × 10 ms, the paper's; configurable down to
//!    one cycle), the OCP (10) is solved on the receding horizon starting from the current command
//!    state. The solve is warm-started from the previous solution shifted in time, primal and
//!    dual; the first solve, and any solve after repeated failures, starts from the reference;
//! 2. the arm command `q_m` is read off the adopted solution, `q_κ + (t - τ_κ) u_κ` (exact for
//!    the model `q̇_m = u`);
//! 3. the wrist command integrates eq. (13) over the cycle, with `R_w^m` of that `q_m`;
//! 4. both pass through the [`LimitEnvelope`], so no command ever breaks a position, velocity,
//!    acceleration or jerk limit in discrete differences at the robot cycle.
//!
//! **The initial state of each OCP is the command state, not the measurement.** An industrial
//! arm is position controlled; its commands must form a limit-respecting stream, and a jump to a
//! measurement that lags or is noisy would break that. The measurement is validated and compared
//! with the command; a deviation above `deviation_tolerance` is reported
//! ([`flags::DEVIATION`]) for the cell to act on.
//!
//! **Failures** never freeze or jump the robot: a solve that fails, hits its deadline or finds
//! the problem infeasible is not adopted, and the remaining valid part of the previous solution
//! keeps being executed ([`flags::FALLBACK`]). When that runs out, the envelope stops the arm with
//! limited jerk ([`flags::STOPPING`]). After `max_failures` failures in a row the next solve starts
//! cold from the reference. An obstacle that appears inside the safety distance makes the sphere
//! constraints soft ([`flags::SOFT_CONSTRAINT`]): the exact penalty drives the wrist point out as
//! fast as the limits allow, instead of making the OCP infeasible.

use crate::backend::Backend;
#[cfg(doc)]
use crate::cycle::Wrist;
use crate::cycle::{CommandState, CycleController, Plan, Setup};
use crate::envelope::LimitEnvelope;
use crate::error::{Error, Result};
use crate::full::{ControllerMode, FullController};
use crate::horizon::{HorizonOcp, OcpSolver};
use crate::ipopt::{Point, SolveReport, SolveStatus};
use crate::problem::{Problem, Sphere};
use crate::reference::{Reference, SampledTrajectory};
use crate::settings::OcpSettings;
use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_kinematics::{Robot, orientation_error, same_hemisphere, split};
use nmpc_planner::Planner;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// Bits of [`StepInfo::flags`].
pub mod flags {
    /// The command comes from an older solution: the latest solve was not adopted.
    pub const FALLBACK: u32 = 1 << 0;
    /// The latest solve hit its wall-clock deadline.
    pub const DEADLINE_HIT: u32 = 1 << 1;
    /// The latest solve found the problem infeasible.
    pub const INFEASIBLE: u32 = 1 << 2;
    /// A sphere constraint of the adopted solution is violated (its slack is active).
    pub const SOFT_CONSTRAINT: u32 = 1 << 3;
    /// No valid solution covers this cycle: the arm is being stopped.
    pub const STOPPING: u32 = 1 << 4;
    /// The limit envelope changed the requested command by more than 1e-4 rad.
    pub const LIMITED: u32 = 1 << 5;
    /// The latest solve started cold (from the reference).
    pub const COLD_START: u32 = 1 << 6;
    /// The latest solve failed otherwise (iteration limit, numerical trouble, callback panic).
    pub const SOLVER_FAILED: u32 = 1 << 7;
    /// The measured joints deviate from the command by more than the tolerance.
    pub const DEVIATION: u32 = 1 << 8;
}

/// Settings of the controller; the defaults reproduce the paper.
///
/// In a configuration file ([`crate::config`]) the loop's own fields form the `[controller]`
/// table, and `ocp` and `planner` are the top-level `[ocp]` and `[planner]` tables.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSettings {
    /// The OCP (the `[ocp]` table).
    #[serde(skip)]
    pub ocp: OcpSettings,
    /// The planner (the `[planner]` table).
    #[serde(skip)]
    pub planner: nmpc_planner::Settings,
    /// Robot cycle, s. Default 0.004.
    pub cycle: f64,
    /// Control horizon: time between OCP solves, s. Default 0.040 (4 × 10 ms, the paper's).
    pub control_horizon: f64,
    /// Diagonal of `K` in eq. (13). Default (20, 20, 20), the paper's.
    pub orientation_gain: Vector3<f64>,
    /// Wall-clock budget of one solve, s; `+∞` for none (deterministic simulation: results then
    /// do not depend on the machine's load). Default 0.030.
    pub solve_deadline: f64,
    /// Failed solves in a row after which the next solve starts cold. Default 3.
    pub max_failures: u32,
    /// Measured-vs-command deviation that raises [`flags::DEVIATION`], rad. Default 0.05.
    pub deviation_tolerance: f64,
    /// Obstacles re-sent within this of the current ones are the same obstacles, m: their
    /// centres predicted for the call's time, their radii, and their predictions over the
    /// prediction horizon differ by less (a camera-fed cell re-sends them every cycle, and a
    /// re-sent obstacle must not invalidate the plans in flight). A larger change is a new
    /// set-up. With 0 only an exact re-send is the same. Default 0.005.
    pub obstacle_tolerance: f64,
    /// Adds the reference's wrist-joint velocity to eq. (13) as a feed-forward,
    /// `q̇_o = q̇_o,ref + J_rotᵀ K ẽ`. Default true. The paper's law (false) is a pure
    /// proportional loop: while `{m}` turns at a few rad/s its orientation error lags by about
    /// `ω / K`, and near a wrist singularity `J_rotᵀ` cannot correct it at all.
    pub orientation_feedforward: bool,
    /// Braking acceleration of eq. (13)'s rate cap, as a fraction of each wrist joint's
    /// acceleration limit
    /// ([`OrientationController::with_braking`](crate::orientation::OrientationController::with_braking));
    /// 0 gives the paper's plain law. Default 0.5, leaving the other half for the jerk-limited
    /// ramps and the feed-forward.
    pub orientation_braking: f64,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        Self {
            ocp: OcpSettings::default(),
            planner: nmpc_planner::Settings::default(),
            cycle: 0.004,
            control_horizon: 0.040,
            orientation_gain: Vector3::repeat(20.0),
            solve_deadline: 0.030,
            max_failures: 3,
            deviation_tolerance: 0.05,
            obstacle_tolerance: 0.005,
            orientation_feedforward: true,
            orientation_braking: 0.5,
        }
    }
}

impl ControllerSettings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] naming the field.
    pub fn validate(&self) -> Result<()> {
        self.ocp.validate()?;
        let bad = |field: &'static str, problem: String| Err(Error::InvalidSettings { field, problem });
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.cycle) {
            return bad("controller.cycle", format!("{} s must be positive", self.cycle));
        }
        if !positive(self.control_horizon) || self.control_horizon + 1e-12 < self.cycle {
            return bad(
                "controller.control_horizon",
                format!(
                    "{} s must be at least one cycle ({} s)",
                    self.control_horizon, self.cycle
                ),
            );
        }
        // The first input is fixed to continue the executed command (`Problem::fix_first_input`):
        // the command's velocity over the first half interval is then its B-spline between
        // `u_{-1}` and `u_0`, both fixed by the command state. A plan re-solved within that half
        // is never followed past it, so the acceleration never changes and the arm never leaves
        // rest (measured: 4.2 with the RTI at a 4 ms control horizon and `dt` = 10 ms stayed at
        // its start, 0.73 m off the goal at 3.5 s; `docs/ocp.md`).
        if self.control_horizon <= 0.5 * self.ocp.dt + 1e-12 {
            return bad(
                "controller.control_horizon",
                format!(
                    "{} s must exceed half an OCP interval ({} s): every solve fixes the first input, \
                     which alone commands the first half interval, so shorter re-solves never change \
                     the motion; re-solving every robot cycle needs ocp.dt below twice the cycle",
                    self.control_horizon,
                    0.5 * self.ocp.dt
                ),
            );
        }
        let horizon = self.ocp.dt * self.ocp.intervals as f64;
        if self.control_horizon > horizon - self.cycle + 1e-12 {
            return bad(
                "controller.control_horizon",
                format!(
                    "{} s leaves no prediction beyond it (horizon {horizon} s)",
                    self.control_horizon
                ),
            );
        }
        if !self.orientation_gain.iter().all(|g| positive(*g)) {
            return bad("controller.orientation_gain", "entries must be positive".into());
        }
        if self.solve_deadline.is_nan() || self.solve_deadline <= 0.0 {
            return bad(
                "controller.solve_deadline",
                format!("{} s must be positive", self.solve_deadline),
            );
        }
        if !(self.orientation_braking.is_finite() && (0.0..=1.0).contains(&self.orientation_braking)) {
            return bad("controller.orientation_braking", "must be in [0, 1]".into());
        }
        if !(self.obstacle_tolerance.is_finite() && self.obstacle_tolerance >= 0.0) {
            return bad(
                "controller.obstacle_tolerance",
                "must be finite and non-negative".into(),
            );
        }
        if !positive(self.deviation_tolerance) {
            return bad("controller.deviation_tolerance", "must be positive".into());
        }
        Ok(())
    }
}

/// What one [`Controller::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// An OCP solve finished and was adopted during this call.
    pub solved: bool,
    /// Wall time of the last finished solve, s.
    pub solve_seconds: f64,
    /// IPOPT iterations of that solve.
    pub iterations: u32,
    /// Outcome of that solve (`None` before the first).
    pub status: Option<SolveStatus>,
    /// IPOPT's return code of that solve.
    pub solver_status: i32,
    /// Distance of the commanded wrist point to the nearest widened sphere, m (`+∞` without
    /// obstacles; negative inside).
    pub min_clearance: f64,
    /// Tool position of the command vs. the reference at the command's time, m.
    pub position_error: f64,
    /// `|ẽ|` of eq. (11) between the commanded and the reference tool orientation.
    pub orientation_error: f64,
    /// [`flags`].
    pub flags: u32,
}

/// The adopted OCP solution: predicted arm joints and inputs on the grid from `t0`.
///
/// Commands are not read off the piecewise-constant `u` directly: its steps between 10 ms
/// intervals would be accelerations of `Δu / 4 ms`, 2.5 times what the OCP bounded. The command
/// velocity is the uniform quadratic B-spline of the inputs instead,
/// `u(τ_κ + s dt) = ½(1-s)² u_{κ-1} + (½ + s - s²) u_κ + ½ s² u_{κ+1}`: its value is a convex
/// combination of inputs (within (10a)), its derivative one of the discrete accelerations and its
/// second derivative the discrete jerk of (10e). The position is its integral from `q_0`, which
/// stays within `|Δu| dt / 6` of the OCP's `q_κ` (the sum telescopes), so it does not drift.
#[derive(Debug, Clone)]
pub(crate) struct Solution {
    pub t0: f64,
    /// Intervals of the fine grid: commands are read off them only (the coarse tail is
    /// foresight, not a plan to execute).
    pub fine: usize,
    pub q: Vec<Vector6<f64>>,
    pub u: Vec<Vector6<f64>>,
    /// `u_{-1}`, the input before the horizon.
    pub u_before: Vector6<f64>,
    pub soft: bool,
}

impl Solution {
    fn input(&self, kappa: isize) -> Vector6<f64> {
        if kappa < 0 {
            self.u_before
        } else {
            self.u[(kappa as usize).min(self.u.len() - 1)]
        }
    }

    /// Commanded joints, velocity and acceleration at `t`, or `None` past the horizon.
    pub fn at(&self, t: f64, dt: f64) -> Option<(Vector6<f64>, Vector6<f64>, Vector6<f64>)> {
        let k = self.fine;
        let s = (t - self.t0) / dt;
        if !(-1e-9..=k as f64 + 1e-9).contains(&s) {
            return None;
        }
        let kappa = (s.floor().max(0.0) as usize).min(k - 1);
        let s = (s - kappa as f64).clamp(0.0, 1.0);
        let mut q = self.q[0];
        for i in 0..kappa as isize {
            q += (self.input(i - 1) + self.input(i) * 4.0 + self.input(i + 1)) * (dt / 6.0);
        }
        let (a, b, c) = (
            self.input(kappa as isize - 1),
            self.input(kappa as isize),
            self.input(kappa as isize + 1),
        );
        let (s2, s3) = (s * s, s * s * s);
        q += (a * ((1.0 - (1.0 - s).powi(3)) / 6.0) + b * (0.5 * s + 0.5 * s2 - s3 / 3.0) + c * (s3 / 6.0)) * dt;
        let u = a * (0.5 * (1.0 - s) * (1.0 - s)) + b * (0.5 + s - s2) + c * (0.5 * s2);
        let acc = (a * (s - 1.0) + b * (1.0 - 2.0 * s) + c * s) / dt;
        Some((q, u, acc))
    }
}

impl Solution {
    /// An empty solution for `k` intervals of which `fine` are fine.
    pub fn empty(fine: usize, k: usize) -> Self {
        Self {
            u_before: Vector6::zeros(),
            t0: 0.0,
            fine,
            q: vec![Vector6::zeros(); k + 1],
            u: vec![Vector6::zeros(); k],
            soft: false,
        }
    }
}

/// The receding-horizon NMPC of one robot, generic over the OCP `O` (the decomposed OCP (10),
/// [`Controller`], or the full one, [`FullController`]) and the solver
/// `S` behind it (IPOPT by default): the solve half (the OCP and its warm starts) and the cycle
/// half ([`CycleController`]) that follows the adopted [`Plan`].
pub struct Nmpc<O: HorizonOcp, S: OcpSolver<O> = Backend<O>> {
    planner: Planner,
    core: SolveCore<O, S>,
    /// The cycle half; its set-up is the one the solves read.
    cycle: CycleController,
    /// The latest solve's result: the adopted solution and the report.
    plan: Plan,
    next_solve: f64,
    /// A solve was adopted and its successor is not prepared yet ([`OcpSolver::prepare`]).
    prepare_next: bool,
    /// The solve on the simulated clock ([`Nmpc::simulate_latency`]); `None`: solves take no
    /// time.
    latency: Option<InFlight>,
}

/// A solve whose wall time is charged to the simulated clock: its result, and the time it reaches
/// the cycle half.
struct InFlight {
    plan: Plan,
    ready: Option<f64>,
}

/// The decomposed NMPC of the paper: the OCP (10) for `q_m` by IPOPT, eq. (13) for `q_o`.
pub type Controller = Nmpc<Problem>;

/// The solve half: the OCP, the warm start, the ids of the plans.
struct SolveCore<O: HorizonOcp, S: OcpSolver<O>> {
    robot: Robot,
    settings: ControllerSettings,
    solver: S,
    /// The last adopted solve's primal-dual point and its start time.
    good_point: Option<Point>,
    good_t0: f64,
    /// The last iterate of a solve cut by its deadline, its start time and set-up epoch: the next
    /// attempt for the same set-up goes on from it ([`Budget`], module docs).
    carry: Point,
    carry_t0: f64,
    carry_epoch: Option<u64>,
    reference_buffer: Vec<O::Target>,
    failures: u32,
    next_id: u64,
    report_seq: u64,
    /// A solve that ends past its deadline is late and not adopted, even a converged one: where
    /// the deadline is the budget of the command (synchronous mode, in line or with the latency
    /// model). The background engine turns it off: its plans start a lead after the state they
    /// are solved from, and one that arrives within the lead is in time.
    late_is_miss: bool,
    /// The set-up epoch and start time of the solve the solver is prepared for
    /// ([`OcpSolver::prepare`]).
    prepared: Option<(u64, f64)>,
    /// Preparation phases run, and the wall time of the last one, s.
    preparations: (u64, f64),
}

/// How long one solve may run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Budget {
    /// Until `controller.solve_deadline`: every solve in synchronous mode (a longer one would
    /// block `step()`), and every solve of a moving arm.
    Deadline,
    /// To the end (`ocp.max_iter`): a solve from rest in background mode. An arm at rest is
    /// safe and `step()` does not wait for the solver thread, so nothing forces the solve to be
    /// cut; cutting it would only start the same solve again.
    ToTheEnd,
}

/// Slack above which a sphere or band constraint counts as violated (m² for a sphere, m for the
/// band).
const SLACK_ACTIVE: f64 = 1e-6;

impl Controller {
    /// The reference of a motion to the tool pose `goal` from the command state `start`, starting
    /// at `t_start`; `duration = None` takes the shortest duration within the limits.
    ///
    /// # Errors
    /// [`Error::Planner`] (unreachable, no branch, limits).
    pub fn plan_goal(
        planner: &Planner,
        start: &CommandState,
        goal: &Isometry3<f64>,
        t_start: f64,
        duration: Option<f64>,
    ) -> Result<Reference> {
        let plan = planner.plan(&start.joint_state(), goal, t_start, duration)?;
        Ok(Reference::Plan(Box::new(plan)))
    }
}

impl<O: HorizonOcp, S: OcpSolver<O>> Nmpc<O, S> {
    /// A controller for `robot`, at rest at `q`, time 0; `settings.ocp.formulation` selects the
    /// OCP's formulation.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] for bad settings, [`Error::Solver`] when the solver refuses.
    pub fn new(robot: Robot, settings: ControllerSettings, q: &Vector6<f64>) -> Result<Self> {
        settings.validate()?;
        let planner = Planner::new(robot.clone(), settings.planner)?;
        let solver = S::build(O::build(robot.clone(), settings.ocp)?, &settings.ocp)?;
        let carry = solver.point().clone();
        let cycle = CycleController::new(robot.clone(), settings.clone(), q, O::WRIST)?;
        let k = settings.ocp.intervals + settings.ocp.tail_intervals;
        let mut c = Self {
            planner,
            plan: Plan::new(&settings, O::WRIST),
            cycle,
            core: SolveCore {
                robot,
                solver,
                good_point: None,
                good_t0: 0.0,
                carry,
                carry_t0: 0.0,
                carry_epoch: None,
                prepared: None,
                preparations: (0, 0.0),
                reference_buffer: vec![O::blank_target(); k],
                failures: 0,
                next_id: 1,
                report_seq: 0,
                late_is_miss: true,
                settings,
            },
            next_solve: 0.0,
            prepare_next: false,
            latency: None,
        };
        c.reset(0.0, q)?;
        Ok(c)
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.core.robot
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.core.settings
    }

    /// The last command (the envelope's position).
    pub fn command(&self) -> Vector6<f64> {
        self.cycle.state().q
    }

    /// The command state after the last command.
    pub fn state(&self) -> CommandState {
        self.cycle.state()
    }

    /// The state a synchronous solve from the last command starts from
    /// ([`CycleController::splice_state`]): for a shadow solve that mirrors the controller's.
    pub fn splice_state(&self) -> CommandState {
        self.cycle.splice_state()
    }

    /// The OCP's solver (for diagnostics and benchmarks: its problem holds the last instance).
    pub fn solver(&self) -> &S {
        &self.core.solver
    }

    /// An empty plan of this controller's OCP (for a solver thread's buffers).
    pub fn empty_plan(&self) -> Plan {
        Plan::new(&self.core.settings, O::WRIST)
    }

    /// The adopted OCP solution: its start time and the predicted joints `q_κ`, `κ = 0..=k`
    /// (for plots and diagnostics; the decomposed OCP predicts the arm joints only, its wrist
    /// entries are zero).
    pub fn prediction(&self) -> Option<(f64, &[Vector6<f64>])> {
        let plan = self.cycle.plan();
        (plan.id != 0).then_some((plan.solution.t0, plan.solution.q.as_slice()))
    }

    /// The reference being tracked.
    pub fn reference(&self) -> &Reference {
        &self.cycle.setup().reference
    }

    /// The set-up the solves are for.
    pub fn setup(&self) -> &Setup {
        self.cycle.setup()
    }

    /// At rest at `q` at time `t`: holds `q`, forgets solutions and warm starts.
    ///
    /// # Errors
    /// [`Error::NotFinite`]; [`Error::InvalidSettings`] (field `q`) outside the joint bounds.
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<()> {
        self.cycle.reset(t, q)?;
        self.plan.id = 0;
        if let Some(f) = &mut self.latency {
            f.ready = None;
            f.plan.id = 0;
        }
        self.forget();
        self.next_solve = t;
        Ok(())
    }

    /// Charges the solves' wall time to the caller's clock (`on`), as the simulator's real-time
    /// evaluation does: a solve started at the step of time `t` that took `w` seconds of wall
    /// time is used from the first command due at or after `t + w` (the command of the step at
    /// `t'` is for `t' + cycle`). It starts from the state the command of its step leaves, at
    /// `t + cycle`, so that the plan it makes continues the one being followed when it arrives;
    /// it is therefore used one cycle later than in line even when it is fast. Until then the arm
    /// follows the plan it had (or stops when that runs out), and no other solve starts. Off
    /// (the default), a solve's result is used in the step that ran it. Either way the solve
    /// runs inside [`step`](Self::step), and `solve_deadline` cuts it.
    pub fn simulate_latency(&mut self, on: bool) {
        self.latency = on.then(|| InFlight {
            plan: self.empty_plan(),
            ready: None,
        });
    }

    /// Forgets the warm start: the next solve starts cold.
    pub fn forget(&mut self) {
        self.core.good_point = None;
        self.core.carry_epoch = None;
        self.core.prepared = None;
        self.core.failures = 0;
    }

    /// Replaces the set-up the solves are for (a solver thread's copy of a set-up made
    /// elsewhere), keeping the state and the warm start.
    pub fn install(&mut self, setup: Setup) {
        *self.cycle.setup_mut() = setup;
    }

    /// Plans a motion to the tool pose `goal` from the current command state, starting at
    /// `t_start`; `duration = None` takes the shortest duration within the limits.
    ///
    /// # Errors
    /// [`Error::Planner`] (unreachable, no branch, limits) — the current reference is kept.
    pub fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<()> {
        let reference = Controller::plan_goal(&self.planner, &self.cycle.state(), goal, t_start, duration)?;
        self.next_epoch().reference = reference;
        Ok(())
    }

    /// Tracks a user-supplied joint trajectory.
    pub fn set_reference(&mut self, reference: SampledTrajectory) {
        self.next_epoch().reference = Reference::Samples(reference);
    }

    /// Replaces the obstacle set; centres are valid at `t`, and move with their velocities.
    ///
    /// # Errors
    /// [`Error::TooManyObstacles`], [`Error::NotFinite`], [`Error::InvalidObstacle`]; the set is
    /// unchanged then.
    pub fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<()> {
        let s = &self.core.settings;
        if self
            .cycle
            .setup()
            .same_obstacles(t, spheres, s.obstacle_tolerance, s.ocp.horizon())
        {
            return Ok(());
        }
        let slots = s.ocp.max_spheres;
        self.cycle.setup_mut().set_obstacles(slots, t, spheres)?;
        self.next_epoch();
        Ok(())
    }

    /// Sets the wrist height band (10g), `z_min ≤ p_z ≤ z_max` (use ±∞ for none).
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN, [`Error::InvalidSettings`] when `z_min > z_max` or the
    /// problem was built without band rows.
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<()> {
        let rows = self.core.settings.ocp.height_band;
        self.cycle.setup_mut().set_height_band(z_min, z_max, rows)?;
        self.next_epoch();
        Ok(())
    }

    fn next_epoch(&mut self) -> &mut Setup {
        let setup = self.cycle.setup_mut();
        setup.epoch += 1;
        setup
    }

    /// One robot cycle at time `t` with the measured joints: returns the command for the next
    /// slot of the command grid ([`CycleController::slot`]: `t + cycle` for a call on the grid,
    /// to within half a cycle). Solves the OCP from the command state when the control horizon
    /// is due
    /// ([`solve_from`](Self::solve_from)), then runs the cycle half ([`CycleController::step`]).
    /// After a miss, at rest, the goal is first planned again from the rest state
    /// ([`Setup::replanned_from_rest`]); that path allocates.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf in `t` or `q_measured`, or a `t` earlier than the last
    /// step; the previous command is held (nothing changes).
    pub fn step(&mut self, t: f64, q_measured: &Vector6<f64>) -> Result<(Vector6<f64>, StepInfo)> {
        self.cycle.check(t, q_measured)?;
        let t_call = t;
        let t = self.cycle.slot(t);
        let state = self.cycle.state();
        let idle = self.latency.as_ref().is_none_or(|f| f.ready.is_none());
        if idle && state.plan == 0 && self.cycle.plan().id() != 0 && !state.covered && state.is_at_rest() {
            // A miss stopped the arm: plan the goal again from here (as the background mode does).
            let start = CommandState { t, ..state };
            if let Some(reference) = self.cycle.setup().replanned_from_rest(&self.planner, &start) {
                self.replan(reference);
                self.next_solve = t;
            }
        }
        if self.latency.is_some() {
            return self.step_with_latency(t, t_call, q_measured);
        }
        let due = self.plan.id == 0 || t >= self.next_solve - 1e-12;
        if due {
            let state = CommandState {
                t,
                ..self.cycle.splice_state()
            };
            let (adopted, _) = self
                .core
                .solve(self.cycle.setup(), &state, &mut self.plan, Budget::Deadline);
            let s = &self.core.settings;
            self.next_solve = t + if adopted { s.control_horizon } else { s.cycle };
            self.prepare_next = adopted && self.core.solver.prepares();
        }
        let out = self.cycle.step(t_call, q_measured, Some(&self.plan))?;
        // The preparation of the next solve runs after the command, in the first call that does
        // not solve (in the same call when every call solves): off the solving call's latency.
        let every_call = self.next_solve - t <= self.core.settings.cycle + 1e-12;
        if self.prepare_next && (!due || every_call) {
            self.prepare_next = false;
            if let Some(next) = self.plan.predict(&self.cycle.state(), self.next_solve) {
                self.core.prepare(self.cycle.setup(), &next);
            }
        }
        Ok(out)
    }

    /// [`step`](Self::step) with the solves' wall time charged to the clock
    /// ([`simulate_latency`](Self::simulate_latency)): the result of the solve in flight reaches
    /// the cycle half once it is due, the cycle half commands, and then the next solve starts,
    /// from the state that command leaves (at `t + cycle`, a state ahead, as the background
    /// engine's solves start), its wall time counted from `t`.
    fn step_with_latency(
        &mut self,
        t: f64,
        t_call: f64,
        q_measured: &Vector6<f64>,
    ) -> Result<(Vector6<f64>, StepInfo)> {
        let Some(f) = self.latency.as_mut() else {
            return self.cycle.step(t_call, q_measured, Some(&self.plan));
        };
        let cycle = self.core.settings.cycle;
        // The command of this step is for `t + cycle`: a result due by then is used for it.
        if f.ready.is_some_and(|ready| t + cycle >= ready - 1e-12) {
            // Its plan, or its report only.
            self.plan.copy_from(&f.plan);
            f.ready = None;
        }
        let out = self.cycle.step(t_call, q_measured, Some(&self.plan))?;
        if f.ready.is_none() && (self.plan.id == 0 || t >= self.next_solve - 1e-12) {
            let state = self.cycle.splice_state();
            let (adopted, _) = self
                .core
                .solve(self.cycle.setup(), &state, &mut f.plan, Budget::Deadline);
            let w = f.plan.report.map_or(0.0, |r| r.seconds);
            f.ready = Some(t + w);
            let s = &self.core.settings;
            let next = t + if adopted { s.control_horizon } else { s.cycle };
            // The preparation of the next solve follows the feedback on the solver: it holds the
            // solver, not the command (predicted for the call on the grid when the solver is
            // free, whose solve starts a cycle ahead, as this one did).
            let mut p = 0.0;
            if adopted && self.core.solver.prepares() {
                let at = t + ((next.max(t + w) - t) / s.cycle - 1e-9).ceil() * s.cycle;
                if let Some(start) = f.plan.predict(&state, at + (state.t - t)) {
                    p = self.core.prepare(self.cycle.setup(), &start);
                }
            }
            self.next_solve = next.max(t + w + p);
        }
        Ok(out)
    }

    /// Solves the OCP for the current set-up from the command `state` (its time is the start of
    /// the horizon) within `budget`. Always writes the report into `out` (a new
    /// [`Plan::report_seq`]); on success also the solution, a new id, `from = state.plan` and the
    /// set-up's epoch. Returns whether the solution was adopted, and the flags of the solve.
    pub fn solve_from(&mut self, state: &CommandState, out: &mut Plan, budget: Budget) -> (bool, u32) {
        self.core.solve(self.cycle.setup(), state, out, budget)
    }

    /// Preparation phases run so far ([`OcpSolver::prepare`]: the SQP's real-time iteration),
    /// and the wall time of the last one, s (its instance, its warm start and the solver's part).
    pub fn preparations(&self) -> (u64, f64) {
        self.core.preparations
    }

    /// The preparation phase of the solve from the predicted command `state`
    /// ([`OcpSolver::prepare`]; nothing for a solver that does not prepare). Returns its wall
    /// time.
    pub fn prepare_from(&mut self, state: &CommandState) -> f64 {
        self.core.prepare(self.cycle.setup(), state)
    }

    /// Whether a solve that ends past its deadline is late and not adopted (the default, for
    /// the synchronous mode); the background engine adopts it when it arrives in time for its
    /// plan's start.
    pub(crate) fn set_late_is_miss(&mut self, on: bool) {
        self.core.late_is_miss = on;
    }

    /// The goal planned again from the rest state after a miss: `reference` replaces the
    /// set-up's, in a new epoch, as [`install_replanned`](Self::install_replanned) does with a
    /// whole set-up (without copying the rest of it).
    fn replan(&mut self, reference: Reference) {
        let carried = self.core.carry_epoch == Some(self.cycle.setup().epoch);
        let setup = self.cycle.setup_mut();
        setup.reference = reference;
        setup.epoch += 1;
        let epoch = setup.epoch;
        self.forget();
        if carried {
            self.core.carry_epoch = Some(epoch);
        }
    }

    /// Replaces the set-up by `setup`, the goal planned again from the rest state after a miss
    /// ([`Setup::replanned_from_rest`]): the warm start is forgotten (the reference now starts at
    /// the arm and is the better guess), but the iterate of a solve cut by its deadline for the
    /// set-up replaced is kept for `setup`, which differs from it only by the time that passed.
    pub fn install_replanned(&mut self, setup: Setup) {
        let carried = self.core.carry_epoch == Some(self.cycle.setup().epoch);
        let epoch = setup.epoch;
        self.install(setup);
        self.forget();
        if carried {
            self.core.carry_epoch = Some(epoch);
        }
    }
}

impl<O: HorizonOcp, S: OcpSolver<O>> SolveCore<O, S> {
    fn solve(&mut self, setup: &Setup, state: &CommandState, out: &mut Plan, budget: Budget) -> (bool, u32) {
        let (adopted, flags, report) = self.run(setup, state, out, budget);
        self.report_seq += 1;
        out.report_seq = self.report_seq;
        out.report = report.or(out.report);
        out.flags = flags;
        out.solved = adopted;
        (adopted, flags)
    }

    fn run(
        &mut self,
        setup: &Setup,
        state: &CommandState,
        out: &mut Plan,
        budget: Budget,
    ) -> (bool, u32, Option<SolveReport>) {
        let mut flags = 0;
        let t = state.t;
        if !self.load(setup, state) {
            return (false, flags::SOLVER_FAILED, None);
        }
        let deadline = match budget {
            Budget::Deadline => deadline(&self.settings),
            Budget::ToTheEnd => None,
        };
        // The solver was prepared for this solve: its point is the warm start shifted here.
        let prepared = self
            .prepared
            .take()
            .is_some_and(|(epoch, t0)| epoch == setup.epoch && (t0 - t).abs() < 1e-6);
        let report = if prepared && self.carry_epoch.is_none() {
            self.solver.solve_prepared(deadline)
        } else {
            let warm = self.warm_start(setup, t);
            if !warm {
                flags |= flags::COLD_START;
                // The initial guess from the reference, shifted to start at the current command.
                let (ocp, point) = self.solver.ocp_and_point_mut();
                ocp.cold_guess(&setup.reference, t, &state.q, point);
            }
            self.solver.solve(warm, deadline)
        };
        self.carry_epoch = None;
        self.finish(setup, state, out, budget, flags, report)
    }

    /// Writes the instance of the solve from the command `state` into the OCP; false when the
    /// OCP refuses it.
    fn load(&mut self, setup: &Setup, state: &CommandState) -> bool {
        let t = state.t;
        let dt = self.settings.ocp.dt;
        // The inputs before the horizon, consistent with the executed command (the B-spline
        // relations at the start of a horizon: velocity ½(u_{-1} + u_0), acceleration
        // (u_0 - u_{-1}) / dt), so that the OCP continues what the robot is doing even when the
        // envelope had to depart from the last plan.
        let (v, a) = (state.v, state.a);
        let u1 = v - a * (0.5 * dt);
        let u_prev = [u1, u1 - a * dt];
        let tau = self.solver.ocp().stage_times();
        for (r, tau) in self.reference_buffer.iter_mut().zip(&tau[1..]) {
            *r = O::target(&self.robot, &setup.reference, t + tau);
        }
        let ocp = self.solver.ocp_mut();
        let set = ocp.set_instance(
            t,
            &state.q,
            &u_prev,
            &self.reference_buffer,
            &setup.obstacles,
            setup.band,
        );
        // The first input continues the executed command: velocity ½(u_{-1} + u_0) = v and
        // acceleration (u_0 - u_{-1}) / dt = a at the splice.
        set.and_then(|()| ocp.fix_first_input(&(u1 + a * dt))).is_ok()
    }

    /// The preparation phase of the solve from the predicted command `state` ([`OcpSolver::
    /// prepare`]): its instance and its warm start, the last adopted point shifted. Nothing
    /// without a solver that prepares, or a warm start to prepare from. Returns its wall time.
    fn prepare(&mut self, setup: &Setup, state: &CommandState) -> f64 {
        let start = Instant::now();
        self.prepared = None;
        if !self.solver.prepares() || self.carry_epoch.is_some() {
            return 0.0;
        }
        if self.good_point.is_some() && self.load(setup, state) && self.warm_start(setup, state.t) {
            self.solver.prepare();
            self.prepared = Some((setup.epoch, state.t));
            self.preparations = (self.preparations.0 + 1, start.elapsed().as_secs_f64());
        }
        start.elapsed().as_secs_f64()
    }

    /// Writes the warm start of a solve at `t` into the solver's point: the iterate of the solve
    /// for this set-up cut by its deadline, else the last adopted point, shifted. False: no warm
    /// start (the caller writes the cold guess).
    fn warm_start(&mut self, setup: &Setup, t: f64) -> bool {
        let dt = self.settings.ocp.dt;
        if self.carry_epoch == Some(setup.epoch) {
            // The last solve for this set-up was cut by its deadline: go on from its iterate.
            let shift = ((t - self.carry_t0) / dt).round().max(0.0) as usize;
            let (ocp, target) = self.solver.ocp_and_point_mut();
            ocp.shift_point(&self.carry, target, shift);
            true
        } else {
            match &self.good_point {
                Some(good) if self.failures < self.settings.max_failures => {
                    let shift = ((t - self.good_t0) / dt).round().max(0.0) as usize;
                    let (ocp, target) = self.solver.ocp_and_point_mut();
                    ocp.shift_point(good, target, shift);
                    true
                }
                _ => false,
            }
        }
    }

    /// Adopts the solve's result or keeps its iterate, by how it ended.
    fn finish(
        &mut self,
        setup: &Setup,
        state: &CommandState,
        out: &mut Plan,
        budget: Budget,
        flags: u32,
        report: SolveReport,
    ) -> (bool, u32, Option<SolveReport>) {
        let t = state.t;
        let mut flags = flags;
        // The solver checks its deadline between iterations: one that converged in the iteration
        // that crossed it is late all the same, and a late plan is not adopted.
        let late = self.late_is_miss && budget == Budget::Deadline && report.seconds > self.settings.solve_deadline;
        match report.status {
            SolveStatus::Converged | SolveStatus::Acceptable if !late => {
                self.adopt(t, state.plan, setup.epoch, out);
                self.failures = 0;
                (true, flags, Some(report))
            }
            SolveStatus::Converged | SolveStatus::Acceptable | SolveStatus::DeadlineHit => {
                // Not a failure of the method: the work is kept for the next attempt, and a loaded
                // machine does not force cold starts, which would be slower still.
                self.carry.copy_from(self.solver.point());
                self.carry_t0 = t;
                self.carry_epoch = Some(setup.epoch);
                (false, flags | flags::DEADLINE_HIT, Some(report))
            }
            status => {
                self.failures += 1;
                flags |= failure_flag(status);
                (false, flags, Some(report))
            }
        }
    }

    /// Copies the solver's result into `out` and keeps it as the next warm start.
    fn adopt(&mut self, t: f64, from: u64, epoch: u64, out: &mut Plan) {
        let ocp = self.solver.ocp();
        let x = &self.solver.point().x;
        let s = &mut out.solution;
        ocp.read_solution(x, &mut s.q, &mut s.u);
        s.soft = ocp.max_slack(x) > SLACK_ACTIVE;
        s.t0 = t;
        s.u_before = ocp.input_before();
        out.id = self.next_id;
        self.next_id += 1;
        out.from = from;
        out.epoch = epoch;
        match &mut self.good_point {
            Some(g) => g.copy_from(self.solver.point()),
            None => self.good_point = Some(self.solver.point().clone()),
        }
        self.good_t0 = t;
    }
}

/// The controller's API behind one pointer, for callers that choose the OCP at run time
/// ([`ControllerMode::build`]: the simulator, the benchmarks, the C ABI's synchronous mode).
/// Every [`Nmpc`] is one; each method is the [`Nmpc`] method of the same name.
pub trait DynController: Send {
    /// As [`Nmpc::robot`].
    fn robot(&self) -> &Robot;
    /// As [`Nmpc::settings`].
    fn settings(&self) -> &ControllerSettings;
    /// As [`Nmpc::command`].
    fn command(&self) -> Vector6<f64>;
    /// As [`Nmpc::state`].
    fn state(&self) -> CommandState;
    /// As [`Nmpc::reference`].
    fn reference(&self) -> &Reference;
    /// As [`Nmpc::prediction`].
    fn prediction(&self) -> Option<(f64, &[Vector6<f64>])>;
    /// As [`Nmpc::preparations`].
    fn preparations(&self) -> (u64, f64);
    /// As [`Nmpc::reset`].
    ///
    /// # Errors
    /// As [`Nmpc::reset`].
    fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<()>;
    /// As [`Nmpc::set_goal`].
    ///
    /// # Errors
    /// As [`Nmpc::set_goal`].
    fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<()>;
    /// As [`Nmpc::set_reference`].
    fn set_reference(&mut self, reference: SampledTrajectory);
    /// As [`Nmpc::set_obstacles`].
    ///
    /// # Errors
    /// As [`Nmpc::set_obstacles`].
    fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<()>;
    /// As [`Nmpc::set_height_band`].
    ///
    /// # Errors
    /// As [`Nmpc::set_height_band`].
    fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<()>;
    /// As [`Nmpc::step`].
    ///
    /// # Errors
    /// As [`Nmpc::step`].
    fn step(&mut self, t: f64, q_measured: &Vector6<f64>) -> Result<(Vector6<f64>, StepInfo)>;
    /// As [`Nmpc::simulate_latency`].
    fn simulate_latency(&mut self, on: bool);
}

impl<O: HorizonOcp, S: OcpSolver<O>> DynController for Nmpc<O, S> {
    fn robot(&self) -> &Robot {
        Nmpc::robot(self)
    }
    fn settings(&self) -> &ControllerSettings {
        Nmpc::settings(self)
    }
    fn command(&self) -> Vector6<f64> {
        Nmpc::command(self)
    }
    fn state(&self) -> CommandState {
        Nmpc::state(self)
    }
    fn reference(&self) -> &Reference {
        Nmpc::reference(self)
    }
    fn prediction(&self) -> Option<(f64, &[Vector6<f64>])> {
        Nmpc::prediction(self)
    }
    fn preparations(&self) -> (u64, f64) {
        Nmpc::preparations(self)
    }
    fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<()> {
        Nmpc::reset(self, t, q)
    }
    fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<()> {
        Nmpc::set_goal(self, goal, t_start, duration)
    }
    fn set_reference(&mut self, reference: SampledTrajectory) {
        Nmpc::set_reference(self, reference);
    }
    fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<()> {
        Nmpc::set_obstacles(self, t, spheres)
    }
    fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<()> {
        Nmpc::set_height_band(self, z_min, z_max)
    }
    fn step(&mut self, t: f64, q_measured: &Vector6<f64>) -> Result<(Vector6<f64>, StepInfo)> {
        Nmpc::step(self, t, q_measured)
    }
    fn simulate_latency(&mut self, on: bool) {
        Nmpc::simulate_latency(self, on);
    }
}

impl ControllerMode {
    /// A controller of this mode for `robot`, at rest at `q`, time 0, solved by IPOPT.
    ///
    /// # Errors
    /// As [`Nmpc::new`].
    pub fn build(self, robot: Robot, settings: ControllerSettings, q: &Vector6<f64>) -> Result<Box<dyn DynController>> {
        Ok(match self {
            Self::Decomposed => Box::new(Controller::new(robot, settings, q)?),
            Self::Full => Box::new(FullController::new(robot, settings, q)?),
        })
    }
}

/// Replaces `obstacles` by `spheres` (centres valid at `t`), or leaves it unchanged on error.
///
/// # Errors
/// [`Error::TooManyObstacles`], [`Error::NotFinite`], [`Error::InvalidObstacle`].
pub(crate) fn replace_obstacles(
    obstacles: &mut Vec<Sphere>,
    slots: usize,
    t: f64,
    spheres: &[(Vector3<f64>, Vector3<f64>, f64)],
) -> Result<()> {
    if spheres.len() > slots {
        return Err(Error::TooManyObstacles {
            given: spheres.len(),
            slots,
        });
    }
    if !t.is_finite() {
        return Err(Error::NotFinite { what: "obstacle time" });
    }
    let sphere = |&(center, velocity, radius): &(Vector3<f64>, Vector3<f64>, f64)| Sphere {
        center,
        velocity,
        radius,
        time: t,
    };
    for (index, s) in spheres.iter().enumerate() {
        sphere(s).check(index)?;
    }
    obstacles.clear();
    obstacles.extend(spheres.iter().map(sphere));
    Ok(())
}

/// Checks a height band for a problem with (`rows`) or without band rows.
///
/// # Errors
/// As [`Controller::set_height_band`].
/// The limit envelope of `robot` at the robot cycle of `settings`.
///
/// # Errors
/// [`Error::InvalidSettings`] (field `controller.cycle`) when the envelope refuses the cycle.
pub(crate) fn cycle_envelope(robot: &Robot, settings: &ControllerSettings) -> Result<LimitEnvelope> {
    LimitEnvelope::new(robot.limits(), settings.cycle).map_err(|e| Error::InvalidSettings {
        field: "controller.cycle",
        problem: e.to_string(),
    })
}

/// Checks a rest state for a reset: finite, inside the joint bounds.
///
/// # Errors
/// [`Error::NotFinite`]; [`Error::InvalidSettings`] (field `q`) outside the joint bounds.
pub(crate) fn check_rest_state(robot: &Robot, t: f64, q: &Vector6<f64>) -> Result<()> {
    if !t.is_finite() || !q.iter().all(|v| v.is_finite()) {
        return Err(Error::NotFinite { what: "reset state" });
    }
    if !robot.limits().contains(q, 0.0) {
        return Err(Error::InvalidSettings {
            field: "q",
            problem: format!("{q} is outside the joint bounds"),
        });
    }
    Ok(())
}

/// Checks the inputs of a step at `t` after the step at `last_time`.
///
/// # Errors
/// [`Error::NotFinite`] for NaN/inf; [`Error::InvalidSettings`] (field `t`) for a time before
/// the last step.
pub(crate) fn check_step_input(t: f64, q_measured: &Vector6<f64>, last_time: f64) -> Result<()> {
    if !t.is_finite() || !q_measured.iter().all(|v| v.is_finite()) {
        return Err(Error::NotFinite { what: "step input" });
    }
    if t < last_time {
        return Err(Error::TimeBeforeLastStep { t, last: last_time });
    }
    Ok(())
}

pub(crate) fn check_band(z_min: f64, z_max: f64, rows: bool) -> Result<()> {
    if z_min.is_nan() || z_max.is_nan() {
        return Err(Error::NotFinite { what: "height band" });
    }
    if let Some(value) = [z_min, z_max]
        .into_iter()
        .find(|z| z.is_finite() && z.abs() > crate::MAX_GEOMETRY)
    {
        return Err(Error::OutOfRange {
            what: "height band edge (m)",
            value,
            limit: crate::MAX_GEOMETRY,
        });
    }
    if z_min > z_max {
        return Err(Error::InvalidSettings {
            field: "height_band",
            problem: format!("z_min {z_min} > z_max {z_max}"),
        });
    }
    if !rows && (z_min.is_finite() || z_max.is_finite()) {
        return Err(Error::InvalidSettings {
            field: "ocp.height_band",
            problem: "the OCP was built without the height band".into(),
        });
    }
    Ok(())
}

/// The flag of a solve that was not adopted.
pub(crate) fn failure_flag(status: SolveStatus) -> u32 {
    match status {
        SolveStatus::DeadlineHit => flags::DEADLINE_HIT,
        SolveStatus::Infeasible => flags::INFEASIBLE,
        _ => flags::SOLVER_FAILED,
    }
}

/// The wall-clock deadline of a solve that starts now; none for an infinite budget, and none
/// for a finite one beyond what the clock can represent (`1e20` s would panic in `Instant`
/// arithmetic; it means "no deadline" in practice).
pub(crate) fn deadline(settings: &ControllerSettings) -> Option<Instant> {
    Duration::try_from_secs_f64(settings.solve_deadline)
        .ok()
        .and_then(|d| Instant::now().checked_add(d))
}

/// The report of one step that commands `q` for time `t` against the `desired` tool pose.
pub(crate) fn step_info(
    robot: &Robot,
    obstacles: &[Sphere],
    report: Option<SolveReport>,
    command: (f64, &Vector6<f64>, &Isometry3<f64>),
    solved: bool,
    flags: u32,
) -> StepInfo {
    let (t, q, desired) = command;
    let pose = robot.forward(q);
    let (q_m, _) = split(q);
    let wrist = robot.wrist_point(&q_m);
    let reach = robot.wrist_reach();
    let min_clearance = obstacles
        .iter()
        .map(|s| (wrist - s.center_at(t)).norm() - (s.radius + reach))
        .fold(f64::INFINITY, f64::min);
    StepInfo {
        solved,
        solve_seconds: report.map_or(0.0, |r| r.seconds),
        iterations: report.map_or(0, |r| r.iterations),
        status: report.map(|r| r.status),
        solver_status: report.map_or(0, |r| r.ipopt_status),
        min_clearance,
        position_error: (pose.translation.vector - desired.translation.vector).norm(),
        orientation_error: orientation_error(&same_hemisphere(&desired.rotation, &pose.rotation), &pose.rotation)
            .norm(),
        flags,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    /// A controller at rest with a goal 10 cm away (no deadline: deterministic).
    fn moving() -> (Controller, Vector6<f64>) {
        let robot = Robot::staubli_tx2_90();
        let q0 = Vector6::new(0.2, 0.3, 1.4, 0.1, 0.6, 0.0);
        let start = robot.forward(&q0);
        let goal = Translation3::new(0.1, 0.05, -0.05) * start;
        let settings = ControllerSettings {
            solve_deadline: f64::INFINITY,
            ..ControllerSettings::default()
        };
        let mut c = Controller::new(robot, settings, &q0).expect("controller");
        c.set_goal(&goal, 0.0, Some(1.0)).expect("goal");
        (c, q0)
    }

    /// Steps from `t` for `n` cycles; returns the new time, the state, and the reports.
    fn run(c: &mut Controller, t: f64, q: Vector6<f64>, n: usize) -> (f64, Vector6<f64>, Vec<StepInfo>) {
        let h = c.settings().cycle;
        let (mut t, mut q, mut infos) = (t, q, Vec::new());
        for _ in 0..n {
            let (cmd, info) = c.step(t, &q).expect("step");
            infos.push(info);
            q = cmd;
            t += h;
        }
        (t, q, infos)
    }

    #[test]
    fn a_panic_inside_a_solve_leaves_the_solver_whole() {
        // The Jacobian's sparsity slots and the warm-start point were moved out of the problem
        // for the evaluation; a panic in between left them empty, and every later solve failed,
        // reset or not (issue 17, item 7).
        let (mut c, q0) = moving();
        let (t, q, infos) = run(&mut c, 0.0, q0, 20);
        assert!(infos.iter().any(|i| i.solved), "solves before the panic");
        crate::derivatives::test_hooks::panic_next();
        let (t, q, infos) = run(&mut c, t, q, 10);
        assert!(
            infos.iter().any(|i| i.status == Some(SolveStatus::CallbackPanicked)),
            "the injected panic stopped a solve"
        );
        let (t, q, infos) = run(&mut c, t, q, 40);
        assert!(
            infos.iter().filter(|i| i.solved).count() >= 3,
            "solves adopted after the panic"
        );
        c.reset(t, &q).expect("reset");
        let (_, _, infos) = run(&mut c, t, q, 20);
        assert!(infos.iter().any(|i| i.solved));
    }

    #[test]
    fn re_sent_obstacles_within_the_tolerance_are_the_same_set_up() {
        let (mut c, _) = moving();
        let v = Vector3::new(0.0, 0.1, 0.0);
        let sphere = |t: f64, dx: f64| (Vector3::new(0.5 + dx, 0.1 * t, 0.2), v, 0.05);
        c.set_obstacles(0.0, &[sphere(0.0, 0.0)]).expect("obstacles");
        let epoch = c.cycle.setup().epoch;
        // The same sphere re-sent where its prediction puts it: the same set-up.
        c.set_obstacles(0.0, &[sphere(0.0, 0.0)]).expect("obstacles");
        c.set_obstacles(0.5, &[sphere(0.5, 0.0)]).expect("obstacles");
        c.set_obstacles(0.5, &[sphere(0.5, 0.004)]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch);
        // Moved by 1 cm, another radius, another velocity, one more or fewer: new set-ups.
        c.set_obstacles(0.5, &[sphere(0.5, 0.01)]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch + 1);
        let (p, _, _) = sphere(0.5, 0.01);
        c.set_obstacles(0.5, &[(p, v, 0.06)]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch + 2);
        c.set_obstacles(0.5, &[(p, v * 2.0, 0.06)]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch + 3);
        c.set_obstacles(0.5, &[]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch + 4);
        // Refused input is still refused, and changes nothing (an empty list at a NaN time too).
        let bad = (Vector3::new(f64::NAN, 0.0, 0.0), v, 0.05);
        assert!(c.set_obstacles(0.5, &[bad]).is_err());
        assert!(c.set_obstacles(f64::NAN, &[]).is_err());
        assert_eq!(c.cycle.setup().epoch, epoch + 4);
        // With a tolerance of 0 only an exact re-send is the same.
        c.core.settings.obstacle_tolerance = 0.0;
        c.set_obstacles(0.5, &[sphere(0.5, 0.0)]).expect("obstacles");
        c.set_obstacles(0.5, &[sphere(0.5, 0.0)]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch + 5);
        c.set_obstacles(0.5, &[sphere(0.5, 1e-6)]).expect("obstacles");
        assert_eq!(c.cycle.setup().epoch, epoch + 6);
    }

    #[test]
    fn a_deadline_beyond_the_clock_is_no_deadline() {
        let mut s = ControllerSettings::default();
        assert!(deadline(&s).is_some());
        for huge in [1e20, f64::MAX, f64::INFINITY] {
            s.solve_deadline = huge;
            assert!(s.validate().is_ok(), "{huge}");
            assert!(deadline(&s).is_none(), "{huge}");
        }
    }
}
