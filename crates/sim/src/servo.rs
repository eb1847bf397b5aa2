//! The joint servo of a position-controlled arm: how the measured joints follow the command.
//!
//! * [`Servo::Ideal`] (the default): each joint is at its command at the end of the cycle,
//!   `q(t + h) = q_cmd(t + h)`. This isolates the controller, as the paper's Gazebo set-up with
//!   stiff joint position controllers did, and it makes the simulated and commanded arm the same.
//! * [`Servo::FirstOrder`]: every joint is a first-order lag `T q̇ = q_cmd - q` with the command
//!   held over the cycle, integrated exactly:
//!   `q(t + h) = q(t) + (1 - e^{-h/T}) (q_cmd - q(t))`. A constant command velocity `v` is then
//!   followed with the steady lag `v T`.
//!
//! The controller starts every OCP from its own command state (`docs/ocp.md`), so a lag changes
//! where the arm is, which the metrics measure, but not what the controller commands.

use nalgebra::Vector6;

/// The servo model of every joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Servo {
    /// The joint reaches its command within the cycle.
    #[default]
    Ideal,
    /// First-order lag.
    FirstOrder {
        /// Time constant `T`, s (positive).
        time_constant: f64,
    },
}

/// The six joints of the simulated arm behind their servos.
#[derive(Debug, Clone)]
pub struct JointServo {
    /// Fraction of the remaining distance covered in one cycle, `1 - e^{-h/T}` (1 when ideal).
    gain: f64,
    q: Vector6<f64>,
}

impl JointServo {
    /// Joints at rest at `q0`, stepped every `cycle` seconds.
    pub fn new(servo: Servo, q0: &Vector6<f64>, cycle: f64) -> Self {
        let gain = match servo {
            Servo::Ideal => 1.0,
            Servo::FirstOrder { time_constant } => -(-cycle / time_constant).exp_m1(),
        };
        Self { gain, q: *q0 }
    }

    /// The joint positions now.
    pub fn position(&self) -> Vector6<f64> {
        self.q
    }

    /// Holds `command` over one cycle; returns the joint positions at its end.
    pub fn step(&mut self, command: &Vector6<f64>) -> Vector6<f64> {
        if self.gain == 1.0 {
            self.q = *command;
        } else {
            self.q += (command - self.q) * self.gain;
        }
        self.q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_servo_is_at_its_command() {
        let mut s = JointServo::new(Servo::Ideal, &Vector6::zeros(), 0.004);
        let c = Vector6::new(0.1, -0.2, 0.3, 0.4, -0.5, 0.6);
        assert_eq!(s.step(&c), c);
        assert_eq!(s.position(), c);
    }

    #[test]
    fn lag_matches_the_continuous_step_response() {
        // A unit step: q(t) = 1 - e^{-t/T} exactly at every cycle.
        let (h, tau) = (0.004, 0.02);
        let mut s = JointServo::new(Servo::FirstOrder { time_constant: tau }, &Vector6::zeros(), h);
        let one = Vector6::repeat(1.0);
        for k in 1..=50 {
            let q = s.step(&one);
            let exact = 1.0 - (-(k as f64) * h / tau).exp();
            assert!((q[0] - exact).abs() < 1e-12, "cycle {k}: {} vs {exact}", q[0]);
        }
    }

    #[test]
    fn lag_follows_a_ramp_with_the_steady_lag_v_tau() {
        let (h, tau, v) = (0.004, 0.01, 0.5);
        let mut s = JointServo::new(Servo::FirstOrder { time_constant: tau }, &Vector6::zeros(), h);
        let mut lag = 0.0;
        for k in 1..=500 {
            // The command held over cycle k is the ramp's value at its end.
            let c = Vector6::repeat(v * k as f64 * h);
            lag = c[0] - s.step(&c)[0];
        }
        // Exact discrete steady state for a command held at the end value of each cycle:
        // lag = v h e^{-h/T} / (1 - e^{-h/T}), which tends to v T as h -> 0.
        let a = (-h / tau).exp();
        let expected = v * h * a / (1.0 - a);
        assert!((lag - expected).abs() < 1e-12, "{lag} vs {expected}");
        assert!((lag - v * tau).abs() < v * h, "{lag} vs v T = {}", v * tau);
    }
}
