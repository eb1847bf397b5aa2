//! Robot description files (TOML): DH rows or OPW parameters, base, tool and joint limits.
//!
//! Lengths are in metres, angles in degrees (as in data sheets), time in seconds:
//!
//! ```toml
//! name = "Staubli TX2-90"
//! [base]                                 # world <- frame 0; optional, default identity
//! translation = [0.0, 0.0, -0.478]
//! rpy_deg = [0.0, 0.0, 0.0]              # roll, pitch, yaw about fixed x, y, z; optional
//! [tool]                                 # flange <- tool frame {e}; optional
//! translation = [0.0, 0.0, 0.150]
//!
//! [[joints]]                             # six of these, J1 first
//! a = 0.050                              # DH row (leave the four out when [opw] is given)
//! alpha_deg = -90.0
//! d = 0.478
//! theta_offset_deg = 0.0
//! direction = 1                          # optional, +1 or -1
//! position_min_deg = -180.0
//! position_max_deg = 180.0
//! velocity_deg_s = 265.0
//! acceleration_deg_s2 = 662.5            # optional: default 2.5 velocity per second
//! jerk_deg_s3 = 6625.0                   # optional: default 10 acceleration per second
//! ```
//!
//! Instead of the DH values, an `[opw]` table gives OPW parameters, inline
//! (`a1 = …`, …, `c4 = …`, `offsets_deg = […]`, `sign_corrections = […]`) or as
//! `file = "opw_parameters_tx2_90.yaml"`, a ROS-Industrial file relative to the TOML file.
//!
//! Unknown keys are errors, so a typo never silently falls back to a default; every error names
//! the field it is about.

use crate::dh::DhRow;
use crate::error::{Error, Result};
use crate::opw::OpwParameters;
use crate::robot::{ACCELERATION_RAMP_TIME, JERK_RAMP_TIME, JOINTS, JointLimits, Robot};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector6};
use serde::Deserialize;
use std::path::Path;

/// A rigid transform in a robot file.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformSpec {
    /// Translation, metres.
    #[serde(default)]
    pub translation: [f64; 3],
    /// Roll, pitch, yaw about the fixed x, y, z axes, degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

impl TransformSpec {
    fn isometry(&self, field: &str) -> Result<Isometry3<f64>> {
        if self
            .translation
            .iter()
            .chain(self.rpy_deg.iter())
            .any(|v| !v.is_finite())
        {
            return Err(Error::InvalidRobot {
                field: field.into(),
                problem: "values must be finite".into(),
            });
        }
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Ok(Isometry3::from_parts(
            Translation3::from(self.translation),
            UnitQuaternion::from_euler_angles(r, p, y),
        ))
    }
}

/// One `[[joints]]` entry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// DH `a`, metres.
    pub a: Option<f64>,
    /// DH `alpha`, degrees.
    pub alpha_deg: Option<f64>,
    /// DH `d`, metres.
    pub d: Option<f64>,
    /// DH `theta` offset, degrees.
    pub theta_offset_deg: Option<f64>,
    /// Joint direction ±1 (default +1).
    pub direction: Option<f64>,
    /// Lower position limit, degrees.
    pub position_min_deg: f64,
    /// Upper position limit, degrees.
    pub position_max_deg: f64,
    /// Speed limit, degrees per second.
    pub velocity_deg_s: f64,
    /// Acceleration limit, degrees per second squared.
    pub acceleration_deg_s2: Option<f64>,
    /// Jerk limit, degrees per second cubed.
    pub jerk_deg_s3: Option<f64>,
}

/// The `[opw]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpwSpec {
    /// A ROS-Industrial `opw_parameters_*.yaml` file, relative to the robot file.
    pub file: Option<String>,
    /// See [`OpwParameters`]; required unless `file` is given.
    pub a1: Option<f64>,
    /// See [`OpwParameters`].
    pub a2: Option<f64>,
    /// See [`OpwParameters`].
    pub b: Option<f64>,
    /// See [`OpwParameters`].
    pub c1: Option<f64>,
    /// See [`OpwParameters`].
    pub c2: Option<f64>,
    /// See [`OpwParameters`].
    pub c3: Option<f64>,
    /// See [`OpwParameters`].
    pub c4: Option<f64>,
    /// Joint offsets, degrees (default 0).
    pub offsets_deg: Option<[f64; 6]>,
    /// Joint sign corrections ±1 (default +1).
    pub sign_corrections: Option<[f64; 6]>,
}

/// A robot description as read from TOML. Embed it in other files (`[robot]` of a controller
/// configuration) and turn it into a [`Robot`] with [`RobotSpec::build`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Display name.
    pub name: String,
    /// World ← base transform.
    #[serde(default)]
    pub base: TransformSpec,
    /// Flange ← tool transform.
    #[serde(default)]
    pub tool: TransformSpec,
    /// OPW parameters instead of DH rows.
    pub opw: Option<OpwSpec>,
    /// The six joints, J1 first.
    pub joints: Vec<JointSpec>,
}

fn invalid(field: impl Into<String>, problem: impl Into<String>) -> Error {
    Error::InvalidRobot {
        field: field.into(),
        problem: problem.into(),
    }
}

/// Renames a model-level field (`joints[2].alpha`) to the file's key (`joints[2].alpha_deg`).
fn file_field(field: &str) -> String {
    const KEYS: [(&str, &str); 8] = [
        (".alpha", ".alpha_deg"),
        (".theta_offset", ".theta_offset_deg"),
        (".position_min", ".position_min_deg"),
        (".position_max", ".position_max_deg"),
        (".position", ".position_min_deg/position_max_deg"),
        (".velocity", ".velocity_deg_s"),
        (".acceleration", ".acceleration_deg_s2"),
        (".jerk", ".jerk_deg_s3"),
    ];
    KEYS.iter().find(|(model, _)| field.ends_with(model)).map_or_else(
        || field.to_string(),
        |(model, key)| format!("{}{key}", &field[..field.len() - model.len()]),
    )
}

impl RobotSpec {
    /// Parses a robot file's text.
    ///
    /// # Errors
    /// [`Error::Parse`] for TOML syntax, types and unknown keys (the message names the key and
    /// line).
    pub fn parse(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::Parse(e.to_string()))
    }

    /// Builds the robot. Relative file names (`[opw] file`) are resolved against `dir`.
    ///
    /// # Errors
    /// [`Error::InvalidRobot`] naming the file's field; [`Error::Parse`] for a referenced OPW
    /// file that does not parse.
    pub fn build(&self, dir: &Path) -> Result<Robot> {
        if self.joints.len() != JOINTS {
            return Err(invalid(
                "joints",
                format!("expected {JOINTS} [[joints]] entries, found {}", self.joints.len()),
            ));
        }
        let base = self.base.isometry("base")?;
        let tool = self.tool.isometry("tool")?;
        let dh = match &self.opw {
            Some(opw) => self.opw_rows(opw, dir)?,
            None => self.dh_rows()?,
        };
        let deg = |f: fn(&JointSpec) -> f64| Vector6::from_fn(|i, _| f(&self.joints[i]).to_radians());
        let velocity = deg(|j| j.velocity_deg_s);
        let acceleration = Vector6::from_fn(|i, _| {
            self.joints[i]
                .acceleration_deg_s2
                .map_or(velocity[i] / ACCELERATION_RAMP_TIME, f64::to_radians)
        });
        let jerk = Vector6::from_fn(|i, _| {
            self.joints[i]
                .jerk_deg_s3
                .map_or(acceleration[i] / JERK_RAMP_TIME, f64::to_radians)
        });
        let limits = JointLimits {
            position_min: deg(|j| j.position_min_deg),
            position_max: deg(|j| j.position_max_deg),
            velocity,
            acceleration,
            jerk,
        };
        Robot::new(self.name.clone(), dh, base, tool, limits).map_err(|e| match e {
            Error::InvalidRobot { field, problem } => Error::InvalidRobot {
                field: file_field(&field),
                problem,
            },
            other => other,
        })
    }

    fn dh_rows(&self) -> Result<[DhRow; JOINTS]> {
        let mut rows = [DhRow::new(0.0, 0.0, 0.0, 0.0); JOINTS];
        for (i, j) in self.joints.iter().enumerate() {
            let need = |v: Option<f64>, key: &str| {
                v.ok_or_else(|| {
                    invalid(
                        format!("joints[{i}].{key}"),
                        "missing (give the DH row, or an [opw] table)",
                    )
                })
            };
            rows[i] = DhRow {
                a: need(j.a, "a")?,
                alpha: need(j.alpha_deg, "alpha_deg")?.to_radians(),
                d: need(j.d, "d")?,
                theta_offset: need(j.theta_offset_deg, "theta_offset_deg")?.to_radians(),
                direction: j.direction.unwrap_or(1.0),
            };
        }
        Ok(rows)
    }

    fn opw_rows(&self, opw: &OpwSpec, dir: &Path) -> Result<[DhRow; JOINTS]> {
        for (i, j) in self.joints.iter().enumerate() {
            if j.a.is_some()
                || j.alpha_deg.is_some()
                || j.d.is_some()
                || j.theta_offset_deg.is_some()
                || j.direction.is_some()
            {
                return Err(invalid(
                    format!("joints[{i}]"),
                    "DH values and direction must be left out when [opw] is given",
                ));
            }
        }
        let params = match &opw.file {
            Some(file) => {
                let inline = [opw.a1, opw.a2, opw.b, opw.c1, opw.c2, opw.c3, opw.c4];
                if inline.iter().any(Option::is_some) || opw.offsets_deg.is_some() || opw.sign_corrections.is_some() {
                    return Err(invalid("opw.file", "give either a file or inline parameters, not both"));
                }
                let path = dir.join(file);
                let text = read_text_file(&path)
                    .map_err(|e| invalid("opw.file", format!("cannot read {}: {e}", path.display())))?;
                OpwParameters::from_ros_yaml(&text)?
            }
            None => {
                let need = |v: Option<f64>, key: &str| v.ok_or_else(|| invalid(format!("opw.{key}"), "missing"));
                OpwParameters {
                    a1: need(opw.a1, "a1")?,
                    a2: need(opw.a2, "a2")?,
                    b: need(opw.b, "b")?,
                    c1: need(opw.c1, "c1")?,
                    c2: need(opw.c2, "c2")?,
                    c3: need(opw.c3, "c3")?,
                    c4: need(opw.c4, "c4")?,
                    offsets: opw.offsets_deg.unwrap_or([0.0; 6]).map(f64::to_radians),
                    sign_corrections: opw.sign_corrections.unwrap_or([1.0; 6]),
                }
            }
        };
        params.validate()?;
        Ok(params.dh())
    }
}

impl Robot {
    /// Reads a robot from TOML text; relative file names resolve against the current directory.
    ///
    /// # Errors
    /// As [`RobotSpec::parse`] and [`RobotSpec::build`].
    pub fn from_toml(text: &str) -> Result<Self> {
        RobotSpec::parse(text)?.build(Path::new("."))
    }

    /// Reads a robot file; relative file names resolve against the file's folder.
    ///
    /// # Errors
    /// [`Error::Parse`] when the file cannot be read, else as [`Robot::from_toml`].
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read_text_file(path).map_err(|e| Error::Parse(format!("cannot read {}: {e}", path.display())))?;
        RobotSpec::parse(&text)?.build(path.parent().unwrap_or(Path::new(".")))
    }
}

/// Longest configuration or robot file read, bytes: a path that names a device (`/dev/zero`) or a
/// huge file must fail, not read without bound.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Reads a text file of at most [`MAX_FILE_BYTES`].
///
/// # Errors
/// The I/O error, or `InvalidData` for a longer file or one that is not UTF-8.
pub fn read_text_file(path: impl AsRef<Path>) -> std::io::Result<String> {
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_FILE_BYTES + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("longer than {MAX_FILE_BYTES} bytes"),
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    const TX2_90: &str = include_str!("../robots/staubli_tx2_90.toml");
    const TX2_90_OPW: &str = include_str!("../robots/staubli_tx2_90_opw.toml");

    fn robots_dir() -> &'static Path {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/robots"))
    }

    #[test]
    fn shipped_files_are_the_built_in_tx2_90() {
        let built_in = Robot::staubli_tx2_90();
        let from_dh = Robot::from_toml_file(robots_dir().join("staubli_tx2_90.toml")).unwrap();
        let from_opw = Robot::from_toml_file(robots_dir().join("staubli_tx2_90_opw.toml")).unwrap();
        let mut rng = StdRng::seed_from_u64(5);
        for r in [&from_dh, &from_opw] {
            assert!((r.limits().jerk - built_in.limits().jerk).norm() < 1e-9);
            assert!((r.limits().position_max - built_in.limits().position_max).norm() < 1e-12);
            for _ in 0..200 {
                let q = Vector6::from_fn(|_, _| rng.random_range(-3.0..3.0));
                let (a, b) = (r.forward(&q), built_in.forward(&q));
                assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
                assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
            }
        }
    }

    fn err(text: &str) -> String {
        RobotSpec::parse(text)
            .and_then(|s| s.build(robots_dir()))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_files_name_the_field_and_the_problem() {
        let typo = TX2_90.replacen("alpha_deg", "alpah_deg", 1);
        assert!(err(&typo).contains("alpah_deg"), "{}", err(&typo));
        let order = TX2_90.replacen("position_min_deg = -130.0", "position_min_deg = 150.0", 1);
        let e = err(&order);
        assert!(
            e.contains("joints[1].position_min_deg") && e.contains("not below"),
            "{e}"
        );
        let jerk = TX2_90.replacen(
            "velocity_deg_s = 315.0",
            "velocity_deg_s = 315.0\njerk_deg_s3 = -1.0",
            1,
        );
        assert!(err(&jerk).contains("joints[2].jerk_deg_s3"), "{}", err(&jerk));
        let wrist = TX2_90.replacen(
            "d = 0.0\ntheta_offset_deg = 0.0\nposition_min_deg = -115.0",
            "d = 0.02\ntheta_offset_deg = 0.0\nposition_min_deg = -115.0",
            1,
        );
        assert!(err(&wrist).contains("joints[4].d"), "{}", err(&wrist));
        let missing = TX2_90.replacen("d = 0.478\n", "", 1);
        assert!(err(&missing).contains("joints[0].d"), "{}", err(&missing));
        let five = TX2_90.rsplit_once("[[joints]]").unwrap().0.to_string();
        assert!(err(&five).contains("found 5"), "{}", err(&five));
        let both = TX2_90_OPW.replacen("file = ", "a1 = 0.05\nfile = ", 1);
        assert!(err(&both).contains("opw.file"), "{}", err(&both));
        let mixed = TX2_90_OPW.replacen("position_min_deg = -180.0", "a = 0.1\nposition_min_deg = -180.0", 1);
        assert!(err(&mixed).contains("joints[0]"), "{}", err(&mixed));
        let syntax = "name = \"x\"\n[[joints]\n";
        assert!(err(syntax).contains("line 2"), "{}", err(syntax));
    }

    #[test]
    fn inline_opw_with_degrees_offsets() {
        let text = TX2_90_OPW.replacen(
            "file = \"opw_parameters_tx2_90.yaml\"",
            "a1 = 0.05\na2 = 0.0\nb = 0.05\nc1 = 0.478\nc2 = 0.425\nc3 = 0.425\nc4 = 0.1\noffsets_deg = [0, 0, 0, 0, 0, 90]",
            1,
        );
        let r = RobotSpec::parse(&text).unwrap().build(robots_dir()).unwrap();
        // q_opw = q - offset: J6 at +90° in robot terms is the OPW zero.
        let q = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!(
            r.forward(&q)
                .rotation
                .angle_to(&Robot::staubli_tx2_90().forward(&Vector6::zeros()).rotation)
                < 1e-12
        );
    }

    #[test]
    fn unbounded_files_are_refused() {
        let e = Robot::from_toml_file("/dev/zero").unwrap_err().to_string();
        assert!(e.contains("longer than"), "{e}");
    }
}
