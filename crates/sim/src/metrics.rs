//! The metrics of one run (issue 6) and its verdict.
//!
//! * Tracking: tool position error `|p̃_w^e|`, maximum and RMS over the planned motion
//!   `t_start ≤ t ≤ t1`, and its final value against the goal at the end time; orientation error
//!   `|ẽ|` (11), maximum over the motion and final.
//! * Clearance: the minimum over the run of the wrist clearance to the widened spheres (10f) and
//!   of the tool tip's clearance to the physical spheres ([`crate::trace`]).
//! * Violations, each a count of cycles and the worst value:
//!   * joint positions of the simulated arm outside their bounds (worst: rad beyond);
//!   * command velocity, acceleration and jerk, in backward differences at the cycle from rest at
//!     `q0` (the check of `crates/ocp/tests/common`; worst: the largest ratio to its limit);
//!   * wrist height outside the band (10g) (worst: m beyond);
//!   * wrist inside a widened sphere (worst: m inside);
//!   * tool tip inside a physical sphere, a collision (worst: m inside).
//!
//!   A violation needs to exceed [`GEOMETRY_TOLERANCE`] (geometry) or the relative
//!   [`LIMIT_TOLERANCE`] (rates): below that it is rounding.
//! * Arrival: the first time after which the tool stays within the goal's tolerances to the end.
//! * Solves: OCP solve wall time, mean, σ, median and p99 (nearest rank) and maximum, and the solves longer
//!   than the deadline: the controller's `solve_deadline` when finite, else the scenario's
//!   `report_deadline` (default 30 ms, the controller's default budget).
//!
//! * Real time ([`RealTime`]): the timing and the execution mode of the run, the deadline
//!   misses, the cycles commanded from a fallback, the stops (runs of `STOPPING` cycles after the
//!   first plan: no plan covered the arm), and the worst reaction latency: the largest age of the
//!   information a command came from, `t - data_time` (the time since the state its plan was
//!   solved from was current). A change of the goal or of an obstacle at `t_c` reaches the
//!   commands at the latest after this latency plus a cycle.
//! * `step()` calls ([`StepStats`]): the wall time of every cycle's call, median, p99 and
//!   maximum (nearest rank), and the calls longer than the robot cycle. In synchronous mode a
//!   call holds the solve it starts (in real time the latency model also runs the RTI's
//!   preparation right after it; otherwise a later call that does not solve runs it); in
//!   background mode it is the non-blocking call alone. In deterministic timing the deadline is
//!   off, so these are the times of unbounded solves.
//!
//! The verdict fails a run that collides, violates a constraint (joint limits, band, widened
//! spheres), stops after the first plan (a deadline miss or a failed solve left the arm without
//! a plan), or has not reached its goal by the end time. Solve times themselves are reported, not
//! judged: what a slow solve costs shows in the real-time run's stops and errors.

use crate::scenario::{Scenario, Timing};
use crate::trace::Trace;
use nmpc_ocp::{ExecutionMode, flags};

/// Geometric violations smaller than this are rounding, m.
pub const GEOMETRY_TOLERANCE: f64 = 1e-6;
/// Rate-limit violations smaller than this relative excess are rounding.
pub const LIMIT_TOLERANCE: f64 = 1e-9;

/// A count of violating cycles and the worst value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Violations {
    /// Cycles with a violation.
    pub count: usize,
    /// The worst value (units per metric; 0 when none).
    pub worst: f64,
}

impl Violations {
    fn record(&mut self, excess: f64, tolerance: f64, worst: f64) {
        if excess > tolerance {
            self.count += 1;
            self.worst = self.worst.max(worst);
        }
    }
}

/// The smallest clearance of a run and where it happened.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// Clearance, m (negative inside).
    pub value: f64,
    /// Time, s.
    pub t: f64,
    /// Name of the obstacle.
    pub obstacle: String,
}

/// Largest ratio of the command rates to their limits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LimitUse {
    /// `max |q̇| / q̇_max`.
    pub velocity: f64,
    /// `max |q̈| / q̈_max`.
    pub acceleration: f64,
    /// `max |q⃛| / q⃛_max`.
    pub jerk: f64,
}

/// Statistics of the OCP solves of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveStats {
    /// Solves (adopted or not).
    pub count: usize,
    /// Solves that were not adopted (failed, infeasible, deadline).
    pub failed: usize,
    /// Mean wall time, s.
    pub mean: f64,
    /// Standard deviation, s.
    pub std_dev: f64,
    /// Median (nearest rank), s.
    pub median: f64,
    /// 99th percentile (nearest rank), s.
    pub p99: f64,
    /// Maximum, s.
    pub max: f64,
    /// The deadline the times are compared with, s.
    pub deadline: f64,
    /// Solves longer than the deadline.
    pub misses: usize,
    /// Mean IPOPT iterations.
    pub iterations_mean: f64,
    /// Maximum IPOPT iterations.
    pub iterations_max: u32,
}

/// The wall times of a run's `step()` calls, one per cycle (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepStats {
    /// Calls.
    pub count: usize,
    /// Median (nearest rank), s.
    pub median: f64,
    /// 99th percentile (nearest rank), s.
    pub p99: f64,
    /// Maximum, s.
    pub max: f64,
    /// The robot cycle the times are compared with, s.
    pub cycle: f64,
    /// Calls longer than the cycle.
    pub over_cycle: usize,
}

/// How the run went in time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealTime {
    /// The timing of the run.
    pub timing: Timing,
    /// The execution mode it ran in.
    pub mode: ExecutionMode,
    /// Cycles commanded from a fallback (an older plan after a failed or late solve).
    pub fallback_cycles: usize,
    /// Stops: runs of `STOPPING` cycles after the first plan.
    pub stops: usize,
    /// Cycles of those runs.
    pub stop_cycles: usize,
    /// Worst age of a command's information, s (module docs).
    pub worst_reaction: f64,
    /// The `step()` calls' wall times.
    pub steps: StepStats,
}

/// Every metric of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Maximum tool position error during the motion, m.
    pub position_error_max: f64,
    /// RMS tool position error during the motion, m.
    pub position_error_rms: f64,
    /// Tool position error against the goal at the end time, m.
    pub position_error_final: f64,
    /// Maximum `|ẽ|` during the motion.
    pub orientation_error_max: f64,
    /// `|ẽ|` against the goal at the end time.
    pub orientation_error_final: f64,
    /// Smallest wrist clearance to a widened sphere (`None` without obstacles).
    pub wrist_clearance: Option<Clearance>,
    /// Smallest tool-tip clearance to a physical sphere.
    pub tool_clearance: Option<Clearance>,
    /// Joint positions outside the bounds (worst: rad).
    pub joint_positions: Violations,
    /// Command rates above their limits (worst: ratio to the limit).
    pub joint_rates: Violations,
    /// Largest use of the rate limits.
    pub limit_use: LimitUse,
    /// Wrist outside the height band (worst: m).
    pub band: Violations,
    /// Wrist inside a widened sphere (worst: m).
    pub spheres: Violations,
    /// Tool tip inside a physical sphere (worst: m).
    pub collisions: Violations,
    /// Highest wrist point of the run, m.
    pub wrist_z_max: f64,
    /// Arrival time, s (`None`: not within the tolerances at the end time).
    pub arrival_time: Option<f64>,
    /// OCP solves.
    pub solves: SolveStats,
    /// Cycles that raised [`flags::STOPPING`].
    pub stopping_cycles: usize,
    /// Misses, fallbacks, stops and the reaction latency.
    pub real_time: RealTime,
}

impl Metrics {
    /// The metrics of `trace`, a run of `scenario`.
    pub fn new(scenario: &Scenario, trace: &Trace) -> Self {
        let robot = &scenario.config.robot;
        let limits = robot.limits();
        let run = &trace.run;
        let h = scenario.config.controller.cycle;
        let in_motion = |t: f64| t >= scenario.goal.t_start - 1e-9 && t <= run.motion_end + 1e-9;
        let during: Vec<_> = trace.rows.iter().filter(|r| in_motion(r.t)).collect();
        let position_error_max = during.iter().map(|r| r.position_error.norm()).fold(0.0, f64::max);
        let position_error_rms =
            (during.iter().map(|r| r.position_error.norm_squared()).sum::<f64>() / during.len().max(1) as f64).sqrt();
        let orientation_error_max = during.iter().map(|r| r.orientation_error.norm()).fold(0.0, f64::max);
        let last = trace.rows.last();

        let names = |i: Option<usize>| i.map_or(String::new(), |i| scenario.obstacles[i].name.clone());
        let clearance = |value: fn(&crate::trace::Row) -> (f64, Option<usize>)| {
            if scenario.obstacles.is_empty() {
                return None;
            }
            trace
                .rows
                .iter()
                .map(|r| (r, value(r)))
                .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
                .map(|(r, (v, i))| Clearance {
                    value: v,
                    t: r.t,
                    obstacle: names(i),
                })
        };
        let wrist_clearance = clearance(|r| (r.wrist_clearance, r.wrist_obstacle));
        let tool_clearance = clearance(|r| (r.tool_clearance, r.tool_obstacle));

        let (z_min, z_max) = scenario.height_band;
        let (mut band, mut spheres, mut collisions) = Default::default();
        let mut joint_positions = Violations::default();
        for (r, s) in trace.rows.iter().zip(&run.samples) {
            let beyond = (z_min - r.wrist.z).max(r.wrist.z - z_max);
            Violations::record(&mut band, beyond, GEOMETRY_TOLERANCE, beyond);
            Violations::record(&mut spheres, -r.wrist_clearance, GEOMETRY_TOLERANCE, -r.wrist_clearance);
            Violations::record(
                &mut collisions,
                -r.tool_clearance,
                GEOMETRY_TOLERANCE,
                -r.tool_clearance,
            );
            let outside = (0..6)
                .map(|j| (limits.position_min[j] - s.q[j]).max(s.q[j] - limits.position_max[j]))
                .fold(f64::NEG_INFINITY, f64::max);
            joint_positions.record(outside, 0.0, outside);
        }
        let wrist_z_max = trace.rows.iter().map(|r| r.wrist.z).fold(f64::NEG_INFINITY, f64::max);

        // Rates of the command stream in backward differences, at rest at q0 before it.
        let mut joint_rates = Violations::default();
        let mut limit_use = LimitUse::default();
        let mut q = [run.q0; 4];
        for s in &run.samples {
            q.rotate_left(1);
            q[3] = s.command;
            let v = |k: usize| (q[k] - q[k - 1]) / h;
            let a = |k: usize| (v(k) - v(k - 1)) / h;
            let (v3, a3, j3) = (v(3), a(3), (a(3) - a(2)) / h);
            let mut worst: f64 = 0.0;
            for j in 0..6 {
                let rv = v3[j].abs() / limits.velocity[j];
                let ra = a3[j].abs() / limits.acceleration[j];
                let rj = j3[j].abs() / limits.jerk[j];
                limit_use.velocity = limit_use.velocity.max(rv);
                limit_use.acceleration = limit_use.acceleration.max(ra);
                limit_use.jerk = limit_use.jerk.max(rj);
                worst = worst.max(rv).max(ra).max(rj);
            }
            joint_rates.record(worst - 1.0, LIMIT_TOLERANCE, worst);
        }

        let tolerance = &scenario.goal;
        let within = |r: &crate::trace::Row| {
            r.goal_position_error <= tolerance.position_tolerance
                && r.goal_orientation_error <= tolerance.orientation_tolerance
        };
        let arrival_time = match trace.rows.iter().rposition(|r| !within(r)) {
            None => trace.rows.first().map(|r| r.t),
            Some(i) if i + 1 < trace.rows.len() => Some(trace.rows[i + 1].t),
            Some(_) => None,
        };

        Self {
            position_error_max,
            position_error_rms,
            position_error_final: last.map_or(f64::NAN, |r| r.goal_position_error),
            orientation_error_max,
            orientation_error_final: last.map_or(f64::NAN, |r| r.goal_orientation_error),
            wrist_clearance,
            tool_clearance,
            joint_positions,
            joint_rates,
            limit_use,
            band,
            spheres,
            collisions,
            wrist_z_max,
            arrival_time,
            solves: solve_stats(scenario, trace),
            stopping_cycles: run
                .samples
                .iter()
                .filter(|s| s.info.flags & flags::STOPPING != 0)
                .count(),
            real_time: real_time(trace, h),
        }
    }

    /// Why the run fails; empty when it passes.
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut check = |v: &Violations, what: &str, unit: &str, scale: f64| {
            if v.count > 0 {
                out.push(format!(
                    "{what}: {} cycles, worst {:.3} {unit}",
                    v.count,
                    v.worst * scale
                ));
            }
        };
        check(&self.collisions, "tool tip inside a sphere (collision)", "mm", 1e3);
        check(&self.spheres, "wrist inside a widened sphere", "mm", 1e3);
        check(&self.band, "wrist outside the height band", "mm", 1e3);
        check(&self.joint_positions, "joint position bound", "rad", 1.0);
        check(&self.joint_rates, "command rate limit", "x limit", 1.0);
        let rt = &self.real_time;
        if rt.stops > 0 {
            out.push(format!(
                "stopped {} times ({} cycles) without a plan, after {} deadline misses and {} failed solves",
                rt.stops, rt.stop_cycles, self.solves.misses, self.solves.failed
            ));
        }
        if self.arrival_time.is_none() {
            out.push(format!(
                "goal not reached: final error {:.3} mm, orientation {:.2e}",
                self.position_error_final * 1e3,
                self.orientation_error_final
            ));
        }
        out
    }

    /// Whether the run passes.
    pub fn passed(&self) -> bool {
        self.failures().is_empty()
    }
}

/// The value of nearest rank `p` of `sorted` (not empty).
fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

fn step_stats(trace: &Trace, cycle: f64) -> StepStats {
    let mut seconds: Vec<f64> = trace.run.samples.iter().map(|s| s.step_seconds).collect();
    if seconds.is_empty() {
        return StepStats {
            cycle,
            ..StepStats::default()
        };
    }
    seconds.sort_by(f64::total_cmp);
    StepStats {
        count: seconds.len(),
        median: nearest_rank(&seconds, 0.5),
        p99: nearest_rank(&seconds, 0.99),
        max: seconds[seconds.len() - 1],
        cycle,
        over_cycle: seconds.iter().filter(|&&s| s > cycle).count(),
    }
}

fn real_time(trace: &Trace, cycle: f64) -> RealTime {
    let run = &trace.run;
    let first_plan = run.samples.iter().position(|s| s.data_time.is_finite());
    let after = first_plan.map_or(&[][..], |i| &run.samples[i..]);
    let (mut stops, mut stop_cycles, mut stopping) = (0, 0, false);
    for s in after {
        let now = s.info.flags & flags::STOPPING != 0;
        stops += usize::from(now && !stopping);
        stop_cycles += usize::from(now);
        stopping = now;
    }
    RealTime {
        timing: run.timing,
        mode: run.mode,
        fallback_cycles: run
            .samples
            .iter()
            .filter(|s| s.info.flags & flags::FALLBACK != 0)
            .count(),
        stops,
        stop_cycles,
        worst_reaction: after
            .iter()
            .map(|s| s.t - s.data_time)
            // From the set-up at t = 0 to the first command from a plan, then the ages.
            .fold(first_plan.map_or(f64::INFINITY, |i| run.samples[i].t), f64::max),
        steps: step_stats(trace, cycle),
    }
}

fn solve_stats(scenario: &Scenario, trace: &Trace) -> SolveStats {
    let failed_flags = flags::DEADLINE_HIT | flags::INFEASIBLE | flags::SOLVER_FAILED;
    let solves: Vec<_> = trace
        .run
        .samples
        .iter()
        .filter(|s| s.info.solved || s.info.flags & failed_flags != 0)
        .collect();
    let deadline = scenario.judged_deadline();
    if solves.is_empty() {
        return SolveStats {
            deadline,
            ..SolveStats::default()
        };
    }
    let n = solves.len() as f64;
    let mut seconds: Vec<f64> = solves.iter().map(|s| s.info.solve_seconds).collect();
    seconds.sort_by(f64::total_cmp);
    let mean = seconds.iter().sum::<f64>() / n;
    let std_dev = (seconds.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n).sqrt();
    SolveStats {
        count: solves.len(),
        failed: solves.iter().filter(|s| !s.info.solved).count(),
        mean,
        std_dev,
        median: nearest_rank(&seconds, 0.5),
        p99: nearest_rank(&seconds, 0.99),
        max: seconds[seconds.len() - 1],
        deadline,
        misses: solves
            .iter()
            .filter(|s| s.info.solve_seconds > deadline || s.info.flags & flags::DEADLINE_HIT != 0)
            .count(),
        iterations_mean: solves.iter().map(|s| f64::from(s.info.iterations)).sum::<f64>() / n,
        iterations_max: solves.iter().map(|s| s.info.iterations).max().unwrap_or(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::simulation::{Run, Sample};
    use nalgebra::Vector6;
    use nmpc_ocp::StepInfo;

    /// A scenario and a run of it that holds the arm at its start, with the plan of each
    /// sample's `data_time` and its flags given.
    fn held(samples: &[(f64, u32)]) -> (Scenario, Trace) {
        let text = r#"
            name = "held"
            end_time = 0.04
            [start]
            position = [0.110, -0.350, -0.405]
            rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
            [goal]
            position = [0.110, -0.350, -0.405]
            rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
            t_start = 0.0
        "#;
        let scenario = Scenario::from_toml(text, std::path::Path::new(".")).unwrap();
        let q0: Vector6<f64> = scenario.start;
        let h = scenario.config.controller.cycle;
        let run = Run {
            q0,
            samples: samples
                .iter()
                .enumerate()
                .map(|(i, &(data_time, flags))| Sample {
                    t: (i + 1) as f64 * h,
                    command: q0,
                    q: q0,
                    reference: q0,
                    info: StepInfo {
                        solved: false,
                        solve_seconds: 0.0,
                        iterations: 0,
                        status: None,
                        solver_status: 0,
                        min_clearance: f64::INFINITY,
                        position_error: 0.0,
                        orientation_error: 0.0,
                        flags,
                    },
                    data_time,
                    step_seconds: 0.0,
                })
                .collect(),
            motion_end: 0.0,
            wall_seconds: 0.0,
            timing: Timing::RealTime,
            mode: ExecutionMode::Synchronous,
        };
        let trace = Trace::new(&scenario, run);
        (scenario, trace)
    }

    #[test]
    fn a_stop_after_the_first_plan_fails_the_run_and_the_wait_for_the_first_does_not() {
        let none = f64::NEG_INFINITY;
        let s = flags::STOPPING;
        // Waiting for the first plan (STOPPING, no plan yet), then following plans of 0 and 0.02.
        let (scenario, trace) = held(&[(none, s), (none, s), (0.0, 0), (0.0, 0), (0.0, 0), (0.02, 0)]);
        let m = Metrics::new(&scenario, &trace);
        assert_eq!((m.real_time.stops, m.real_time.stop_cycles), (0, 0));
        assert!(m.passed(), "{:?}", m.failures());
        // The first command from a plan at 0.012 s (the set-up was at 0), the oldest
        // information 0.020 s old (the command at 0.020 from the plan of 0.0).
        assert!(
            (m.real_time.worst_reaction - 0.020).abs() < 1e-12,
            "{}",
            m.real_time.worst_reaction
        );

        // The same with two stops after the first plan: the run fails, and says why.
        let (scenario, trace) = held(&[
            (none, s),
            (0.0, 0),
            (0.0, s | flags::FALLBACK),
            (0.0, s),
            (0.0, 0),
            (0.0, s),
        ]);
        let m = Metrics::new(&scenario, &trace);
        assert_eq!((m.real_time.stops, m.real_time.stop_cycles), (2, 3));
        assert_eq!(m.real_time.fallback_cycles, 1);
        let failures = m.failures();
        assert!(
            failures.iter().any(|f| f.starts_with("stopped 2 times (3 cycles)")),
            "{failures:?}"
        );
    }

    #[test]
    fn step_times_are_counted_every_cycle_by_nearest_rank() {
        let (scenario, mut trace) = held(&[(0.0, 0); 200]);
        // 0.1, 0.2, ..., 20 ms, shuffled: the statistics must not depend on the order.
        for (i, s) in trace.run.samples.iter_mut().enumerate() {
            s.step_seconds = ((i * 37) % 200 + 1) as f64 * 1e-4;
        }
        let m = Metrics::new(&scenario, &trace);
        let steps = m.real_time.steps;
        assert_eq!(steps.count, 200);
        assert!((steps.median - 100.0e-4).abs() < 1e-15, "{}", steps.median);
        assert!((steps.p99 - 198.0e-4).abs() < 1e-15, "{}", steps.p99);
        assert!((steps.max - 200.0e-4).abs() < 1e-15, "{}", steps.max);
        assert_eq!(steps.cycle, scenario.config.controller.cycle);
        // The cycle is 4 ms: 4.1 ms and above, 160 calls.
        assert_eq!(steps.cycle, 0.004);
        assert_eq!(steps.over_cycle, 160);
    }
}
