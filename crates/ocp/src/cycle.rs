//! The cycle half of the NMPC of Section 3.2: what happens every robot cycle between two OCP
//! solves, split from the solve half so that a solver thread can run the solves.
//!
//! A [`CycleController`] follows one adopted [`Plan`] (an OCP solution on the grid from `t0`):
//! every cycle it reads the planned joints off the plan's input B-spline and passes the command
//! through the [`LimitEnvelope`]. With [`Wrist::Orientation`] (the decomposed OCP) the plan gives
//! the arm joints `q_m` and the orientation controller (13) is integrated for the wrist; with
//! [`Wrist::Planned`] (the full OCP) the plan gives all six.
//! [`Controller::step`](crate::Controller::step) is "solve when due, then this"; the background
//! mode of the C ABI runs the same two halves on two threads.
//!
//! **Hand-over.** A plan offered to [`CycleController::step`] is queued when it is new (its id is
//! above [`CycleController::seen`]), was predicted from the plan being followed ([`Plan::from`]
//! equals that plan's id, 0 for none), and was solved for the current set-up ([`Setup::epoch`])
//! or for the one staged by [`CycleController::stage`], which then replaces the current one. A
//! queued plan is adopted when the next command time reaches its start; a newer plan from the
//! followed one supersedes it. A plan chained from the queued one is left undecided (not
//! `seen`) until that one is adopted. Anything else is refused, so a stale plan can never splice
//! a command stream it was not predicted from; a queued plan that can no longer be adopted is
//! dropped. When the followed plan's fine horizon runs out, the envelope stops the arm
//! ([`flags::STOPPING`]); the set-up (the goal) is kept.

use crate::envelope::LimitEnvelope;
#[cfg(doc)]
use crate::error::Error;
use crate::error::Result;
use crate::ipopt::SolveReport;
use crate::nmpc::{
    Controller, ControllerSettings, Solution, StepInfo, check_band, check_rest_state, check_step_input, cycle_envelope,
    flags, replace_obstacles, step_info,
};
use crate::orientation::{OrientationController, WristState};
use crate::problem::Sphere;
use crate::reference::Reference;
use nalgebra::{Vector3, Vector6};
use nmpc_kinematics::{Robot, join, split};
use nmpc_planner::{JointState, Planner};

/// Difference between the requested and the emitted command above which [`flags::LIMITED`] is
/// raised, rad (about 0.05 mm at the tool of the TX2-90).
const LIMITED_REPORT: f64 = 1e-4;

/// The command state: the envelope's state after the command for time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandState {
    /// Time of the command, s.
    pub t: f64,
    /// Joints, rad.
    pub q: Vector6<f64>,
    /// Velocity in discrete differences, rad/s.
    pub v: Vector6<f64>,
    /// Acceleration in discrete differences, rad/s².
    pub a: Vector6<f64>,
    /// Id of the plan being followed (0: none).
    pub plan: u64,
    /// The followed plan covers `t` (false while stopping after a miss, or without a plan).
    pub covered: bool,
}

impl CommandState {
    /// At rest at `q` at time `t`, following no plan.
    pub fn rest(t: f64, q: &Vector6<f64>) -> Self {
        Self {
            t,
            q: *q,
            v: Vector6::zeros(),
            a: Vector6::zeros(),
            plan: 0,
            covered: false,
        }
    }

    /// Whether velocity and acceleration are zero.
    pub fn is_at_rest(&self) -> bool {
        self.v == Vector6::zeros() && self.a == Vector6::zeros()
    }

    /// The state as the planner's start.
    pub fn joint_state(&self) -> JointState {
        JointState {
            position: self.q,
            velocity: self.v,
            acceleration: self.a,
            jerk: Vector6::zeros(),
        }
    }
}

/// What the OCP is solved for: the reference, the obstacles and the height band, numbered by an
/// epoch that every [`Plan`] carries.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The reference tracked.
    pub reference: Reference,
    /// The obstacles (at most `ocp.max_spheres`).
    pub obstacles: Vec<Sphere>,
    /// Wrist height band (10g), m.
    pub band: (f64, f64),
    /// Number of this set-up; plans solved for another epoch are not adopted.
    pub epoch: u64,
}

impl Setup {
    /// Replaces the obstacles by `spheres` (centres valid at `t`), at most `slots`.
    ///
    /// # Errors
    /// As [`Controller::set_obstacles`](crate::Controller::set_obstacles); unchanged then.
    pub fn set_obstacles(&mut self, slots: usize, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<()> {
        replace_obstacles(&mut self.obstacles, slots, t, spheres)
    }

    /// Whether `spheres` (centres valid at `t`) are the current obstacles to within `tolerance`
    /// (m) over `horizon` (s): as many, in the same order, each with its centre predicted for
    /// `t` and its radius within `tolerance`, and its velocity within `tolerance / horizon`, so
    /// that the two predictions stay within about `tolerance` over the horizon. False for any
    /// non-finite input (the call then goes on to refuse it).
    pub fn same_obstacles(
        &self,
        t: f64,
        spheres: &[(Vector3<f64>, Vector3<f64>, f64)],
        tolerance: f64,
        horizon: f64,
    ) -> bool {
        t.is_finite()
            && spheres.len() == self.obstacles.len()
            && self
                .obstacles
                .iter()
                .zip(spheres)
                .all(|(old, (center, velocity, radius))| {
                    let predicted = old.center + old.velocity * (t - old.time);
                    (predicted - center).norm() <= tolerance
                        && (old.radius - radius).abs() <= tolerance
                        && (old.velocity - velocity).norm() * horizon <= tolerance
                })
    }

    /// Sets the height band of a problem with (`rows`) or without band rows.
    ///
    /// # Errors
    /// As [`Controller::set_height_band`](crate::Controller::set_height_band); unchanged then.
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64, rows: bool) -> Result<()> {
        check_band(z_min, z_max, rows)?;
        self.band = (z_min, z_max);
        Ok(())
    }

    /// The goal planned again from the rest state `start` (at `start.t`), for a motion that a miss
    /// interrupted: its time-indexed reference has moved on while the arm stopped, and catching
    /// up with it from rest can cost solves beyond their deadline. Takes the goal's own duration
    /// (the rest of the way is shorter), else the shortest within the limits (which runs at a
    /// limit and leaves the OCP no room). `None` when the reference is not a planned goal, is at
    /// rest at `start` already, or cannot be planned again.
    pub fn replanned_from_rest(&self, planner: &Planner, start: &CommandState) -> Option<Reference> {
        let Reference::Plan(plan) = &self.reference else {
            return None;
        };
        let t = start.t;
        if (plan.position(t) - start.q).amax() < 1e-9 && plan.velocity(t).amax() == 0.0 {
            return None;
        }
        let goal = plan.tool_pose(plan.t1());
        Controller::plan_goal(planner, start, &goal, t, Some(plan.duration()))
            .or_else(|_| Controller::plan_goal(planner, start, &goal, t, None))
            .ok()
    }

    /// Holding `q`, without obstacles or band, epoch 0, with room for `max_spheres` obstacles.
    pub fn hold(q: &Vector6<f64>, max_spheres: usize) -> Self {
        Self {
            reference: Reference::Hold(*q),
            obstacles: Vec::with_capacity(max_spheres),
            band: (f64::NEG_INFINITY, f64::INFINITY),
            epoch: 0,
        }
    }
}

/// How the joints that the OCP does not plan are commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrist {
    /// The decomposed controller: the OCP plans the arm joints `q_m`, and the orientation
    /// controller (13) commands the wrist joints `q_o` every cycle.
    Orientation,
    /// The full controller: the OCP plans all six joints.
    Planned,
}

impl Wrist {
    /// The joints the OCP plans: the first three, or all six.
    pub(crate) fn planned_joints(self) -> usize {
        match self {
            Wrist::Orientation => 3,
            Wrist::Planned => 6,
        }
    }
}

/// An OCP solution with its provenance and the report of the latest solve, in fixed capacity:
/// [`copy_from`](Self::copy_from) never allocates.
#[derive(Debug, Clone)]
pub struct Plan {
    pub(crate) solution: Solution,
    pub(crate) wrist: Wrist,
    pub(crate) dt: f64,
    pub(crate) id: u64,
    pub(crate) from: u64,
    pub(crate) epoch: u64,
    pub(crate) solved: bool,
    pub(crate) report: Option<SolveReport>,
    pub(crate) flags: u32,
    pub(crate) report_seq: u64,
}

impl Plan {
    /// An empty plan (id 0) for the OCP of `settings`, whose wrist joints are commanded as
    /// `wrist` says.
    pub fn new(settings: &ControllerSettings, wrist: Wrist) -> Self {
        let s = &settings.ocp;
        Self {
            solution: Solution::empty(s.intervals, s.intervals + s.tail_intervals),
            wrist,
            dt: s.dt,
            id: 0,
            from: 0,
            epoch: 0,
            solved: false,
            report: None,
            flags: 0,
            report_seq: 0,
        }
    }

    /// Copies `other` (a plan of the same settings) without allocating.
    pub fn copy_from(&mut self, other: &Plan) {
        let (a, b) = (&mut self.solution, &other.solution);
        a.t0 = b.t0;
        a.fine = b.fine;
        a.q.copy_from_slice(&b.q);
        a.u.copy_from_slice(&b.u);
        a.u_before = b.u_before;
        a.soft = b.soft;
        self.wrist = other.wrist;
        self.dt = other.dt;
        self.id = other.id;
        self.from = other.from;
        self.epoch = other.epoch;
        self.solved = other.solved;
        self.report = other.report;
        self.flags = other.flags;
        self.report_seq = other.report_seq;
    }

    /// Id of the solution (0: none yet).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Id of the plan whose prediction the solution started from (0: none).
    pub fn from(&self) -> u64 {
        self.from
    }

    /// Set-up epoch the solution was solved for.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Start time of the solution, s.
    pub fn t0(&self) -> f64 {
        self.solution.t0
    }

    /// End of the fine horizon, s: commands are read off the plan up to here.
    pub fn end(&self) -> f64 {
        self.solution.t0 + self.solution.fine as f64 * self.dt
    }

    /// Whether the latest solve succeeded and produced this solution.
    pub fn solved(&self) -> bool {
        self.solved
    }

    /// Report of the latest solve.
    pub fn report(&self) -> Option<SolveReport> {
        self.report
    }

    /// [`flags`] of the latest solve.
    pub fn flags(&self) -> u32 {
        self.flags
    }

    /// Number of the latest solve (increases with every solve, adopted or not).
    pub fn report_seq(&self) -> u64 {
        self.report_seq
    }

    /// The planned joints, velocity and acceleration at `t`, or `None` outside the fine horizon
    /// or without a solution. With [`Wrist::Orientation`] only the arm joints are planned (the
    /// wrist entries are zero).
    pub fn joints_at(&self, t: f64) -> Option<(Vector6<f64>, Vector6<f64>, Vector6<f64>)> {
        if self.id == 0 {
            return None;
        }
        self.solution.at(t, self.dt)
    }

    /// The command state at `t` predicted by following this plan from `now`, or `None` outside
    /// the fine horizon. With [`Wrist::Orientation`] the wrist joints of `now` are kept, at rest
    /// (the OCP does not depend on them).
    ///
    /// Where the command stream has left the plan by more than 1e-4 rad (`LIMITED_REPORT`: the
    /// envelope could not follow it, [`flags::LIMITED`]), the predicted joints carry that offset,
    /// so that the next solve starts where the arm will be rather than where the plan would have
    /// put it.
    /// Without it, the solves of background mode never saw the offset (synchronous mode solves
    /// from the command state itself), and it grew from plan to plan: measured in 4.4 (a) with
    /// the SQP in background mode, 0.1 mrad to 5 mrad over three plans (`docs/ocp.md`).
    pub fn predict(&self, now: &CommandState, t: f64) -> Option<CommandState> {
        let (mut q, v, a) = self.joints_at(t)?;
        if now.plan == self.id
            && let Some((q_now, _, _)) = self.joints_at(now.t)
        {
            let joints = self.wrist.planned_joints();
            let offset = now.q - q_now;
            if (0..joints).any(|i| offset[i].abs() > LIMITED_REPORT) {
                for i in 0..joints {
                    q[i] += offset[i];
                }
            }
        }
        let (q, v, a) = match self.wrist {
            Wrist::Orientation => {
                let arm = |x: &Vector6<f64>, wrist: &Vector3<f64>| join(&split(x).0, wrist);
                (
                    arm(&q, &split(&now.q).1),
                    arm(&v, &Vector3::zeros()),
                    arm(&a, &Vector3::zeros()),
                )
            }
            Wrist::Planned => (q, v, a),
        };
        Some(CommandState {
            t,
            q,
            v,
            a,
            plan: self.id,
            covered: true,
        })
    }
}

/// The cycle half of the controller: plan following, the orientation controller and the limit
/// envelope. It never solves, never waits, and never allocates after warm-up.
pub struct CycleController {
    robot: Robot,
    settings: ControllerSettings,
    envelope: LimitEnvelope,
    wrist: Wrist,
    orientation: OrientationController,
    /// Eq. (13)'s own integrated wrist joints ([`WristState`]).
    wrist_state: WristState,
    setup: Setup,
    staged: Option<Setup>,
    /// The staged set-up was swapped in: `staged` holds the replaced one, to be dropped by the
    /// next set-up call rather than inside `step`.
    staged_spent: bool,
    plan: Plan,
    /// An adoptable plan that is not due yet, kept until it is (the snapshot it came in may be
    /// replaced meanwhile by its successor).
    next: Plan,
    /// The highest plan id offered and decided on (queued, adopted or refused); a plan chained
    /// from the queued one is left undecided until that one is adopted.
    seen: u64,
    /// The followed plan ran out: the arm is being stopped, and only a plan solved from the
    /// actual state (`from` 0) is adopted.
    exhausted: bool,
    /// The command for `t_command` was read off the plan.
    covered: bool,
    /// Time of the envelope's state.
    t_command: f64,
    /// Commands in a row whose planned joints the envelope followed ([`Step::followed`]).
    ///
    /// [`Step::followed`]: crate::envelope::Step::followed
    exact_run: u32,
    last_time: f64,
    last_report: Option<SolveReport>,
    report_seq: u64,
    failed: bool,
}

impl CycleController {
    /// At rest at `q`, time 0, with the wrist joints commanded as `wrist` says.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] for bad settings.
    pub fn new(robot: Robot, settings: ControllerSettings, q: &Vector6<f64>, wrist: Wrist) -> Result<Self> {
        settings.validate()?;
        let envelope = cycle_envelope(&robot, &settings)?;
        let mut c = Self {
            orientation: OrientationController::new(settings.orientation_gain)
                .with_braking(split(&robot.limits().acceleration).1 * settings.orientation_braking),
            envelope,
            wrist,
            wrist_state: WristState::at_rest(&split(q).1),
            setup: Setup::hold(q, settings.ocp.max_spheres),
            staged: None,
            staged_spent: false,
            plan: Plan::new(&settings, wrist),
            next: Plan::new(&settings, wrist),
            seen: 0,
            exhausted: false,
            covered: false,
            t_command: 0.0,
            exact_run: 0,
            last_time: f64::NEG_INFINITY,
            last_report: None,
            report_seq: 0,
            failed: false,
            robot,
            settings,
        };
        c.reset(0.0, q)?;
        Ok(c)
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// How the wrist joints are commanded.
    pub fn wrist(&self) -> Wrist {
        self.wrist
    }

    /// The current set-up.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// The current set-up, to change it in place (synchronous mode: the solves read it too).
    pub(crate) fn setup_mut(&mut self) -> &mut Setup {
        &mut self.setup
    }

    /// The plan being followed.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The adoptable plan kept until its start, if any.
    pub fn queued(&self) -> Option<&Plan> {
        (self.next.id != 0).then_some(&self.next)
    }

    /// The highest plan id offered and decided on: queued, adopted or refused. A solver thread
    /// reads it to learn the fate of the plans it published (see [`step`](Self::step)).
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// The command state after the last command.
    pub fn state(&self) -> CommandState {
        CommandState {
            t: self.t_command,
            q: self.envelope.position(),
            v: self.envelope.velocity(),
            a: self.envelope.acceleration(),
            plan: self.following(),
            covered: self.covered,
        }
    }

    /// The state a solve from the last command starts from: [`state`](Self::state), except
    /// where the last three commands of the planned joints were the followed plan's own
    /// samples, which the envelope followed (to rounding, and to its near misses at a limit:
    /// [`Step::followed`](crate::envelope::Step::followed)): there the stream is that plan's
    /// spline, and its velocity and acceleration at the command's time are the plan's.
    ///
    /// Why: the envelope's velocity and acceleration are backward differences over the cycle,
    /// which lag a smooth motion by about half a cycle and one cycle. Every solve fixes its first
    /// input to continue the state it starts from
    /// ([`Problem::fix_first_input`](crate::Problem::fix_first_input)), so a solve from the
    /// differences threw away what the acceleration gained in the last cycle. With a solve every
    /// cycle or two that kept the arm near its start (measured: 4.2 with a 4 ms control horizon
    /// and `dt` 4 ms was 1.01 m off its path at worst, with every backend; `docs/ocp.md`,
    /// "Re-solving every robot cycle"). Where the envelope changed a command, the stream is not
    /// the plan's, and the differences are kept.
    ///
    /// A plan that rides a jerk limit meets it only to its solver's tolerance, so its samples
    /// are a rounding over the limit. When those counted as changed, the obstacle scenes (whose
    /// plans ride the limits) spliced from the differences at almost every solve and left the
    /// plans with every backend (`docs/ocp.md`, "Re-solving every robot cycle with obstacles").
    pub fn splice_state(&self) -> CommandState {
        let mut s = self.state();
        if self.exact_run >= 3
            && s.covered
            && s.plan != 0
            && s.plan == self.plan.id
            && let Some((_, v, a)) = self.plan.joints_at(s.t)
        {
            for i in 0..self.wrist.planned_joints() {
                s.v[i] = v[i];
                s.a[i] = a[i];
            }
        }
        s
    }

    fn following(&self) -> u64 {
        if self.exhausted { 0 } else { self.plan.id }
    }

    /// At rest at `q` at time `t`: holds `q` (a new set-up of the next epoch, obstacles and band
    /// kept), follows no plan.
    ///
    /// # Errors
    /// [`Error::NotFinite`]; [`Error::InvalidSettings`] (field `q`) outside the joint bounds.
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<()> {
        check_rest_state(&self.robot, t, q)?;
        self.envelope.reset(q);
        self.exact_run = 0;
        self.wrist_state = WristState::at_rest(&split(q).1);
        if let Some(staged) = self.staged.take()
            && !self.staged_spent
        {
            // A staged set-up not yet in force still describes the obstacles the caller set.
            self.setup = staged;
        }
        self.staged_spent = false;
        self.setup.reference = Reference::Hold(*q);
        self.setup.epoch += 1;
        self.plan.id = 0;
        self.next.id = 0;
        self.exhausted = false;
        self.covered = false;
        self.failed = false;
        self.t_command = t;
        self.last_time = t;
        Ok(())
    }

    /// Stages `setup` (of a higher epoch): it replaces the current set-up when the first plan of
    /// its epoch is adopted. Drops a set-up staged or replaced earlier.
    pub fn stage(&mut self, setup: Setup) {
        self.staged = Some(setup);
        self.staged_spent = false;
    }

    /// Stages the set-up in `slot` without allocating or dropping: what was staged (a set-up not
    /// yet in force, or one replaced) goes back into `slot`, for the caller to drop elsewhere.
    /// For a set-up made by a solver thread from the newest one (see `stage`).
    pub fn swap_staged(&mut self, slot: &mut Option<Setup>) {
        if slot.is_some() {
            std::mem::swap(&mut self.staged, slot);
            self.staged_spent = false;
        }
    }

    /// Renumbers the current set-up (after a [`reset`](Self::reset), by a caller that numbers
    /// set-ups itself; plans for the old number are no longer adopted).
    pub fn renumber(&mut self, epoch: u64) {
        self.setup.epoch = epoch;
    }

    /// The newest set-up given: the staged one if it is not yet in force, else the current one.
    pub fn newest_setup(&self) -> &Setup {
        match &self.staged {
            Some(s) if !self.staged_spent => s,
            _ => &self.setup,
        }
    }

    /// Drops a replaced set-up (call from set-up calls: dropping may free memory).
    pub fn release(&mut self) {
        if self.staged_spent {
            self.staged = None;
            self.staged_spent = false;
        }
    }

    /// Drops the followed and the queued plan: the next [`step`](Self::step) stops the arm (a
    /// plan source that can no longer be trusted). The set-up is kept.
    pub fn abandon(&mut self) {
        self.plan.id = 0;
        self.next.id = 0;
        self.exhausted = false;
    }

    /// Checks the inputs of a [`step`](Self::step).
    ///
    /// # Errors
    /// As [`step`](Self::step).
    pub fn check(&self, t: f64, q_measured: &Vector6<f64>) -> Result<()> {
        check_step_input(t, q_measured, self.last_time)
    }

    /// The slot on the command grid of a step called at `t`: the time of the last command when
    /// `t` is within half a cycle of it, else `t` itself (the first step, or a call after
    /// skipped cycles, starts the grid again). The commands go out one per robot cycle whatever
    /// the jitter of the calls, so a call's jitter must not shape them: read at the jittered
    /// times, the plan gives a command stream whose acceleration and jerk are the plan's plus
    /// the jitter's, which the envelope then has to cut.
    pub fn slot(&self, t: f64) -> f64 {
        if (t - self.t_command).abs() <= 0.5 * self.settings.cycle {
            self.t_command
        } else {
            t
        }
    }

    /// Whether `plan` would be adopted once the command time reaches its start: it is new, was
    /// predicted from the plan being followed, and is for the current or the staged set-up.
    pub fn adoptable(&self, plan: &Plan) -> bool {
        let epoch_ok = plan.epoch == self.setup.epoch
            || (!self.staged_spent && self.staged.as_ref().is_some_and(|s| s.epoch == plan.epoch));
        plan.id != 0 && plan.id != self.plan.id && plan.from == self.following() && epoch_ok
    }

    fn acceptable(&self, plan: &Plan, t_next: f64) -> bool {
        self.adoptable(plan) && plan.joints_at(t_next).is_some()
    }

    /// One robot cycle at time `t` with the measured joints and the latest plan offered: returns
    /// the command for the next slot of the command grid, `slot(t) + cycle`
    /// ([`slot`](Self::slot)).
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf in `t` or `q_measured`, or a `t` earlier than the last
    /// step; the previous command is held (nothing changes).
    pub fn step(&mut self, t: f64, q_measured: &Vector6<f64>, plan: Option<&Plan>) -> Result<(Vector6<f64>, StepInfo)> {
        self.check(t, q_measured)?;
        self.last_time = t;
        let t = self.slot(t);
        let mut flags = 0;
        let deviation = (q_measured - self.envelope.position()).amax();
        if deviation > self.settings.deviation_tolerance {
            flags |= flags::DEVIATION;
        }
        let cycle = self.settings.cycle;
        let t_next = t + cycle;
        let mut solved = false;
        if let Some(p) = plan {
            if p.report_seq != self.report_seq {
                self.report_seq = p.report_seq;
                self.last_report = p.report;
                self.failed = !p.solved;
                flags |= p.flags;
            }
            if p.id > self.seen {
                if self.adoptable(p) {
                    // A newer plan from the followed one supersedes a queued plan: it was
                    // predicted from the followed plan at its own start, which that plan covers.
                    if p.id != self.next.id {
                        self.next.copy_from(p);
                    }
                    self.seen = p.id;
                } else if self.next.id == 0 || p.from != self.next.id {
                    self.seen = p.id;
                }
                // Else it was chained from the queued plan: decided once that one is adopted.
            }
        }
        if self.next.id != 0 && self.acceptable(&self.next, t_next) {
            if self.next.epoch != self.setup.epoch
                && let Some(staged) = self.staged.as_mut()
            {
                std::mem::swap(&mut self.setup, staged);
                self.staged_spent = true;
            }
            std::mem::swap(&mut self.plan, &mut self.next);
            self.next.id = 0;
            self.exhausted = false;
            solved = true;
        } else if self.next.id != 0 && (!self.adoptable(&self.next) || self.next.end() < t_next) {
            // It can never be adopted now (the followed plan changed or ran out, or it expired).
            self.next.id = 0;
        }
        if self.failed && self.plan.id != 0 && !solved {
            flags |= flags::FALLBACK;
        }

        let target = self.plan.joints_at(t_next);
        let reference = &self.setup.reference;
        let desired = reference.tool_pose(&self.robot, t_next);
        let step = match target {
            Some((q, u, acc)) => {
                if self.plan.solution.soft {
                    flags |= flags::SOFT_CONSTRAINT;
                }
                let (target, u, acc) = match self.wrist {
                    Wrist::Orientation => {
                        // Eq. (13) for the wrist joints, with `R_w^m` of the planned `q_m`.
                        let ((q_m, _), (u_m, _), (acc_m, _)) = (split(&q), split(&u), split(&acc));
                        let feedforward = if self.settings.orientation_feedforward {
                            split(&reference.velocity(t_next)).1
                        } else {
                            Vector3::zeros()
                        };
                        let o = self.orientation.integrate(
                            &self.robot,
                            &q_m,
                            &mut self.wrist_state,
                            &desired.rotation,
                            &feedforward,
                            cycle,
                        );
                        (join(&q_m, &o.q), join(&u_m, &o.velocity), join(&acc_m, &o.acceleration))
                    }
                    Wrist::Planned => (q, u, acc),
                };
                let step = self.envelope.step_with_acceleration(&target, &u, &acc);
                let exact = step.followed[..self.wrist.planned_joints()].iter().all(|&f| f);
                self.exact_run = if exact { self.exact_run.saturating_add(1) } else { 0 };
                // Splicing a new solution onto the running command costs the envelope a few
                // 1e-5 rad; only a real intervention is reported.
                if (step.q - target).amax() > LIMITED_REPORT {
                    flags |= flags::LIMITED;
                }
                step
            }
            None => {
                flags |= flags::STOPPING;
                self.exhausted = self.plan.id != 0;
                let step = self.envelope.stop();
                self.exact_run = 0;
                // Eq. (13) resumes from where the wrist is brought to rest.
                self.wrist_state = WristState::at_rest(&split(&step.q).1);
                step
            }
        };
        self.covered = target.is_some();
        self.t_command = t_next;
        let info = step_info(
            &self.robot,
            &self.setup.obstacles,
            self.last_report,
            (t_next, &step.q, &desired),
            solved,
            flags,
        );
        Ok((step.q, info))
    }
}
