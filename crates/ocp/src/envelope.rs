//! The limit envelope: the last stage every joint position command passes before it leaves the
//! library. Whatever the NMPC, the orientation controller or a fallback asks for, the envelope
//! emits the command closest to it that keeps every joint inside its position bounds and its
//! velocity, acceleration and jerk limits, in discrete differences at the robot cycle, and never
//! enters a state from which the joint cannot brake to rest inside its bounds.
//!
//! # The model
//! Joints are treated independently. With the robot cycle `h` (`dt`) and the emitted positions
//! `q_k`, the robot sees the backward differences
//!
//! `v_k = (q_k - q_{k-1}) / h`, `a_k = (v_k - v_{k-1}) / h`, `j_k = (a_k - a_{k-1}) / h`,
//!
//! so the state of a joint is `x = (q, v, a)` and the only free choice in a cycle is the jerk `j`:
//!
//! `a' = a + j h`, `v' = v + a' h`, `q' = q + v' h`.                                   (1)
//!
//! The state is re-derived from the emitted position with the differences above, so it is exactly
//! what the robot computes, not a parallel integration that could drift from it. The limits are
//!
//! `q_min <= q' <= q_max`, `|v'| <= V`, `|a'| <= A`, `|j| <= J`.                         (2)
//!
//! # Braking awareness: the safe set
//! `σ(v, a) = v + a|a| / (2J)` is the velocity at which the acceleration reaches zero when it is
//! released at full jerk. The time-optimal stop `P(v, a)` (jerk `-J`, hold at `-A` if needed,
//! jerk `+J`, so that velocity and acceleration reach zero together; mirrored for `σ < 0`) sweeps
//! the displacements `[low, high]` and comes to rest at `end`, all in closed form. Its velocity
//! never exceeds `max(|v|, |σ|)` in magnitude. The safe set is
//!
//! `S = { |a| <= A, |v| <= V, |σ(v, a)| <= V, q + high(v, a) <= q_max, q + low(v, a) >= q_min }`. (3)
//!
//! From any state of `S` the joint can come to rest inside its bounds without breaking a limit,
//! along `P`. Each cycle the jerk is restricted to `J(x) = { j in [-J, J] : x'(j) in S }`. Every
//! function in (3) is non-decreasing in `j` (`q'`, `v'`, `a'` are, and `high`, `low`, `σ` are
//! non-decreasing in `v` and `a`), so `J(x)` is an interval: the acceleration and velocity bounds
//! are linear in `j`, the other four are bracketed roots (Illinois regula falsi with bisection
//! steps), always keeping the admissible end of the bracket.
//!
//! `J(x)` is not empty for `x` in `S`. The formulas of `P` are those of continuous time; the
//! discrete chain (1) differs from exact integration over a cycle by `j h²/2` in `v'` and by
//! `a h²/2 + 5 j h³/6` in `q'`. Ramping into braking (`j = -J`) and holding `-A` therefore brake
//! *shorter* than `P` predicts (by about `A h²/2` a cycle, and `σ` drops by `J h²/2` a cycle at
//! full jerk); in the final release, where full jerk would land `5 J h³/6` beyond the prediction, a
//! jerk a little below `J` keeps `x'` in `S`. That is the argument; the proof is in the tests,
//! which put states on every face of `S` and check that `J(x)` is non-empty and that the joint then
//! stops inside its bounds, and which drive the envelope with hostile command streams and check
//! every emitted command against (2) from the emitted positions alone.
//!
//! Rounding can leave a state a few ulps outside `S`. The constraints are therefore met in
//! priority order (jerk, acceleration, velocity, `σ`, upper bound, lower bound): each one is
//! intersected with the interval of the previous ones, or, if it misses it, the end nearest to it
//! is kept. The braking constraints allow a slack of four ulps of the position, so that a joint
//! can land exactly on a bound. The emitted position is clamped into the bounds and, where
//! rounding of `q'` alone (about `ulp(q) / h³` in jerk) would put a difference over its limit,
//! moved by an ulp or two. All of this acts at the level of rounding; on the faces of `S` the
//! priority order is never needed (tested).
//!
//! # Choosing the jerk
//! A target outside the bounds is first clamped into them (and its feed-forward set to zero).
//!
//! 1. **Exact pass-through.** `j* = (((q_t - q) / h - v) / h - a) / h` lands exactly on the target
//!    `q_t`. If `j*` is in `J(x)`, the target is emitted unchanged. A target stream whose own
//!    differences respect (2) and stay in `S` therefore comes through bit for bit. One exception:
//!    a target *held still* (the same position as in the last call, zero feed-forward) asks for
//!    rest there, so it is landed on only if holding it for the next two cycles is admissible too;
//!    otherwise the last cycles of an approach would land with speed left and turn back.
//!    A `j*` within `1e-4 J` of `J(x)` (`NEAR_MISS`) is followed at the nearest end of `J(x)`,
//!    within `1e-4 J h³` of the target: a plan that rides a limit meets it only to its solver's
//!    tolerance.
//! 2. **Tracking.** Otherwise the target is treated as moving at its feed-forward velocity `v_t`
//!    and acceleration `a_t` (clamped to `±V`, `±A`; zero unless given). The jerk in `J(x)` that
//!    puts the *relative* stopping point on the target, `q' - q_t + end(v' - v_t, a' - a_t) = 0`,
//!    is taken, or the nearer end of `J(x)`. Far from
//!    the target this is full jerk; closer, it rides the braking surface, which in continuous time
//!    is the time-optimal rest-to-rest motion and reaches the target without overshoot; the last
//!    cycles are taken by rule 1.
//! 3. **Stop** ([`LimitEnvelope::stop`]). If holding the position (`q' = q`) is admissible and so
//!    is holding it once more, the joint is at rest after two cycles (`v' = 0`, then `a'' = 0`).
//!    Otherwise the jerk in `J(x)` with `σ(v', a') = 0` is taken, or the nearer end: full jerk into
//!    braking, then along the switching curve `σ = 0`, which is the time-optimal stop.
//!
//! A target containing NaN or an infinity makes the whole call a stop, reported as limited.
//!
//! # Why discrete differences at the robot cycle
//! The OCP plans on a 10 ms grid and its limits hold for its own model between grid points. The
//! robot interface never sees that model: it receives one position every cycle (4 ms here; 1 ms
//! for libfranka, 4 or 12 ms for KUKA RSI, 4 ms for ABB EGM) and checks, or filters, the
//! differences of consecutive commands. Re-sampling a plan that respects its limits does not give
//! a stream that respects them: a kink of the 10 ms interpolation is a jerk spike at 4 ms, and a
//! solver that returns late or a fallback that switches source is a step. A command that breaks a
//! limit in these differences makes the interface stop the cell, so they are what the envelope
//! bounds, on exactly the stream that leaves the library.
//!
//! # Limits of this design
//! Joints are limited independently: when one joint is limited, the others are not slowed down to
//! keep the Cartesian path. The stop is braking-aware in position only; it knows nothing of
//! obstacles. The braking distances are those of continuous time, conservative by the discrete
//! effects above (a fraction of `A h²` per cycle); a point-to-point move takes a few cycles (about
//! 2 %) longer than the continuous-time optimum.

use nalgebra::Vector6;
use nmpc_kinematics::{JOINTS, JointLimits};
use thiserror::Error;

/// The default robot cycle, s.
pub const DEFAULT_CYCLE: f64 = 0.004;

/// Width, relative to the jerk limit, to which the roots bounding the admissible jerk are
/// bracketed. 1e-9 J moves a position by 1e-9 J h³, far below anything a robot resolves.
const ROOT_TOLERANCE: f64 = 1e-9;

/// Iteration cap of the root brackets. Every third iteration bisects, so the cap guarantees a
/// bracket of `2^-33` of the initial width; regula falsi usually converges in under ten.
const ROOT_ITERATIONS: usize = 100;

/// How far, relative to the jerk limit, a target's exact jerk `j*` may lie outside the admissible
/// interval and still be followed at the interval's nearest end (moving the command by at most
/// `NEAR_MISS · J h³`, 7e-10 rad for the TX2-90's first joint at 4 ms) instead of by the tracking
/// rule. A plan that rides a jerk limit meets it only to its solver's tolerance (IPOPT relaxes
/// every bound by 1e-8 relative); such a target missed rule 1 by rounding, and the tracking rule
/// then turned full jerk into full jerk of the other sign.
const NEAR_MISS: f64 = 1e-4;

/// How many ulps [`Axis::emit`] may move a command to undo rounding. One or two suffice; more
/// would mean the interval was wrong, which must not be hidden.
const EMIT_NUDGES: usize = 4;

/// Failures to build a [`LimitEnvelope`] or to place it.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EnvelopeError {
    /// The robot cycle is not a positive, finite number of seconds.
    #[error("robot cycle dt = {dt} s must be positive and finite")]
    InvalidCycle {
        /// The cycle given, s.
        dt: f64,
    },
    /// The joint limits are not valid (see [`JointLimits::validate`]).
    #[error("joint limits: {0}")]
    InvalidLimits(#[from] nmpc_kinematics::Error),
    /// A position handed to [`LimitEnvelope::try_reset`] is NaN or infinite.
    #[error("joint {joint}: reset position is not finite")]
    NotFinite {
        /// Index of the joint, from 0.
        joint: usize,
    },
    /// A position handed to [`LimitEnvelope::try_reset`] is outside the joint's bounds.
    #[error("joint {joint}: reset position {value} rad is outside [{min}, {max}] rad")]
    OutOfBounds {
        /// Index of the joint, from 0.
        joint: usize,
        /// The position given, rad.
        value: f64,
        /// Lower bound, rad.
        min: f64,
        /// Upper bound, rad.
        max: f64,
    },
}

/// One cycle's command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The commanded joint positions, rad.
    pub q: Vector6<f64>,
    /// Whether the request could not be followed exactly by at least one joint: a target was
    /// changed, a target was not finite, or (for [`LimitEnvelope::stop`]) the arm is not yet at
    /// rest.
    pub limited: bool,
    /// Per joint: the target was followed by rule 1 of the module docs, landed on or, for a near
    /// miss, within `1e-4 J h³` of it (false for [`LimitEnvelope::stop`]).
    pub followed: [bool; JOINTS],
}

/// The per-joint limit envelope at the robot cycle; see the [module docs](self).
///
/// Holds the state of every joint in discrete differences (position, velocity, acceleration of
/// the emitted stream), the limits and the cycle; no heap memory, and [`step`](Self::step) and
/// [`stop`](Self::stop) allocate nothing.
///
/// ```
/// use nalgebra::Vector6;
/// use nmpc_kinematics::Robot;
/// use nmpc_ocp::envelope::LimitEnvelope;
///
/// let robot = Robot::staubli_tx2_90();
/// let mut envelope = LimitEnvelope::new(robot.limits(), 0.004)?;
/// envelope.reset(&Vector6::zeros());
/// let goal = Vector6::repeat(1.0);
/// // A jump of 1 rad cannot be followed in one cycle: the first command moves by J h³ < 20 µrad.
/// let step = envelope.step(&goal, &Vector6::zeros());
/// assert!(step.limited && step.q.amax() < 2e-5);
/// // It is reached exactly and at rest in 196 cycles, within 2 % of the continuous-time optimum of
/// // the slowest joint (joint 2: 0.768 s, 192 cycles).
/// let mut cycles = 1;
/// while !(envelope.is_at_rest() && envelope.position() == goal) {
///     envelope.step(&goal, &Vector6::zeros());
///     cycles += 1;
/// }
/// assert_eq!(cycles, 196);
/// # Ok::<(), nmpc_ocp::envelope::EnvelopeError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LimitEnvelope {
    axes: [Axis; JOINTS],
    joints: [Joint; JOINTS],
    /// The previous call's targets, to tell a target held still.
    last_target: [Option<f64>; JOINTS],
    dt: f64,
}

impl LimitEnvelope {
    /// An envelope for `limits` at the robot cycle `dt` (s), at rest at the position nearest to
    /// zero inside the bounds. Call [`reset`](Self::reset) with the robot's position before the
    /// first [`step`](Self::step).
    ///
    /// # Errors
    /// [`EnvelopeError::InvalidCycle`] unless `dt` is positive and finite;
    /// [`EnvelopeError::InvalidLimits`] when `limits` fails [`JointLimits::validate`].
    pub fn new(limits: &JointLimits, dt: f64) -> Result<Self, EnvelopeError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(EnvelopeError::InvalidCycle { dt });
        }
        limits.validate()?;
        let axes: [Axis; JOINTS] = std::array::from_fn(|i| Axis {
            q_min: limits.position_min[i],
            q_max: limits.position_max[i],
            q_slack: 4.0 * f64::EPSILON * limits.position_min[i].abs().max(limits.position_max[i].abs()),
            v_max: limits.velocity[i],
            a_max: limits.acceleration[i],
            j_max: limits.jerk[i],
            h: dt,
        });
        let joints = std::array::from_fn(|i| Joint::rest(0.0_f64.clamp(axes[i].q_min, axes[i].q_max)));
        Ok(Self {
            axes,
            joints,
            last_target: [None; JOINTS],
            dt,
        })
    }

    /// Puts every joint at rest at `q`: the last three commands are taken to be `q`.
    ///
    /// A component outside its bounds is clamped into them; a NaN or infinite component leaves
    /// that joint at rest where it was. Use [`try_reset`](Self::try_reset) to have both rejected.
    pub fn reset(&mut self, q: &Vector6<f64>) {
        for (i, (joint, axis)) in self.joints.iter_mut().zip(&self.axes).enumerate() {
            let p = if q[i].is_finite() {
                q[i].clamp(axis.q_min, axis.q_max)
            } else {
                joint.q
            };
            *joint = Joint::rest(p);
        }
        self.last_target = [None; JOINTS];
    }

    /// Puts every joint at rest at `q`, or changes nothing.
    ///
    /// # Errors
    /// [`EnvelopeError::NotFinite`] or [`EnvelopeError::OutOfBounds`] for the first offending
    /// joint.
    pub fn try_reset(&mut self, q: &Vector6<f64>) -> Result<(), EnvelopeError> {
        for (i, axis) in self.axes.iter().enumerate() {
            if !q[i].is_finite() {
                return Err(EnvelopeError::NotFinite { joint: i });
            }
            if q[i] < axis.q_min || q[i] > axis.q_max {
                return Err(EnvelopeError::OutOfBounds {
                    joint: i,
                    value: q[i],
                    min: axis.q_min,
                    max: axis.q_max,
                });
            }
        }
        self.reset(q);
        Ok(())
    }

    /// Puts the joints in the state `(q, v, a)` of a command stream (another envelope's, to run
    /// it ahead): its positions, velocities and accelerations, taken as they are.
    pub(crate) fn set_state(&mut self, q: &Vector6<f64>, v: &Vector6<f64>, a: &Vector6<f64>) {
        for (i, joint) in self.joints.iter_mut().enumerate() {
            *joint = Joint {
                q: q[i],
                v: v[i],
                a: a[i],
            };
        }
        self.last_target = [None; JOINTS];
    }

    /// The last commanded positions, rad.
    pub fn position(&self) -> Vector6<f64> {
        Vector6::from_fn(|i, _| self.joints[i].q)
    }

    /// The velocity of the emitted stream, `(q_k - q_{k-1}) / dt`, rad/s.
    pub fn velocity(&self) -> Vector6<f64> {
        Vector6::from_fn(|i, _| self.joints[i].v)
    }

    /// The acceleration of the emitted stream, `(v_k - v_{k-1}) / dt`, rad/s².
    pub fn acceleration(&self) -> Vector6<f64> {
        Vector6::from_fn(|i, _| self.joints[i].a)
    }

    /// The robot cycle, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// One cycle: the command closest to tracking `target_q` (rad) with feed-forward `target_v`
    /// (rad/s) that keeps all limits and stays braking-safe.
    ///
    /// Returns the new commanded position and whether any joint was limited (its target could not
    /// be followed exactly). A NaN or infinite entry anywhere in the targets makes the call a
    /// [`stop`](Self::stop), reported as limited.
    pub fn step(&mut self, target_q: &Vector6<f64>, target_v: &Vector6<f64>) -> Step {
        self.step_with_acceleration(target_q, target_v, &Vector6::zeros())
    }

    /// As [`step`](Self::step), with the target's acceleration `target_a` (rad/s²) as a second
    /// feed-forward: when tracking (rule 2), the target is extrapolated at `(v_t, a_t)`, so an
    /// accelerating target is caught up with instead of trailed.
    pub fn step_with_acceleration(
        &mut self,
        target_q: &Vector6<f64>,
        target_v: &Vector6<f64>,
        target_a: &Vector6<f64>,
    ) -> Step {
        if !target_q
            .iter()
            .chain(target_v.iter())
            .chain(target_a.iter())
            .all(|x| x.is_finite())
        {
            return Step {
                limited: true,
                ..self.stop()
            };
        }
        let mut limited = false;
        let mut followed = [false; JOINTS];
        for i in 0..JOINTS {
            let (axis, x) = (&self.axes[i], self.joints[i]);
            let admissible = axis.admissible(&x);
            // A target beyond a bound is followed as far as the bound.
            let q_t = target_q[i].clamp(axis.q_min, axis.q_max);
            let (v_t, a_t) = if q_t == target_q[i] {
                (target_v[i], target_a[i])
            } else {
                (0.0, 0.0)
            };
            // A target held still is a request to come to rest on it: land only if rest follows.
            let held = self.last_target[i] == Some(target_q[i]) && v_t == 0.0;
            let j_star = axis.exact_jerk(&x, q_t);
            let lands = admissible.contains(j_star)
                && (!held || {
                    let y = x.commit(q_t, axis.h);
                    axis.can_hold(&y, &axis.admissible(&y))
                });
            self.last_target[i] = Some(target_q[i]);
            let near = !lands && !held && admissible.distance(j_star) <= NEAR_MISS * axis.j_max;
            let q = if lands {
                q_t
            } else if near {
                x.advance(admissible.clamp(j_star), axis.h).q
            } else {
                x.advance(axis.track(&x, &admissible, q_t, v_t, a_t), axis.h).q
            };
            self.joints[i] = axis.emit(&x, q);
            limited |= self.joints[i].q != target_q[i];
            followed[i] = (lands || near) && q_t == target_q[i];
        }
        Step {
            q: self.position(),
            limited,
            followed,
        }
    }

    /// One cycle of a jerk-limited stop: velocity and acceleration are brought to zero as fast as
    /// the limits allow, inside the position bounds. Once at rest the position is held.
    ///
    /// `limited` is true while the arm is not yet at rest.
    pub fn stop(&mut self) -> Step {
        self.last_target = [None; JOINTS];
        for (joint, axis) in self.joints.iter_mut().zip(&self.axes) {
            let x = *joint;
            let admissible = axis.admissible(&x);
            let q = if axis.can_hold(&x, &admissible) {
                x.q
            } else {
                x.advance(axis.brake(&x, &admissible), axis.h).q
            };
            *joint = axis.emit(&x, q);
        }
        Step {
            q: self.position(),
            limited: !self.is_at_rest(),
            followed: [false; JOINTS],
        }
    }

    /// Whether every joint is at rest: the last three commands of each joint are identical.
    pub fn is_at_rest(&self) -> bool {
        self.joints.iter().all(|x| x.v == 0.0 && x.a == 0.0)
    }
}

/// The state of one joint in discrete differences of the emitted stream.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Joint {
    q: f64,
    v: f64,
    a: f64,
}

impl Joint {
    fn rest(q: f64) -> Self {
        Self { q, v: 0.0, a: 0.0 }
    }

    /// The state after one cycle of jerk `j`, eq. (1) as written: smooth in `j`, which is what the
    /// root brackets need. The state actually entered is [`commit`](Self::commit)'s.
    fn advance(&self, j: f64, h: f64) -> Self {
        let a = self.a + j * h;
        let v = self.v + a * h;
        Self {
            q: self.q + v * h,
            v,
            a,
        }
    }

    /// The state after emitting `q`, re-derived with the robot's own differences.
    fn commit(&self, q: f64, h: f64) -> Self {
        let v = (q - self.q) / h;
        let a = (v - self.v) / h;
        Self { q, v, a }
    }
}

/// The limits of one joint and the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    q_min: f64,
    q_max: f64,
    /// A few ulps of the largest position, by which the braking constraints of eq. (3) may be
    /// exceeded. Without it a joint resting one ulp short of a bound could never land on it: a
    /// velocity of one ulp per cycle towards the bound already has a braking distance above zero.
    /// The emitted position is still clamped into the bounds exactly.
    q_slack: f64,
    v_max: f64,
    a_max: f64,
    j_max: f64,
    h: f64,
}

impl Axis {
    /// `σ(v, a)`: the velocity reached when the acceleration is released to zero at full jerk.
    fn sigma(&self, v: f64, a: f64) -> f64 {
        v + a * a.abs() / (2.0 * self.j_max)
    }

    /// The admissible jerk `J(x)` of eq. (3), in priority order.
    fn admissible(&self, x: &Joint) -> Interval {
        let (h, tol) = (self.h, ROOT_TOLERANCE * self.j_max);
        let mut iv = Interval {
            lo: -self.j_max,
            hi: self.j_max,
        };
        iv.meet((-self.a_max - x.a) / h, (self.a_max - x.a) / h);
        let v_free = x.v + x.a * h;
        iv.meet((-self.v_max - v_free) / (h * h), (self.v_max - v_free) / (h * h));
        iv.at_most(
            |j| {
                let y = x.advance(j, h);
                self.sigma(y.v, y.a) - self.v_max
            },
            tol,
        );
        iv.at_least(
            |j| {
                let y = x.advance(j, h);
                self.sigma(y.v, y.a) + self.v_max
            },
            tol,
        );
        iv.at_most(
            |j| {
                let y = x.advance(j, h);
                y.q + Excursion::of(y.v, y.a, self.a_max, self.j_max).high - self.q_max - self.q_slack
            },
            tol,
        );
        iv.at_least(
            |j| {
                let y = x.advance(j, h);
                y.q + Excursion::of(y.v, y.a, self.a_max, self.j_max).low - self.q_min + self.q_slack
            },
            tol,
        );
        iv
    }

    /// `j*`: the jerk that lands exactly on `q_target` this cycle.
    fn exact_jerk(&self, x: &Joint, q_target: f64) -> f64 {
        let h = self.h;
        (((q_target - x.q) / h - x.v) / h - x.a) / h
    }

    /// Rule 2 of the module docs: the jerk that puts the stopping point relative to the target
    /// `q_t`, extrapolated at its feed-forward velocity and acceleration, on the target.
    fn track(&self, x: &Joint, admissible: &Interval, q_t: f64, v_target: f64, a_target: f64) -> f64 {
        let v_t = v_target.clamp(-self.v_max, self.v_max);
        let a_t = a_target.clamp(-self.a_max, self.a_max);
        admissible.root(
            |j| {
                let y = x.advance(j, self.h);
                y.q - q_t + Excursion::of(y.v - v_t, y.a - a_t, self.a_max, self.j_max).end
            },
            ROOT_TOLERANCE * self.j_max,
        )
    }

    /// Rule 3: the jerk that steers onto the switching curve `σ = 0` of the time-optimal stop.
    fn brake(&self, x: &Joint, admissible: &Interval) -> f64 {
        admissible.root(
            |j| {
                let y = x.advance(j, self.h);
                self.sigma(y.v, y.a)
            },
            ROOT_TOLERANCE * self.j_max,
        )
    }

    /// The state after emitting `q`, clamped into the bounds and moved by as few ulps as needed
    /// for the differences, computed exactly as the robot computes them, to keep the rate limits
    /// that rounding of `q` could otherwise break by about `ulp(q) / h³`.
    fn emit(&self, x: &Joint, q: f64) -> Joint {
        let mut q = q.clamp(self.q_min, self.q_max);
        for _ in 0..EMIT_NUDGES {
            let y = x.commit(q, self.h);
            let j = (y.a - x.a) / self.h;
            let high = y.v > self.v_max || y.a > self.a_max || j > self.j_max;
            let low = y.v < -self.v_max || y.a < -self.a_max || j < -self.j_max;
            let next = match (high, low) {
                (true, false) => q.next_down(),
                (false, true) => q.next_up(),
                _ => return y,
            };
            if !(self.q_min..=self.q_max).contains(&next) {
                return y;
            }
            q = next;
        }
        x.commit(q, self.h)
    }

    /// Whether emitting the same position twice is admissible: the first hold sets `v' = 0` and
    /// `a' = -v / h`, the second `a'' = 0` with jerk `v / h²`.
    fn can_hold(&self, x: &Joint, admissible: &Interval) -> bool {
        let h = self.h;
        admissible.contains((-x.v / h - x.a) / h) && x.v.abs() <= self.j_max * h * h
    }
}

/// The time-optimal stop of one joint from velocity `v` and acceleration `a` under `|a| <= A`,
/// `|j| <= J`, as displacements from the start: the lowest and highest positions it passes and the
/// position where it comes to rest.
///
/// With `σ = v + a|a|/(2J) >= 0` the stop needs a net negative acceleration (`σ < 0` is its
/// mirror image). With `W = v + a²/(2J)` the acceleration is ramped at `-J` from `a` to
/// `a_p = -min(√(J W), A)`, held for `T_2 = W/A - A/J` if `a_p = -A` (else 0), and released at
/// `+J` to zero, which it reaches together with the velocity. If `v < 0` the velocity changes sign
/// once while `a > 0`, at `t_0 = -2v / (a + √(2Jσ))`; after that it is non-negative to the end.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Excursion {
    /// Lowest displacement, `<= 0`, rad.
    low: f64,
    /// Highest displacement, `>= 0`, rad.
    high: f64,
    /// Displacement at rest, rad.
    end: f64,
}

impl Excursion {
    fn of(v: f64, a: f64, a_max: f64, j_max: f64) -> Self {
        let a = a.clamp(-a_max, a_max);
        if v + a * a.abs() / (2.0 * j_max) < 0.0 {
            let m = Self::braking(-v, -a, a_max, j_max);
            return Self {
                low: -m.high,
                high: -m.low,
                end: -m.end,
            };
        }
        Self::braking(v, a, a_max, j_max)
    }

    /// The case `σ >= 0`.
    fn braking(v: f64, a: f64, a_max: f64, j_max: f64) -> Self {
        let w = (v + a * a / (2.0 * j_max)).max(0.0);
        let (a_peak, hold) = if j_max * w <= a_max * a_max {
            (-(j_max * w).sqrt(), 0.0)
        } else {
            (-a_max, w / a_max - a_max / j_max)
        };
        let mut s = ramp((0.0, v, a), -j_max, ((a - a_peak) / j_max).max(0.0));
        s = ramp(s, 0.0, hold);
        s = ramp(s, j_max, -a_peak / j_max);
        let end = s.0;
        let low = if v < 0.0 {
            // σ >= 0 with v < 0 means a > 0, and a² + 2 J v = 2 J σ >= 0.
            let t0 = -2.0 * v / (a + (a * a + 2.0 * j_max * v).max(0.0).sqrt());
            ramp((0.0, v, a), -j_max, t0).0
        } else {
            0.0
        };
        Self {
            low: low.min(0.0),
            high: end.max(0.0),
            end,
        }
    }
}

/// `(q, v, a)` after `t` seconds of constant jerk `j`, integrated exactly.
fn ramp((q, v, a): (f64, f64, f64), j: f64, t: f64) -> (f64, f64, f64) {
    (
        q + t * (v + t * (a / 2.0 + t * j / 6.0)),
        v + t * (a + t * j / 2.0),
        a + t * j,
    )
}

/// A closed interval of jerk, narrowed constraint by constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Interval {
    lo: f64,
    hi: f64,
}

impl Interval {
    fn contains(&self, j: f64) -> bool {
        self.lo <= j && j <= self.hi
    }

    /// The point of the interval nearest to `j`.
    fn clamp(&self, j: f64) -> f64 {
        j.clamp(self.lo, self.hi)
    }

    /// How far `j` lies outside the interval (0 inside).
    fn distance(&self, j: f64) -> f64 {
        (self.lo - j).max(j - self.hi).max(0.0)
    }

    /// Intersects with `[lo, hi]`; if they are disjoint, keeps the end nearest to it.
    fn meet(&mut self, lo: f64, hi: f64) {
        if hi < self.lo {
            self.hi = self.lo;
        } else if lo > self.hi {
            self.lo = self.hi;
        } else {
            self.lo = self.lo.max(lo);
            self.hi = self.hi.min(hi);
        }
    }

    /// Intersects with `{ j : g(j) <= 0 }` for a non-decreasing `g`; if that misses the interval,
    /// keeps `lo`, where `g` is smallest.
    fn at_most(&mut self, g: impl Fn(f64) -> f64, tol: f64) {
        let g_hi = g(self.hi);
        if g_hi <= 0.0 {
            return;
        }
        let g_lo = g(self.lo);
        self.hi = if g_lo > 0.0 {
            self.lo
        } else {
            bracket(&g, self.lo, self.hi, g_lo, g_hi, tol).0
        };
    }

    /// Intersects with `{ j : g(j) >= 0 }` for a non-decreasing `g`; if that misses the interval,
    /// keeps `hi`, where `g` is largest.
    fn at_least(&mut self, g: impl Fn(f64) -> f64, tol: f64) {
        let g_lo = g(self.lo);
        if g_lo >= 0.0 {
            return;
        }
        let g_hi = g(self.hi);
        self.lo = if g_hi < 0.0 {
            self.hi
        } else {
            bracket(&g, self.lo, self.hi, g_lo, g_hi, tol).1
        };
    }

    /// Where the non-decreasing `g` crosses zero in the interval, or the end nearest to it.
    fn root(&self, g: impl Fn(f64) -> f64, tol: f64) -> f64 {
        let g_lo = g(self.lo);
        if g_lo >= 0.0 {
            return self.lo;
        }
        let g_hi = g(self.hi);
        if g_hi <= 0.0 {
            return self.hi;
        }
        let (a, b) = bracket(&g, self.lo, self.hi, g_lo, g_hi, tol);
        0.5 * (a + b)
    }
}

/// Narrows `[a, b]` with `g(a) <= 0 <= g(b)`, `g` non-decreasing, to width `tol` or less, keeping
/// the signs at the ends: Illinois regula falsi, with a bisection every third step so that kinks
/// (the phase changes of [`Excursion`]) cannot stall it.
fn bracket(g: &impl Fn(f64) -> f64, mut a: f64, mut b: f64, mut ga: f64, mut gb: f64, tol: f64) -> (f64, f64) {
    let mut last_side = 0_i8;
    for k in 0..ROOT_ITERATIONS {
        if b - a <= tol {
            break;
        }
        let secant = a - ga * (b - a) / (gb - ga);
        let x = if k % 3 == 2 || !(secant > a && secant < b) {
            0.5 * (a + b)
        } else {
            secant
        };
        let gx = g(x);
        if gx == 0.0 {
            return (x, x);
        }
        if gx < 0.0 {
            a = x;
            ga = gx;
            if last_side < 0 {
                gb *= 0.5;
            }
            last_side = -1;
        } else {
            b = x;
            gb = gx;
            if last_side > 0 {
                ga *= 0.5;
            }
            last_side = 1;
        }
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nmpc_kinematics::Robot;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    const DT: f64 = 0.004;
    /// Relative slack on the rate limits: what rounding of the emitted positions can add.
    const RATE_SLACK: f64 = 1e-9;

    fn tx2() -> JointLimits {
        Robot::staubli_tx2_90().limits().clone()
    }

    fn envelope() -> LimitEnvelope {
        LimitEnvelope::new(&tx2(), DT).unwrap()
    }

    /// Checks the emitted positions against eq. (2), computing the differences from the positions
    /// alone.
    struct Monitor {
        limits: JointLimits,
        h: f64,
        /// `q_{k-1}, q_{k-2}, q_{k-3}` of each joint, most recent first.
        history: [[f64; 3]; JOINTS],
        cycles: usize,
    }

    impl Monitor {
        fn at_rest(limits: &JointLimits, h: f64, q: &Vector6<f64>) -> Self {
            Self {
                limits: limits.clone(),
                h,
                history: std::array::from_fn(|i| [q[i]; 3]),
                cycles: 0,
            }
        }

        /// A history whose differences are `(v, a)` at `q`, for states built by hand.
        fn at_state(limits: &JointLimits, h: f64, x: &[Joint; JOINTS]) -> Self {
            let history = std::array::from_fn(|i| {
                let q1 = x[i].q - x[i].v * h;
                let q2 = q1 - (x[i].v - x[i].a * h) * h;
                [x[i].q, q1, q2]
            });
            Self {
                limits: limits.clone(),
                h,
                history,
                cycles: 0,
            }
        }

        fn push(&mut self, q: &Vector6<f64>) -> Result<(), String> {
            let (h, l) = (self.h, &self.limits);
            self.cycles += 1;
            for i in 0..JOINTS {
                let [q1, q2, q3] = self.history[i];
                let (v, v1, v2) = ((q[i] - q1) / h, (q1 - q2) / h, (q2 - q3) / h);
                let (a, a1) = ((v - v1) / h, (v1 - v2) / h);
                let j = (a - a1) / h;
                let cycle = self.cycles;
                if !(q[i] >= l.position_min[i] && q[i] <= l.position_max[i]) {
                    return Err(format!("cycle {cycle}, joint {i}: q = {} outside bounds", q[i]));
                }
                for (name, value, limit) in [
                    ("v", v, l.velocity[i]),
                    ("a", a, l.acceleration[i]),
                    ("j", j, l.jerk[i]),
                ] {
                    if value.is_nan() || value.abs() > limit * (1.0 + RATE_SLACK) {
                        return Err(format!("cycle {cycle}, joint {i}: |{name}| = {value} > {limit}"));
                    }
                }
                self.history[i] = [q[i], q1, q2];
            }
            Ok(())
        }
    }

    /// Calls `stop` until at rest, checking every command; returns the number of cycles.
    fn stop_to_rest(env: &mut LimitEnvelope, monitor: &mut Monitor, max_cycles: usize) -> Result<usize, String> {
        for n in 1..=max_cycles {
            let step = env.stop();
            monitor.push(&step.q)?;
            if env.is_at_rest() {
                if step.limited {
                    return Err("stop reports limited at rest".into());
                }
                return Ok(n);
            }
        }
        Err(format!("not at rest after {max_cycles} stop cycles: {:?}", env.joints))
    }

    /// An upper bound on the cycles any stop can need: the time-optimal stop from full speed and
    /// full acceleration, plus slack for the discrete finish.
    fn stop_cycles(l: &JointLimits, h: f64) -> usize {
        (0..JOINTS)
            .map(|i| {
                let (v, a, j) = (l.velocity[i], l.acceleration[i], l.jerk[i]);
                ((2.0 * v / a + 3.0 * a / j) / h).ceil() as usize + 10
            })
            .max()
            .unwrap_or(0)
    }

    #[test]
    fn construction_rejects_bad_cycles_and_limits() {
        for dt in [0.0, -0.004, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            match LimitEnvelope::new(&tx2(), dt) {
                Err(EnvelopeError::InvalidCycle { .. }) => {}
                other => panic!("dt = {dt}: {other:?}"),
            }
        }
        let mut l = tx2();
        l.jerk[3] = 0.0;
        assert!(matches!(
            LimitEnvelope::new(&l, DT),
            Err(EnvelopeError::InvalidLimits(_))
        ));
        let mut l = tx2();
        l.position_min[1] = l.position_max[1];
        assert!(matches!(
            LimitEnvelope::new(&l, DT),
            Err(EnvelopeError::InvalidLimits(_))
        ));
        let env = LimitEnvelope::new(&tx2(), DT).unwrap();
        assert_eq!(env.dt(), DT);
        assert!(env.is_at_rest());
        assert_eq!(env.position(), Vector6::zeros());
    }

    #[test]
    fn reset_puts_the_arm_at_rest_at_q() {
        let l = tx2();
        let mut env = envelope();
        // Move first, so that reset has a state to overwrite.
        for _ in 0..50 {
            env.step(&Vector6::repeat(1.0), &Vector6::zeros());
        }
        assert!(!env.is_at_rest());
        let q = Vector6::new(0.1, -0.2, 0.3, -0.4, 0.5, -0.6);
        env.reset(&q);
        assert_eq!(env.position(), q);
        assert_eq!(env.velocity(), Vector6::zeros());
        assert_eq!(env.acceleration(), Vector6::zeros());
        assert!(env.is_at_rest());
        // Holding after a reset emits q exactly, unlimited.
        let step = env.step(&q, &Vector6::zeros());
        assert_eq!(
            step,
            Step {
                q,
                limited: false,
                followed: [true; JOINTS]
            }
        );

        let outside = Vector6::new(10.0, -10.0, f64::NAN, 0.0, f64::INFINITY, 0.0);
        env.reset(&outside);
        let p = env.position();
        assert_eq!(p[0], l.position_max[0]);
        assert_eq!(p[1], l.position_min[1]);
        assert_eq!(p[2], q[2], "a NaN entry keeps the joint where it was");
        assert_eq!(p[4], q[4]);
        assert!(env.is_at_rest());

        assert_eq!(
            env.try_reset(&outside),
            Err(EnvelopeError::OutOfBounds {
                joint: 0,
                value: 10.0,
                min: l.position_min[0],
                max: l.position_max[0],
            })
        );
        let nan = Vector6::new(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0);
        assert_eq!(env.try_reset(&nan), Err(EnvelopeError::NotFinite { joint: 2 }));
        assert_eq!(env.position(), p, "a rejected reset changes nothing");
        env.try_reset(&q).unwrap();
        assert_eq!(env.position(), q);
    }

    #[test]
    fn the_stop_profile_has_the_textbook_distances() {
        let (v, a, j) = (2.0, 5.0, 50.0);
        // From cruise with the acceleration saturated: v (v/A + A/J) / 2.
        let e = Excursion::of(v, 0.0, a, j);
        assert!((e.end - v * (v / a + a / j) / 2.0).abs() < 1e-12, "{e:?}");
        assert_eq!((e.low, e.high), (0.0, e.end));
        // Without saturation: v √(v/J).
        let small = 0.1;
        let e = Excursion::of(small, 0.0, a, j);
        assert!((e.end - small * (small / j).sqrt()).abs() < 1e-14, "{e:?}");
        // Mirror image.
        let m = Excursion::of(-small, 0.0, a, j);
        assert!((m.end + e.end).abs() < 1e-15 && m.low == -e.high && m.high == 0.0);
        // Moving down but accelerating up hard: goes down first, then ends above.
        let e = Excursion::of(-0.05, a, a, j);
        assert!(e.low < 0.0 && e.end > 0.0 && e.high == e.end, "{e:?}");
        assert_eq!(
            Excursion::of(0.0, 0.0, a, j),
            Excursion {
                low: 0.0,
                high: 0.0,
                end: 0.0
            }
        );
    }

    /// The velocity and acceleration at rest at the end of the profile are zero; checked by
    /// integrating it in many small steps of the same phases.
    #[test]
    fn the_stop_profile_ends_at_rest() {
        let mut rng = StdRng::seed_from_u64(5);
        let (a_max, j_max) = (5.0_f64, 50.0_f64);
        for _ in 0..1000 {
            let a: f64 = rng.random_range(-a_max..a_max);
            let v: f64 = rng.random_range(-3.0..3.0);
            let (v, a) = if v + a * a.abs() / (2.0 * j_max) < 0.0 {
                (-v, -a)
            } else {
                (v, a)
            };
            let w = v + a * a / (2.0 * j_max);
            let (a_peak, hold) = if j_max * w <= a_max * a_max {
                (-(j_max * w).sqrt(), 0.0)
            } else {
                (-a_max, w / a_max - a_max / j_max)
            };
            // The bang-bang jerk schedule, integrated numerically (not with the closed-form
            // `ramp` the implementation uses): it must end at rest, at `Excursion::end`.
            let schedule = [
                (-j_max, ((a - a_peak) / j_max).max(0.0)),
                (0.0, hold),
                (j_max, -a_peak / j_max),
            ];
            let (mut q, mut vel, mut acc) = (0.0, v, a);
            let h = 1e-3;
            for (jerk, duration) in schedule {
                let steps = (duration / h).ceil() as usize;
                let dt = if steps > 0 { duration / steps as f64 } else { 0.0 };
                for _ in 0..steps {
                    // Exact over one step for constant jerk.
                    q += vel * dt + acc * dt * dt / 2.0 + jerk * dt * dt * dt / 6.0;
                    vel += acc * dt + jerk * dt * dt / 2.0;
                    acc += jerk * dt;
                }
            }
            assert!(
                vel.abs() < 1e-9 && acc.abs() < 1e-9,
                "v = {v}, a = {a}: ends at ({vel}, {acc})"
            );
            let end = Excursion::braking(v, a, a_max, j_max).end;
            assert!((q - end).abs() < 1e-9, "v = {v}, a = {a}: end {end} vs integrated {q}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]
        /// `high`, `low` and `end` never decrease when the velocity or the acceleration grows,
        /// which makes every constraint of eq. (3) monotone in the jerk.
        #[test]
        fn the_stop_profile_is_monotone(
            v in -5.0..5.0f64, a in -10.0..10.0f64, dv in 0.0..0.5f64, da in 0.0..2.0f64,
        ) {
            let (a_max, j_max) = (10.0, 100.0);
            let e0 = Excursion::of(v, a, a_max, j_max);
            let e1 = Excursion::of(v + dv, (a + da).min(a_max), a_max, j_max);
            let tol = 1e-12;
            prop_assert!(e1.high >= e0.high - tol && e1.low >= e0.low - tol && e1.end >= e0.end - tol,
                "{e0:?} -> {e1:?}");
            prop_assert!(e0.low <= e0.end + tol && e0.end <= e0.high + tol && e0.low <= 0.0 && e0.high >= 0.0);
        }
    }

    /// A state of `S` chosen by `(u, w, z)` in `[0, 1]³` and a face: the acceleration from `u`,
    /// the velocity from `w` over its admissible range, and the position on the chosen face
    /// (0: upper braking bound, 1: lower braking bound, 2: anywhere) from `z`.
    fn state_in_safe_set(axis: &Axis, u: f64, w: f64, z: f64, face: u8) -> Option<Joint> {
        let a = axis.a_max * (2.0 * u - 1.0);
        let s = a * a.abs() / (2.0 * axis.j_max);
        let (v_lo, v_hi) = ((-axis.v_max - s).max(-axis.v_max), (axis.v_max - s).min(axis.v_max));
        if v_lo > v_hi {
            return None;
        }
        let v = v_lo + (v_hi - v_lo) * w;
        let e = Excursion::of(v, a, axis.a_max, axis.j_max);
        // The positions allowed by the braking constraints, shrunk by a hair against rounding.
        let (q_lo, q_hi) = (axis.q_min - e.low + 1e-12, axis.q_max - e.high - 1e-12);
        if q_lo > q_hi {
            return None;
        }
        let q = match face {
            0 => q_hi,
            1 => q_lo,
            _ => q_lo + (q_hi - q_lo) * z,
        };
        Some(Joint { q, v, a })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]
        /// The invariant, face by face: from any state of `S` (including its faces, velocity and
        /// acceleration at their limits), the admissible jerk is a true interval (no constraint
        /// had to be relaxed), and stopping from there keeps every limit and ends at rest inside
        /// the bounds.
        #[test]
        fn every_state_of_the_safe_set_can_stop(
            joint in 0..JOINTS,
            u in prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64],
            w in prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64],
            z in 0.0..1.0f64,
            face in 0..3u8,
        ) {
            let l = tx2();
            let mut env = envelope();
            let axis = env.axes[joint];
            let Some(x) = state_in_safe_set(&axis, u, w, z, face) else { return Ok(()) };
            let iv = axis.admissible(&x);
            prop_assert!(iv.lo <= iv.hi, "{x:?}: {iv:?}");
            // Every constraint of eq. (3) holds at both ends of the interval: none was relaxed.
            let relaxed = [iv.lo, iv.hi].iter().any(|&j| {
                let y = x.advance(j, axis.h);
                {
                    let e = Excursion::of(y.v, y.a, axis.a_max, axis.j_max);
                    y.a.abs() > axis.a_max * (1.0 + 1e-12)
                        || y.v.abs() > axis.v_max * (1.0 + 1e-12)
                        || axis.sigma(y.v, y.a).abs() > axis.v_max * (1.0 + 1e-12)
                        || y.q + e.high > axis.q_max + axis.q_slack
                        || y.q + e.low < axis.q_min - axis.q_slack
                }
            });
            prop_assert!(!relaxed, "{x:?}: {iv:?} breaks a constraint");
            let mut joints = [Joint::rest(0.0); JOINTS];
            joints[joint] = x;
            env.joints = joints;
            let mut monitor = Monitor::at_state(&l, DT, &joints);
            let n = stop_to_rest(&mut env, &mut monitor, stop_cycles(&l, DT));
            prop_assert!(n.is_ok(), "{x:?}: {n:?}");
        }
    }

    /// What a hostile upstream controller sends in one cycle.
    fn hostile_target(
        rng: &mut StdRng,
        mode: u8,
        k: usize,
        l: &JointLimits,
        env: &LimitEnvelope,
        held: &(Vector6<f64>, Vector6<f64>),
    ) -> (Vector6<f64>, Vector6<f64>) {
        let span = |i: usize, rng: &mut StdRng, over: f64| {
            let (lo, hi) = (l.position_min[i], l.position_max[i]);
            rng.random_range(lo - over..hi + over)
        };
        match mode {
            // Teleports across (and beyond) the whole range every cycle.
            0 => (Vector6::from_fn(|i, _| span(i, rng, 1.0)), Vector6::zeros()),
            // Alternating extremes with huge feed-forward of the wrong sign.
            1 => {
                let up = k.is_multiple_of(2);
                (
                    Vector6::from_fn(|i, _| {
                        if up {
                            l.position_max[i] + 0.5
                        } else {
                            l.position_min[i] - 0.5
                        }
                    }),
                    Vector6::repeat(if up { -1e6 } else { 1e6 }),
                )
            }
            // NaN and infinities interleaved with valid targets.
            2 => {
                let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
                let mut q = Vector6::from_fn(|i, _| span(i, rng, 0.0));
                let mut v = Vector6::zeros();
                if rng.random_bool(0.5) {
                    let i = rng.random_range(0..JOINTS);
                    let b = bad[rng.random_range(0..3)];
                    if rng.random_bool(0.5) { q[i] = b } else { v[i] = b }
                }
                (q, v)
            }
            // Huge feed-forward velocities near the current position.
            3 => (
                env.position() + Vector6::from_fn(|_, _| rng.random_range(-0.1..0.1)),
                Vector6::from_fn(|_, _| rng.random_range(-1e9..1e9)),
            ),
            // A fixed target held for the segment (possibly outside the bounds), with feed-forward.
            4 => *held,
            // A fast sinusoid far beyond every limit.
            5 => {
                let t = k as f64 * DT;
                (
                    Vector6::from_fn(|i, _| 4.0 * (t * (3.0 + i as f64)).sin()),
                    Vector6::from_fn(|i, _| 4.0 * (3.0 + i as f64) * (t * (3.0 + i as f64)).cos()),
                )
            }
            // Exactly on the bounds, pushing outwards.
            6 => (
                Vector6::from_fn(|i, _| {
                    if i % 2 == 0 {
                        l.position_max[i]
                    } else {
                        l.position_min[i]
                    }
                }),
                Vector6::from_fn(|i, _| if i % 2 == 0 { 1e3 } else { -1e3 }),
            ),
            // Small random steps around the current command: often within the limits, often not.
            _ => (
                env.position() + Vector6::from_fn(|_, _| rng.random_range(-1e-4..1e-4)),
                env.velocity() + Vector6::from_fn(|_, _| rng.random_range(-0.1..0.1)),
            ),
        }
    }

    /// Runs a hostile stream for `cycles` cycles; every command is checked, then the arm is
    /// stopped and must come to rest inside its bounds.
    fn run_hostile(l: &JointLimits, h: f64, seed: u64, cycles: usize) -> Result<(), String> {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut env = LimitEnvelope::new(l, h).map_err(|e| e.to_string())?;
        let q0 = Vector6::from_fn(|i, _| rng.random_range(l.position_min[i]..l.position_max[i]));
        env.reset(&q0);
        let mut monitor = Monitor::at_rest(l, h, &q0);
        let (mut mode, mut left) = (0_u8, 0_usize);
        let mut held = (Vector6::zeros(), Vector6::zeros());
        for k in 0..cycles {
            if left == 0 {
                // Segments from one cycle (switching mode every cycle) to a few hundred.
                mode = rng.random_range(0..9);
                left = if rng.random_bool(0.3) {
                    1
                } else {
                    rng.random_range(1..300)
                };
                held = (
                    Vector6::from_fn(|i, _| rng.random_range(l.position_min[i] - 0.3..l.position_max[i] + 0.3)),
                    Vector6::from_fn(|i, _| rng.random_range(-2.0 * l.velocity[i]..2.0 * l.velocity[i])),
                );
            }
            left -= 1;
            let step = if mode == 8 {
                env.stop()
            } else {
                let (q, v) = hostile_target(&mut rng, mode, k, l, &env, &held);
                env.step(&q, &v)
            };
            monitor
                .push(&step.q)
                .map_err(|e| format!("seed {seed}, mode {mode}: {e}"))?;
            if step.q != env.position() {
                return Err("the step's q is not the envelope's position".into());
            }
        }
        stop_to_rest(&mut env, &mut monitor, stop_cycles(l, h)).map_err(|e| format!("seed {seed}: {e}"))?;
        if monitor.cycles <= cycles {
            return Err(format!("only {} cycles checked", monitor.cycles));
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]
        /// The guarantee of the module: hostile command streams never make an emitted command
        /// break a limit, in differences of the emitted positions, and never leave the arm in a
        /// state it cannot stop from.
        #[test]
        fn hostile_streams_never_break_a_limit(seed in any::<u64>()) {
            let r = run_hostile(&tx2(), DT, seed, 2000);
            prop_assert!(r.is_ok(), "{r:?}");
        }

        /// The same for random limits, cycles and narrow ranges, far from the TX2-90's.
        #[test]
        fn hostile_streams_keep_random_limits(
            seed in any::<u64>(),
            range in prop_oneof![1e-3..0.05f64, 0.05..10.0f64],
            v in 0.1..10.0f64, ramp_a in 0.01..1.0f64, ramp_j in 0.004..0.5f64, h in 0.001..0.012f64,
        ) {
            let robot_limits = JointLimits {
                position_min: Vector6::from_fn(|i, _| -range * (1.0 + 0.1 * i as f64)),
                position_max: Vector6::from_fn(|i, _| 0.5 * range * (1.0 + 0.1 * i as f64)),
                velocity: Vector6::from_fn(|i, _| v * (1.0 + 0.3 * i as f64)),
                acceleration: Vector6::from_fn(|i, _| v * (1.0 + 0.3 * i as f64) / ramp_a),
                jerk: Vector6::from_fn(|i, _| v * (1.0 + 0.3 * i as f64) / ramp_a / ramp_j),
            };
            let r = run_hostile(&robot_limits, h, seed, 500);
            prop_assert!(r.is_ok(), "{r:?}");
        }
    }

    /// `35τ⁴ - 84τ⁵ + 70τ⁶ - 20τ⁷` and its first derivative.
    fn smoothstep(tau: f64) -> (f64, f64) {
        let t = tau.clamp(0.0, 1.0);
        let t3 = t * t * t;
        (
            t3 * t * (35.0 + t * (-84.0 + t * (70.0 - 20.0 * t))),
            t3 * (140.0 + t * (-420.0 + t * (420.0 - 140.0 * t))),
        )
    }

    /// Rest-to-rest degree-7 moves per joint, back to back, sized to 85 % of the tightest limit;
    /// one ends 10 mrad from an upper bound.
    #[test]
    fn a_limit_respecting_reference_passes_through_exactly() {
        let l = tx2();
        let mut env = envelope();
        let q0 = Vector6::new(0.0, -1.0, 1.0, 0.5, -0.5, 2.0);
        let q1 = Vector6::new(l.position_max[0] - 0.01, 1.5, -2.0, -3.0, 1.5, -3.0);
        let q2 = Vector6::new(-2.5, 0.0, 0.5, 4.0, -1.9, 0.0);
        // Per joint, the duration for which the smoothstep's peaks (35/16, 7.5132, 52.5 over T,
        // T², T³ times the distance) reach 85 % of the limits.
        let duration = |d: f64, i: usize| {
            let f = 0.85;
            (2.1875 * d / (f * l.velocity[i]))
                .max((7.5132 * d / (f * l.acceleration[i])).sqrt())
                .max((52.5 * d / (f * l.jerk[i])).cbrt())
        };
        let legs = [(q0, q1), (q1, q2)];
        let t_leg: [[f64; JOINTS]; 2] =
            std::array::from_fn(|k| std::array::from_fn(|i| duration((legs[k].1[i] - legs[k].0[i]).abs(), i)));
        let leg_time = |k: usize| t_leg[k].iter().fold(0.0_f64, |m, &t| m.max(t));
        let total = leg_time(0) + leg_time(1);
        let reference = |t: f64| {
            let (k, t_local) = if t < leg_time(0) { (0, t) } else { (1, t - leg_time(0)) };
            let (from, to) = legs[k];
            let mut q = Vector6::zeros();
            let mut v = Vector6::zeros();
            for i in 0..JOINTS {
                let (s, ds) = smoothstep(t_local / t_leg[k][i]);
                let tau_rate = if t_local < t_leg[k][i] { 1.0 / t_leg[k][i] } else { 0.0 };
                q[i] = from[i] + (to[i] - from[i]) * s;
                v[i] = (to[i] - from[i]) * ds * tau_rate;
            }
            (q, v)
        };
        env.reset(&q0);
        let mut monitor = Monitor::at_rest(&l, DT, &q0);
        // The reference itself must respect the limits for the test to mean anything.
        let mut reference_monitor = Monitor::at_rest(&l, DT, &q0);
        let cycles = (total / DT).ceil() as usize + 50;
        let mut worst = 0.0_f64;
        for k in 1..=cycles {
            let (q_ref, v_ref) = reference(k as f64 * DT);
            reference_monitor.push(&q_ref).unwrap();
            let step = env.step(&q_ref, &v_ref);
            monitor.push(&step.q).unwrap();
            assert!(
                !step.limited,
                "cycle {k}: limited, {} from the reference",
                (step.q - q_ref).amax()
            );
            worst = worst.max((step.q - q_ref).amax());
        }
        assert!(worst < 1e-9, "deviation {worst}");
        assert!(env.is_at_rest());
        assert_eq!(env.position(), q2);
    }

    /// A plan that rides the jerk limit meets it only to its solver's tolerance. A target stream
    /// 1e-8 over the limit (IPOPT's `bound_relax_factor`) is followed at the limit, within
    /// rounding: its exact jerk missed the admissible interval by 1e-8 J, and the tracking rule
    /// took over and turned full jerk into full jerk of the other sign (1.5e-5 rad off in one
    /// cycle, in the closed loop of `docs/ocp.md`, "Re-solving every robot cycle with obstacles";
    /// 1.3 mrad after these ten cycles).
    #[test]
    fn a_target_a_rounding_over_the_jerk_limit_is_followed_at_the_limit() {
        let l = tx2();
        let mut env = envelope();
        // Mid-motion, as in that loop: accelerating at 0.6 A, at half speed, and the new plan
        // takes the acceleration down at full jerk (1e-8 over). Its continuous state at the
        // splice continues the stream's differences (`v + h a / 2`, `a`).
        let joints: [Joint; JOINTS] = std::array::from_fn(|i| Joint {
            q: 0.1 * i as f64 - 0.2,
            v: 0.5 * l.velocity[i],
            a: 0.6 * l.acceleration[i],
        });
        env.joints = joints;
        let mut monitor = Monitor::at_state(&l, DT, &joints);
        let over = 1.0 + 1e-8;
        let mut worst = 0.0_f64;
        for k in 1..=10 {
            let t = k as f64 * DT;
            let (mut q_t, mut v_t, mut a_t) = (Vector6::zeros(), Vector6::zeros(), Vector6::zeros());
            for (i, x) in joints.iter().enumerate() {
                let (v0, a0, j) = (x.v + 0.5 * DT * x.a, x.a, -over * l.jerk[i]);
                q_t[i] = x.q + v0 * t + a0 * t * t / 2.0 + j * t * t * t / 6.0;
                v_t[i] = v0 + a0 * t + j * t * t / 2.0;
                a_t[i] = a0 + j * t;
            }
            let step = env.step_with_acceleration(&q_t, &v_t, &a_t);
            monitor.push(&step.q).unwrap();
            worst = worst.max((step.q - q_t).amax());
        }
        assert!(worst <= 1e-9, "{worst} rad off the target");
    }

    /// The same reference, but starting a quarter of a degree off: the envelope must catch up and
    /// then pass it through.
    #[test]
    fn an_offset_reference_is_caught_and_then_followed() {
        let l = tx2();
        let mut env = envelope();
        let q0 = Vector6::repeat(0.3);
        env.reset(&(q0 - Vector6::repeat(0.004)));
        let mut monitor = Monitor::at_rest(&l, DT, &env.position());
        let d = 1.0;
        let t_move = 1.5;
        let mut last_limited = 0;
        for k in 1..=((t_move / DT) as usize + 100) {
            let (s, ds) = smoothstep(k as f64 * DT / t_move);
            let q_ref = q0 + Vector6::repeat(d * s);
            let step = env.step(&q_ref, &Vector6::repeat(d * ds / t_move));
            monitor.push(&step.q).unwrap();
            if step.limited {
                last_limited = k;
            } else {
                assert!((step.q - q_ref).amax() == 0.0);
            }
        }
        assert!(last_limited < 100, "still limited at cycle {last_limited}");
        assert!(env.is_at_rest());
    }

    /// The time-optimal rest-to-rest duration in continuous time is at most `d/V + V/A + A/J`.
    fn rest_to_rest_bound(d: f64, v: f64, a: f64, j: f64) -> f64 {
        d / v + v / a + a / j
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]
        /// A fixed target reached from rest: at rest within 1e-9 rad of it, in close to the
        /// time-optimal number of cycles, without overshoot and without turning back.
        #[test]
        fn a_fixed_target_is_reached_without_overshoot(
            start in proptest::array::uniform6(0.0..1.0f64),
            goal in proptest::array::uniform6(0.0..1.0f64),
        ) {
            let l = tx2();
            let at = |u: &[f64; 6]| Vector6::from_fn(|i, _| l.position_min[i] + (l.position_max[i] - l.position_min[i]) * u[i]);
            let (q0, q_r) = (at(&start), at(&goal));
            let mut env = envelope();
            env.reset(&q0);
            let mut monitor = Monitor::at_rest(&l, DT, &q0);
            let bound = (0..JOINTS)
                .map(|i| rest_to_rest_bound((q_r[i] - q0[i]).abs(), l.velocity[i], l.acceleration[i], l.jerk[i]))
                .fold(0.0_f64, f64::max);
            let max_cycles = (1.02 * bound / DT).ceil() as usize + 10;
            let mut overshoot = 0.0_f64;
            let mut reversals = [0_usize; JOINTS];
            let mut arrived = None;
            for k in 1..=max_cycles {
                let before = env.velocity();
                let step = env.step(&q_r, &Vector6::zeros());
                monitor.push(&step.q).map_err(TestCaseError::fail)?;
                let v = env.velocity();
                for i in 0..JOINTS {
                    let dir = (q_r[i] - q0[i]).signum();
                    overshoot = overshoot.max((step.q[i] - q_r[i]) * dir);
                    if v[i] * dir < 0.0 && before[i] * dir >= 0.0 {
                        reversals[i] += 1;
                    }
                }
                if env.is_at_rest() && (step.q - q_r).amax() <= 1e-9 {
                    arrived = Some(k);
                    break;
                }
            }
            prop_assert!(arrived.is_some(), "not at the target after {max_cycles} cycles: {:?}", env.joints);
            prop_assert!(overshoot <= 1e-9, "overshoot {overshoot}");
            prop_assert!(reversals.iter().all(|&r| r == 0), "reversals {reversals:?}, q0 {q0:?}, q_r {q_r:?}");
        }
    }

    /// Driven at full speed into a bound, the envelope brakes along the braking boundary and comes
    /// to rest at the bound, not short of it.
    #[test]
    fn a_target_beyond_a_bound_stops_at_the_bound() {
        let l = tx2();
        let mut env = envelope();
        let q0 = Vector6::from_fn(|i, _| l.position_min[i] + 0.01);
        env.reset(&q0);
        let mut monitor = Monitor::at_rest(&l, DT, &q0);
        let beyond = Vector6::from_fn(|i, _| l.position_max[i] + 5.0);
        let mut top_speed = Vector6::<f64>::zeros();
        for _ in 0..3000 {
            let step = env.step(&beyond, &l.velocity);
            monitor.push(&step.q).unwrap();
            top_speed = top_speed.zip_map(&env.velocity(), f64::max);
        }
        assert!(env.is_at_rest());
        for i in 0..JOINTS {
            assert!(
                (top_speed[i] - l.velocity[i]).abs() < 1e-9,
                "joint {i} never reached full speed"
            );
            let gap = l.position_max[i] - env.position()[i];
            assert!(
                (0.0..=1e-12).contains(&gap),
                "joint {i}: rests {gap} rad short of the bound"
            );
        }
    }

    /// `stop` from full speed toward a bound, at the last moment braking is still possible: the
    /// arm stops inside the bound, in the time of the time-optimal stop.
    #[test]
    fn stop_from_full_speed_toward_a_bound_stops_inside_it() {
        let l = tx2();
        let mut env = envelope();
        let q0 = Vector6::from_fn(|i, _| l.position_min[i] + 0.01);
        env.reset(&q0);
        let mut monitor = Monitor::at_rest(&l, DT, &q0);
        let beyond = Vector6::from_fn(|i, _| l.position_max[i] + 5.0);
        // Run at full speed until the braking constraint takes over on some joint.
        let mut braking = false;
        for _ in 0..3000 {
            let v = env.velocity();
            let step = env.step(&beyond, &l.velocity);
            monitor.push(&step.q).unwrap();
            if (0..JOINTS).any(|i| v[i] >= l.velocity[i] * (1.0 - 1e-12) && env.velocity()[i] < v[i]) {
                braking = true;
                break;
            }
        }
        assert!(braking);
        let speed = env.velocity();
        let start = env.position();
        let n = stop_to_rest(&mut env, &mut monitor, 10_000).unwrap();
        let worst_time = (0..JOINTS)
            .map(|i| l.velocity[i] / l.acceleration[i] + l.acceleration[i] / l.jerk[i])
            .fold(0.0_f64, f64::max);
        assert!(n as f64 * DT <= worst_time + 4.0 * DT, "{n} cycles");
        for i in 0..JOINTS {
            let q = env.position()[i];
            assert!(q <= l.position_max[i], "joint {i} at {q}");
            // A joint still at full speed travels the time-optimal distance (a little less in
            // discrete time), which is what the bound was reserved for.
            if speed[i] >= l.velocity[i] * (1.0 - 1e-9) {
                let (v, a, j) = (l.velocity[i], l.acceleration[i], l.jerk[i]);
                let distance = q - start[i];
                let optimal = v * (v / a + a / j) / 2.0;
                assert!(
                    distance <= optimal && distance >= optimal - 2.0 * v * DT,
                    "joint {i}: {distance} vs {optimal}"
                );
            }
        }
    }

    #[test]
    fn stop_at_rest_holds_and_reports_unlimited() {
        let mut env = envelope();
        let q = Vector6::new(0.5, 0.1, -0.2, 0.3, 0.0, 1.0);
        env.reset(&q);
        let step = env.stop();
        assert_eq!(
            step,
            Step {
                q,
                limited: false,
                followed: [false; JOINTS]
            }
        );
    }

    #[test]
    fn non_finite_targets_stop_the_arm() {
        let l = tx2();
        let mut env = envelope();
        env.reset(&Vector6::zeros());
        let mut monitor = Monitor::at_rest(&l, DT, &Vector6::zeros());
        for _ in 0..100 {
            monitor
                .push(&env.step(&Vector6::repeat(3.0), &Vector6::zeros()).q)
                .unwrap();
        }
        let mut reference = env.clone();
        let mut targets = [Vector6::repeat(3.0); 4];
        targets[0][2] = f64::NAN;
        targets[1][0] = f64::INFINITY;
        let mut velocities = [Vector6::zeros(); 4];
        velocities[2][5] = f64::NEG_INFINITY;
        velocities[3][1] = f64::NAN;
        for (q, v) in targets.iter().zip(&velocities) {
            let step = env.step(q, v);
            monitor.push(&step.q).unwrap();
            assert_eq!(step.q, reference.stop().q, "a non-finite target is a stop");
            assert!(step.limited);
        }
        // Keep feeding NaN: the arm comes to rest and stays there, still reported as limited.
        let mut nan = Vector6::zeros();
        nan[4] = f64::NAN;
        for _ in 0..200 {
            let step = env.step(&nan, &Vector6::zeros());
            monitor.push(&step.q).unwrap();
            assert!(step.limited);
        }
        assert!(env.is_at_rest());
    }
}
