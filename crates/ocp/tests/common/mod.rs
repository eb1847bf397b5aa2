//! Helpers shared by the closed-loop scenario tests: the paper's motion, an ideal
//! joint-position-controlled robot (measured = last command), and the limit check of a command
//! stream in discrete differences at the robot cycle.

#![allow(dead_code)] // each test file uses a subset
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

pub mod derivatives;

use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};
use nmpc_kinematics::{JointLimits, Robot, orientation_error, pose_from_parts, same_hemisphere};
use nmpc_ocp::ipopt::Nlp;
use nmpc_ocp::{ControllerSettings, FullProblem, HorizonOcp, Nmpc, Problem};

/// The [`OcpSolver`](nmpc_ocp::OcpSolver) methods that a test's wrapper of a solver forwards
/// unchanged to its field `$inner`: the OCP and point accessors, and with `prepare` also
/// `prepares` and `prepare`. The wrapper writes `build` and the solves it observes.
#[allow(unused_macros)] // each test file uses a subset of `common`
macro_rules! forward_solver {
    ($inner:tt, $ocp:ty) => {
        fn ocp(&self) -> &$ocp {
            nmpc_ocp::OcpSolver::ocp(&self.$inner)
        }
        fn ocp_mut(&mut self) -> &mut $ocp {
            nmpc_ocp::OcpSolver::ocp_mut(&mut self.$inner)
        }
        fn point(&self) -> &nmpc_ocp::ipopt::Point {
            nmpc_ocp::OcpSolver::point(&self.$inner)
        }
        fn ocp_and_point_mut(&mut self) -> (&$ocp, &mut nmpc_ocp::ipopt::Point) {
            nmpc_ocp::OcpSolver::ocp_and_point_mut(&mut self.$inner)
        }
    };
    ($inner:tt, $ocp:ty, prepare) => {
        forward_solver!($inner, $ocp);
        fn prepares(&self) -> bool {
            nmpc_ocp::OcpSolver::prepares(&self.$inner)
        }
        fn prepare(&mut self) {
            nmpc_ocp::OcpSolver::prepare(&mut self.$inner);
        }
    };
}
#[allow(unused_imports)] // each test file uses a subset
pub(crate) use forward_solver;

/// Start and goal tool positions of the paper's motion (x, y); z is per scenario.
pub const START_XY: (f64, f64) = (0.110, -0.350);
pub const GOAL_XY: (f64, f64) = (0.780, 0.390);
/// Start time and duration of the planned motion, s.
pub const T0: f64 = 0.5;
pub const DURATION: f64 = 1.5;

/// Tool pose with its z axis pointing down, `R = diag(-1, 1, -1)`.
pub fn tool_down(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    pose_from_parts(
        &Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
        &Vector3::new(x, y, z),
    )
    .unwrap()
}

pub fn start_pose(z: f64) -> Isometry3<f64> {
    tool_down(START_XY.0, START_XY.1, z)
}

pub fn goal_pose(z: f64) -> Isometry3<f64> {
    tool_down(GOAL_XY.0, GOAL_XY.1, z)
}

/// The first IK solution of the start pose.
pub fn start_q(robot: &Robot, z: f64) -> Vector6<f64> {
    robot.inverse(&start_pose(z)).unwrap().as_slice()[0].q
}

/// The paper's defaults without a wall-clock deadline (deterministic closed loop).
pub fn deterministic() -> ControllerSettings {
    ControllerSettings {
        solve_deadline: f64::INFINITY,
        ..ControllerSettings::default()
    }
}

pub fn arm(q: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(q[0], q[1], q[2])
}

/// Tool position error (m) and `|ẽ|` of eq. (11) of the command `q` against `goal`.
pub fn pose_errors(robot: &Robot, q: &Vector6<f64>, goal: &Isometry3<f64>) -> (f64, f64) {
    let pose = robot.forward(q);
    let p = (pose.translation.vector - goal.translation.vector).norm();
    let o = orientation_error(&same_hemisphere(&goal.rotation, &pose.rotation), &pose.rotation).norm();
    (p, o)
}

/// Relative tolerance of the discrete-difference limit checks.
pub const LIMIT_RTOL: f64 = 1e-9;

/// Largest ratio of |velocity|, |acceleration|, |jerk| to its limit, in backward differences at
/// the cycle `h` of the command stream `commands` that starts at rest at `q0`.
#[derive(Debug, Clone, Copy, Default)]
pub struct LimitUse {
    pub velocity: f64,
    pub acceleration: f64,
    pub jerk: f64,
}

/// Checks every command of the stream (preceded by the rest state `q0`) against the position
/// bounds and, in backward differences at `h`, against the velocity, acceleration and jerk limits
/// (relative tolerance [`LIMIT_RTOL`]). Returns the worst ratios, or the first violation.
pub fn check_limits(
    limits: &JointLimits,
    h: f64,
    q0: &Vector6<f64>,
    commands: &[Vector6<f64>],
) -> Result<LimitUse, String> {
    let mut use_ = LimitUse::default();
    // At rest before the first command: two more copies of q0 make v = a = 0 there.
    let mut q: Vec<Vector6<f64>> = vec![*q0; 3];
    q.extend_from_slice(commands);
    for k in 3..q.len() {
        let c = &q[k];
        if !c.iter().all(|x| x.is_finite()) {
            return Err(format!("command {} is not finite: {c:?}", k - 3));
        }
        let v = |i: usize| (q[i] - q[i - 1]) / h;
        let a = |i: usize| (v(i) - v(i - 1)) / h;
        let (vk, ak, jk) = (v(k), a(k), (a(k) - a(k - 1)) / h);
        for j in 0..6 {
            if c[j] < limits.position_min[j] || c[j] > limits.position_max[j] {
                return Err(format!(
                    "command {}: joint {j} at {} outside [{}, {}]",
                    k - 3,
                    c[j],
                    limits.position_min[j],
                    limits.position_max[j]
                ));
            }
            for (name, value, limit, worst) in [
                ("velocity", vk[j], limits.velocity[j], &mut use_.velocity),
                ("acceleration", ak[j], limits.acceleration[j], &mut use_.acceleration),
                ("jerk", jk[j], limits.jerk[j], &mut use_.jerk),
            ] {
                let ratio = value.abs() / limit;
                *worst = worst.max(ratio);
                if ratio > 1.0 + LIMIT_RTOL {
                    return Err(format!(
                        "command {}: joint {j} {name} {value} exceeds {limit} (ratio {ratio})",
                        k - 3
                    ));
                }
            }
        }
    }
    Ok(use_)
}

/// Names of the set bits of `StepInfo::flags`.
pub fn flag_names(f: u32) -> String {
    use nmpc_ocp::flags::*;
    let names = [
        (FALLBACK, "FALLBACK"),
        (DEADLINE_HIT, "DEADLINE_HIT"),
        (INFEASIBLE, "INFEASIBLE"),
        (SOFT_CONSTRAINT, "SOFT"),
        (STOPPING, "STOPPING"),
        (LIMITED, "LIMITED"),
        (COLD_START, "COLD"),
        (SOLVER_FAILED, "FAILED"),
        (DEVIATION, "DEVIATION"),
    ];
    names
        .iter()
        .filter(|(b, _)| f & b != 0)
        .map(|(_, n)| *n)
        .collect::<Vec<_>>()
        .join("|")
}

/// One cycle of a closed-loop run: the time the command is for, the command, the report.
#[derive(Debug, Clone, Copy)]
pub struct Cycle {
    pub t: f64,
    pub q: Vector6<f64>,
    pub info: nmpc_ocp::StepInfo,
}

/// An OCP the tests run the controller over: the decomposed [`Problem`] or the [`FullProblem`]
/// (IPOPT behind both).
pub trait Ocp: HorizonOcp + Nlp + nmpc_ocp::sqp::Staged + Clone {
    /// For messages.
    const NAME: &'static str;
}

impl Ocp for Problem {
    const NAME: &'static str = "decomposed";
}

impl Ocp for FullProblem {
    const NAME: &'static str = "full";
}

/// A controller at rest at the start of the paper's motion (tool height `z`), with the goal set.
pub fn paper_controller(settings: ControllerSettings, z: f64) -> (nmpc_ocp::Controller, Vector6<f64>) {
    paper_controller_of::<Problem>(settings, z)
}

/// [`paper_controller`] over the OCP `O`.
pub fn paper_controller_of<O: Ocp>(settings: ControllerSettings, z: f64) -> (Nmpc<O>, Vector6<f64>) {
    let robot = Robot::staubli_tx2_90();
    let q0 = start_q(&robot, z);
    let mut c = Nmpc::<O>::new(robot, settings, &q0).unwrap();
    c.set_goal(&goal_pose(z), T0, Some(DURATION)).unwrap();
    (c, q0)
}

/// Runs the ideal robot (measured = last command) from `q0` until the command for `until`;
/// `before_step(controller, t, cycles so far)` runs before every step.
pub fn run_ideal<O: Ocp>(
    c: &mut Nmpc<O>,
    q0: &Vector6<f64>,
    until: f64,
    mut before_step: impl FnMut(&mut Nmpc<O>, f64, &[Cycle]),
) -> Vec<Cycle> {
    let h = c.settings().cycle;
    let n = (until / h).round() as usize;
    let mut q = *q0;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 * h;
        before_step(c, t, &out);
        let (cmd, info) = c.step(t, &q).unwrap();
        q = cmd;
        out.push(Cycle { t: t + h, q: cmd, info });
    }
    out
}

/// Solve statistics of a run, for the report.
pub fn solve_stats(cycles: &[Cycle]) -> String {
    let solved: Vec<_> = cycles.iter().filter(|c| c.info.solved).collect();
    if solved.is_empty() {
        return "no solve adopted".into();
    }
    let mut ms: Vec<f64> = solved.iter().map(|c| c.info.solve_seconds * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    let iterations = solved.iter().map(|c| c.info.iterations).max().unwrap_or(0);
    format!(
        "{} solves adopted, median {:.3} ms, max {:.3} ms, iterations max {iterations}",
        ms.len(),
        ms[ms.len() / 2],
        ms[ms.len() - 1]
    )
}

/// Runs each generic test `name::<O>()` for both OCPs: as `decomposed::name` and `full::name`.
#[macro_export]
macro_rules! for_both_ocps {
    ($($name:ident),* $(,)?) => {
        mod decomposed {
            $(
                #[test]
                fn $name() {
                    super::$name::<nmpc_ocp::Problem>();
                }
            )*
        }
        mod full {
            $(
                #[test]
                fn $name() {
                    super::$name::<nmpc_ocp::FullProblem>();
                }
            )*
        }
    };
}
