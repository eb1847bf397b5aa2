//! The configuration file: one TOML format for the Rust API, the C ABI and the simulator.
//!
//! Every table is optional; a missing table or key keeps the paper's default, and an unknown key
//! is an error that names it, so a typo never falls back to a default silently.
//!
//! ```toml
//! mode = "synchronous"        # or "background" (the C ABI's solver thread); default synchronous
//!
//! [robot]                     # default: the built-in Staubli TX2-90 (paper Table 2)
//! file = "robots/staubli_tx2_90.toml"   # a robot file, relative to this file's folder ...
//! # ... or the robot file's keys inline: name = "...", [robot.tool], [[robot.joints]], ...
//!
//! [controller]                # nmpc::ControllerSettings without ocp and planner
//! nmpc = "decomposed"         # or "full" (ControllerMode; see below); default decomposed
//! cycle = 0.004
//! control_horizon = 0.040
//! orientation_gain = [20.0, 20.0, 20.0]
//! solve_deadline = 0.030      # inf: no deadline (deterministic)
//! max_failures = 3
//! deviation_tolerance = 0.05
//! orientation_feedforward = true
//! orientation_braking = 0.5
//!
//! [ocp]                       # settings::OcpSettings
//! formulation = "differential"          # or "direct"
//! dt = 0.010
//! intervals = 10
//! tail_intervals = 5
//! tail_dt = 0.1
//! elbow_margin = 0.05
//! max_spheres = 4
//! height_band = true
//! sphere_penalty = 1e9
//! band_penalty = 1e9
//! sphere_decay = 0.03
//! tol = 1e-8
//! max_iter = 300
//! [ocp.weights]
//! mu_u = 1e4
//! mu_qdd = 1e2
//! mu_p = 1e10
//!
//! [planner]                   # nmpc_planner::Settings
//! sample_period = 0.01
//! ```
//!
//! The full list of keys, with units and defaults, is the field documentation of
//! [`ControllerSettings`], [`OcpSettings`] and [`nmpc_planner::Settings`].
//!
//! `controller.nmpc` is the [`ControllerMode`] ([`Config::nmpc`]): `"decomposed"` (the paper's
//! method) or `"full"` (the full 6-DOF baseline, whose `ocp.formulation` picks the paper's full
//! system, `"differential"`, or the direct one). Both are the one controller
//! [`Nmpc`](crate::Nmpc) over their OCP ([`ControllerMode::build`]); the simulator, the benchmarks
//! and the C ABI (in both execution modes) run either.

use crate::error::{Error, Result};
use crate::full::ControllerMode;
use crate::nmpc::ControllerSettings;
use crate::settings::OcpSettings;
use nmpc_kinematics::{Robot, RobotSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the C ABI runs the solver (the Rust [`crate::Controller`] is always synchronous).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ExecutionMode {
    /// The OCP is solved inside `step()` when the control horizon is due: deterministic, for
    /// simulations and benchmarks.
    #[default]
    Synchronous,
    /// A solver thread solves continuously from the latest state; `step()` only interpolates and
    /// never waits for it.
    Background,
}

/// A parsed and validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// The robot.
    pub robot: Robot,
    /// Every setting of the controller, the OCP and the planner.
    pub controller: ControllerSettings,
    /// Execution mode of the C ABI.
    pub mode: ExecutionMode,
    /// Which NMPC to build (`controller.nmpc`).
    pub nmpc: ControllerMode,
}

impl Default for Config {
    /// The paper's set-up: the TX2-90 with every default.
    fn default() -> Self {
        Self {
            robot: Robot::staubli_tx2_90(),
            controller: ControllerSettings::default(),
            mode: ExecutionMode::default(),
            nmpc: ControllerMode::default(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    #[serde(default)]
    mode: ExecutionMode,
    robot: Option<toml::Table>,
    #[serde(default)]
    controller: ControllerSettings,
    #[serde(default)]
    ocp: OcpSettings,
    #[serde(default)]
    planner: nmpc_planner::Settings,
}

impl Config {
    /// Parses configuration text; relative file names resolve against `dir`. Empty text gives
    /// [`Config::default`].
    ///
    /// # Errors
    /// [`Error::Config`] for syntax, types and unknown keys (the message names the key and
    /// line), and for a robot that does not build; [`Error::InvalidSettings`] naming the field
    /// of a value out of range.
    pub fn from_toml(text: &str, dir: &Path) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Error::Config(e.to_string()))?;
        Self::from_table(table, dir)
    }

    /// Reads a configuration file; relative file names resolve against its folder.
    ///
    /// # Errors
    /// [`Error::Config`] when the file cannot be read, else as [`Config::from_toml`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = nmpc_kinematics::read_text_file(path)
            .map_err(|e| Error::Config(format!("cannot read {}: {e}", path.display())))?;
        Self::from_toml(&text, path.parent().unwrap_or(Path::new("."))).map_err(|e| match e {
            Error::Config(message) => Error::Config(format!("{}: {message}", path.display())),
            other => other,
        })
    }

    /// Builds a configuration from an already parsed table, e.g. the configuration part of a
    /// simulator scenario; relative file names resolve against `dir`.
    ///
    /// # Errors
    /// As [`Config::from_toml`].
    pub fn from_table(mut table: toml::Table, dir: &Path) -> Result<Self> {
        // `controller.nmpc` picks the controller; it is not one of the settings.
        let nmpc = match table.get_mut("controller") {
            Some(toml::Value::Table(controller)) => match controller.remove("nmpc") {
                None => ControllerMode::default(),
                Some(value) => value
                    .try_into()
                    .map_err(|e: toml::de::Error| Error::Config(format!("controller.nmpc: {}", e.message())))?,
            },
            _ => ControllerMode::default(),
        };
        let file: ConfigFile = table
            .try_into()
            .map_err(|e: toml::de::Error| Error::Config(e.to_string()))?;
        let robot = match file.robot {
            None => Robot::staubli_tx2_90(),
            Some(robot) => build_robot(robot, dir)?,
        };
        let mut controller = file.controller;
        controller.ocp = file.ocp;
        controller.planner = file.planner;
        controller.validate()?;
        controller.planner.validate()?;
        Ok(Self {
            robot,
            controller,
            mode: file.mode,
            nmpc,
        })
    }
}

/// `[robot]`: either `file = "…"` alone, or a robot file's keys inline.
fn build_robot(mut table: toml::Table, dir: &Path) -> Result<Robot> {
    let robot_error = |e: nmpc_kinematics::Error| Error::Config(format!("robot: {e}"));
    match table.remove("file") {
        Some(toml::Value::String(file)) => {
            if let Some(key) = table.keys().next() {
                return Err(Error::Config(format!(
                    "robot: `{key}` cannot be combined with `file`: give the file or the robot inline"
                )));
            }
            let path: PathBuf = dir.join(file);
            Robot::from_toml_file(&path).map_err(robot_error)
        }
        Some(other) => Err(Error::Config(format!(
            "robot.file: expected a string, found {}",
            other.type_str()
        ))),
        None => {
            let spec: RobotSpec = table
                .try_into()
                .map_err(|e: toml::de::Error| Error::Config(format!("robot: {e}")))?;
            spec.build(dir).map_err(robot_error)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::Formulation;

    #[test]
    fn empty_text_is_the_paper_default() {
        let config = Config::from_toml("", Path::new(".")).unwrap();
        assert_eq!(config.controller, ControllerSettings::default());
        assert_eq!(config.mode, ExecutionMode::Synchronous);
        assert_eq!(config.robot.name(), Robot::staubli_tx2_90().name());
    }

    #[test]
    fn every_table_is_read() {
        let text = r#"
            mode = "background"
            [controller]
            control_horizon = 0.02
            orientation_gain = [10.0, 11.0, 12.0]
            solve_deadline = inf
            [ocp]
            formulation = "direct"
            intervals = 20
            [ocp.weights]
            mu_p = 1e9
            [planner]
            sample_period = 0.005
        "#;
        let config = Config::from_toml(text, Path::new(".")).unwrap();
        assert_eq!(config.mode, ExecutionMode::Background);
        let c = &config.controller;
        assert_eq!(c.control_horizon, 0.02);
        assert_eq!(c.orientation_gain.as_slice(), &[10.0, 11.0, 12.0]);
        assert_eq!(c.solve_deadline, f64::INFINITY);
        assert_eq!(c.cycle, 0.004, "missing keys keep their defaults");
        assert_eq!(c.ocp.formulation, Formulation::Direct);
        assert_eq!(c.ocp.intervals, 20);
        assert_eq!(c.ocp.weights.mu_p, 1e9);
        assert_eq!(c.ocp.weights.mu_u, 1e4);
        assert_eq!(c.planner.sample_period, 0.005);
    }

    #[test]
    fn controller_mode_is_read() {
        let dir = Path::new(".");
        let config = Config::from_toml("", dir).unwrap();
        assert_eq!(
            (config.nmpc, config.controller),
            (ControllerMode::Decomposed, ControllerSettings::default())
        );
        let text = "[controller]\nnmpc = \"full\"\ncycle = 0.002\n[ocp]\nformulation = \"direct\"";
        let config = Config::from_toml(text, dir).unwrap();
        assert_eq!(config.nmpc, ControllerMode::Full);
        assert_eq!(
            config.controller.cycle, 0.002,
            "the other [controller] keys are still read"
        );
        assert_eq!(config.controller.ocp.formulation, Formulation::Direct);
        let decomposed = Config::from_toml("[controller]\nnmpc = \"decomposed\"", dir).unwrap();
        assert_eq!(decomposed.nmpc, ControllerMode::Decomposed);
        assert_eq!(decomposed.controller, ControllerSettings::default());
        let message = Config::from_toml("[controller]\nnmpc = 1", dir)
            .unwrap_err()
            .to_string();
        assert!(message.contains("controller.nmpc"), "{message}");
    }

    #[test]
    fn robot_from_a_file_and_inline() {
        let robots = Path::new(env!("CARGO_MANIFEST_DIR")).join("../kinematics/robots");
        let from_file = Config::from_toml("[robot]\nfile = \"staubli_tx2_90.toml\"", &robots).unwrap();
        let inline = std::fs::read_to_string(robots.join("staubli_tx2_90.toml")).unwrap();
        // Inline: the robot file's keys under [robot] (its sub-tables become [robot.*]).
        let inline = inline
            .replace("[base]", "[robot.base]")
            .replace("[tool]", "[robot.tool]")
            .replace("[[joints]]", "[[robot.joints]]");
        let inline = format!("[robot]\n{inline}");
        let inline = Config::from_toml(&inline, &robots).unwrap();
        let q = nalgebra::Vector6::new(0.1, -0.4, 1.2, 0.3, 0.7, -0.2);
        let builtin = Robot::staubli_tx2_90();
        for robot in [&from_file.robot, &inline.robot] {
            let d = robot.forward(&q).translation.vector - builtin.forward(&q).translation.vector;
            assert!(d.norm() < 1e-12);
        }
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            ("[ocp]\ndt = -1.0", "ocp.dt"),
            ("[ocp]\nintervalls = 3", "intervalls"),
            ("[controller]\ncycle = \"fast\"", "cycle"),
            ("[controller]\ncontrol_horizon = 0.001", "controller.control_horizon"),
            // Within half an interval of the default 10 ms grid: no authority (ControllerSettings).
            ("[controller]\ncontrol_horizon = 0.004", "controller.control_horizon"),
            ("mode = \"sometimes\"", "sometimes"),
            ("[robot]\nfile = \"missing.toml\"", "missing.toml"),
            ("[robot]\nfile = \"x.toml\"\nname = \"y\"", "name"),
            ("[planner]\nsample_period = 0.0", "sample_period"),
            ("[robot]\nfile = \"/dev/zero\"", "longer than"),
            ("[ocp.weights]\nmu_p = -1.0", "ocp.weights.mu_p"),
            ("[controller]\nnmpc = \"partial\"", "controller.nmpc"),
        ];
        for (text, field) in cases {
            let message = Config::from_toml(text, Path::new(".")).unwrap_err().to_string();
            assert!(message.contains(field), "{text:?}: {message:?} does not name {field}");
        }
    }

    /// Re-solving every robot cycle is accepted on a grid fine enough for it.
    #[test]
    fn a_solve_every_cycle_needs_a_fine_grid() {
        let text = "[controller]\ncontrol_horizon = 0.004\n[ocp]\ndt = 0.004\nintervals = 25";
        let config = Config::from_toml(text, Path::new(".")).unwrap();
        assert_eq!(config.controller.control_horizon, 0.004);
    }
}
