//! A scenario: start and goal pose of the tool, timing, obstacles, height band, servo, noise and
//! controller overrides, read from a TOML file.
//!
//! ```toml
//! name = "4.3a-fixed-obstacles-lower-bound"   # required: [A-Za-z0-9._-], names the outputs
//! title = "Section 4.3 (a)"                   # optional, for the report
//! description = "..."                         # optional
//! end_time = 3.5                              # s, end of the run; default 3.5
//!
//! [start]                                     # the tool frame {e} in the world frame {w}
//! position = [0.110, -0.350, -0.445]          # m
//! rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]   # R_w^e, rows
//! # joints = [q1, ..., q6]                    # rad; instead of the pose. Default: the first
//! #                                           # closed-form IK solution of the pose
//!
//! [goal]
//! position = [0.780, 0.390, -0.445]
//! rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
//! t_start = 0.5                               # s, start of the planned motion
//! duration = 1.5                              # s; omitted: the shortest within the limits
//! position_tolerance = 1e-3                   # m, to count as arrived; default 1e-3
//! orientation_tolerance = 1e-3                # |ẽ| of eq. (11); default 1e-3
//!
//! [height_band]                               # (10g) on the wrist point; omitted: none
//! z_min = -0.228                              # m; omitted: -inf
//! z_max = -0.145                              # m; omitted: +inf
//!
//! [[obstacles]]                               # spheres, any number up to ocp.max_spheres
//! name = "I"
//! center = [0.35, -0.25, -0.42]               # m, at t = 0
//! velocity = [0.0, 0.0, 0.0]                  # m/s; default 0
//! radius = 0.05                               # m, the physical radius: the controller widens
//!                                             # it by Robot::wrist_reach (10f)
//!
//! [servo]
//! model = "ideal"                             # or "first_order" with time_constant = 0.01 (s)
//!
//! [noise]                                     # omitted: none
//! std_dev = 1e-4                              # rad, per joint and cycle
//! seed = 1
//!
//! [simulation]
//! timing = "real_time"                        # or "deterministic" (below); nmpc-eval
//!                                             # --deterministic sets it for every scenario
//! obstacle_updates = "every_cycle"            # or "once" (at t = 0; the controller predicts)
//! report_deadline = 0.030                     # s, deterministic timing: a solve longer than
//!                                             # this is reported as a deadline miss
//!
//! # Controller overrides: exactly the tables of nmpc_ocp::config ([robot], [controller],
//! # [ocp], [ocp.weights], [planner], mode), or `config = "file.toml"` (relative to this file).
//! [controller]
//! nmpc = "decomposed"                         # or "full": the full 6-DOF baseline, with
//! #                                           # [ocp] formulation = "differential" (the paper's
//! #                                           # full system) or "direct"; default decomposed
//! control_horizon = 0.040
//! ```
//!
//! Unknown keys are errors, and every error names the key's path (`obstacles[1].radius`).
//!
//! **Timing** ([`Timing`], `docs/scenarios.md`). `real_time` (the default) runs the controller
//! as a cell would: the configured `controller.solve_deadline` is on (30 ms unless set), and a
//! solve costs its wall time on the simulated clock. `mode = "synchronous"` charges the wall time
//! of each solve to the simulated clock ([`nmpc_ocp::Nmpc::simulate_latency`]);
//! `mode = "background"` runs the C ABI's own engine ([`nmpc_ocp::background`]) with its solver
//! thread, the steps paced at the cycle in wall time. `deterministic` switches the deadline off
//! (`solve_deadline = inf`) and lets solves take no time, so that a run does not depend on the
//! machine's load (reproducible figures); solve times are recorded anyway and compared with
//! `report_deadline`. A deterministic run of a background scenario runs synchronously (the
//! background engine only has real time).

use crate::error::{Error, Result};
use crate::noise::NoiseSettings;
use crate::servo::Servo;
use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};
use nmpc_kinematics::pose_from_parts;
use nmpc_ocp::{Config, ControllerMode, ControllerSettings};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The tables and keys that belong to the controller's configuration format.
const CONFIG_KEYS: [&str; 5] = ["mode", "robot", "controller", "ocp", "planner"];

/// A spherical obstacle moving with constant velocity.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Name (for plots and the report).
    pub name: String,
    /// Centre at `t = 0`, m.
    pub center: Vector3<f64>,
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Physical radius, m (not widened).
    pub radius: f64,
}

impl Obstacle {
    /// The centre at time `t`.
    pub fn center_at(&self, t: f64) -> Vector3<f64> {
        self.center + self.velocity * t
    }
}

/// The goal of the motion and when it counts as reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Tool pose `H_w,des^e`.
    pub pose: Isometry3<f64>,
    /// Start of the planned motion, s.
    pub t_start: f64,
    /// Duration of the planned motion, s (`None`: the shortest within the limits).
    pub duration: Option<f64>,
    /// Tool position error below which the goal is reached, m.
    pub position_tolerance: f64,
    /// Orientation error `|ẽ|` below which the goal is reached.
    pub orientation_tolerance: f64,
}

/// How the simulated clock treats the solves (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// The configured deadline on, and a solve's wall time spent on the simulated clock.
    #[default]
    RealTime,
    /// No deadline, and solves take no time: reproducible, and not real time.
    Deterministic,
}

impl Timing {
    /// The label of the report.
    pub fn label(self) -> &'static str {
        match self {
            Self::RealTime => "real time",
            Self::Deterministic => "deterministic (deadline off, solves take no time)",
        }
    }
}

/// When the simulator hands the obstacles to the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleUpdates {
    /// Every cycle, with the current centres and the velocities (what a perception loop does).
    #[default]
    EveryCycle,
    /// Once at `t = 0`; the controller predicts the motion from the velocities.
    Once,
}

/// A parsed and validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name; the outputs are named after it.
    pub name: String,
    /// Title for the report (the name when not given).
    pub title: String,
    /// Free text: what the scenario shows and how it was built.
    pub description: String,
    /// The file it was read from (`<text>` otherwise).
    pub source: String,
    /// Robot and controller settings.
    pub config: Config,
    /// Which NMPC drives the arm (`controller.nmpc`).
    pub controller_mode: ControllerMode,
    /// Start configuration of the arm, at rest.
    pub start: Vector6<f64>,
    /// The goal.
    pub goal: Goal,
    /// End of the run, s.
    pub end_time: f64,
    /// Wrist height band `(z_min, z_max)`, m (±∞ where open).
    pub height_band: (f64, f64),
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Joint servo model.
    pub servo: Servo,
    /// Measurement noise (`None`: exact measurements).
    pub noise: Option<NoiseSettings>,
    /// When the obstacles are handed to the controller.
    pub obstacle_updates: ObstacleUpdates,
    /// Solve time above which a solve counts as a deadline miss in deterministic timing, s.
    pub report_deadline: f64,
    /// How the simulated clock treats the solves.
    pub timing: Timing,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    #[serde(default)]
    title: Option<String>,
    #[serde(default)]
    description: String,
    #[serde(default = "default_end_time")]
    end_time: f64,
    #[serde(default)]
    config: Option<String>,
    start: StartSpec,
    goal: GoalSpec,
    #[serde(default)]
    height_band: Option<BandSpec>,
    #[serde(default)]
    obstacles: Vec<ObstacleSpec>,
    #[serde(default)]
    servo: ServoSpec,
    #[serde(default)]
    noise: Option<NoiseSpec>,
    #[serde(default)]
    simulation: SimulationSpec,
}

fn default_end_time() -> f64 {
    3.5
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StartSpec {
    position: Option<[f64; 3]>,
    rotation: Option<[[f64; 3]; 3]>,
    joints: Option<[f64; 6]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalSpec {
    position: [f64; 3],
    rotation: [[f64; 3]; 3],
    t_start: f64,
    duration: Option<f64>,
    #[serde(default = "default_tolerance")]
    position_tolerance: f64,
    #[serde(default = "default_tolerance")]
    orientation_tolerance: f64,
}

fn default_tolerance() -> f64 {
    1e-3
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BandSpec {
    z_min: Option<f64>,
    z_max: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleSpec {
    #[serde(default)]
    name: Option<String>,
    center: [f64; 3],
    #[serde(default)]
    velocity: [f64; 3],
    radius: f64,
}

#[derive(Deserialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
enum ServoModel {
    #[default]
    Ideal,
    FirstOrder,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ServoSpec {
    #[serde(default)]
    model: ServoModel,
    time_constant: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NoiseSpec {
    std_dev: f64,
    #[serde(default)]
    seed: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SimulationSpec {
    #[serde(default)]
    timing: Timing,
    #[serde(default)]
    obstacle_updates: ObstacleUpdates,
    #[serde(default = "default_report_deadline")]
    report_deadline: f64,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            timing: Timing::default(),
            obstacle_updates: ObstacleUpdates::default(),
            report_deadline: default_report_deadline(),
        }
    }
}

/// The controller's default wall-clock budget, the real-time target the report compares with.
fn default_report_deadline() -> f64 {
    ControllerSettings::default().solve_deadline
}

impl Scenario {
    /// Reads a scenario file; relative paths in it resolve against its folder.
    ///
    /// # Errors
    /// [`Error::Read`], or as [`Scenario::from_toml`] with the file named.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, dir, &path.display().to_string())
    }

    /// Parses scenario text; relative paths resolve against `dir`.
    ///
    /// # Errors
    /// [`Error::Parse`] for syntax, types, missing and unknown keys, [`Error::Invalid`] for
    /// values out of range, [`Error::Controller`] for the controller tables; each names the key.
    pub fn from_toml(text: &str, dir: &Path) -> Result<Self> {
        Self::parse(text, dir, "<text>")
    }

    /// Every scenario in `path`: the file itself, or every `*.toml` file of the folder in name
    /// order.
    ///
    /// # Errors
    /// As [`Scenario::from_file`], for the first file that fails, and [`Error::Invalid`] when a
    /// folder holds none or two scenarios share a name.
    pub fn load(path: impl AsRef<Path>) -> Result<Vec<Self>> {
        let path = path.as_ref();
        if !path.is_dir() {
            return Ok(vec![Self::from_file(path)?]);
        }
        let read_error = |source| Error::Read {
            path: path.to_path_buf(),
            source,
        };
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(read_error)?
            .map(|e| e.map(|e| e.path()))
            .collect::<std::io::Result<_>>()
            .map_err(read_error)?;
        files.retain(|f| f.extension().is_some_and(|e| e == "toml") && f.is_file());
        files.sort();
        if files.is_empty() {
            return Err(Error::Invalid {
                file: path.display().to_string(),
                field: ".".into(),
                problem: "the folder holds no *.toml scenario".into(),
            });
        }
        let scenarios = files.iter().map(Self::from_file).collect::<Result<Vec<_>>>()?;
        for (i, s) in scenarios.iter().enumerate() {
            if let Some(other) = scenarios[..i].iter().find(|o| o.name == s.name) {
                return Err(Error::Invalid {
                    file: s.source.clone(),
                    field: "name".into(),
                    problem: format!("`{}` is also the name of {}", s.name, other.source),
                });
            }
        }
        Ok(scenarios)
    }

    fn parse(text: &str, dir: &Path, source: &str) -> Result<Self> {
        let file_name = source.to_string();
        let parse_error = |field: String, message: String| Error::Parse {
            file: file_name.clone(),
            field,
            message,
        };
        let invalid = |field: &str, problem: String| Error::Invalid {
            file: file_name.clone(),
            field: field.to_string(),
            problem,
        };
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| parse_error(".".into(), e.to_string().trim_end().to_string()))?;
        let mut config_table = toml::Table::new();
        for key in CONFIG_KEYS {
            if let Some(value) = table.remove(key) {
                config_table.insert(key.to_string(), value);
            }
        }
        let file: File = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let field = e.path().to_string();
            parse_error(field, e.into_inner().message().to_string())
        })?;

        // Controller: inline tables or a referenced configuration file, not both.
        if let Some(config_file) = &file.config {
            if let Some(key) = config_table.keys().next() {
                return Err(invalid(
                    key,
                    format!("cannot be combined with `config = \"{config_file}\"`: give the file or the tables"),
                ));
            }
            let path = dir.join(config_file);
            let text = std::fs::read_to_string(&path).map_err(|source| Error::Read { path, source })?;
            config_table = text
                .parse()
                .map_err(|e: toml::de::Error| parse_error("config".into(), e.to_string().trim_end().to_string()))?;
        }
        let config = Config::from_table(config_table, dir).map_err(|source| Error::Controller {
            file: file_name.clone(),
            source,
        })?;
        let controller_mode = config.nmpc;

        if file.name.is_empty()
            || !file
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
        {
            return Err(invalid(
                "name",
                format!(
                    "{:?} must be non-empty ASCII letters, digits, '.', '_' or '-'",
                    file.name
                ),
            ));
        }
        let finite = |field: &str, values: &[f64]| {
            if values.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(invalid(field, format!("{values:?} must be finite")))
            }
        };
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(field, format!("{v} must be positive")))
            }
        };
        let pose = |field: &str, position: &[f64; 3], rotation: &[[f64; 3]; 3]| {
            finite(&format!("{field}.position"), position)?;
            let r = Matrix3::from_fn(|i, j| rotation[i][j]);
            pose_from_parts(&r, &Vector3::from(*position))
                .map_err(|e| invalid(&format!("{field}.rotation"), e.to_string()))
        };

        let robot = &config.robot;
        let start = match (&file.start.position, &file.start.rotation, &file.start.joints) {
            (None, None, Some(q)) => {
                finite("start.joints", q)?;
                let q = Vector6::from_column_slice(q);
                if !robot.limits().contains(&q, 0.0) {
                    return Err(invalid("start.joints", format!("{q:?} is outside the joint bounds")));
                }
                q
            }
            (Some(p), Some(r), None) => {
                let pose = pose("start", p, r)?;
                let solutions = robot
                    .inverse(&pose)
                    .map_err(|e| invalid("start.position", format!("not reachable: {e}")))?;
                solutions
                    .iter()
                    .find(|s| robot.limits().contains(&s.q, 0.0))
                    .map(|s| s.q)
                    .ok_or_else(|| invalid("start.position", "no IK solution within the joint bounds".into()))?
            }
            _ => {
                return Err(invalid(
                    "start",
                    "give either `position` and `rotation`, or `joints`".into(),
                ));
            }
        };

        let g = &file.goal;
        let goal = Goal {
            pose: pose("goal", &g.position, &g.rotation)?,
            t_start: g.t_start,
            duration: g.duration,
            position_tolerance: g.position_tolerance,
            orientation_tolerance: g.orientation_tolerance,
        };
        if !(goal.t_start.is_finite() && goal.t_start >= 0.0) {
            return Err(invalid(
                "goal.t_start",
                format!("{} s must be non-negative", goal.t_start),
            ));
        }
        if let Some(d) = goal.duration {
            positive("goal.duration", d)?;
        }
        positive("goal.position_tolerance", goal.position_tolerance)?;
        positive("goal.orientation_tolerance", goal.orientation_tolerance)?;
        positive("end_time", file.end_time)?;
        if file.end_time <= goal.t_start {
            return Err(invalid(
                "end_time",
                format!("{} s must be after goal.t_start = {} s", file.end_time, goal.t_start),
            ));
        }

        let height_band = match &file.height_band {
            None => (f64::NEG_INFINITY, f64::INFINITY),
            Some(b) => (b.z_min.unwrap_or(f64::NEG_INFINITY), b.z_max.unwrap_or(f64::INFINITY)),
        };
        if height_band.0.is_nan() || height_band.1.is_nan() || height_band.0 >= height_band.1 {
            return Err(invalid(
                "height_band",
                format!("z_min {} must be below z_max {}", height_band.0, height_band.1),
            ));
        }

        let mut obstacles = Vec::with_capacity(file.obstacles.len());
        for (i, o) in file.obstacles.iter().enumerate() {
            let field = |key: &str| format!("obstacles[{i}].{key}");
            finite(&field("center"), &o.center)?;
            finite(&field("velocity"), &o.velocity)?;
            positive(&field("radius"), o.radius)?;
            obstacles.push(Obstacle {
                name: o.name.clone().unwrap_or_else(|| format!("{}", i + 1)),
                center: Vector3::from(o.center),
                velocity: Vector3::from(o.velocity),
                radius: o.radius,
            });
        }
        let slots = config.controller.ocp.max_spheres;
        if obstacles.len() > slots {
            return Err(invalid(
                "obstacles",
                format!("{} obstacles, but ocp.max_spheres is {slots}", obstacles.len()),
            ));
        }
        if height_band != (f64::NEG_INFINITY, f64::INFINITY) && !config.controller.ocp.height_band {
            return Err(invalid("height_band", "needs ocp.height_band = true".into()));
        }

        let servo = match (&file.servo.model, file.servo.time_constant) {
            (ServoModel::Ideal, None) => Servo::Ideal,
            (ServoModel::Ideal, Some(_)) => {
                return Err(invalid(
                    "servo.time_constant",
                    "only for model = \"first_order\"".into(),
                ));
            }
            (ServoModel::FirstOrder, Some(t)) => {
                positive("servo.time_constant", t)?;
                Servo::FirstOrder { time_constant: t }
            }
            (ServoModel::FirstOrder, None) => {
                return Err(invalid(
                    "servo.time_constant",
                    "missing: model = \"first_order\" needs it".into(),
                ));
            }
        };
        let noise = match &file.noise {
            None => None,
            Some(n) => {
                if !(n.std_dev.is_finite() && n.std_dev >= 0.0) {
                    return Err(invalid("noise.std_dev", format!("{} must be non-negative", n.std_dev)));
                }
                Some(NoiseSettings {
                    std_dev: n.std_dev,
                    seed: n.seed,
                })
            }
        };
        positive("simulation.report_deadline", file.simulation.report_deadline)?;

        Ok(Self {
            title: file.title.unwrap_or_else(|| file.name.clone()),
            name: file.name,
            description: file.description.trim().to_string(),
            source: source.to_string(),
            config,
            controller_mode,
            start,
            goal,
            end_time: file.end_time,
            height_band,
            obstacles,
            servo,
            noise,
            obstacle_updates: file.simulation.obstacle_updates,
            report_deadline: file.simulation.report_deadline,
            timing: file.simulation.timing,
        })
    }

    /// The controller's settings of a run: the configured ones, with the deadline off in
    /// deterministic timing.
    pub fn controller_settings(&self) -> ControllerSettings {
        let mut settings = self.config.controller.clone();
        if self.timing == Timing::Deterministic {
            settings.solve_deadline = f64::INFINITY;
        }
        settings
    }

    /// The deadline a solve is judged by: the configured one when finite (also in deterministic
    /// timing, where it is not enforced), else `report_deadline`.
    pub fn judged_deadline(&self) -> f64 {
        let deadline = self.config.controller.solve_deadline;
        if deadline.is_finite() {
            deadline
        } else {
            self.report_deadline
        }
    }

    /// The obstacles as the controller takes them, `(centre at t, velocity, radius)`.
    pub fn obstacles_at(&self, t: f64) -> Vec<(Vector3<f64>, Vector3<f64>, f64)> {
        self.obstacles
            .iter()
            .map(|o| (o.center_at(t), o.velocity, o.radius))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
        name = "minimal"
        [start]
        position = [0.110, -0.350, -0.405]
        rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
        [goal]
        position = [0.780, 0.390, -0.405]
        rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
        t_start = 0.5
        duration = 1.5
    "#;

    fn parse(text: &str) -> Result<Scenario> {
        Scenario::from_toml(text, Path::new("."))
    }

    #[test]
    fn minimal_scenario_has_the_documented_defaults() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.end_time, 3.5);
        assert_eq!(s.servo, Servo::Ideal);
        assert_eq!(s.noise, None);
        assert_eq!(s.obstacle_updates, ObstacleUpdates::EveryCycle);
        assert_eq!(s.report_deadline, 0.030);
        assert_eq!(s.height_band, (f64::NEG_INFINITY, f64::INFINITY));
        assert_eq!(s.timing, Timing::RealTime);
        assert_eq!(s.config.controller.solve_deadline, 0.030);
        assert_eq!(s.controller_settings().solve_deadline, 0.030);
        assert_eq!(s.config.controller.cycle, 0.004);
        assert_eq!(s.goal.position_tolerance, 1e-3);
        assert_eq!(s.controller_mode, ControllerMode::Decomposed);
        let tool = s.config.robot.forward(&s.start).translation.vector;
        assert!((tool - Vector3::new(0.110, -0.350, -0.405)).norm() < 1e-9);
    }

    #[test]
    fn controller_tables_and_scenario_keys_are_read() {
        let text = format!(
            "{MINIMAL}\n{}",
            r#"
            [controller]
            nmpc = "full"
            solve_deadline = 0.02
            control_horizon = 0.02
            [ocp.weights]
            mu_u = 2e4
            [height_band]
            z_min = -0.228
            [[obstacles]]
            name = "I"
            center = [0.4, 0.0, -0.4]
            velocity = [-0.03, 0.045, 0]
            radius = 0.05
            [servo]
            model = "first_order"
            time_constant = 0.01
            [noise]
            std_dev = 1e-4
            seed = 3
            [simulation]
            obstacle_updates = "once"
            timing = "deterministic"
            "#
        );
        let s = parse(&text).unwrap();
        assert_eq!(s.controller_mode, ControllerMode::Full);
        assert_eq!(s.config.controller.solve_deadline, 0.02);
        assert_eq!(s.timing, Timing::Deterministic);
        assert_eq!(s.controller_settings().solve_deadline, f64::INFINITY);
        assert_eq!(s.judged_deadline(), 0.02);
        assert_eq!(s.config.controller.control_horizon, 0.02);
        assert_eq!(s.config.controller.ocp.weights.mu_u, 2e4);
        assert_eq!(s.height_band, (-0.228, f64::INFINITY));
        assert_eq!(s.obstacles.len(), 1);
        let c = s.obstacles[0].center_at(2.0);
        assert!((c - Vector3::new(0.34, 0.09, -0.4)).norm() < 1e-12);
        assert_eq!(s.servo, Servo::FirstOrder { time_constant: 0.01 });
        assert_eq!(s.noise, Some(NoiseSettings { std_dev: 1e-4, seed: 3 }));
        assert_eq!(s.obstacle_updates, ObstacleUpdates::Once);
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            ("name = \"x\"\n", "start"),
            (
                "name = \"bad name\"\n[start]\njoints = [0,0,0,0,0,0]\n[goal]\nposition = [0.78,0.39,-0.4]\nrotation = [[-1,0,0],[0,1,0],[0,0,-1]]\nt_start = 0.5",
                "name",
            ),
        ];
        for (text, field) in cases {
            let message = parse(text).unwrap_err().to_string();
            assert!(message.contains(field), "{text:?}: {message:?} does not name {field}");
        }
        let with = |extra: &str| format!("{MINIMAL}\n{extra}");
        let cases = [
            (
                "[[obstacles]]\ncenter = [0, 0, 0]\nradius = \"big\"",
                "obstacles[0].radius",
            ),
            ("[[obstacles]]\ncenter = [0, 0]\nradius = 0.1", "obstacles[0].center"),
            (
                "[[obstacles]]\ncenter = [0, 0, 0]\nradius = 0.1\n[[obstacles]]\ncenter = [0, 0, 0]\nradius = -0.1",
                "obstacles[1].radius",
            ),
            ("[[obstacles]]\ncentre = [0, 0, 0]\nradius = 0.1", "centre"),
            ("[height_band]\nz_min = -0.1\nz_max = -0.2", "height_band"),
            ("[servo]\nmodel = \"first_order\"", "servo.time_constant"),
            ("[servo]\nmodel = \"laggy\"", "servo.model"),
            ("[noise]\nstd_dev = -1.0", "noise.std_dev"),
            ("[simulation]\nobstacle_update = \"once\"", "obstacle_update"),
            ("[ocp]\nintervalls = 3", "intervalls"),
            ("[controller]\ncycle = -1.0", "controller.cycle"),
            ("[controller]\nnmpc = \"both\"", "controller.nmpc"),
            ("end_time = 0.2", "end_time"),
        ];
        for (extra, field) in cases {
            let message = parse(&with(extra)).unwrap_err().to_string();
            assert!(message.contains(field), "{extra:?}: {message:?} does not name {field}");
        }
        // Keys before the first table header are top-level.
        let message = parse(&format!("config = \"other.toml\"\n{MINIMAL}\n[ocp]\ndt = 0.01"))
            .unwrap_err()
            .to_string();
        assert!(message.contains("`ocp`") && message.contains("config"), "{message}");
        let message = parse(&MINIMAL.replace("t_start = 0.5", "t_start = \"soon\""))
            .unwrap_err()
            .to_string();
        assert!(message.contains("goal.t_start"), "{message}");
        let message = parse(&MINIMAL.replace(
            "[[-1, 0, 0], [0, 1, 0], [0, 0, -1]]\n        [goal]",
            "[[2, 0, 0], [0, 1, 0], [0, 0, -1]]\n        [goal]",
        ))
        .unwrap_err()
        .to_string();
        assert!(message.contains("start.rotation"), "{message}");
    }
}
