//! Closed-loop simulator of a joint-position-controlled 6R arm driven by the decomposed NMPC
//! (`nmpc-ocp`) or a full 6-DOF baseline, and the paper's evaluation (Reinhold, Baumann, Meurer
//! 2023, Sections 4.2–4.4).
//!
//! * [`scenario`]: the scenario file (start, goal, timing, obstacles, band, servo, noise,
//!   controller overrides);
//! * [`servo`]: ideal or first-order-lag joint servos;
//! * [`noise`]: seeded measurement noise;
//! * [`simulation`]: the loop at the robot cycle, driving the controller's public API;
//! * [`trace`]: the derived time series (errors, clearances) and its CSV;
//! * [`metrics`]: the metrics of a run and its verdict;
//! * [`plots`]: the paper-style figures (SVG and PNG);
//! * [`comparison`]: one scenario run by the decomposed and both full controllers (issue 7);
//! * [`report`]: the one-page HTML report and the metrics tables;
//! * [`error`].
//!
//! ```no_run
//! use nmpc_sim::{Evaluation, Scenario};
//!
//! let scenario = Scenario::from_file("scenarios/4.2-tracking.toml")?;
//! let evaluation = Evaluation::run(&scenario)?;
//! assert!(evaluation.metrics.passed(), "{:?}", evaluation.metrics.failures());
//! # Ok::<(), nmpc_sim::Error>(())
//! ```
#![deny(missing_docs)]

pub mod comparison;
pub mod error;
pub mod metrics;
pub mod noise;
pub mod plots;
pub mod report;
pub mod scenario;
pub mod servo;
pub mod simulation;
pub mod trace;

pub use comparison::{Comparison, Contender};
pub use error::{Error, Result};
pub use metrics::Metrics;
pub use scenario::{Obstacle, Scenario};
pub use servo::Servo;
pub use simulation::{Run, run};
pub use trace::Trace;

/// A scenario, its run and its metrics.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The scenario.
    pub scenario: Scenario,
    /// The run's time series.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: Metrics,
}

impl Evaluation {
    /// Runs `scenario` and evaluates it.
    ///
    /// # Errors
    /// As [`simulation::run`].
    pub fn run(scenario: &Scenario) -> Result<Self> {
        let trace = Trace::new(scenario, simulation::run(scenario)?);
        let metrics = Metrics::new(scenario, &trace);
        Ok(Self {
            scenario: scenario.clone(),
            trace,
            metrics,
        })
    }
}
