//! Planner settings: a plain struct whose defaults reproduce the paper's Section 3.1, validated
//! once when the [`crate::Planner`] is built.
//!
//! The planned motion always ends at rest (`q̇ = q̈ = q⃛ = 0` at `t1`), as in the paper ("without
//! loss of generality, the acceleration and jerk are chosen to be zero ... at the end"); a
//! trajectory to a moving end state can be built directly with [`crate::Trajectory::new`].

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Settings of [`crate::Planner`]. See each field for its default. Read from the `[planner]`
/// table of a configuration file; missing keys keep their defaults, unknown keys are errors.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Sampling period `t_γ` of the jump check and of eq. (9), s. Default 0.01 (the paper's).
    pub sample_period: f64,
    /// A sampled configuration whose wrist point lies closer than this to the shoulder
    /// singularity ([`nmpc_kinematics::Posture::shoulder`], metres) touches it. Default 0.01 m.
    pub shoulder_threshold: f64,
    /// Same for the elbow (`|sin|` of the elbow angle, [`nmpc_kinematics::Posture::elbow`]).
    /// Default 0.01 (0.57° from stretched or folded).
    pub elbow_threshold: f64,
    /// Same for the wrist (`|sin q5|`, [`nmpc_kinematics::Posture::wrist`]). Default 0.01 (0.57°).
    ///
    /// The three defaults mark where the decomposed Jacobians of eqs. (4)–(5) become conditioned
    /// worse than about 1:100 (their small singular value scales with these quantities), which
    /// the differential-kinematics NMPC should not be asked to pass through; they stay well below
    /// the postures of ordinary motions (the paper's start pose has `|sin q5| = 0.035`).
    pub wrist_threshold: f64,
    /// Two candidates whose eq.-(9) margins differ by at most this much tie, rad; the tie is
    /// broken by the smaller largest joint displacement, then by the branch order. Default 1e-9.
    pub margin_tie: f64,
    /// Shortest duration the planner chooses when none is given, s; it gives a zero-length motion
    /// a time axis. Default 0.01 (one `t_γ`).
    pub min_duration: f64,
    /// Longest duration the moving-start search tries, s. Default 60.
    pub max_duration: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            sample_period: 0.01,
            shoulder_threshold: 0.01,
            elbow_threshold: 0.01,
            wrist_threshold: 0.01,
            margin_tie: 1e-9,
            min_duration: 0.01,
            max_duration: 60.0,
        }
    }
}

impl Settings {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, value, problem| Err(Error::InvalidSettings { field, value, problem });
        let positive = [
            ("sample_period", self.sample_period),
            ("min_duration", self.min_duration),
            ("max_duration", self.max_duration),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(field, value, "must be a positive, finite number of seconds");
            }
        }
        let non_negative = [
            ("shoulder_threshold", self.shoulder_threshold),
            ("elbow_threshold", self.elbow_threshold),
            ("wrist_threshold", self.wrist_threshold),
            ("margin_tie", self.margin_tie),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return bad(field, value, "must be a non-negative, finite number");
            }
        }
        if self.max_duration < self.min_duration {
            return bad("max_duration", self.max_duration, "must not be below min_duration");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_fields_are_named() {
        assert!(Settings::default().validate().is_ok());
        let s = Settings {
            sample_period: 0.0,
            ..Settings::default()
        };
        assert!(s.validate().unwrap_err().to_string().contains("`sample_period`"));
        let s = Settings {
            wrist_threshold: f64::NAN,
            ..Settings::default()
        };
        assert!(s.validate().unwrap_err().to_string().contains("`wrist_threshold`"));
        let s = Settings {
            max_duration: 0.001,
            ..Settings::default()
        };
        assert!(s.validate().unwrap_err().to_string().contains("`max_duration`"));
    }
}
