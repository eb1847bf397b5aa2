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
//! **Integrated on its own state** (our reading of "integrated over the robot cycle"): the
//! paper's robot follows `q_o` exactly, so eq. (13) is evaluated at the `q_o` it produced
//! itself ([`WristState`]), not at the limit envelope's output. The envelope is a jerk-limited,
//! braking-aware tracker; placed inside the loop (eq. (13) evaluated at the envelope's position)
//! its lag and its saturation close a second loop that settles into a limit cycle. Measured with
//! the TX2-90 at `K = 20`: 158 of 300 random rest-to-rest wrist turns never settled within 8 s,
//! `q4` and `q6` swinging ±0.2 rad at their acceleration limits (the test
//! `integrated_loop_settles_behind_the_envelope` with the loop closed at the envelope), and the
//! soak missed a goal by 15 mm that way (issue 17). On its own state the loop is the paper's,
//! with its Lyapunov argument, and the envelope follows a target that comes to rest, which its
//! tracking rule reaches without overshoot. The state is kept inside the position bounds (no
//! wind-up against a bound the envelope holds) and is put back on the envelope's position
//! whenever the arm is stopped or reset.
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

/// The wrist joints that eq. (13), integrated over the robot cycle, has reached, and the rate
/// of the last cycle: the loop's own state (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristState {
    q: Vector3<f64>,
    rate: Vector3<f64>,
}

/// One cycle of eq. (13) integrated on its [`WristState`]: the target the limit envelope follows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristCommand {
    /// The integrated wrist joints, rad.
    pub q: Vector3<f64>,
    /// Their rate over the cycle, rad/s.
    pub velocity: Vector3<f64>,
    /// The change of the rate over the cycle, rad/s².
    pub acceleration: Vector3<f64>,
    /// `ẽ` of eq. (11) before the cycle, in `{m}`.
    pub error: Vector3<f64>,
}

impl WristState {
    /// At rest at the wrist joints `q_o`.
    pub fn at_rest(q_o: &Vector3<f64>) -> Self {
        Self {
            q: *q_o,
            rate: Vector3::zeros(),
        }
    }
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

    /// One robot cycle `h` of eq. (13) on its own state: the rate at `state` plus the
    /// feed-forward `feedforward` (rad/s), integrated and kept inside the robot's wrist position
    /// bounds (a clamped joint's rate is what it moved). Updates `state`.
    pub fn integrate(
        &self,
        robot: &Robot,
        q_m: &Vector3<f64>,
        state: &mut WristState,
        tool_desired: &UnitQuaternion<f64>,
        feedforward: &Vector3<f64>,
        h: f64,
    ) -> WristCommand {
        let step = self.rate(robot, q_m, &state.q, tool_desired);
        let limits = robot.limits();
        let (lo, hi) = (
            limits.position_min.fixed_rows::<3>(3),
            limits.position_max.fixed_rows::<3>(3),
        );
        let mut q = state.q + (step.rate + feedforward) * h;
        for i in 0..3 {
            q[i] = q[i].clamp(lo[i], hi[i]);
        }
        let velocity = (q - state.q) / h;
        let acceleration = (velocity - state.rate) / h;
        *state = WristState { q, rate: velocity };
        WristCommand {
            q,
            velocity,
            acceleration,
            error: step.error,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;
    use nmpc_kinematics::{join, split};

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

    /// Random rest-to-rest wrist turns, as the cycle controller commands them: eq. (13) on its
    /// own state, followed by the limit envelope. Every one settles. Evaluated at the
    /// envelope's position instead (the loop closed around the envelope), about half of them
    /// swing at the acceleration limits for ever (module docs).
    #[test]
    fn integrated_loop_settles_behind_the_envelope() {
        use crate::envelope::LimitEnvelope;
        let robot = Robot::staubli_tx2_90();
        let braking = split(&robot.limits().acceleration).1 * 0.5;
        let c = OrientationController::new(Vector3::repeat(20.0)).with_braking(braking);
        let h = 0.004;
        let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
        let mut uniform = |lo: f64, hi: f64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        let mut worst: f64 = 0.0;
        for case in 0..100 {
            // The soak's ranges (ci/soak.c), and its missed goal of issue 17 first.
            let (q_m, from, to) = if case == 0 {
                (
                    Vector3::new(-0.753045, -0.315451, 1.636667),
                    Vector3::new(0.476262, 0.738365, 0.941044),
                    Vector3::new(-0.439541, 0.566523, -0.836463),
                )
            } else {
                let q_m = Vector3::new(uniform(-1.2, 1.2), uniform(-0.5, 0.5), uniform(0.9, 1.9));
                let from = Vector3::new(uniform(-1.0, 1.0), uniform(0.4, 1.4), uniform(-1.0, 1.0));
                (
                    q_m,
                    from,
                    Vector3::new(uniform(-1.0, 1.0), uniform(0.4, 1.4), uniform(-1.0, 1.0)),
                )
            };
            let desired = robot.forward(&join(&q_m, &to)).rotation;
            let mut envelope = LimitEnvelope::new(robot.limits(), h).unwrap();
            envelope.reset(&join(&q_m, &from));
            let mut state = WristState::at_rest(&from);
            let error = |envelope: &LimitEnvelope| robot.forward(&envelope.position()).rotation.angle_to(&desired);
            let mut at_6s = f64::NAN;
            for k in 0..2000 {
                if k == 1500 {
                    at_6s = error(&envelope);
                }
                let o = c.integrate(&robot, &q_m, &mut state, &desired, &Vector3::zeros(), h);
                envelope.step_with_acceleration(
                    &join(&q_m, &o.q),
                    &join(&Vector3::zeros(), &o.velocity),
                    &join(&Vector3::zeros(), &o.acceleration),
                );
            }
            // Settled, or still converging along the slow direction of `J_rotᵀ` near `q5 = 0`
            // (a rate proportional to `1 - cos q5`): never swinging.
            let (at_8s, speed) = (error(&envelope), split(&envelope.velocity()).1.amax());
            assert!(
                at_8s < 5e-3 && at_8s <= at_6s + 1e-9 && speed < 0.02,
                "case {case} ({from:?} to {to:?}): {at_6s} rad off after 6 s, {at_8s} rad after 8 s, \
                 moving at {speed} rad/s"
            );
            worst = worst.max(at_8s);
        }
        println!("worst orientation error after 8 s: {worst:.2e} rad");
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
