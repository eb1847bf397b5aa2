//! Shared inputs of the criterion benchmarks in `benches/benches/`: the paper's poses and motions,
//! so that every benchmark measures the same instances.

use nalgebra::{Isometry3, Matrix3, Translation3, Vector3};
use nmpc_kinematics::quaternion_from_rotation;

/// Tool orientation of the paper's motions: z axis pointing down, `R = diag(-1, 1, -1)`.
pub fn tool_down() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0))
}

/// A tool pose at `(x, y, z)` m with the tool z axis pointing down.
pub fn tool_down_at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    match quaternion_from_rotation(&tool_down()) {
        Ok(r) => Isometry3::from_parts(Translation3::new(x, y, z), r),
        Err(e) => unreachable!("diag(-1, 1, -1) is a rotation: {e}"),
    }
}

/// The paper's start pose (Section 4.2): tool at (0.110, -0.350, -0.405) m, z pointing down.
pub fn paper_start_pose() -> Isometry3<f64> {
    tool_down_at(0.110, -0.350, -0.405)
}

/// The paper's goal pose (Section 4.2): tool at (0.780, 0.390, -0.405) m, z pointing down.
pub fn paper_goal_pose() -> Isometry3<f64> {
    tool_down_at(0.780, 0.390, -0.405)
}

use nalgebra::Vector6;
use nmpc_kinematics::Robot;
use nmpc_ocp::ipopt::Nlp;
use nmpc_ocp::{
    Controller, ControllerMode, ControllerSettings, DynController, Formulation, HorizonOcp, Nmpc, OcpSettings,
    SolverKind, SqpHessian, SqpMode, flags,
};

/// The three cases of the paper's Table 3, on the paper's motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    /// Section 4.2: tracking, no obstacle, tool at z = -0.405 m.
    NoObstacle,
    /// One sphere across the path, tool at z = -0.445 m.
    OneObstacle,
    /// The same sphere and the height band -0.228 <= p_wrist,z <= -0.145 m (Section 4.3 b).
    ObstacleAndBand,
}

impl Case {
    /// All three, in the order of Table 3.
    pub const ALL: [Case; 3] = [Case::NoObstacle, Case::OneObstacle, Case::ObstacleAndBand];

    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            Case::NoObstacle => "no obstacle",
            Case::OneObstacle => "one obstacle",
            Case::ObstacleAndBand => "obstacle + band",
        }
    }

    /// Tool height of the motion, m.
    pub fn tool_z(self) -> f64 {
        match self {
            Case::NoObstacle => -0.405,
            _ => -0.445,
        }
    }
}

/// Solve-time samples of closed-loop runs: every solve is a sample at its wall time, the ones
/// that were not adopted (failed, infeasible, cut off) included and marked. A real-time
/// iteration's solve is its feedback phase; its preparation phases are samples of their own.
#[derive(Debug, Clone, Default)]
pub struct SolveTimes {
    seconds: Vec<f64>,
    iterations: Vec<u32>,
    failed: Vec<bool>,
    preparation: Vec<f64>,
}

impl SolveTimes {
    /// The solve times, s, in the order of the runs.
    pub fn seconds(&self) -> &[f64] {
        &self.seconds
    }
    /// The iteration counts, in the order of the runs.
    pub fn iterations(&self) -> &[u32] {
        &self.iterations
    }
    /// Per sample: the solve was not adopted (failed, infeasible or cut off).
    pub fn failed_mask(&self) -> &[bool] {
        &self.failed
    }
    /// The preparation phases' wall times, s (`mode = "rti"`; empty for the other solvers).
    pub fn preparation(&self) -> &[f64] {
        &self.preparation
    }
    /// Number of solves (samples), the failed ones included.
    pub fn count(&self) -> usize {
        self.seconds.len()
    }
    /// Mean, s.
    pub fn mean(&self) -> f64 {
        self.seconds.iter().sum::<f64>() / self.seconds.len().max(1) as f64
    }
    /// Standard deviation, s.
    pub fn std_dev(&self) -> f64 {
        let m = self.mean();
        (self.seconds.iter().map(|s| (s - m).powi(2)).sum::<f64>() / self.seconds.len().max(1) as f64).sqrt()
    }
    /// The `p`-quantile (nearest rank), s.
    pub fn quantile(&self, p: f64) -> f64 {
        let mut s = self.seconds.clone();
        s.sort_by(f64::total_cmp);
        let i = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len().max(1)) - 1;
        s.get(i).copied().unwrap_or(f64::NAN)
    }
    /// The p99, s, or `None` below [`MIN_P99_SAMPLES`] samples (it would be the maximum).
    pub fn p99(&self) -> Option<f64> {
        (self.count() >= MIN_P99_SAMPLES).then(|| self.quantile(0.99))
    }
    /// Median iteration count.
    pub fn iterations_median(&self) -> u32 {
        let mut i = self.iterations.clone();
        i.sort_unstable();
        i.get(i.len() / 2).copied().unwrap_or(0)
    }
    /// Samples of solves that were not adopted (failed, infeasible, cut off).
    pub fn failed(&self) -> usize {
        self.failed.iter().filter(|f| **f).count()
    }
    /// Largest iteration count.
    pub fn iterations_max(&self) -> u32 {
        self.iterations.iter().copied().max().unwrap_or(0)
    }
    /// Appends the samples of `other`.
    pub fn extend(&mut self, other: &SolveTimes) {
        self.seconds.extend_from_slice(&other.seconds);
        self.iterations.extend_from_slice(&other.iterations);
        self.failed.extend_from_slice(&other.failed);
        self.preparation.extend_from_slice(&other.preparation);
    }
}

/// Fewest samples a p99 is quoted from: below it, the p99 is the maximum or next to it.
pub const MIN_P99_SAMPLES: usize = 300;

/// A controller for `case` with the paper's settings except the formulation and `k`, sized for
/// exactly the constraints of the case, at the start of the paper's motion with its goal set.
pub fn paper_controller(case: Case, formulation: Formulation, k: usize) -> (Controller, Vector6<f64>) {
    controller(&Setup::table3(case, ControllerMode::Decomposed, formulation, k))
}

/// One benchmark set-up: a Table 3 case, the controller mode and formulation, `k`, and extra
/// sphere slots (filled with spheres far from the path, for the scaling curves).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Setup {
    /// The Table 3 case.
    pub case: Case,
    /// Decomposed or full.
    pub mode: ControllerMode,
    /// State representation.
    pub formulation: Formulation,
    /// Fine intervals `k`.
    pub k: usize,
    /// Spheres added away from the path (each costs `k` rows per solve).
    pub extra_spheres: usize,
    /// The OCP solver.
    pub solver: Solver,
    /// Start offset of the run: the motion starts `start` × [`START_STEP`] later, so that the
    /// solves of run `start` fall at another phase of the reference (and are other instances).
    pub start: usize,
}

/// The step between the start offsets of repeated runs, s: two robot cycles, so that five runs
/// tile the 40 ms control horizon.
pub const START_STEP: f64 = 0.008;

/// The OCP solver of a benchmark row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solver {
    /// IPOPT (`solver = "ipopt"`, the default).
    Ipopt,
    /// The SQP backend iterated to convergence (`solver = "sqp"`, `mode = "converged"`).
    Sqp,
    /// The SQP backend's real-time iteration (`solver = "sqp"`, `mode = "rti"`).
    SqpRti,
    /// The converged SQP with the stage-wise projected Hessian (`hessian = "projected"`); not in
    /// Table 3's [`Solver::ALL`].
    SqpProjected,
}

impl Solver {
    /// All three, in the order of the tables.
    pub const ALL: [Solver; 3] = [Solver::Ipopt, Solver::Sqp, Solver::SqpRti];

    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            Solver::Ipopt => "IPOPT",
            Solver::Sqp => "SQP",
            Solver::SqpRti => "SQP (RTI)",
            Solver::SqpProjected => "SQP (projected)",
        }
    }

    fn apply(self, ocp: &mut OcpSettings) {
        (ocp.solver, ocp.sqp.mode) = match self {
            Solver::Ipopt => (SolverKind::Ipopt, SqpMode::Converged),
            Solver::Sqp => (SolverKind::Sqp, SqpMode::Converged),
            Solver::SqpRti => (SolverKind::Sqp, SqpMode::Rti),
            Solver::SqpProjected => (SolverKind::Sqp, SqpMode::Converged),
        };
        if self == Solver::SqpProjected {
            ocp.sqp.hessian = SqpHessian::Projected;
        }
    }
}

impl Setup {
    /// A Table 3 set-up (no extra spheres).
    pub fn table3(case: Case, mode: ControllerMode, formulation: Formulation, k: usize) -> Self {
        Self {
            case,
            mode,
            formulation,
            k,
            extra_spheres: 0,
            solver: Solver::Ipopt,
            start: 0,
        }
    }

    /// The same set-up with `solver`.
    pub fn with_solver(self, solver: Solver) -> Self {
        Self { solver, ..self }
    }

    /// Short name: `decomposed`, `full (paper)` or `full (direct)`, with the formulation for the
    /// decomposed one.
    pub fn name(&self) -> String {
        match (self.mode, self.formulation) {
            (ControllerMode::Decomposed, f) => format!("decomposed ({f:?})").to_lowercase(),
            (ControllerMode::Full, Formulation::Differential) => "full (paper)".into(),
            (ControllerMode::Full, Formulation::Direct) => "full (direct)".into(),
        }
    }
}

/// The controller of `setup` (its mode chosen at run time) at the start of the paper's motion
/// with its goal, obstacles and band.
pub fn any_controller(setup: &Setup) -> (Box<dyn DynController>, Vector6<f64>) {
    let (robot, settings, q0) = settings_of(setup);
    let mut c = match setup.mode.build(robot, settings, &q0) {
        Ok(c) => c,
        Err(e) => panic!("controller: {e}"),
    };
    prepare(c.as_mut(), setup);
    (c, q0)
}

/// The controller of `setup` over the OCP `O` (`setup.mode` is not read), as [`any_controller`].
pub fn controller<O: HorizonOcp + Nlp + nmpc_ocp::sqp::Staged>(setup: &Setup) -> (Nmpc<O>, Vector6<f64>) {
    let (robot, settings, q0) = settings_of(setup);
    let mut c = match Nmpc::<O>::new(robot, settings, &q0) {
        Ok(c) => c,
        Err(e) => panic!("controller: {e}"),
    };
    prepare(&mut c, setup);
    (c, q0)
}

/// The robot, the settings and the start of `setup`.
fn settings_of(setup: &Setup) -> (Robot, ControllerSettings, Vector6<f64>) {
    let Setup {
        case,
        formulation,
        k,
        extra_spheres,
        solver,
        ..
    } = *setup;
    let robot = Robot::staubli_tx2_90();
    let z = case.tool_z();
    let q0 = match robot.inverse(&tool_down_at(0.110, -0.350, z)) {
        Ok(s) => s.as_slice()[0].q,
        Err(e) => panic!("start pose reachable: {e}"),
    };
    let mut ocp = OcpSettings {
        formulation,
        intervals: k,
        max_spheres: usize::from(case != Case::NoObstacle) + extra_spheres,
        height_band: case == Case::ObstacleAndBand,
        ..OcpSettings::default()
    };
    solver.apply(&mut ocp);
    let settings = ControllerSettings {
        ocp,
        solve_deadline: f64::INFINITY,
        ..ControllerSettings::default()
    };
    (robot, settings, q0)
}

/// Sets the goal, the obstacles and the band of `setup` on `c`, at rest at `q0`.
fn prepare(c: &mut dyn DynController, setup: &Setup) {
    let Setup {
        case,
        extra_spheres,
        start,
        ..
    } = *setup;
    let z = case.tool_z();
    let robot = c.robot().clone();
    let offset = start as f64 * START_STEP;
    if let Err(e) = c.set_goal(&tool_down_at(0.780, 0.390, z), 0.5 + offset, Some(1.5)) {
        panic!("goal: {e}");
    }
    let mut spheres = Vec::new();
    if case != Case::NoObstacle {
        // Across the reference path at 1.25 s into the run, 15 cm above it: a detour is needed.
        let center = c.reference().wrist_point(&robot, 1.25 + offset) + nalgebra::Vector3::new(0.0, 0.0, 0.15);
        spheres.push((center, nalgebra::Vector3::zeros(), 0.05));
    }
    // Extra spheres on a ring 2.5 m from the base axis, 1 m above it: out of reach, inactive.
    for i in 0..extra_spheres {
        let a = std::f64::consts::TAU * i as f64 / extra_spheres as f64;
        let center = nalgebra::Vector3::new(2.5 * a.cos(), 2.5 * a.sin(), 1.0);
        spheres.push((center, nalgebra::Vector3::zeros(), 0.05));
    }
    if let Err(e) = c.set_obstacles(0.0, &spheres) {
        panic!("obstacles: {e}");
    }
    if case == Case::ObstacleAndBand
        && let Err(e) = c.set_height_band(-0.228, -0.145)
    {
        panic!("band: {e}");
    }
}

/// Length of the closed-loop runs, s: 2.5 (the paper's motion), or `BENCH_MOTION_SECONDS` for a
/// quick smoke run (`BENCH_QUICK=1 bash ci/bench.sh` sets 0.8).
pub fn motion_seconds() -> f64 {
    std::env::var("BENCH_MOTION_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .unwrap_or(2.5)
}

/// Runs the paper's motion in closed loop (ideal robot, 2.5 s) and collects every solve's time.
pub fn closed_loop_solve_times(case: Case, formulation: Formulation, k: usize) -> SolveTimes {
    closed_loop(&Setup::table3(case, ControllerMode::Decomposed, formulation, k))
}

/// Number of runs per benchmark row, each with its own start offset (`setup.start` = 0, 1, …):
/// 5, so that a row of the 2.5 s motion has ≥ 300 solves, or `BENCH_RUNS`
/// (`BENCH_QUICK=1 bash ci/bench.sh` sets 1).
pub fn runs() -> usize {
    std::env::var("BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
        .filter(|n| *n > 0)
        .unwrap_or(5)
}

/// [`runs`] closed loops of `setup` with the start offsets 0, 1, …, their samples in one
/// record.
pub fn closed_loops(setup: &Setup) -> SolveTimes {
    let mut all = SolveTimes::default();
    for start in 0..runs() {
        all.extend(&closed_loop(&Setup { start, ..*setup }));
    }
    all
}

/// Runs `setup` in closed loop (ideal robot, 2.5 s of the paper's motion, no wall-clock
/// deadline) and collects every solve's wall time and iterations: adopted or not (a failed or
/// infeasible solve is a sample too, marked in [`SolveTimes::failed_mask`]).
pub fn closed_loop(setup: &Setup) -> SolveTimes {
    let (mut c, mut q) = any_controller(setup);
    let cycle = c.settings().cycle;
    let mut out = SolveTimes::default();
    let not_adopted = flags::SOLVER_FAILED | flags::INFEASIBLE | flags::DEADLINE_HIT;
    let mut preparations = c.preparations().0;
    for i in 0..(motion_seconds() / cycle).round() as usize {
        match c.step(i as f64 * cycle, &q) {
            Ok((cmd, info)) => {
                q = cmd;
                let failed = info.flags & not_adopted != 0;
                if info.solved || failed {
                    out.seconds.push(info.solve_seconds);
                    out.iterations.push(info.iterations);
                    out.failed.push(!info.solved);
                }
                let (count, seconds) = c.preparations();
                if count > preparations {
                    out.preparation.push(seconds);
                    preparations = count;
                }
            }
            Err(e) => panic!("step: {e}"),
        }
    }
    out
}

/// A named curve of `(x, y)` points.
pub type Curve = (String, Vec<(f64, f64)>);

/// Plots `curves` to an SVG at `path`: linear x, logarithmic y from `y_min`, a legend.
///
/// # Errors
/// When the file cannot be written.
pub fn plot_curves(
    path: &str,
    x_label: &str,
    y_label: &str,
    y_min: f64,
    curves: &[Curve],
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let x_max = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.0))
        .fold(1.0, f64::max);
    let y_max = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.1))
        .fold(1.0, f64::max);
    let root = SVGBackend::new(path, (720, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max * 1.05, (y_min..y_max * 1.5).log_scale())?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw()?;
    for (i, (name, points)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(points.iter().copied(), color.stroke_width(2)))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(points.iter().map(|p| Circle::new(*p, 3, color.filled())))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
