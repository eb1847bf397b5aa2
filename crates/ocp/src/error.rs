//! The crate's error type: set-up and input failures. Solver outcomes are not errors; they are
//! statuses in the step report.

use thiserror::Error;

/// Everything that can go wrong building or feeding the controller.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// A setting is out of range; `field` is its path in the configuration file.
    #[error("settings: `{field}`: {problem}")]
    InvalidSettings {
        /// Path of the field, e.g. `ocp.dt`.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// A configuration file that does not parse, has an unknown key or a robot that does not
    /// build; the message names the key.
    #[error("config: {0}")]
    Config(String),
    /// An input contained NaN or an infinity.
    #[error("{what} is not finite (NaN or inf)")]
    NotFinite {
        /// Which input.
        what: &'static str,
    },
    /// A step's time is earlier than the last step's. Carries no heap data: the cycle's error
    /// paths do not allocate.
    #[error("time {t} s is before the last step {last} s")]
    TimeBeforeLastStep {
        /// The step's time, s.
        t: f64,
        /// The last step's time, s.
        last: f64,
    },
    /// More obstacles than the problem has sphere slots.
    #[error("{given} obstacles, but the OCP was built with {slots} sphere slots (ocp.max_spheres)")]
    TooManyObstacles {
        /// Obstacles given.
        given: usize,
        /// Slots available.
        slots: usize,
    },
    /// A sphere radius that is negative or not finite.
    #[error("obstacle {index}: radius {radius} must be finite and non-negative")]
    InvalidObstacle {
        /// Index of the obstacle.
        index: usize,
        /// The radius.
        radius: f64,
    },
    /// A finite geometric input beyond [`MAX_GEOMETRY`](crate::MAX_GEOMETRY): a height band
    /// edge, an obstacle's centre coordinate or radius (m), or its speed (m/s).
    #[error("{what} {value} is beyond ±{limit}, outside any robot cell")]
    OutOfRange {
        /// What was given.
        what: &'static str,
        /// The value.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
    /// IPOPT refused the problem or an option.
    #[error(transparent)]
    Solver(#[from] crate::ipopt::SolverError),
    /// An error from the kinematics.
    #[error(transparent)]
    Kinematics(#[from] nmpc_kinematics::Error),
    /// An error from the planner.
    #[error(transparent)]
    Planner(#[from] nmpc_planner::Error),
}

/// Shorthand for this crate's results.
pub type Result<T> = std::result::Result<T, Error>;
