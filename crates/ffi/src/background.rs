//! Background execution: the solve half of the controller runs on a solver thread, the cycle
//! half ([`CycleController`]) in `step()`.
//!
//! Both halves are the same code as in synchronous mode ([`nmpc_ocp::Controller::step`] is
//! "solve when due, then the cycle half"); this module only moves data between the two threads,
//! through two lock-free latest-value snapshots ([`triple_buffer`]):
//!
//! * `step()` publishes its [`CommandState`] after every call;
//! * the solver thread reads the latest state at `t_s`, predicts the command state at
//!   `t0 = max(t_s + lead, t0_followed + control_horizon)` by evaluating the plan `step()` follows
//!   (`lead` covers one solve at its deadline, rounded up to the cycle, plus a cycle), solves
//!   from it, and publishes the [`Plan`]. It waits until that plan is adopted, then repeats, so
//!   that plans come every control horizon as in synchronous mode. A new set-up does not wait:
//!   it is solved for at once, from the plan being followed.
//! * `step()` adopts a published plan when the next command time has reached its `t0`, it was
//!   predicted from the plan being followed and it is for the current or the staged set-up
//!   ([`CycleController`]'s hand-over rule).
//!
//! `step()` never locks, waits or allocates: it reads one snapshot, runs the cycle half, writes
//! the other snapshot.
//!
//! **A miss** (the followed plan's fine horizon runs out: the solver thread stalled or failed
//! repeatedly) stops the arm through the envelope with limited jerk ([`flags::STOPPING`] |
//! [`flags::FALLBACK`], status DEGRADED). The set-up is kept: once the arm is at rest, the solver
//! thread solves from the actual rest state, `step()` adopts that plan, and the motion resumes
//! towards the goal (the reference is time-indexed; the OCP catches up within the limits).
//!
//! Set-up calls (`set_goal`, `set_obstacles`, `set_height_band`) run on the caller's thread and
//! do not wait for the solver thread: they build the new [`Setup`] (the goal is planned here, from
//! the current command state), stage it on the step side and post a copy to the solver thread
//! through a mutex-guarded mailbox (a lock that `step()` never takes). The step side keeps the
//! previous set-up until it adopts the first plan of the new epoch; anything replaced is dropped
//! inside a later set-up call, never inside `step()`. `reset` waits (up to 5 s) for the first plan.

use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_ocp::{CommandState, Controller, CycleController, Error, Plan, Setup, StepInfo, flags};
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
/// Plans the solver thread keeps to predict from (the followed one is among the last three).
const HISTORY: usize = 3;

/// A set-up for the solver thread.
struct Order {
    setup: Setup,
    /// Forget the warm start and the plan history (a reset).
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

struct Shared {
    mailbox: Mutex<Option<Order>>,
    stop: AtomicBool,
    /// The solver thread caught a panic; cleared by a reset.
    faulted: AtomicBool,
    /// Test hook: the solver thread sleeps this long (µs) before its next solve.
    stall_us: AtomicU64,
}

fn lock(m: &Mutex<Option<Order>>) -> MutexGuard<'_, Option<Order>> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The step side of a background controller.
pub struct Background {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    cycle: CycleController,
    planner: Planner,
    states: Input<CommandState>,
    plans: Output<Plan>,
    slots: usize,
    band_rows: bool,
}

/// What one background step did, beyond the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Miss {
    /// The command came from a plan.
    None,
    /// No plan covers this cycle: the arm is being stopped.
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
    pub fn new(controller: Controller) -> Result<Self, Error> {
        let settings = controller.settings().clone();
        let robot = controller.robot().clone();
        let q = controller.command();
        let cycle = CycleController::new(robot.clone(), settings.clone(), &q)?;
        let planner = Planner::new(robot, settings.planner)?;
        let (states, state_out) = triple_buffer(&CommandState {
            t: f64::NEG_INFINITY,
            ..CommandState::rest(0.0, &q)
        });
        let empty = Plan::new(&settings);
        let (plans_in, plans) = triple_buffer(&empty);
        let shared = Arc::new(Shared {
            mailbox: Mutex::new(None),
            stop: AtomicBool::new(false),
            faulted: AtomicBool::new(false),
            stall_us: AtomicU64::new(0),
        });
        let fine = settings.ocp.dt * settings.ocp.intervals as f64;
        let budget = settings.solve_deadline.min(0.5 * fine);
        let worker = Worker {
            lead: ((budget / settings.cycle).ceil() + 1.0) * settings.cycle,
            control_horizon: settings.control_horizon,
            cycle: settings.cycle,
            controller,
            shared: shared.clone(),
            states: state_out,
            plans: plans_in,
            history: std::array::from_fn(|_| empty.clone()),
            next_slot: 0,
            work: empty,
            pending: None,
            dirty: false,
            fresh: false,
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
            band_rows: settings.ocp.height_band,
        })
    }

    fn post(&mut self, setup: Setup, reset: bool) {
        // A set-up the thread has not taken yet is replaced (and dropped here).
        *lock(&self.shared.mailbox) = Some(Order { setup, reset });
    }

    /// At rest at `q` at time `t`; waits until the solver thread has made the first plan, or
    /// failed to (at most 5 s; `step()` holds the arm still until a plan comes).
    ///
    /// # Errors
    /// As [`CycleController::reset`].
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<(), Failure> {
        self.cycle.reset(t, q).map_err(Failure::Ocp)?;
        self.cycle.release();
        self.shared.faulted.store(false, Ordering::Release);
        self.states.write(self.cycle.state());
        let epoch = self.cycle.setup().epoch;
        self.post(self.cycle.setup().clone(), true);
        let seq = self.plans.read().report_seq();
        let start = Instant::now();
        while start.elapsed() < PRIME_TIMEOUT {
            let plan = self.plans.read();
            // The first plan, or the second solve reported since the call failed (the first
            // may have been running when the reset came): step() holds the arm still until a
            // plan comes.
            if (plan.epoch() == epoch && plan.id() != 0) || plan.report_seq() > seq + 1 {
                break;
            }
            if self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                return Err(Failure::Internal("the solver thread does not answer"));
            }
            std::thread::sleep(IDLE);
        }
        Ok(())
    }

    /// A copy of the newest set-up with the next epoch, the replaced one dropped.
    fn next_setup(&mut self) -> Setup {
        self.cycle.release();
        let mut setup = self.cycle.newest_setup().clone();
        setup.epoch += 1;
        setup
    }

    fn install(&mut self, setup: Setup) {
        self.post(setup.clone(), false);
        self.cycle.stage(setup);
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

    /// How far the plans reach beyond the last command, s: the followed plan, or the latest
    /// published one when `step()` will adopt it. The arm can go on that long without a new
    /// plan.
    pub fn lead(&mut self) -> f64 {
        let followed = self.cycle.plan();
        let mut end = if followed.id() == 0 || self.cycle.state().plan == 0 {
            f64::NEG_INFINITY
        } else {
            followed.end()
        };
        let queued = self.cycle.queued().map(|q| (q.id(), q.end()));
        if let Some((_, e)) = queued {
            end = end.max(e);
        }
        let published = self.plans.read();
        let successor = queued.is_some_and(|(id, _)| published.from() == id && published.id() != id);
        if self.cycle.adoptable(published) || successor {
            end = end.max(published.end());
        }
        (end - self.cycle.state().t).max(0.0)
    }

    /// Test hook: the solver thread sleeps `seconds` before its next solve (a stalled solver).
    #[doc(hidden)]
    pub fn stall_next_solve(&self, seconds: f64) {
        self.shared.stall_us.store((seconds * 1e6) as u64, Ordering::Release);
    }

    /// One robot cycle at `t`; `q_measured = None` skips the deviation check (an invalid
    /// measurement). Never locks, waits or allocates.
    ///
    /// # Errors
    /// As [`CycleController::step`] (a time before the last step); nothing changes.
    pub fn step(&mut self, t: f64, q_measured: Option<&Vector6<f64>>) -> Result<(Vector6<f64>, StepInfo, Miss), Error> {
        let q = q_measured.copied().unwrap_or_else(|| self.cycle.state().q);
        let faulted = self.shared.faulted.load(Ordering::Acquire);
        let plan = (!faulted).then(|| self.plans.read());
        let (q, mut info) = self.cycle.step(t, &q, plan)?;
        self.states.write(self.cycle.state());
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
struct Worker {
    controller: Controller,
    shared: Arc<Shared>,
    states: Output<CommandState>,
    plans: Input<Plan>,
    /// The latest solve's result (its solution is the latest adopted one).
    work: Plan,
    /// The latest adopted solutions, to predict from the one `step()` follows.
    history: [Plan; HISTORY],
    next_slot: usize,
    /// The published plan not yet seen followed: its id, and the state time when `step()` must
    /// have adopted it.
    pending: Option<(u64, f64)>,
    /// A set-up arrived that no plan was solved for yet.
    dirty: bool,
    /// No plan was made since the last reset.
    fresh: bool,
    started: bool,
    lead: f64,
    control_horizon: f64,
    cycle: f64,
}

impl Worker {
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

    /// One unit of work; false when there was nothing to do.
    fn turn(&mut self) -> bool {
        if let Some(order) = lock(&self.shared.mailbox).take() {
            if order.reset {
                self.controller.forget();
                for p in &mut self.history {
                    *p = Plan::new(self.controller.settings());
                }
                self.pending = None;
                self.fresh = true;
                self.shared.faulted.store(false, Ordering::Release);
            }
            self.controller.install(order.setup);
            self.started = true;
            self.dirty = true;
        }
        if !self.started || self.shared.faulted.load(Ordering::Acquire) {
            return false;
        }
        let s = *self.states.read();
        if let Some((id, due)) = self.pending
            && (s.plan == id || s.t > due)
        {
            self.pending = None;
        }
        if self.pending.is_some() && !self.dirty {
            return false;
        }
        let (start, due) = if s.covered {
            // A new set-up is chained onto a pending plan that step() has already taken (it
            // adopts it at its start), else onto the plan being followed.
            let chain = match self.pending {
                Some((id, _)) if self.plans.consumed() => id,
                _ => s.plan,
            };
            let Some(base) = self.history.iter().find(|p| p.id() == chain && p.id() != 0) else {
                return false;
            };
            let mut t0 = (s.t + self.lead).max(base.t0());
            if !self.dirty {
                t0 = t0.max(base.t0() + self.control_horizon);
            }
            match base.predict(&s, t0) {
                Some(start) => (start, t0),
                // The followed plan runs out before a solve could finish: a miss is coming.
                None => return false,
            }
        } else if s.is_at_rest() {
            // The arm holds still until the plan's start: a lead ahead, so that it is adopted at
            // its start, except right after a reset, which waits for this plan.
            let t0 = if self.fresh { s.t } else { s.t + self.lead };
            (CommandState { t: t0, ..s }, t0)
        } else {
            // Stopping after a miss: solve from the rest state.
            return false;
        };
        let stall = self.shared.stall_us.swap(0, Ordering::AcqRel);
        if stall > 0 {
            std::thread::sleep(Duration::from_micros(stall));
        }
        let (adopted, _) = self.controller.solve_from(&start, &mut self.work);
        if adopted {
            self.history[self.next_slot].copy_from(&self.work);
            self.next_slot = (self.next_slot + 1) % HISTORY;
            self.pending = Some((self.work.id(), due.max(s.t + self.lead) + 2.0 * self.cycle));
            self.dirty = false;
            self.fresh = false;
        }
        self.plans.input_buffer_mut().copy_from(&self.work);
        self.plans.publish();
        true
    }
}
