//! The shipped scenarios of the paper's Sections 4.2–4.4 in the closed-loop simulator (issue 6):
//! every one must reach its goal within 1 mm and 1e-3 by t = 3.5 s, keep every clearance, the
//! band and the joint limits; 4.3 (a) must rise above the spheres and 4.3 (b) stay in the band.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use nmpc_sim::metrics::GEOMETRY_TOLERANCE;
use nmpc_sim::{Evaluation, Scenario, Servo};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Goal tolerances and time of the issue.
const POSITION_TOLERANCE: f64 = 1e-3;
const ORIENTATION_TOLERANCE: f64 = 1e-3;
const END_TIME: f64 = 3.5;

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"))
}

/// The scenario in deterministic timing: these tests check what the controller does, not how
/// fast this machine is (the real-time runs are `bash ci/main.sh`'s; the latency model's tests
/// are `crates/ocp/tests/latency.rs`, the verdict's `nmpc_sim::metrics::tests`).
fn scenario(name: &str) -> Scenario {
    let mut s = Scenario::from_file(scenario_path(name)).unwrap();
    s.timing = nmpc_sim::scenario::Timing::Deterministic;
    s
}

fn evaluate(name: &str) -> Evaluation {
    let e = Evaluation::run(&scenario(name)).unwrap();
    println!("{}", nmpc_sim::report::text_summary(std::slice::from_ref(&e)));
    e
}

/// The 4.2 run, shared by the tests that need it.
fn tracking() -> &'static Evaluation {
    static RUN: OnceLock<Evaluation> = OnceLock::new();
    RUN.get_or_init(|| evaluate("4.2-tracking"))
}

/// The requirements of every shipped scenario; returns what fails.
fn requirement_failures(e: &Evaluation) -> Vec<String> {
    let m = &e.metrics;
    let mut out = Vec::new();
    assert_eq!(e.scenario.end_time, END_TIME);
    let last = e.trace.rows.last().unwrap();
    assert!((last.t - END_TIME).abs() < 1e-9);
    if m.position_error_final > POSITION_TOLERANCE || m.orientation_error_final > ORIENTATION_TOLERANCE {
        out.push(format!(
            "at {END_TIME} s: position error {:.3} mm, orientation error {:.2e}",
            m.position_error_final * 1e3,
            m.orientation_error_final
        ));
    }
    for (what, c) in [("wrist", &m.wrist_clearance), ("tool tip", &m.tool_clearance)] {
        if let Some(c) = c
            && c.value < -GEOMETRY_TOLERANCE
        {
            out.push(format!(
                "{what} clearance {:.1} mm at {:.3} s ({})",
                c.value * 1e3,
                c.t,
                c.obstacle
            ));
        }
    }
    if m.band.count > 0 {
        out.push(format!(
            "band left in {} cycles, by up to {:.1} mm",
            m.band.count,
            m.band.worst * 1e3
        ));
    }
    if m.joint_positions.count > 0 {
        out.push(format!("joint bounds broken in {} cycles", m.joint_positions.count));
    }
    if m.joint_rates.count > 0 {
        out.push(format!(
            "command rates above the limits in {} cycles, worst {:.3} x limit",
            m.joint_rates.count, m.joint_rates.worst
        ));
    }
    out
}

fn assert_requirements(name: &str) {
    let e = evaluate(name);
    let failures = requirement_failures(&e);
    assert!(failures.is_empty(), "{name}: {}", failures.join("; "));
    assert!(e.metrics.passed(), "{:?}", e.metrics.failures());
}

#[test]
fn scenarios_encode_the_paper() {
    let all = Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")).unwrap();
    let names: Vec<_> = all.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "4.2-tracking",
            "4.3a-fixed-obstacles-lower-bound",
            "4.3b-fixed-obstacles-band",
            "4.4a-moving-obstacles",
            "4.4b-moving-central-obstacle"
        ]
    );
    for s in &all {
        let z = if s.name.starts_with("4.2") { -0.405 } else { -0.445 };
        let robot = &s.config.robot;
        let start = robot.forward(&s.start);
        assert!((start.translation.vector - nalgebra::Vector3::new(0.110, -0.350, z)).norm() < 1e-9);
        let goal = s.goal.pose.translation.vector;
        assert!((goal - nalgebra::Vector3::new(0.780, 0.390, z)).norm() < 1e-12);
        let down = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(-1.0, 1.0, -1.0));
        for r in [start.rotation, s.goal.pose.rotation] {
            assert!((r.to_rotation_matrix().matrix() - down).norm() < 1e-9, "{}", s.name);
        }
        assert_eq!((s.goal.t_start, s.goal.duration), (0.5, Some(1.5)));
        assert_eq!((s.goal.position_tolerance, s.goal.orientation_tolerance), (1e-3, 1e-3));
        assert_eq!(s.servo, Servo::Ideal);
        // The controller's default deadline: the scenarios run in real time.
        assert_eq!(s.config.controller.solve_deadline, 0.030);
        assert_eq!(s.timing, nmpc_sim::scenario::Timing::RealTime);
        assert_eq!(s.config.controller.ocp.intervals, 10);
        assert_eq!(s.config.controller.control_horizon, 0.040);
    }
    assert!(all[0].obstacles.is_empty());
    assert_eq!(all[0].height_band, (f64::NEG_INFINITY, f64::INFINITY));
    assert_eq!(all[1].height_band, (-0.228, f64::INFINITY));
    for s in &all[2..] {
        assert_eq!(s.height_band, (-0.228, -0.145));
    }
    let v = |s: &Scenario| -> Vec<[f64; 3]> { s.obstacles.iter().map(|o| o.velocity.into()).collect() };
    assert_eq!(v(&all[1]), [[0.0; 3]; 4]);
    assert_eq!(v(&all[2]), [[0.0; 3]; 4]);
    assert_eq!(v(&all[3]), [[-0.030, 0.045, 0.0]; 4]);
    assert_eq!(v(&all[4]), [[0.0; 3], [0.0; 3], [0.0; 3], [-0.060, 0.0, 0.0]]);
    // The reconstructed spheres are the same in every obstacle scenario (IV of 4.4 b starts
    // elsewhere), and the goal is clear of the widened spheres at the end time.
    for s in &all[1..] {
        assert_eq!(s.obstacles.len(), 4);
        let reach = s.config.robot.wrist_reach();
        let goal_wrist = s.config.robot.wrist_point(&{
            let q = s.config.robot.inverse(&s.goal.pose).unwrap().as_slice()[0].q;
            nalgebra::Vector3::new(q[0], q[1], q[2])
        });
        for o in &s.obstacles {
            assert_eq!(o.radius, 0.06);
            let clearance = (goal_wrist - o.center_at(END_TIME)).norm() - (o.radius + reach);
            assert!(clearance > 0.05, "{}: goal {clearance} m from {}", s.name, o.name);
        }
    }
}

#[test]
fn tracking_4_2_meets_the_requirements() {
    let e = tracking();
    let failures = requirement_failures(e);
    assert!(failures.is_empty(), "{}", failures.join("; "));
    // The controller's own report agrees with the simulator's recomputation (ideal servo).
    let reported = e
        .trace
        .run
        .samples
        .iter()
        .map(|s| s.info.position_error)
        .fold(0.0, f64::max);
    let recomputed = e.trace.rows.iter().map(|r| r.position_error.norm()).fold(0.0, f64::max);
    assert!((reported - recomputed).abs() < 1e-9, "{reported} vs {recomputed}");
    assert!(e.metrics.position_error_max <= 5e-3, "{}", e.metrics.position_error_max);
    assert!(e.metrics.arrival_time.is_some_and(|t| t > 1.5 && t < END_TIME));
    assert_eq!(e.metrics.solves.failed, 0);
}

#[test]
fn fixed_obstacles_4_3a_meet_the_requirements() {
    assert_requirements("4.3a-fixed-obstacles-lower-bound");
}

#[test]
fn fixed_obstacles_4_3a_rise_above_the_spheres() {
    let e = evaluate("4.3a-fixed-obstacles-lower-bound");
    // Upward swerve: the wrist rises above the reference's highest point by more than the
    // obstacles are tall (120 mm) ...
    let reference_top = e
        .trace
        .rows
        .iter()
        .map(|r| r.wrist_reference.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let rise = e.metrics.wrist_z_max - reference_top;
    // ... while in the xy-plane it stays closer to the reference arc than a detour around a
    // sphere would take it (the widened radius, 0.31 m). Figure 4 (yellow) shows the paper's
    // robot on the arc; ours also swerves sideways, by 151 mm (measured, docs/scenarios.md).
    let deviation = e
        .trace
        .rows
        .iter()
        .map(|r| (r.tool.xy() - r.tool_reference.xy()).norm())
        .fold(0.0, f64::max);
    println!("rise {:.1} mm, xy deviation {:.1} mm", rise * 1e3, deviation * 1e3);
    assert!(rise > 0.12, "wrist rises {rise} m");
    assert!(deviation < 0.2, "tool leaves the reference xy path by {deviation} m");
    let failures = requirement_failures(&e);
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

#[test]
fn fixed_obstacles_4_3b_stay_inside_the_band() {
    let e = evaluate("4.3b-fixed-obstacles-band");
    let (lo, hi) = e.scenario.height_band;
    let (z_lo, z_hi) = e
        .trace
        .rows
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(r.wrist.z), b.max(r.wrist.z))
        });
    println!("wrist z in [{z_lo:.4}, {z_hi:.4}] m, band [{lo}, {hi}] m");
    assert!(z_lo >= lo - GEOMETRY_TOLERANCE && z_hi <= hi + GEOMETRY_TOLERANCE);
    let failures = requirement_failures(&e);
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

#[test]
fn moving_obstacles_4_4a_meet_the_requirements() {
    assert_requirements("4.4a-moving-obstacles");
}

#[test]
fn moving_central_obstacle_4_4b_meets_the_requirements() {
    assert_requirements("4.4b-moving-central-obstacle");
}

/// A variant of the 4.2 scenario with extra tables.
fn tracking_with(extra: &str) -> Evaluation {
    let path = scenario_path("4.2-tracking");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut s = Scenario::from_toml(&format!("{text}\n{extra}"), path.parent().unwrap()).unwrap();
    s.timing = nmpc_sim::scenario::Timing::Deterministic;
    Evaluation::run(&s).unwrap()
}

#[test]
fn servo_lag_moves_the_arm_not_the_commands() {
    let ideal = tracking();
    let lagged = tracking_with("[servo]\nmodel = \"first_order\"\ntime_constant = 0.01");
    // The controller starts each OCP from its command state: the command stream is the same.
    for (a, b) in ideal.trace.run.samples.iter().zip(&lagged.trace.run.samples) {
        assert_eq!(a.command, b.command, "t = {}", a.t);
    }
    // The arm lags by about v T: at the tool's top speed (about 2 m/s) some 20 mm.
    let (e0, e1) = (ideal.metrics.position_error_max, lagged.metrics.position_error_max);
    println!("max tool error: ideal {:.2} mm, lag 10 ms {:.2} mm", e0 * 1e3, e1 * 1e3);
    assert!(e1 > e0 + 0.010, "{e1} vs {e0}");
    // At rest the lag dies out.
    assert!(lagged.metrics.position_error_final < 1e-4);
}

#[test]
fn measurement_noise_changes_no_command() {
    let ideal = tracking();
    let noisy = tracking_with("[noise]\nstd_dev = 1e-3\nseed = 11");
    for (a, b) in ideal.trace.run.samples.iter().zip(&noisy.trace.run.samples) {
        assert_eq!(a.command, b.command, "t = {}", a.t);
    }
    // A 0.06 rad noise (60 sigma) would raise DEVIATION; 1 mrad does not.
    assert!(
        noisy
            .trace
            .run
            .samples
            .iter()
            .all(|s| s.info.flags & nmpc_ocp::flags::DEVIATION == 0)
    );
    let loud = tracking_with("[noise]\nstd_dev = 0.06\nseed = 11");
    let deviations = loud
        .trace
        .run
        .samples
        .iter()
        .filter(|s| s.info.flags & nmpc_ocp::flags::DEVIATION != 0)
        .count();
    assert!(deviations > 100, "{deviations} cycles flagged");
}

#[test]
fn a_malformed_scenario_file_names_the_field() {
    let dir = std::env::temp_dir().join(format!("nmpc-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = std::fs::read_to_string(scenario_path("4.3b-fixed-obstacles-band")).unwrap();
    let cases = [
        (good.replace("radius = 0.06", "radius = \"big\""), "obstacles[0].radius"),
        (
            good.replacen("radius = 0.06", "radius = -0.06", 2),
            "obstacles[0].radius",
        ),
        (good.replace("z_max = -0.145", "z_maximum = -0.145"), "z_maximum"),
        (good.replace("t_start = 0.5", "t_start = [0.5]"), "goal.t_start"),
        (format!("{good}\n[ocp]\nintervals = 0\n"), "ocp.intervals"),
        (good.replace("name = \"4.3b-fixed-obstacles-band\"\n", ""), "name"),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let path = dir.join(format!("case{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let message = Scenario::from_file(&path).unwrap_err().to_string();
        assert!(message.contains(field), "case {i}: {message:?} does not name {field}");
        assert!(
            message.contains(&format!("case{i}.toml")),
            "case {i}: {message:?} does not name the file"
        );
    }
    let message = Scenario::load(dir.join("missing.toml")).unwrap_err().to_string();
    assert!(message.contains("missing.toml"), "{message}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn report_holds_every_output() {
    let e = tracking();
    let dir = std::env::temp_dir().join(format!("nmpc-sim-report-{}", std::process::id()));
    let index = nmpc_sim::report::write(&dir, std::slice::from_ref(e), &[], "test").unwrap();
    let html = std::fs::read_to_string(&index).unwrap();
    for stem in [
        "4.2-tracking-errors",
        "4.2-tracking-positions",
        "4.2-tracking-xy",
        "paths-xy",
        "solve-times",
    ] {
        for ext in ["svg", "png"] {
            let f = dir.join(format!("{stem}.{ext}"));
            assert!(std::fs::metadata(&f).unwrap().len() > 1000, "{}", f.display());
        }
        assert!(html.contains(&format!("{stem}.svg")), "{stem} not in the report");
    }
    let csv = std::fs::read_to_string(dir.join("4.2-tracking.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + e.trace.rows.len());
    let header: Vec<_> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<_> = csv.lines().nth(500).unwrap().split(',').collect();
    assert_eq!(header.len(), row.len());
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let t: f64 = row[column("t")].parse().unwrap();
    assert!((t - e.trace.rows[499].t).abs() < 1e-9);
    let err: f64 = row[column("pos_err_norm")].parse().unwrap();
    assert!((err - e.trace.rows[499].position_error.norm()).abs() < 1e-12);
    // Every cycle's step() call is timed, and the CSV holds its time.
    let step_ms: f64 = row[column("step_ms")].parse().unwrap();
    assert!(
        (step_ms - e.trace.run.samples[499].step_seconds * 1e3).abs() < 1e-4,
        "{step_ms}"
    );
    let steps = e.metrics.real_time.steps;
    assert_eq!(steps.count, e.trace.rows.len());
    assert!(steps.median > 0.0 && steps.median <= steps.p99 && steps.p99 <= steps.max);
    assert!(
        std::fs::read_to_string(dir.join("metrics.md"))
            .unwrap()
            .contains("| 4.2-tracking | pass |")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
