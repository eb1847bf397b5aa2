//! The time series of a run: per cycle, the tool and wrist positions of the simulated arm and of
//! the reference, the tracking errors and the clearances. Metrics, plots and the CSV read it.
//!
//! * Tool position error `p̃_w^e = p_w,des^e − p_w^e` (the paper's Figure 3b sign).
//! * Orientation error `ẽ` of eq. (11) between the reference and the simulated tool orientation,
//!   with the desired quaternion put on the current one's hemisphere (as the controller does).
//! * Wrist clearance: `|p_w^ζ − c_i(t)| − (r_i + d_f + sqrt(a_e² + d_e²))`, the margin of (10f)
//!   to the widened sphere; tool clearance: `|p_w^e − c_i(t)| − r_i`, the tool tip's distance to
//!   the physical sphere. Both are the minimum over the obstacles (`+∞` without any).

use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::simulation::Run;
use nalgebra::{Vector3, Vector6};
use nmpc_kinematics::{orientation_error, same_hemisphere};
use std::io::Write;
use std::path::Path;

/// Derived quantities of one cycle.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Time, s.
    pub t: f64,
    /// Tool position of the simulated arm, m.
    pub tool: Vector3<f64>,
    /// Reference tool position, m.
    pub tool_reference: Vector3<f64>,
    /// Wrist point of the simulated arm, m.
    pub wrist: Vector3<f64>,
    /// Reference wrist point, m.
    pub wrist_reference: Vector3<f64>,
    /// `p_w,des^e − p_w^e`, m.
    pub position_error: Vector3<f64>,
    /// `ẽ` of eq. (11).
    pub orientation_error: Vector3<f64>,
    /// Tool position error against the goal pose, m.
    pub goal_position_error: f64,
    /// `|ẽ|` against the goal orientation.
    pub goal_orientation_error: f64,
    /// Wrist point to the nearest widened sphere, m.
    pub wrist_clearance: f64,
    /// Index of that sphere (`None` without obstacles).
    pub wrist_obstacle: Option<usize>,
    /// Tool tip to the nearest physical sphere, m.
    pub tool_clearance: f64,
    /// Index of that sphere.
    pub tool_obstacle: Option<usize>,
}

/// The derived time series of a run, with the run itself.
#[derive(Debug, Clone)]
pub struct Trace {
    /// The run.
    pub run: Run,
    /// One row per sample of the run.
    pub rows: Vec<Row>,
}

/// Minimum of `distance(i) ` over the obstacles, with its index.
fn nearest(count: usize, distance: impl Fn(usize) -> f64) -> (f64, Option<usize>) {
    (0..count)
        .map(|i| (distance(i), Some(i)))
        .fold((f64::INFINITY, None), |a, b| if b.0 < a.0 { b } else { a })
}

impl Trace {
    /// Derives the time series of `run` of `scenario`.
    pub fn new(scenario: &Scenario, run: Run) -> Self {
        let robot = &scenario.config.robot;
        let reach = robot.wrist_reach();
        let arm = |q: &Vector6<f64>| Vector3::new(q[0], q[1], q[2]);
        let goal = &scenario.goal.pose;
        let obstacles = &scenario.obstacles;
        let rows = run
            .samples
            .iter()
            .map(|s| {
                let tool = robot.forward(&s.q);
                let reference = robot.forward(&s.reference);
                let wrist = robot.wrist_point(&arm(&s.q));
                let p = tool.translation.vector;
                let error = |desired: &nalgebra::UnitQuaternion<f64>| {
                    orientation_error(&same_hemisphere(desired, &tool.rotation), &tool.rotation)
                };
                let (wrist_clearance, wrist_obstacle) = nearest(obstacles.len(), |i| {
                    let o = &obstacles[i];
                    (wrist - o.center_at(s.t)).norm() - (o.radius + reach)
                });
                let (tool_clearance, tool_obstacle) = nearest(obstacles.len(), |i| {
                    let o = &obstacles[i];
                    (p - o.center_at(s.t)).norm() - o.radius
                });
                Row {
                    t: s.t,
                    tool: p,
                    tool_reference: reference.translation.vector,
                    wrist,
                    wrist_reference: robot.wrist_point(&arm(&s.reference)),
                    position_error: reference.translation.vector - p,
                    orientation_error: error(&reference.rotation),
                    goal_position_error: (goal.translation.vector - p).norm(),
                    goal_orientation_error: error(&goal.rotation).norm(),
                    wrist_clearance,
                    wrist_obstacle,
                    tool_clearance,
                    tool_obstacle,
                }
            })
            .collect();
        Self { run, rows }
    }

    /// Writes the time series as CSV: one header line, one line per cycle.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let write_error = |e: std::io::Error| Error::Write {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = std::fs::File::create(path).map_err(write_error)?;
        let mut w = std::io::BufWriter::new(file);
        let mut header = vec!["t".to_string()];
        for prefix in ["q_cmd", "q", "q_ref"] {
            header.extend((1..=6).map(|j| format!("{prefix}{j}")));
        }
        for prefix in ["tool", "tool_ref", "wrist", "wrist_ref", "pos_err"] {
            header.extend(["x", "y", "z"].map(|a| format!("{prefix}_{a}")));
        }
        header.extend(
            [
                "pos_err_norm",
                "ori_err_x",
                "ori_err_y",
                "ori_err_z",
                "ori_err_norm",
                "wrist_clearance",
                "tool_clearance",
                "solved",
                "solve_ms",
                "iterations",
                "flags",
                "step_ms",
            ]
            .map(String::from),
        );
        writeln!(w, "{}", header.join(",")).map_err(write_error)?;
        let mut line = String::with_capacity(1024);
        for (s, r) in self.run.samples.iter().zip(&self.rows) {
            line.clear();
            let mut push = |v: f64| {
                if !line.is_empty() {
                    line.push(',');
                }
                if v.is_finite() {
                    line.push_str(&format!("{v:.9e}"));
                } else {
                    line.push_str(&format!("{v}"));
                }
            };
            push(s.t);
            for q in [&s.command, &s.q, &s.reference] {
                q.iter().for_each(|v| push(*v));
            }
            for v in [r.tool, r.tool_reference, r.wrist, r.wrist_reference, r.position_error] {
                v.iter().for_each(|v| push(*v));
            }
            push(r.position_error.norm());
            r.orientation_error.iter().for_each(|v| push(*v));
            push(r.orientation_error.norm());
            push(r.wrist_clearance);
            push(r.tool_clearance);
            line.push_str(&format!(
                ",{},{:.4},{},{},{:.4}",
                u8::from(s.info.solved),
                s.info.solve_seconds * 1e3,
                s.info.iterations,
                s.info.flags,
                s.step_seconds * 1e3
            ));
            writeln!(w, "{line}").map_err(write_error)?;
        }
        w.flush().map_err(write_error)
    }
}
