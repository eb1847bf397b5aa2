//! Background execution: the solve half of the controller runs on a solver thread, the cycle
//! half ([`CycleController`]) in `step()`.
//!
//! Both halves are the same code as in synchronous mode ([`Controller::step`](crate::Nmpc::step) is
//! "solve when due, then the cycle half"); this module only moves data between the two threads,
//! through two lock-free latest-value snapshots ([`triple_buffer`](mod@triple_buffer)):
//!
//! * after every call, `step()` publishes a `StepSnapshot`: its [`CommandState`], the plan it
//!   has queued, and the highest plan id it has decided on ([`CycleController::seen`]);
//! * the solver thread reads the latest snapshot at `t_s`, predicts the command state at
//!   `t0 = max(t_s + lead, t0_base + control_horizon)` on the plan the arm will be following
//!   then (`lead` covers one solve at its deadline, rounded up to the cycle, plus a cycle; the
//!   cycle half's limit envelope run ahead on that plan, `predict_through`), solves from it, and
//!   publishes the [`Plan`]. A new set-up does not wait for the control horizon: it
//!   is solved for at once, at `t0 = t_s + lead`.
//! * `step()` queues a published plan when it was predicted from the plan being followed and is
//!   for the current or the staged set-up, and adopts it when the next command time reaches its
//!   `t0` ([`CycleController`]'s hand-over rule).
//!
//! **The hand-over is deterministic.** The solver thread keeps at most one plan undecided: it
//! publishes the next one only after `step()` has reported the previous one as followed, queued
//! or refused. A plan chained from the queued one (a new set-up while a plan is queued) is left
//! undecided by `step()` until the queued one is adopted, and then adopted in turn. A refused plan
//! (the arm ran out of its plan meanwhile, or a newer set-up came) is solved again at once. So a
//! plan is never lost in the snapshot, and no stale plan can splice a command stream it was not
//! predicted from.
//!
//! `step()` never waits or allocates: it reads one snapshot, runs the cycle half, writes the
//! other snapshot. The only lock it touches is the hand-back slot below, with `try_lock` (it
//! skips the slot when the solver thread holds it, and looks again next cycle).
//!
//! **A miss** (the followed plan's fine horizon runs out: the solver thread stalled or failed
//! repeatedly) stops the arm through the envelope with limited jerk ([`flags::STOPPING`] |
//! [`flags::FALLBACK`], status DEGRADED). The goal is kept: once the arm is at rest, the solver
//! thread plans the goal again from the rest state ([`Setup::replanned_from_rest`]: the
//! time-indexed reference has moved on while the arm stopped), solves from there, and hands the
//! new set-up to `step()` through a slot that `step()` only `try_lock`s and swaps (nothing is
//! dropped on its side). `step()` adopts that plan a lead later, and the motion resumes.
//!
//! **A solve from rest runs to the end** ([`Budget::ToTheEnd`], bounded by `ocp.max_iter`): the
//! arm is safe at rest and `step()` does not wait, so cutting the solve at the deadline would only
//! start it again, and on a loaded machine never finish one (issue 17, item 1). Its plan starts
//! where the last solve from rest ended (`1.25 ×` its wall time, at least the lead), so that it
//! arrives with its whole horizon ahead. Every other solve keeps the deadline; one cut by it is
//! carried over ([`Nmpc::solve_from`]: the next attempt goes on from its iterate) and does not
//! count towards `max_failures`.
//!
//! Set-up calls (`set_goal`, `set_obstacles`, `set_height_band`) run on the caller's thread and
//! do not wait for the solver thread: they build the new [`Setup`] (the goal is planned here, from
//! the current command state), stage it on the step side and post a copy to the solver thread
//! through a mutex-guarded mailbox (a lock that `step()` never takes). The step side keeps the
//! previous set-up until it adopts the first plan of the new epoch; anything replaced is dropped
//! inside a later set-up call, never inside `step()`. `reset` waits (up to 5 s) for the first plan.

use crate::envelope::LimitEnvelope;
use crate::{
    Budget, CommandState, Controller, CycleController, Error, HorizonOcp, Nmpc, OcpSolver, Plan, Setup, StepInfo, flags,
};
use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_planner::Planner;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use triple_buffer::{Input, Output, triple_buffer};

/// Sleep of the idle solver thread.
const IDLE: Duration = Duration::from_micros(500);
/// How long `reset` waits for the first plan.
const PRIME_TIMEOUT: Duration = Duration::from_secs(5);
/// Plans the solver thread keeps to predict from: the followed one, the queued one and the one
/// undecided are among the last three solved.
const HISTORY: usize = 4;

/// A set-up for the solver thread.
struct Order {
    setup: Setup,
    /// Forget the warm start and the plans (a reset).
    reset: bool,
}

/// Why a set-up call failed.
#[derive(Debug)]
pub enum Failure {
    /// The controller refused it.
    Ocp(Error),
    /// The solver thread panicked while applying it, or does not answer.
    Internal(&'static str),
}

/// What `step()` tells the solver thread after every call.
#[derive(Debug, Clone, Copy)]
struct StepSnapshot {
    /// The command state after the call.
    state: CommandState,
    /// Id of the queued plan (0: none): it will be followed from its start.
    queued: u64,
    /// The highest plan id decided on ([`CycleController::seen`]).
    seen: u64,
    /// Epoch of the newest set-up on the step side (staged or in force).
    newest: u64,
}

/// A set-up the solver thread made: the goal re-planned from the rest state after a miss.
struct Handback {
    setup: Option<Setup>,
    /// Epoch of the set-up it was made from: `step()` takes it only while that one is newest.
    based_on: u64,
}

struct Shared {
    mailbox: Mutex<Option<Order>>,
    /// Taken by `step()` with `try_lock` (never waiting), by swapping: nothing is dropped there.
    handback: Mutex<Handback>,
    /// The last set-up epoch given out: both threads number set-ups from it.
    epochs: AtomicU64,
    stop: AtomicBool,
    /// The solver thread caught a panic; cleared by a reset.
    faulted: AtomicBool,
    /// Test hook: the solver thread sleeps this long (µs) before its next solve.
    #[cfg(feature = "fault-injection")]
    stall_us: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Shared {
    /// A new set-up epoch, above every one given out.
    fn next_epoch(&self) -> u64 {
        self.epochs.fetch_add(1, Ordering::AcqRel) + 1
    }
}

/// The step side of a background controller.
pub struct Background {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    cycle: CycleController,
    planner: Planner,
    states: Input<StepSnapshot>,
    plans: Output<Plan>,
    slots: usize,
    /// `controller.obstacle_tolerance`, m.
    obstacle_tolerance: f64,
    /// The OCP's prediction horizon, s.
    horizon: f64,
    band_rows: bool,
    /// How far ahead of the state it reads the solver thread starts a plan, s.
    solve_lead: f64,
}

/// What one background step did, beyond the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Miss {
    /// The command came from a plan.
    None,
    /// No plan covers this cycle: the arm is being stopped (or held, before the first plan).
    Stopping,
    /// The solver thread caught a panic; the arm is being stopped until a reset.
    Faulted,
}

impl Background {
    /// Moves `controller` (its solve half) onto a new solver thread; the step side gets a
    /// [`CycleController`] of the same robot and settings. No plan is made before the first
    /// [`reset`](Self::reset).
    ///
    /// # Errors
    /// As [`CycleController::new`] and [`Planner::new`]; [`Error::Config`] when the thread
    /// cannot start.
    pub fn new<O: HorizonOcp, S: OcpSolver<O>>(mut controller: Nmpc<O, S>) -> Result<Self, Error> {
        // A plan is in time when it arrives before its start, a lead after its state.
        controller.set_late_is_miss(false);
        let settings = controller.settings().clone();
        let robot = controller.robot().clone();
        let q = controller.command();
        let cycle = CycleController::new(robot.clone(), settings.clone(), &q, O::WRIST)?;
        let planner = Planner::new(robot, settings.planner)?;
        let (states, state_out) = triple_buffer(&StepSnapshot {
            state: cycle.state(),
            queued: 0,
            seen: 0,
            newest: cycle.setup().epoch,
        });
        let empty = controller.empty_plan();
        let (plans_in, plans) = triple_buffer(&empty);
        let shared = Arc::new(Shared {
            mailbox: Mutex::new(None),
            handback: Mutex::new(Handback {
                setup: None,
                based_on: 0,
            }),
            epochs: AtomicU64::new(cycle.setup().epoch),
            stop: AtomicBool::new(false),
            faulted: AtomicBool::new(false),
            #[cfg(feature = "fault-injection")]
            stall_us: AtomicU64::new(0),
        });
        let fine = settings.ocp.dt * settings.ocp.intervals as f64;
        let budget = settings.solve_deadline.min(0.5 * fine);
        let solve_lead = ((budget / settings.cycle).ceil() + 1.0) * settings.cycle;
        let ahead = crate::nmpc::cycle_envelope(controller.robot(), &settings)?;
        let worker = Worker {
            ahead,
            lead: solve_lead,
            control_horizon: settings.control_horizon,
            cycle: settings.cycle,
            planner: planner.clone(),
            controller,
            shared: shared.clone(),
            states: state_out,
            plans: plans_in,
            history: std::array::from_fn(|_| empty.clone()),
            next_slot: 0,
            work: empty,
            undecided: None,
            dirty: false,
            fresh: false,
            rest_solve: 0.0,
            started: false,
        };
        let thread = std::thread::Builder::new()
            .name("nmpc-solver".into())
            .spawn(move || worker.run())
            .map_err(|e| Error::Config(format!("cannot start the solver thread: {e}")))?;
        Ok(Self {
            shared,
            thread: Some(thread),
            cycle,
            planner,
            states,
            plans,
            slots: settings.ocp.max_spheres,
            obstacle_tolerance: settings.obstacle_tolerance,
            horizon: settings.ocp.horizon(),
            band_rows: settings.ocp.height_band,
            solve_lead,
        })
    }

    fn post(&mut self, setup: Setup, reset: bool) {
        // A set-up the thread has not taken yet is replaced (and dropped here).
        *lock(&self.shared.mailbox) = Some(Order { setup, reset });
    }

    fn publish_state(&mut self) {
        self.states.write(StepSnapshot {
            state: self.cycle.state(),
            queued: self.cycle.queued().map_or(0, Plan::id),
            seen: self.cycle.seen(),
            newest: self.cycle.newest_setup().epoch,
        });
    }

    /// At rest at `q` at time `t`; waits until the solver thread has made the first plan, or
    /// failed to (at most 5 s; `step()` holds the arm still until a plan comes). Returns whether
    /// the plan exists: `false` after a failed first solve or the timeout.
    ///
    /// # Errors
    /// As [`CycleController::reset`]; [`Failure::Internal`] when the solver thread is gone.
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<bool, Failure> {
        self.cycle.reset(t, q).map_err(Failure::Ocp)?;
        self.cycle.renumber(self.shared.next_epoch());
        self.cycle.release();
        lock(&self.shared.handback).setup = None;
        self.shared.faulted.store(false, Ordering::Release);
        self.publish_state();
        let epoch = self.cycle.setup().epoch;
        self.post(self.cycle.setup().clone(), true);
        let seq = self.plans.read().report_seq();
        let start = Instant::now();
        while start.elapsed() < PRIME_TIMEOUT {
            let plan = self.plans.read();
            // The first plan, or the second solve reported since the call failed (the first
            // may have been running when the reset came): step() holds the arm still until a
            // plan comes.
            if plan.epoch() == epoch && plan.id() != 0 {
                return Ok(true);
            }
            if plan.report_seq() > seq + 1 {
                return Ok(false);
            }
            if self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                return Err(Failure::Internal("the solver thread does not answer"));
            }
            std::thread::sleep(IDLE);
        }
        let plan = self.plans.read();
        Ok(plan.epoch() == epoch && plan.id() != 0)
    }

    /// A copy of the newest set-up with the next epoch, the replaced one dropped.
    fn next_setup(&mut self) -> Setup {
        self.cycle.release();
        // A re-planned set-up not taken yet is superseded by this one.
        lock(&self.shared.handback).setup = None;
        let mut setup = self.cycle.newest_setup().clone();
        setup.epoch = self.shared.next_epoch();
        setup
    }

    fn install(&mut self, setup: Setup) {
        self.post(setup.clone(), false);
        self.cycle.stage(setup);
        self.publish_state();
    }

    /// As [`Controller::set_goal`], planned from the current command state; takes effect with
    /// the next plan.
    ///
    /// # Errors
    /// As [`Controller::set_goal`].
    pub fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<(), Failure> {
        let reference =
            Controller::plan_goal(&self.planner, &self.cycle.state(), goal, t_start, duration).map_err(Failure::Ocp)?;
        let mut setup = self.next_setup();
        setup.reference = reference;
        self.install(setup);
        Ok(())
    }

    /// As [`Controller::set_obstacles`]; takes effect with the next plan.
    ///
    /// # Errors
    /// As [`Controller::set_obstacles`].
    pub fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<(), Failure> {
        // Re-sent obstacles within the tolerance are the same set-up: the plans in flight stay
        // adoptable (a camera-fed cell re-sends them every cycle).
        if self
            .cycle
            .newest_setup()
            .same_obstacles(t, spheres, self.obstacle_tolerance, self.horizon)
        {
            return Ok(());
        }
        let mut setup = self.next_setup();
        setup.set_obstacles(self.slots, t, spheres).map_err(Failure::Ocp)?;
        self.install(setup);
        Ok(())
    }

    /// As [`Controller::set_height_band`]; takes effect with the next plan.
    ///
    /// # Errors
    /// As [`Controller::set_height_band`].
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<(), Failure> {
        let mut setup = self.next_setup();
        setup
            .set_height_band(z_min, z_max, self.band_rows)
            .map_err(Failure::Ocp)?;
        self.install(setup);
        Ok(())
    }

    /// The last command.
    pub fn command(&self) -> Vector6<f64> {
        self.cycle.state().q
    }

    /// The reference of the newest set-up: the goal's (from `set_goal` on, before its first plan
    /// is adopted), or its re-plan from rest after a miss.
    pub fn reference(&self) -> &crate::Reference {
        &self.cycle.newest_setup().reference
    }

    /// The start time of the plan being followed (`None` before the first).
    pub fn plan_start(&self) -> Option<f64> {
        let plan = self.cycle.plan();
        (plan.id() != 0).then(|| plan.t0())
    }

    /// How far ahead of the command state it reads the solver thread starts a moving arm's plan,
    /// s: a solve at its deadline, rounded up to the cycle, plus a cycle (module docs). A plan
    /// that starts at `t0` was solved from the state of about `t0 - solve_lead`.
    pub fn solve_lead(&self) -> f64 {
        self.solve_lead
    }

    /// How far the plans reach beyond the last command, s: the followed plan, the queued one,
    /// and the latest published one when `step()` will queue it. The arm can go on that long
    /// without a new plan. Lock-free.
    pub fn lead(&mut self) -> f64 {
        let state = self.cycle.state();
        let mut end = if state.covered && state.plan != 0 {
            self.cycle.plan().end()
        } else {
            f64::NEG_INFINITY
        };
        let queued = self.cycle.queued().map(|q| (q.id(), q.end()));
        if let Some((_, e)) = queued {
            end = end.max(e);
        }
        let seen = self.cycle.seen();
        let published = self.plans.read();
        let chained = queued.is_some_and(|(id, _)| published.from() == id);
        if published.id() > seen && (self.cycle.adoptable(published) || chained) {
            end = end.max(published.end());
        }
        (end - state.t).max(0.0)
    }

    /// Test hook: the solver thread sleeps `seconds` before its next solve (a stalled solver;
    /// feature `fault-injection`).
    #[cfg(feature = "fault-injection")]
    #[doc(hidden)]
    pub fn stall_next_solve(&self, seconds: f64) {
        self.shared.stall_us.store((seconds * 1e6) as u64, Ordering::Release);
    }

    /// One robot cycle at `t`; `q_measured = None` skips the deviation check (an invalid
    /// measurement). Never waits or allocates (one `try_lock` when a re-planned set-up is
    /// offered).
    ///
    /// # Errors
    /// As [`CycleController::step`] (a time before the last step); nothing changes.
    pub fn step(&mut self, t: f64, q_measured: Option<&Vector6<f64>>) -> Result<(Vector6<f64>, StepInfo, Miss), Error> {
        let q = q_measured.copied().unwrap_or_else(|| self.cycle.state().q);
        // Refuse a bad call before anything changes.
        self.cycle.check(t, &q)?;
        let faulted = self.shared.faulted.load(Ordering::Acquire);
        let (q, mut info) = if faulted {
            // No plan from a faulted thread is trusted: stop now.
            self.cycle.abandon();
            self.cycle.step(t, &q, None)?
        } else {
            let plan = self.plans.read();
            let newest = self.cycle.newest_setup().epoch;
            if plan.id() > self.cycle.seen()
                && plan.epoch() > newest
                && let Ok(mut handback) = self.shared.handback.try_lock()
                && handback.based_on == newest
                && handback.setup.as_ref().is_some_and(|s| s.epoch == plan.epoch())
            {
                // The solver thread re-planned the goal from rest: stage its set-up (what was
                // staged goes back into the slot, to be dropped off this thread).
                self.cycle.swap_staged(&mut handback.setup);
            }
            self.cycle.step(t, &q, Some(plan))?
        };
        self.publish_state();
        let miss = if faulted {
            Miss::Faulted
        } else if info.flags & flags::STOPPING != 0 {
            Miss::Stopping
        } else {
            Miss::None
        };
        if miss != Miss::None {
            info.flags |= flags::STOPPING | flags::FALLBACK;
        }
        Ok((q, info, miss))
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(thread) = self.thread.take() {
            // A panic on the thread was already caught and reported; nothing is left to do.
            let _ = thread.join();
        }
    }
}

/// The solver thread.
struct Worker<O: HorizonOcp, S: OcpSolver<O>> {
    controller: Nmpc<O, S>,
    /// Re-plans the goal from the rest state after a miss.
    planner: Planner,
    shared: Arc<Shared>,
    states: Output<StepSnapshot>,
    plans: Input<Plan>,
    /// The latest solve's result (its solution is the latest solved one).
    work: Plan,
    /// The latest solved plans, to predict from the one `step()` follows or has queued.
    history: [Plan; HISTORY],
    next_slot: usize,
    /// The published plan `step()` has not decided on yet.
    undecided: Option<u64>,
    /// A set-up arrived (or a plan was refused) that no plan was published for yet.
    dirty: bool,
    /// No plan was made since the last reset.
    fresh: bool,
    /// Wall time of the last solve from rest, s.
    rest_solve: f64,
    started: bool,
    lead: f64,
    control_horizon: f64,
    cycle: f64,
    /// The cycle half's limit envelope, run ahead on the followed plan to predict a start.
    ahead: LimitEnvelope,
}

impl<O: HorizonOcp, S: OcpSolver<O>> Worker<O, S> {
    fn run(mut self) {
        while !self.shared.stop.load(Ordering::Acquire) {
            match catch_unwind(AssertUnwindSafe(|| self.turn())) {
                Ok(true) => {}
                Ok(false) => std::thread::sleep(IDLE),
                Err(_) => {
                    self.shared.faulted.store(true, Ordering::Release);
                    std::thread::sleep(IDLE);
                }
            }
        }
    }

    fn take_order(&mut self) {
        let Some(order) = lock(&self.shared.mailbox).take() else {
            return;
        };
        if order.reset {
            self.controller.forget();
            for p in &mut self.history {
                *p = self.controller.empty_plan();
            }
            self.undecided = None;
            self.fresh = true;
            self.shared.faulted.store(false, Ordering::Release);
        }
        self.controller.install(order.setup);
        self.started = true;
        self.dirty = true;
    }

    fn solved(&self, id: u64) -> Option<&Plan> {
        self.history.iter().find(|p| p.id() == id && id != 0)
    }

    /// The first time on the command grid of `now` at or after `t`.
    fn on_grid(&self, now: f64, t: f64) -> f64 {
        now + ((t - now) / self.cycle - 1e-6).ceil().max(0.0) * self.cycle
    }

    /// The start of the next solve (where the arm will be at `t0`) and its budget: a solve from
    /// rest runs to the end. `None`: nothing to do now.
    fn next_start(&mut self) -> Option<(CommandState, Budget)> {
        let snap = *self.states.read();
        let s = snap.state;
        // The fate of the undecided plan.
        let mut chain = None;
        if let Some(id) = self.undecided {
            if s.plan == id {
                self.undecided = None;
            } else if snap.queued == id {
                chain = Some(id);
            } else if snap.seen >= id {
                // Refused: solve again at once.
                self.undecided = None;
                self.dirty = true;
            } else {
                // step() has not read it yet: it will within a cycle.
                return None;
            }
        }
        let (base, earliest) = match chain {
            // It is queued: chain a new set-up onto it; else it is the next plan.
            Some(id) if self.dirty => (self.solved(id)?, s.t + self.lead),
            Some(_) => return None,
            None if s.covered && s.plan != 0 => {
                let base = self.solved(s.plan)?;
                let due = base.t0() + self.control_horizon;
                if !self.dirty && s.t + self.lead < due - 0.5 * self.cycle {
                    return None;
                }
                (
                    base,
                    if self.dirty {
                        s.t + self.lead
                    } else {
                        due.max(s.t + self.lead)
                    },
                )
            }
            // At rest and not following a plan (after a reset or a miss): solve from rest; the
            // arm holds still until the plan's start, a lead ahead so that it is adopted at its
            // start, except right after a reset, whose caller waits for this plan.
            None if s.is_at_rest() => {
                // This solve runs to the end: start the plan when the last one from rest ended,
                // so that it arrives with its whole horizon ahead (a late plan would leave the
                // next solve too little of it).
                let lead = self.lead.max(self.on_grid(0.0, 1.25 * self.rest_solve + self.cycle));
                let t0 = if self.fresh { s.t } else { s.t + lead };
                let start = CommandState { t: t0, ..s };
                if !self.fresh {
                    self.replan_from_rest(&start, snap.newest);
                }
                return Some((start, Budget::ToTheEnd));
            }
            // Stopping after a miss: wait for the rest state.
            None => return None,
        };
        // The base plan must cover the start: a late start is better than none (the plan is
        // adopted on arrival, spliced by the envelope), no start is a miss.
        let mut t0 = self.on_grid(s.t, earliest.max(base.t0()));
        if t0 > base.end() {
            t0 = self.on_grid(s.t, base.end() - self.cycle);
        }
        if t0 <= s.t {
            return None;
        }
        let base_id = base.id();
        let base = self.history.iter().find(|p| p.id() == base_id)?;
        predict_through(&mut self.ahead, base, &s, t0, self.cycle).map(|start| (start, Budget::Deadline))
    }

    /// After a miss the arm rests off the goal's time-indexed reference: plan the goal again from
    /// the rest state ([`Setup::replanned_from_rest`]) and hand the new set-up to `step()`.
    /// `newest` is the newest set-up on the step side: the new one replaces it (a re-plan `step()`
    /// has not taken is made again from that one).
    fn replan_from_rest(&mut self, start: &CommandState, newest: u64) {
        let setup = self.controller.setup();
        let Some(reference) = setup.replanned_from_rest(&self.planner, start) else {
            return;
        };
        let mut new = setup.clone();
        new.reference = reference;
        new.epoch = self.shared.next_epoch();
        let copy = new.clone();
        // The reference now starts at the arm: the reference is the better guess.
        self.controller.install_replanned(new);
        // What was in the slot (an older hand-back, or a set-up `step()` swapped out) is dropped
        // here, on the solver thread.
        *lock(&self.shared.handback) = Handback {
            setup: Some(copy),
            based_on: newest,
        };
    }

    /// One unit of work; false when there was nothing to do.
    fn turn(&mut self) -> bool {
        self.take_order();
        if !self.started || self.shared.faulted.load(Ordering::Acquire) {
            return false;
        }
        let Some((start, budget)) = self.next_start() else {
            return false;
        };
        #[cfg(feature = "fault-injection")]
        {
            let stall = self.shared.stall_us.swap(0, Ordering::AcqRel);
            if stall > 0 {
                std::thread::sleep(Duration::from_micros(stall));
            }
        }
        let (solved, _) = self.controller.solve_from(&start, &mut self.work, budget);
        if budget == Budget::ToTheEnd {
            self.rest_solve = self.work.report().map_or(0.0, |r| r.seconds);
        }
        if solved {
            self.history[self.next_slot].copy_from(&self.work);
            self.next_slot = (self.next_slot + 1) % HISTORY;
            self.undecided = Some(self.work.id());
            self.dirty = false;
            self.fresh = false;
        }
        // A failed solve publishes its report with the last solved plan, which step() has
        // already decided on (no plan is undecided when a solve starts, or it is queued).
        self.plans.input_buffer_mut().copy_from(&self.work);
        self.plans.publish();
        // The preparation of the next solve (a real-time iteration's), after the feedback is
        // published: from this plan at its control horizon, where the next solve starts when
        // `step()` follows it.
        if solved && let Some(next) = self.work.predict(&start, start.t + self.control_horizon) {
            self.controller.prepare_from(&next);
        }
        true
    }
}

/// The start at `t0` of a solve from the command state `now` following `base`: where the cycle
/// half will command the arm at `t0` if no other plan arrives before. The plan's own state there
/// ([`Plan::predict`]), with the planned joints replaced by the limit envelope `ahead` run from
/// `now` on the plan to `t0` as the cycle half runs it (their limits are per joint, so the arm
/// joints' run does not depend on the wrist's). Where the envelope cannot follow the plan, the
/// plan's state is not where the arm will be, in velocity and acceleration too, and every plan
/// started from the wrong state: the envelope spliced each one, departed again, and the arm
/// never settled (measured: the paper's motion next to a sphere, 0.10–0.23 m off the goal from
/// 2 s to 4 s, `q_3` on the mirrored elbow branch; with the envelope run ahead, 1.6e-7 m at
/// 3.6 s; `tests/sqp.rs`, `background_mode_reaches_the_goal_next_to_the_sphere`). It needs the
/// state `now` to follow `base`; else the plan's own state.
fn predict_through(
    ahead: &mut LimitEnvelope,
    base: &Plan,
    now: &CommandState,
    t0: f64,
    cycle: f64,
) -> Option<CommandState> {
    let mut start = base.predict(now, t0)?;
    if now.plan != base.id() {
        return Some(start);
    }
    ahead.set_state(&now.q, &now.v, &now.a);
    let mut t = now.t;
    while t + 0.5 * cycle < t0 {
        t += cycle;
        let (q, v, a) = base.joints_at(t)?;
        ahead.step_with_acceleration(&q, &v, &a);
    }
    let joints = base.wrist.planned_joints();
    let (q, v, a) = (ahead.position(), ahead.velocity(), ahead.acceleration());
    for i in 0..joints {
        start.q[i] = q[i];
        start.v[i] = v[i];
        start.a[i] = a[i];
    }
    Some(start)
}
