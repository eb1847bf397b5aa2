//! The status code of every call, and how the Rust errors map onto it.

use nmpc_kinematics::Error as KinematicsError;
use nmpc_ocp::Error;
use nmpc_planner::Error as PlannerError;

/// The outcome of a call. The numbers are part of the ABI: a code is never renumbered, and a
/// retired code is never reused.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(non_camel_case_types)]
pub enum NmpcStatus {
    /// Success; every output was written.
    NMPC_OK = 0,
    /// A command was written, but from a fallback: the latest solve was not adopted and an older
    /// solution is being executed, or no solution covers the cycle and the arm is being stopped.
    /// `info->flags` says which.
    NMPC_DEGRADED = 1,
    /// A required pointer was NULL. Nothing was written.
    NMPC_ERR_NULL = 2,
    /// An input was NaN or infinite, out of its domain (joints outside their bounds, a time
    /// earlier than the last step, a pose that is not a rigid transform, too many obstacles, a
    /// negative radius), or not UTF-8. No output was written.
    NMPC_ERR_INVALID_INPUT = 3,
    /// The configuration does not parse, has an unknown key, a value out of range, or a robot
    /// that does not build. `nmpc_controller_last_error` or `nmpc_config_check` names the key.
    NMPC_ERR_CONFIG = 4,
    /// The goal pose has no inverse-kinematics solution, or none within the joint limits that
    /// the arm can reach without a branch change.
    NMPC_ERR_UNREACHABLE = 5,
    /// A panic was caught inside the library (a bug). The handle is poisoned until
    /// `nmpc_controller_reset` succeeds.
    NMPC_ERR_INTERNAL = 6,
    /// The handle is poisoned by an earlier NMPC_ERR_INTERNAL: call `nmpc_controller_reset`.
    NMPC_ERR_POISONED = 7,
    /// The planner found no trajectory to a reachable goal within the limits (e.g. the duration
    /// is too short; the message gives the shortest one).
    NMPC_ERR_PLANNER = 8,
    /// IPOPT refused the problem or an option while the controller was built.
    NMPC_ERR_SOLVER = 9,
    /// `nmpc_controller_step` or `nmpc_controller_set_goal` before the first successful
    /// `nmpc_controller_reset`: the controller does not know where the robot is.
    NMPC_ERR_NOT_RESET = 10,
    /// `nmpc_controller_reset` in background mode took effect, but the solver thread made no
    /// plan: its first solve failed, or none came within 5 s. `nmpc_controller_step` holds the
    /// arm still until a plan comes; `nmpc_controller_last_error` says which.
    NMPC_NO_PLAN = 11,
}

use NmpcStatus::*;

/// Every status, in numeric order.
pub(crate) const ALL: [NmpcStatus; 12] = [
    NMPC_OK,
    NMPC_DEGRADED,
    NMPC_ERR_NULL,
    NMPC_ERR_INVALID_INPUT,
    NMPC_ERR_CONFIG,
    NMPC_ERR_UNREACHABLE,
    NMPC_ERR_INTERNAL,
    NMPC_ERR_POISONED,
    NMPC_ERR_PLANNER,
    NMPC_ERR_SOLVER,
    NMPC_ERR_NOT_RESET,
    NMPC_NO_PLAN,
];

impl NmpcStatus {
    /// A static, NUL-terminated description.
    pub fn text(self) -> &'static std::ffi::CStr {
        match self {
            NMPC_OK => c"ok",
            NMPC_DEGRADED => c"degraded: command from a fallback (see info->flags)",
            NMPC_ERR_NULL => c"a required pointer is NULL",
            NMPC_ERR_INVALID_INPUT => c"invalid input (NaN, inf, or out of its domain)",
            NMPC_ERR_CONFIG => c"invalid configuration",
            NMPC_ERR_UNREACHABLE => c"goal pose unreachable",
            NMPC_ERR_INTERNAL => c"internal error (caught panic); reset the controller",
            NMPC_ERR_POISONED => c"controller poisoned by an earlier internal error; reset it",
            NMPC_ERR_PLANNER => c"no trajectory to the goal within the limits",
            NMPC_ERR_SOLVER => c"IPOPT refused the problem",
            NMPC_ERR_NOT_RESET => c"call nmpc_controller_reset first",
            NMPC_NO_PLAN => c"reset took effect, but no plan yet: step() holds the arm still",
        }
    }

    /// Whether a command was written (OK or DEGRADED).
    pub fn wrote_command(self) -> bool {
        matches!(self, NMPC_OK | NMPC_DEGRADED)
    }
}

/// The status of an error from building a controller (`nmpc_controller_new`): settings errors
/// are configuration errors there.
pub fn setup_status(e: &Error) -> NmpcStatus {
    match e {
        Error::Config(_) | Error::InvalidSettings { .. } | Error::Kinematics(_) | Error::Planner(_) => NMPC_ERR_CONFIG,
        Error::Solver(_) => NMPC_ERR_SOLVER,
        _ => runtime_status(e),
    }
}

/// The status of an error from a call on a running controller.
pub fn runtime_status(e: &Error) -> NmpcStatus {
    match e {
        Error::NotFinite { .. }
        | Error::TimeBeforeLastStep { .. }
        | Error::TooManyObstacles { .. }
        | Error::InvalidObstacle { .. }
        | Error::OutOfRange { .. }
        | Error::InvalidSettings { .. } => NMPC_ERR_INVALID_INPUT,
        Error::Config(_) => NMPC_ERR_CONFIG,
        Error::Solver(_) => NMPC_ERR_SOLVER,
        Error::Kinematics(k) => kinematics_status(k),
        Error::Planner(p) => planner_status(p),
        _ => NMPC_ERR_INTERNAL,
    }
}

/// The status of a planner error.
pub fn planner_status(e: &PlannerError) -> NmpcStatus {
    match e {
        PlannerError::GoalUnreachable(_)
        | PlannerError::NoBranchWithinLimits { .. }
        | PlannerError::EveryBranchJumps { .. } => NMPC_ERR_UNREACHABLE,
        PlannerError::NotFinite { .. } | PlannerError::InvalidSettings { .. } => NMPC_ERR_INVALID_INPUT,
        PlannerError::Kinematics(k) => kinematics_status(k),
        _ => NMPC_ERR_PLANNER,
    }
}

/// The status of a kinematics error.
pub fn kinematics_status(e: &KinematicsError) -> NmpcStatus {
    match e {
        KinematicsError::Unreachable { .. } => NMPC_ERR_UNREACHABLE,
        KinematicsError::InvalidRobot { .. } | KinematicsError::Parse(_) => NMPC_ERR_CONFIG,
        _ => NMPC_ERR_INVALID_INPUT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_stable_and_distinct() {
        // The ABI: these numbers may never change.
        for (i, s) in ALL.iter().enumerate() {
            assert_eq!(*s as i32, i as i32);
        }
        let texts: std::collections::HashSet<_> = ALL.iter().map(|s| s.text()).collect();
        assert_eq!(texts.len(), ALL.len());
    }

    #[test]
    fn errors_map_to_their_codes() {
        assert_eq!(runtime_status(&Error::NotFinite { what: "x" }), NMPC_ERR_INVALID_INPUT);
        assert_eq!(
            runtime_status(&Error::TooManyObstacles { given: 9, slots: 8 }),
            NMPC_ERR_INVALID_INPUT
        );
        assert_eq!(setup_status(&Error::Config("x".into())), NMPC_ERR_CONFIG);
        let unreachable = KinematicsError::Unreachable { reason: "far".into() };
        assert_eq!(
            runtime_status(&Error::Planner(PlannerError::GoalUnreachable(unreachable))),
            NMPC_ERR_UNREACHABLE
        );
        assert_eq!(
            runtime_status(&Error::Planner(PlannerError::EmptyInterval { t0: 1.0, t1: 0.0 })),
            NMPC_ERR_PLANNER
        );
    }
}
