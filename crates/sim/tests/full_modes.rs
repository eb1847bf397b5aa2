//! Both full 6-DOF baselines (issue 7) run the paper's motion of Section 4.2 closed loop in the
//! simulator, selected by the scenario's `controller.nmpc = "full"` and `ocp.formulation`.
//!
//! To keep the test short (some 15 s for both) the run ends at 2.5 s (t1 + 0.5 s, 63 solves)
//! instead of the scenario's 3.5 s: the paper's full formulation takes some 0.2 s per solve. The
//! bounds are the measured values with margin (docs/scenarios.md has the 3.5 s numbers of
//! `bash ci/main.sh`).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use nmpc_ocp::{ControllerMode, Formulation};
use nmpc_sim::{Contender, Evaluation, Scenario};
use std::path::Path;

fn run(formulation: &str) -> Evaluation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/4.2-tracking.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("end_time = 3.5", "end_time = 2.5");
    assert!(text.contains("end_time = 2.5"));
    let text = format!("{text}\n[controller]\nnmpc = \"full\"\n[ocp]\nformulation = \"{formulation}\"\n");
    let mut s = Scenario::from_toml(&text, path.parent().unwrap()).unwrap();
    // What the full controllers do, not how fast this machine is: deterministic timing.
    s.timing = nmpc_sim::scenario::Timing::Deterministic;
    assert_eq!(s.controller_mode, ControllerMode::Full);
    let e = Evaluation::run(&s).unwrap();
    println!("{}", nmpc_sim::report::text_summary(std::slice::from_ref(&e)));
    e
}

fn assert_tracks(e: &Evaluation) {
    let m = &e.metrics;
    println!(
        "final position error {:.3e} m, orientation {:.3e}",
        m.position_error_final, m.orientation_error_final
    );
    assert!(m.passed(), "{:?}", m.failures());
    // Measured (both formulations, 2.5 s): during the motion max 0.340 mm, RMS 0.179 mm, |e| up
    // to 2.22e-3; final 1e-7 m and 1.2e-7; arrival at 1.908 s; 63 solves, none failed.
    assert!(m.position_error_max < 0.5e-3, "max error {} m", m.position_error_max);
    assert!(m.position_error_rms < 0.25e-3, "RMS error {} m", m.position_error_rms);
    assert!(
        m.position_error_final < 1e-5,
        "final error {} m",
        m.position_error_final
    );
    assert!(
        m.orientation_error_max < 3e-3,
        "orientation {}",
        m.orientation_error_max
    );
    assert!(
        m.orientation_error_final < 1e-6,
        "final orientation {}",
        m.orientation_error_final
    );
    assert!(
        m.arrival_time.is_some_and(|t| t > 1.8 && t < 2.1),
        "{:?}",
        m.arrival_time
    );
    assert_eq!(m.solves.failed, 0);
    assert!(m.solves.count > 60, "{} solves", m.solves.count);
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_paper_formulation() {
    let e = run("differential");
    assert_eq!(e.scenario.config.controller.ocp.formulation, Formulation::Differential);
    assert_eq!(Contender::of(&e.scenario), Contender::FullPaper);
    assert_tracks(&e);
}

#[test]
fn paper_motion_is_tracked_by_the_full_system_direct_formulation() {
    let e = run("direct");
    assert_eq!(e.scenario.config.controller.ocp.formulation, Formulation::Direct);
    assert_eq!(Contender::of(&e.scenario), Contender::FullDirect);
    assert_tracks(&e);
}
