//! Background execution: the [`Controller`] runs on its own solver thread, ahead of the robot,
//! and `step()` only takes the next command from a lock-free ring.
//!
//! The Rust controller's commands do not depend on the measurement: each OCP starts from the
//! *command* state (see `nmpc_ocp::nmpc`), and the measurement only raises
//! [`flags::DEVIATION`]. So the solver thread can run the unchanged controller a fixed
//! *look-ahead* in front of the robot: it steps it at the robot's grid times `t0 + k cycle` with
//! its own last command as the measurement, and pushes every command, with its report, into a
//! single-producer single-consumer [`ring`](crate::ring). It keeps the ring filled to
//! `lead_cycles`, which covers one solve at its deadline, then sleeps. No control logic is
//! duplicated here; the controller is the same code as in synchronous mode, and produces the same
//! stream.
//!
//! `step(t)` takes the command the thread computed for `t`, passes it through a second
//! [`LimitEnvelope`] of its own (which lets a limit-respecting stream through bit for bit), checks
//! the measurement for [`flags::DEVIATION`], and returns. It never locks, waits or allocates.
//!
//! **A miss** (no command for `t`: the thread fell behind, or the caller's clock left the grid)
//! stops the arm through the step-side envelope, with limited jerk ([`flags::STOPPING`], status
//! DEGRADED). The stream is then broken, so the stop is carried through to rest even if commands
//! arrive again; at rest, the solver thread is re-synchronised there (a `reset` at the current
//! position, which drops the goal), and commands flow again. The cell must send the goal again.
//!
//! Set-up calls (`reset`, `set_goal`, `set_obstacles`, `set_height_band`) are handed to the
//! thread through a mutex-guarded mailbox and wait for its answer: up to one solve. New goals and
//! obstacles reach the commands one look-ahead later than in synchronous mode; a goal whose start
//! time is already inside the look-ahead starts at its end.

use crate::ring::{self, Consumer, Producer};
use nalgebra::{Isometry3, Vector3, Vector6};
use nmpc_ocp::envelope::LimitEnvelope;
use nmpc_ocp::{Controller, Error, StepInfo, flags};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Difference between the thread's and the emitted command above which [`flags::LIMITED`] is
/// raised, rad: the same threshold as the controller's own.
const LIMITED_REPORT: f64 = 1e-4;
/// Sleep of the idle solver thread, s.
const IDLE: Duration = Duration::from_micros(500);
/// Solve budget assumed for the look-ahead when the configuration has no deadline, s.
const UNBOUNDED_BUDGET: f64 = 0.1;
/// How long a set-up call waits for the solver thread before giving up.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(30);
/// How long `reset` waits for the look-ahead to fill.
const PRIME_TIMEOUT: Duration = Duration::from_secs(5);

/// One command computed by the solver thread.
#[derive(Debug, Clone, Copy)]
struct Slot {
    epoch: u64,
    /// The step time: the command is for `t + cycle`.
    t: f64,
    q: Vector6<f64>,
    v: Vector6<f64>,
    a: Vector6<f64>,
    info: StepInfo,
}

const EMPTY_INFO: StepInfo = StepInfo {
    solved: false,
    solve_seconds: 0.0,
    iterations: 0,
    status: None,
    solver_status: 0,
    min_clearance: f64::INFINITY,
    position_error: 0.0,
    orientation_error: 0.0,
    flags: 0,
};

enum Request {
    Reset {
        t: f64,
        q: Vector6<f64>,
    },
    Goal {
        goal: Isometry3<f64>,
        t_start: f64,
        duration: Option<f64>,
    },
    Obstacles {
        t: f64,
        spheres: Vec<(Vector3<f64>, Vector3<f64>, f64)>,
    },
    Band {
        z_min: f64,
        z_max: f64,
    },
}

/// Why a set-up call failed.
#[derive(Debug)]
pub enum Failure {
    /// The controller refused it.
    Ocp(Error),
    /// The solver thread panicked while applying it, or does not answer.
    Internal(&'static str),
}

#[derive(Default)]
struct Mailbox {
    request: Option<Request>,
    reply: Option<Result<u64, Failure>>,
}

struct Shared {
    mailbox: Mutex<Mailbox>,
    answered: Condvar,
    stop: AtomicBool,
    /// Set by `step` (at rest after a miss) with `resync_state = [t, q]`; taken by the thread.
    resync: AtomicBool,
    resync_state: [AtomicU64; 7],
    /// The solver thread caught a panic outside a request; cleared by a reset.
    faulted: AtomicBool,
}

fn lock(m: &Mutex<Mailbox>) -> MutexGuard<'_, Mailbox> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The step side of a background controller.
pub struct Background {
    shared: Arc<Shared>,
    consumer: Consumer<Slot>,
    thread: Option<JoinHandle<()>>,
    envelope: LimitEnvelope,
    cycle: f64,
    deviation_tolerance: f64,
    lead_cycles: usize,
    epoch: u64,
    /// A miss broke the stream: stop to rest, then re-synchronise.
    diverged: bool,
    resync_pending: bool,
    last_info: StepInfo,
    /// Time of the last step (or reset).
    last_time: f64,
}

/// What one background step did, beyond the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Miss {
    /// The command came from the solver thread.
    None,
    /// No command for this cycle: the arm is being stopped.
    Stopping,
    /// The solver thread caught a panic; the arm is being stopped until a reset.
    Faulted,
}

impl Background {
    /// Moves `controller` onto a new solver thread. It does not produce commands until the
    /// first [`reset`](Self::reset).
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] when the step-side envelope cannot be built (it can, whenever
    /// the controller could).
    pub fn new(controller: Controller) -> Result<Self, Error> {
        let settings = controller.settings().clone();
        let cycle = settings.cycle;
        let budget = if settings.solve_deadline.is_finite() {
            settings.solve_deadline
        } else {
            UNBOUNDED_BUDGET
        };
        // One solve at its deadline, plus a cycle of iteration overshoot and the idle sleep.
        let lead_cycles = ((budget + IDLE.as_secs_f64()) / cycle).ceil() as usize + 2;
        let envelope = LimitEnvelope::new(controller.robot().limits(), cycle).map_err(|e| Error::InvalidSettings {
            field: "controller.cycle",
            problem: e.to_string(),
        })?;
        let empty = Slot {
            epoch: 0,
            t: f64::NEG_INFINITY,
            q: Vector6::zeros(),
            v: Vector6::zeros(),
            a: Vector6::zeros(),
            info: EMPTY_INFO,
        };
        let (producer, consumer) = ring::channel(2 * lead_cycles, empty);
        let shared = Arc::new(Shared {
            mailbox: Mutex::new(Mailbox::default()),
            answered: Condvar::new(),
            stop: AtomicBool::new(false),
            resync: AtomicBool::new(false),
            resync_state: Default::default(),
            faulted: AtomicBool::new(false),
        });
        let worker = Worker {
            history: [controller.command(); 2],
            controller,
            producer,
            shared: shared.clone(),
            epoch: 0,
            t0: 0.0,
            k: 0,
            started: false,
            cycle,
            lead_cycles,
        };
        let thread = std::thread::Builder::new()
            .name("nmpc-solver".into())
            .spawn(move || worker.run())
            .map_err(|e| Error::Config(format!("cannot start the solver thread: {e}")))?;
        Ok(Self {
            shared,
            consumer,
            thread: Some(thread),
            envelope,
            cycle,
            deviation_tolerance: settings.deviation_tolerance,
            lead_cycles,
            epoch: 0,
            diverged: false,
            resync_pending: false,
            last_info: EMPTY_INFO,
            last_time: f64::NEG_INFINITY,
        })
    }

    fn request(&mut self, request: Request) -> Result<u64, Failure> {
        let mut mailbox = lock(&self.shared.mailbox);
        mailbox.reply = None;
        mailbox.request = Some(request);
        let start = Instant::now();
        loop {
            if let Some(reply) = mailbox.reply.take() {
                return reply;
            }
            if start.elapsed() > ANSWER_TIMEOUT || self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                mailbox.request = None;
                return Err(Failure::Internal("the solver thread does not answer"));
            }
            mailbox = self
                .shared
                .answered
                .wait_timeout(mailbox, Duration::from_millis(50))
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// At rest at `q` at time `t`; waits until the look-ahead is filled (at most a few seconds).
    ///
    /// # Errors
    /// As [`Controller::reset`]; [`Failure::Internal`] when the thread does not answer.
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<(), Failure> {
        self.shared.resync.store(false, Ordering::Release);
        self.epoch = self.request(Request::Reset { t, q: *q })?;
        self.envelope.reset(q);
        self.diverged = false;
        self.resync_pending = false;
        self.last_info = EMPTY_INFO;
        self.last_time = t;
        let start = Instant::now();
        loop {
            while self.consumer.front().is_some_and(|s| s.epoch < self.epoch) {
                self.consumer.advance();
            }
            if self.consumer.filled() >= self.lead_cycles || start.elapsed() > PRIME_TIMEOUT {
                return Ok(());
            }
            std::thread::sleep(IDLE);
        }
    }

    /// As [`Controller::set_goal`], applied at the solver thread's time.
    ///
    /// # Errors
    /// As [`Controller::set_goal`].
    pub fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<(), Failure> {
        self.request(Request::Goal {
            goal: *goal,
            t_start,
            duration,
        })
        .map(drop)
    }

    /// As [`Controller::set_obstacles`].
    ///
    /// # Errors
    /// As [`Controller::set_obstacles`].
    pub fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<(), Failure> {
        self.request(Request::Obstacles {
            t,
            spheres: spheres.to_vec(),
        })
        .map(drop)
    }

    /// As [`Controller::set_height_band`].
    ///
    /// # Errors
    /// As [`Controller::set_height_band`].
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<(), Failure> {
        self.request(Request::Band { z_min, z_max }).map(drop)
    }

    /// The last command.
    pub fn command(&self) -> Vector6<f64> {
        self.envelope.position()
    }

    /// Commands buffered ahead of the robot, s.
    pub fn lead(&self) -> f64 {
        self.consumer.filled() as f64 * self.cycle
    }

    /// One robot cycle at `t`; `q_measured = None` skips the deviation check (an invalid
    /// measurement). Never blocks, never allocates.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] (field `t`) for a time before the last step; nothing changes.
    pub fn step(&mut self, t: f64, q_measured: Option<&Vector6<f64>>) -> Result<(Vector6<f64>, StepInfo, Miss), Error> {
        if t < self.last_time {
            return Err(Error::InvalidSettings {
                field: "t",
                problem: String::new(),
            });
        }
        self.last_time = t;
        let h = self.cycle;
        let mut deviation = 0;
        if let Some(q) = q_measured
            && (q - self.envelope.position()).amax() > self.deviation_tolerance
        {
            deviation = flags::DEVIATION;
        }
        let slot = self.take(t);
        let faulted = self.shared.faulted.load(Ordering::Acquire);
        let (q, mut info, miss) = match slot {
            Some(s) if !self.diverged && !faulted => {
                let step = self.envelope.step_with_acceleration(&s.q, &s.v, &s.a);
                let mut info = s.info;
                if (step.q - s.q).amax() > LIMITED_REPORT {
                    info.flags |= flags::LIMITED;
                }
                self.last_info = info;
                (step.q, info, Miss::None)
            }
            _ => {
                self.diverged = true;
                let step = self.envelope.stop();
                if !faulted && !self.resync_pending && self.envelope.is_at_rest() {
                    self.post_resync(t + h);
                }
                let info = StepInfo {
                    solved: false,
                    flags: flags::STOPPING | flags::FALLBACK,
                    ..self.last_info
                };
                (step.q, info, if faulted { Miss::Faulted } else { Miss::Stopping })
            }
        };
        info.flags |= deviation;
        Ok((q, info, miss))
    }

    /// The command the thread computed for `t`, dropping older ones.
    fn take(&mut self, t: f64) -> Option<Slot> {
        let h = self.cycle;
        while let Some(s) = self.consumer.front() {
            if s.epoch > self.epoch && self.resync_pending {
                // The thread has re-synchronised at the position the arm came to rest at.
                self.epoch = s.epoch;
                self.resync_pending = false;
                self.diverged = false;
            }
            if s.epoch != self.epoch || s.t < t - 0.5 * h {
                self.consumer.advance();
                continue;
            }
            if s.t > t + 0.5 * h {
                return None;
            }
            self.consumer.advance();
            return Some(s);
        }
        None
    }

    fn post_resync(&mut self, t: f64) {
        let q = self.envelope.position();
        let state = &self.shared.resync_state;
        state[0].store(t.to_bits(), Ordering::Relaxed);
        for i in 0..6 {
            state[i + 1].store(q[i].to_bits(), Ordering::Relaxed);
        }
        self.shared.resync.store(true, Ordering::Release);
        self.resync_pending = true;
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
    producer: Producer<Slot>,
    shared: Arc<Shared>,
    epoch: u64,
    t0: f64,
    k: u64,
    started: bool,
    cycle: f64,
    lead_cycles: usize,
    /// The last two commands, newest first (for the feed-forward velocity and acceleration).
    history: [Vector6<f64>; 2],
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

    fn time(&self) -> f64 {
        self.t0 + self.k as f64 * self.cycle
    }

    /// One unit of work; false when there was nothing to do.
    fn turn(&mut self) -> bool {
        let request = lock(&self.shared.mailbox).request.take();
        if let Some(request) = request {
            let reply = match catch_unwind(AssertUnwindSafe(|| self.apply(request))) {
                Ok(reply) => reply.map_err(Failure::Ocp),
                Err(_) => Err(Failure::Internal("the solver thread panicked")),
            };
            lock(&self.shared.mailbox).reply = Some(reply);
            self.shared.answered.notify_all();
            return true;
        }
        if self.shared.resync.swap(false, Ordering::AcqRel) {
            let state = &self.shared.resync_state;
            let t = f64::from_bits(state[0].load(Ordering::Relaxed));
            let q = Vector6::from_fn(|i, _| f64::from_bits(state[i + 1].load(Ordering::Relaxed)));
            if self.restart(t, &q).is_err() {
                self.shared.faulted.store(true, Ordering::Release);
            }
            return true;
        }
        if !self.started || self.shared.faulted.load(Ordering::Acquire) || self.producer.filled() >= self.lead_cycles {
            return false;
        }
        let t = self.time();
        match self.controller.step(t, &self.history[0]) {
            Ok((q, info)) => {
                let h = self.cycle;
                let v = (q - self.history[0]) / h;
                let a = (v - (self.history[0] - self.history[1]) / h) / h;
                self.history = [q, self.history[0]];
                let pushed = self.producer.push(Slot {
                    epoch: self.epoch,
                    t,
                    q,
                    v,
                    a,
                    info,
                });
                debug_assert!(pushed, "the ring holds twice the look-ahead");
                self.k += 1;
            }
            // Only a time before the last step or NaN, which the grid cannot produce.
            Err(_) => self.shared.faulted.store(true, Ordering::Release),
        }
        true
    }

    fn restart(&mut self, t: f64, q: &Vector6<f64>) -> Result<u64, Error> {
        self.controller.reset(t, q)?;
        self.epoch += 1;
        self.t0 = t;
        self.k = 0;
        self.history = [*q; 2];
        self.started = true;
        self.shared.faulted.store(false, Ordering::Release);
        Ok(self.epoch)
    }

    fn apply(&mut self, request: Request) -> Result<u64, Error> {
        match request {
            Request::Reset { t, q } => self.restart(t, &q),
            Request::Goal {
                goal,
                t_start,
                duration,
            } => {
                let t_start = if self.started {
                    t_start.max(self.time())
                } else {
                    t_start
                };
                self.controller.set_goal(&goal, t_start, duration).map(|()| self.epoch)
            }
            Request::Obstacles { t, spheres } => self.controller.set_obstacles(t, &spheres).map(|()| self.epoch),
            Request::Band { z_min, z_max } => self.controller.set_height_band(z_min, z_max).map(|()| self.epoch),
        }
    }
}
