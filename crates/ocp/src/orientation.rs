//! The Jacobian-transpose orientation controller of Section 3.3, eqs. (3), (11)–(13).
//!
//! The NMPC places the wrist point with `q_m`, which also fixes the elbow frame `{m}`. The wrist
//! joints `q_o` then have to produce the flange orientation that makes the tool take its
//! desired orientation:
//!
//! * eq. (3): the desired flange orientation relative to `{m}`,
//!   `R_m^f,des = R_w^m(q_m)ᵀ R_w^f,des` with `R_w^f,des = R_w^e,des (R_f^e)ᵀ`. Here `q_m` is that of
//!   the *current* NMPC solution (the command of this cycle), not the measured one;
//! * eq. (11): the error `ẽ` between its unit quaternion and that of `R_m^f(q_o)`;
//! * eq. (13): `q̇_o = J_rot(q_o)ᵀ K ẽ`, integrated over the robot cycle. Limits are applied
//!   afterwards by the limit envelope.
//!
//! **Braking-aware rate** (our addition): the limit envelope bounds the wrist joints'
//! acceleration, and a proportional rate demand `K ẽ` for a large error (after a detour, or a
//! goal with a large turn) asks for more speed than the joints can take back in time: with the
//! acceleration saturated, the loop overshoots and settles into a limit cycle (measured: `q5`
//! swinging ±0.7 rad at the end of an obstacle detour). With [`OrientationController::with_braking`]
//! each joint's rate is capped by `sqrt(2 A_b |d|)`, the speed from which it can stop over its
//! remaining distance `d = q̇ / k` at the braking acceleration `A_b` (the square-root law of
//! time-optimal positioning). For small errors, `|d| < 2 A_b / k²` (0.03 rad for the TX2-90's
//! wrist at `K = 20`), the law is the paper's unchanged.
//!
//! `J_rot` maps `q̇_o` to the angular velocity in `{m}`, and `ẽ` is expressed in `{m}`, so
//! eq. (13) needs no inverse and passes through wrist singularities. The Lyapunov argument
//! (14a)–(14b) gives `V̇ = -ẽᵀ K ẽ ≤ 0`.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use nmpc_kinematics::{Robot, orientation_error, same_hemisphere};

/// The controller of eq. (13) with its gain `K`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationController {
    gain: Matrix3<f64>,
    /// Braking acceleration `A_b` per wrist joint, rad/s² (`None`: the paper's plain law).
    braking: Option<Vector3<f64>>,
}

/// One evaluation of eq. (13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationStep {
    /// `q̇_o = J_rotᵀ K ẽ`, rad/s.
    pub rate: Vector3<f64>,
    /// `ẽ` of eq. (11), in `{m}`.
    pub error: Vector3<f64>,
}

impl OrientationController {
    /// A controller with the diagonal gain `K = diag(gain)` (the paper: `diag(20, 20, 20)`).
    pub fn new(gain: Vector3<f64>) -> Self {
        Self {
            gain: Matrix3::from_diagonal(&gain),
            braking: None,
        }
    }

    /// Caps each joint's rate so that it can still stop over its remaining distance at the
    /// braking acceleration `acceleration` (module docs). Non-positive entries are ignored.
    pub fn with_braking(mut self, acceleration: Vector3<f64>) -> Self {
        self.braking = Some(acceleration);
        self
    }

    /// The gain matrix `K`.
    pub fn gain(&self) -> &Matrix3<f64> {
        &self.gain
    }

    /// Eq. (13) at the arm joints `q_m` (of the current NMPC solution) and the wrist joints
    /// `q_o`, for the desired *tool* orientation `tool_desired` in `{w}`.
    pub fn rate(
        &self,
        robot: &Robot,
        q_m: &Vector3<f64>,
        q_o: &Vector3<f64>,
        tool_desired: &UnitQuaternion<f64>,
    ) -> OrientationStep {
        // eq. (3), with eq. (1) for the tool.
        let flange_desired = robot.flange_orientation_for(tool_desired);
        let desired = robot.arm_orientation(q_m).inverse() * flange_desired;
        let current = robot.wrist_orientation(q_o);
        // Take the short way round: q and -q are the same rotation.
        let desired = same_hemisphere(&desired, &current);
        let error = orientation_error(&desired, &current);
        let mut rate = robot.wrist_jacobian(q_o).transpose() * self.gain * error;
        if let Some(braking) = self.braking {
            let k = self.gain.diagonal().max();
            for i in 0..3 {
                if braking[i] > 0.0 {
                    let distance = rate[i].abs() / k;
                    rate[i] = rate[i].signum() * rate[i].abs().min((2.0 * braking[i] * distance).sqrt());
                }
            }
        }
        OrientationStep { rate, error }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;
    use nmpc_kinematics::join;

    /// Integrating eq. (13) from a wrong wrist drives the tool orientation to the desired one, and
    /// the Lyapunov function (14a) never increases.
    #[test]
    fn closed_loop_converges_and_lyapunov_decreases() {
        let robot = Robot::staubli_tx2_90();
        let c = OrientationController::new(Vector3::repeat(20.0));
        let q_m = Vector3::new(0.3, 0.4, 1.2);
        let target = Vector6::new(0.3, 0.4, 1.2, 0.5, 0.8, -0.4);
        let tool_desired = robot.forward(&target).rotation;
        let mut q_o = Vector3::new(-0.6, 0.2, 1.0);
        let dt = 0.004;
        let mut last = f64::INFINITY;
        for _ in 0..2000 {
            let step = c.rate(&robot, &q_m, &q_o, &tool_desired);
            let v = step.error.norm_squared();
            assert!(v <= last + 1e-15, "V rose from {last} to {v}");
            last = v;
            q_o += step.rate * dt;
        }
        let reached = robot.forward(&join(&q_m, &q_o)).rotation;
        assert!(
            reached.angle_to(&tool_desired) < 1e-6,
            "{}",
            reached.angle_to(&tool_desired)
        );
    }

    #[test]
    fn aligned_wrist_has_no_error_and_no_rate() {
        let robot = Robot::staubli_tx2_90();
        let q = Vector6::new(-0.2, 0.1, 0.9, 1.0, -0.7, 0.3);
        let (q_m, q_o) = nmpc_kinematics::split(&q);
        let s = OrientationController::new(Vector3::repeat(20.0)).rate(&robot, &q_m, &q_o, &robot.forward(&q).rotation);
        assert!(s.error.norm() < 1e-14 && s.rate.norm() < 1e-12);
    }

    #[test]
    fn braking_caps_large_rates_only() {
        let robot = Robot::staubli_tx2_90();
        let plain = OrientationController::new(Vector3::repeat(20.0));
        let braking = Vector3::repeat(5.0);
        let shaped = plain.with_braking(braking);
        let q_m = Vector3::new(0.3, 0.4, 1.2);
        let q_o = Vector3::new(0.2, 0.9, -0.3);
        for (offset, expect_equal) in [(1e-3, true), (0.6, false)] {
            let target = Vector6::new(0.3, 0.4, 1.2, 0.2 + offset, 0.9 - offset, -0.3 + offset);
            let desired = robot.forward(&target).rotation;
            let a = plain.rate(&robot, &q_m, &q_o, &desired).rate;
            let b = shaped.rate(&robot, &q_m, &q_o, &desired).rate;
            for i in 0..3 {
                assert!(b[i].abs() <= a[i].abs() + 1e-15 && b[i] * a[i] >= 0.0);
                let cap = (2.0 * braking[i] * a[i].abs() / 20.0).sqrt();
                assert!(b[i].abs() <= cap + 1e-12);
            }
            if expect_equal {
                assert!((a - b).norm() < 1e-15, "small errors keep the paper's law");
            } else {
                assert!((a - b).norm() > 0.1, "a large error is capped: {a} vs {b}");
            }
        }
    }
}
