//! No process-wide lock in the SQP backend (issue 15): while one thread is stopped inside an
//! IPOPT solve (holding IPOPT's process-wide lock: MUMPS is not thread-safe), two SQP
//! controllers on two other threads run through 2 s of the paper's motion, solving at the same
//! time. The control is an IPOPT controller, which cannot solve then.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::*;
use nmpc_ocp::ipopt::{Nlp, OptionValue, Sizes, SolveReport, Solver};
use nmpc_ocp::{Backend, Nmpc, OcpSettings, OcpSolver, Problem, SolverKind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Solves made by the controllers of this test.
static SOLVES: AtomicUsize = AtomicUsize::new(0);

/// The configured backend, with every solve counted.
struct Counted(Backend<Problem>);

impl OcpSolver<Problem> for Counted {
    fn build(ocp: Problem, settings: &OcpSettings) -> nmpc_ocp::Result<Self> {
        Ok(Self(OcpSolver::build(ocp, settings)?))
    }
    forward_solver!(0, Problem);
    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        SOLVES.fetch_add(1, Ordering::Relaxed);
        self.0.solve(warm, deadline)
    }
}

/// A one-variable NLP, `min (x − 1)²`, whose first objective evaluation signals `inside` and
/// waits for `release`: an IPOPT solve that stops inside its callbacks, holding IPOPT's lock.
struct Blocking {
    inside: Option<mpsc::Sender<()>>,
    release: Option<mpsc::Receiver<()>>,
}

impl Nlp for Blocking {
    fn sizes(&self) -> Sizes {
        Sizes {
            variables: 1,
            constraints: 0,
            jacobian_nonzeros: 0,
            hessian_nonzeros: 1,
        }
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], _: &mut [f64], _: &mut [f64]) {
        x_l[0] = -10.0;
        x_u[0] = 10.0;
    }
    fn objective(&mut self, x: &[f64]) -> f64 {
        if let (Some(inside), Some(release)) = (self.inside.take(), self.release.take()) {
            inside.send(()).unwrap();
            release.recv().unwrap();
        }
        (x[0] - 1.0).powi(2)
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) {
        grad[0] = 2.0 * (x[0] - 1.0);
    }
    fn constraints(&mut self, _: &[f64], _: &mut [f64]) {}
    fn jacobian_structure(&self, _: &mut [i32], _: &mut [i32]) {}
    fn jacobian_values(&mut self, _: &[f64], _: &mut [f64]) {}
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows[0] = 0;
        cols[0] = 0;
    }
    fn hessian_values(&mut self, _: &[f64], sigma: f64, _: &[f64], values: &mut [f64]) {
        values[0] = 2.0 * sigma;
    }
}

/// Runs `steps` cycles of the paper's motion with `solver` on a new thread; true if they ended
/// within `limit` (else the thread finishes later), and the thread, to be joined before the
/// test returns: a thread still inside IPOPT when the process exits races the C++ and Fortran
/// runtimes' teardown (a SIGSEGV after the test had passed, in CI, 2026-12-17 22:24 UTC).
fn closed_loop_ends(solver: SolverKind, steps: usize, limit: Duration) -> (bool, std::thread::JoinHandle<()>) {
    let (done, finished) = mpsc::channel();
    let thread = std::thread::spawn(move || {
        let mut s = deterministic();
        s.ocp.solver = solver;
        let robot = nmpc_kinematics::Robot::staubli_tx2_90();
        let q0 = start_q(&robot, -0.405);
        let mut c = Nmpc::<Problem, Counted>::new(robot, s, &q0).unwrap();
        c.set_goal(&goal_pose(-0.405), T0, Some(DURATION)).unwrap();
        let mut q = q0;
        for i in 0..steps {
            q = c.step(i as f64 * 0.004, &q).unwrap().0;
        }
        done.send(()).ok();
    });
    (finished.recv_timeout(limit).is_ok(), thread)
}

#[test]
fn sqp_controllers_solve_while_another_thread_holds_ipopts_lock() {
    // Thread A: an IPOPT solve, stopped inside its objective (it holds the process-wide lock).
    let (inside_tx, inside) = mpsc::channel();
    let (release, release_rx) = mpsc::channel();
    let blocked = std::thread::spawn(move || {
        let nlp = Blocking {
            inside: Some(inside_tx),
            release: Some(release_rx),
        };
        let mut solver = Solver::new(nlp, &[("print_level", OptionValue::Int(0))]).unwrap();
        solver.solve(None).status
    });
    inside.recv().unwrap();
    // Meanwhile: two SQP controllers on two more threads, each through 2 s of the paper's motion.
    let sqp = [(); 2]
        .map(|()| std::thread::spawn(|| closed_loop_ends(SolverKind::Sqp, 500, Duration::from_secs(60))))
        .map(|t| t.join().unwrap());
    let sqp_solves = SOLVES.load(Ordering::Relaxed);
    // The control: an IPOPT controller cannot solve while the lock is held.
    let (ipopt, control) = closed_loop_ends(SolverKind::Ipopt, 20, Duration::from_secs(3));
    release.send(()).unwrap();
    assert!(blocked.join().unwrap().is_optimal());
    // Every thread ends before the test does (the control's 20 cycles, now that the lock is free).
    control.join().unwrap();
    let sqp = sqp.map(|(ended, thread)| {
        thread.join().unwrap();
        ended
    });
    println!(
        "while IPOPT's lock was held: SQP closed loops ended {sqp:?} ({sqp_solves} solves); IPOPT's ended: {ipopt}"
    );
    assert_eq!(sqp, [true, true], "an SQP controller waited for IPOPT's lock");
    assert!(sqp_solves >= 80, "{sqp_solves} solves");
    assert!(
        !ipopt,
        "the IPOPT controller solved while its lock was held: the control is void"
    );
}
