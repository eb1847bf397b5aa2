//! The plain C structs of the ABI and their conversions.

use nalgebra::Vector3;
use nmpc_ocp::StepInfo;

/// A spherical obstacle: `center` (m, world frame {w}) at the time given to
/// `nmpc_controller_set_obstacles`, moving with the constant `velocity` (m/s); `radius` (m) is
/// the obstacle's own radius, which the controller widens by the wrist's reach.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NmpcSphere {
    /// Centre, m.
    pub center: [f64; 3],
    /// Velocity, m/s.
    pub velocity: [f64; 3],
    /// Radius, m; finite and non-negative.
    pub radius: f64,
}

impl NmpcSphere {
    /// The (centre, velocity, radius) triple of the Rust API.
    pub fn to_rust(self) -> (Vector3<f64>, Vector3<f64>, f64) {
        (Vector3::from(self.center), Vector3::from(self.velocity), self.radius)
    }
}

/// What one `nmpc_controller_step` did.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NmpcStepInfo {
    /// 1 if an OCP solve finished and was adopted for this cycle, else 0.
    pub solved: u32,
    /// Wall time of the last finished OCP solve, s (0 before the first).
    pub solve_seconds: f64,
    /// IPOPT iterations of that solve.
    pub iterations: u32,
    /// IPOPT's return status (`ApplicationReturnStatus`) of that solve.
    pub solver_status: i32,
    /// Distance from the commanded wrist point to the nearest widened sphere, m; negative
    /// inside; `INFINITY` without obstacles.
    pub min_clearance: f64,
    /// Tool position of the command vs. the reference at the command's time, m.
    pub position_error: f64,
    /// Norm of the quaternion error vector of eq. (11), command vs. reference.
    pub orientation_error: f64,
    /// Bit set of `NMPC_FLAG_*`.
    pub flags: u32,
}

impl From<StepInfo> for NmpcStepInfo {
    fn from(i: StepInfo) -> Self {
        Self {
            solved: u32::from(i.solved),
            solve_seconds: i.solve_seconds,
            iterations: i.iterations,
            solver_status: i.solver_status,
            min_clearance: i.min_clearance,
            position_error: i.position_error,
            orientation_error: i.orientation_error,
            flags: i.flags,
        }
    }
}
