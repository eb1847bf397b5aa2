//! The receding-horizon controller of the full system: the loop of [`crate::nmpc`] with the full
//! OCP in place of the decomposed one and no orientation controller, since the OCP commands all
//! six joints.
//!
//! Everything around the OCP is the decomposed controller's: the planner reference, the initial
//! state taken from the command state, the splice with `u_0` fixed, the warm start from the
//! shifted primal-dual point, the commands read off the B-spline of the inputs, the limit
//! envelope at the robot cycle, the failure handling and the [`StepInfo`] report.

use super::problem::FullProblem;
use crate::cycle::CommandState;
use crate::envelope::LimitEnvelope;
#[cfg(doc)]
use crate::error::Error;
use crate::error::Result;
use crate::ipopt::{Point, SolveReport, SolveStatus, Solver};
use crate::nmpc::{
    Controller, ControllerSettings, Solution, StepInfo, check_band, check_rest_state, check_step_input, cycle_envelope,
    deadline, failure_flag, flags, replace_obstacles, solver_options, step_info,
};
use crate::problem::Sphere;
use crate::reference::{Reference, SampledTrajectory};
use nalgebra::{Isometry3, UnitQuaternion, Vector3, Vector6};
use nmpc_kinematics::Robot;
use nmpc_planner::Planner;

/// Slack above which a sphere or band constraint counts as violated.
const SLACK_ACTIVE: f64 = 1e-6;
/// Envelope intervention above which [`flags::LIMITED`] is raised, rad.
const LIMITED_REPORT: f64 = 1e-4;

/// The full 6-DOF NMPC controller of one robot, with the API of [`crate::Controller`].
pub struct FullController {
    robot: Robot,
    planner: Planner,
    settings: ControllerSettings,
    solver: Solver<FullProblem>,
    envelope: LimitEnvelope,
    reference: Reference,
    obstacles: Vec<Sphere>,
    band: (f64, f64),
    solution: Option<Solution<6>>,
    scratch: Solution<6>,
    good_point: Option<Point>,
    reference_buffer: Vec<(Vector3<f64>, UnitQuaternion<f64>)>,
    next_solve: f64,
    failures: u32,
    last_time: f64,
    last_report: Option<SolveReport>,
}

impl FullController {
    /// A controller for `robot`, at rest at `q`, time 0; `settings.ocp.formulation` selects the
    /// paper's formulation (`Differential`) or the direct one.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] for bad settings, [`Error::Solver`] when IPOPT refuses.
    pub fn new(robot: Robot, settings: ControllerSettings, q: &Vector6<f64>) -> Result<Self> {
        settings.validate()?;
        let planner = Planner::new(robot.clone(), settings.planner)?;
        let problem = FullProblem::new(robot.clone(), settings.ocp)?;
        let solver = Solver::new(problem, &solver_options(&settings.ocp))?;
        let envelope = cycle_envelope(&robot, &settings)?;
        let k = settings.ocp.intervals + settings.ocp.tail_intervals;
        let mut c = Self {
            robot,
            planner,
            solver,
            envelope,
            reference: Reference::Hold(*q),
            obstacles: Vec::with_capacity(settings.ocp.max_spheres),
            band: (f64::NEG_INFINITY, f64::INFINITY),
            solution: None,
            scratch: Solution::empty(settings.ocp.intervals, k),
            good_point: None,
            reference_buffer: vec![(Vector3::zeros(), UnitQuaternion::identity()); k],
            next_solve: 0.0,
            failures: 0,
            last_time: f64::NEG_INFINITY,
            last_report: None,
            settings,
        };
        c.reset(0.0, q)?;
        Ok(c)
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// The last command (the envelope's position).
    pub fn command(&self) -> Vector6<f64> {
        self.envelope.position()
    }

    /// The reference being tracked.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The adopted OCP solution: its start time and the predicted joints `q_κ`, `κ = 0..=k`.
    pub fn prediction(&self) -> Option<(f64, &[Vector6<f64>])> {
        self.solution.as_ref().map(|s| (s.t0, s.q.as_slice()))
    }

    /// At rest at `q` at time `t`, as [`crate::Controller::reset`].
    ///
    /// # Errors
    /// [`Error::NotFinite`]; [`Error::InvalidSettings`] (field `q`) outside the joint bounds.
    pub fn reset(&mut self, t: f64, q: &Vector6<f64>) -> Result<()> {
        check_rest_state(&self.robot, t, q)?;
        self.envelope.reset(q);
        self.reference = Reference::Hold(*q);
        self.solution = None;
        self.good_point = None;
        self.failures = 0;
        self.next_solve = t;
        self.last_time = t;
        Ok(())
    }

    /// Plans a motion to the tool pose `goal`, as [`crate::Controller::set_goal`].
    ///
    /// # Errors
    /// [`Error::Planner`]; the current reference is kept.
    pub fn set_goal(&mut self, goal: &Isometry3<f64>, t_start: f64, duration: Option<f64>) -> Result<()> {
        let start = CommandState {
            v: self.envelope.velocity(),
            a: self.envelope.acceleration(),
            ..CommandState::rest(self.last_time, &self.envelope.position())
        };
        self.reference = Controller::plan_goal(&self.planner, &start, goal, t_start, duration)?;
        Ok(())
    }

    /// Tracks a user-supplied joint trajectory.
    pub fn set_reference(&mut self, reference: SampledTrajectory) {
        self.reference = Reference::Samples(reference);
    }

    /// Replaces the obstacle set, as [`crate::Controller::set_obstacles`].
    ///
    /// # Errors
    /// [`Error::TooManyObstacles`], [`Error::NotFinite`], [`Error::InvalidObstacle`].
    pub fn set_obstacles(&mut self, t: f64, spheres: &[(Vector3<f64>, Vector3<f64>, f64)]) -> Result<()> {
        replace_obstacles(&mut self.obstacles, self.settings.ocp.max_spheres, t, spheres)
    }

    /// Sets the wrist height band, as [`crate::Controller::set_height_band`].
    ///
    /// # Errors
    /// As [`crate::Controller::set_height_band`].
    pub fn set_height_band(&mut self, z_min: f64, z_max: f64) -> Result<()> {
        check_band(z_min, z_max, self.settings.ocp.height_band)?;
        self.band = (z_min, z_max);
        Ok(())
    }

    /// One robot cycle at time `t` with the measured joints: the command for `t + cycle`.
    ///
    /// # Errors
    /// As [`crate::Controller::step`].
    pub fn step(&mut self, t: f64, q_measured: &Vector6<f64>) -> Result<(Vector6<f64>, StepInfo)> {
        check_step_input(t, q_measured, self.last_time)?;
        self.last_time = t;
        let mut flags = 0;
        if (q_measured - self.envelope.position()).amax() > self.settings.deviation_tolerance {
            flags |= flags::DEVIATION;
        }
        let mut solved = false;
        if self.solution.is_none() || t >= self.next_solve - 1e-12 {
            let (adopted, f) = self.solve(t);
            solved = adopted;
            flags |= f;
            self.next_solve = t + if adopted {
                self.settings.control_horizon
            } else {
                self.settings.cycle
            };
            if !adopted && self.solution.is_some() {
                flags |= flags::FALLBACK;
            }
        } else if self.failures > 0 {
            flags |= flags::FALLBACK;
        }
        let t_next = t + self.settings.cycle;
        let desired = self.reference.tool_pose(&self.robot, t_next);
        let step = match self.solution.as_ref().and_then(|s| s.at(t_next, self.settings.ocp.dt)) {
            Some((q, u, acc)) => {
                if self.solution.as_ref().is_some_and(|s| s.soft) {
                    flags |= flags::SOFT_CONSTRAINT;
                }
                let step = self.envelope.step_with_acceleration(&q, &u, &acc);
                if (step.q - q).amax() > LIMITED_REPORT {
                    flags |= flags::LIMITED;
                }
                step
            }
            None => {
                flags |= flags::STOPPING;
                self.envelope.stop()
            }
        };
        let info = step_info(
            &self.robot,
            &self.obstacles,
            self.last_report,
            (t_next, &step.q, &desired),
            solved,
            flags,
        );
        Ok((step.q, info))
    }

    /// Solves the full OCP from the command state at `t`: whether it was adopted, and the flags.
    fn solve(&mut self, t: f64) -> (bool, u32) {
        let mut flags = 0;
        let dt = self.settings.ocp.dt;
        let q0 = self.envelope.position();
        let (v, a) = (self.envelope.velocity(), self.envelope.acceleration());
        let u1 = v - a * (0.5 * dt);
        let u_prev = [u1, u1 - a * dt];
        let tau = self.solver.nlp().stage_times();
        for (r, tau) in self.reference_buffer.iter_mut().zip(&tau[1..]) {
            let pose = self.reference.tool_pose(&self.robot, t + tau);
            *r = (pose.translation.vector, pose.rotation);
        }
        let problem = self.solver.nlp_mut();
        let set = problem
            .set_instance(t, &q0, &u_prev, &self.reference_buffer, &self.obstacles, self.band)
            .and_then(|()| problem.fix_first_input(&(u1 + a * dt)));
        if set.is_err() {
            return (false, flags::SOLVER_FAILED);
        }
        let warm = match (&self.good_point, &self.solution) {
            (Some(good), Some(sol)) if self.failures < self.settings.max_failures => {
                let shift = ((t - sol.t0) / dt).round().max(0.0) as usize;
                let (nlp, target) = self.solver.nlp_and_point_mut();
                nlp.shift_point(good, target, shift);
                true
            }
            _ => false,
        };
        if !warm {
            flags |= flags::COLD_START;
            self.cold_guess(t, &q0);
        }
        self.solver.set_warm_start(warm);
        let report = self.solver.solve(deadline(&self.settings));
        self.last_report = Some(report);
        if matches!(report.status, SolveStatus::Converged | SolveStatus::Acceptable) {
            self.adopt(t);
            self.failures = 0;
            (true, flags)
        } else {
            self.failures += 1;
            (false, flags | failure_flag(report.status))
        }
    }

    /// Copies the solver's result into the adopted solution and keeps it as the next warm start.
    fn adopt(&mut self, t: f64) {
        let problem = self.solver.nlp();
        let x = &self.solver.point().x;
        problem.read_solution(x, &mut self.scratch.q, &mut self.scratch.u);
        self.scratch.soft = problem.max_slack(x) > SLACK_ACTIVE;
        self.scratch.t0 = t;
        self.scratch.u_before = problem.instance().u_prev[0];
        match &mut self.solution {
            Some(s) => std::mem::swap(s, &mut self.scratch),
            None => self.solution = Some(self.scratch.clone()),
        }
        match &mut self.good_point {
            Some(g) => g.copy_from(self.solver.point()),
            None => self.good_point = Some(self.solver.point().clone()),
        }
    }

    /// The initial guess from the reference, shifted to start at the current command.
    fn cold_guess(&mut self, t: f64, q0: &Vector6<f64>) {
        let (nlp, point) = self.solver.nlp_and_point_mut();
        nlp.cold_guess(&self.reference, t, q0, point);
    }
}
