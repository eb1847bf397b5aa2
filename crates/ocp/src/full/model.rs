//! The full system's model (paper Section 4.1): eq. (4) integrated over one interval, and the
//! pose quantities that the cost and the constraints of a stage read.
//!
//! Every function is generic over the scalar, so that the values come from `f64` and the exact
//! first and second derivatives from forward-mode AD (`num-dual`) over the same code
//! (`expand`).
//!
//! **Dynamics** (the paper's formulation, states `x = [p_e, ξ, q]`):
//! `ṗ_e = J_v(q) u`, `ξ̇ = ½ [0, ω] ⊗ ξ` with `ω = J_ω(q) u` (rows 0..3 and 3..6 of `J_w^e`, eq. (4),
//! `ω` in `{w}`), `q̇ = u`. One RK4 step per interval: `q` is linear in time, so the two middle
//! stages share `q + h/2 u` and the `p_e` update is Simpson's rule, as in the decomposed OCP. The
//! quaternion stages are the classical RK4 of the linear ODE `ξ̇ = ½ Ω(ω(τ)) ξ`, and the result is
//! **normalised** (a projection onto the unit sphere after each step, so every predicted `ξ_κ`
//! is a unit quaternion exactly; a norm constraint instead would duplicate what the dynamics
//! already fix and break the constraint qualification).

use nalgebra::{Quaternion, RealField, Vector3, Vector6, convert};
use nmpc_kinematics::Robot;
use num_dual::{Derivative, Dual2SVec64};

/// Number of pose outputs of a stage: tool point `p_e` (3), orientation `ξ = [η, ζ]` (4), wrist
/// point `p_ζ` (3).
pub(crate) const STAGE_OUTPUTS: usize = 10;
/// Number of outputs of one dynamics step: the `p_e` increment (3) and `ξ_{κ+1}` (4).
pub(crate) const STEP_OUTPUTS: usize = 7;
/// Inputs of one dynamics step: `ξ_κ` (4), `q_κ` (6), `u_κ` (6).
pub(crate) const STEP_INPUTS: usize = 16;

/// `ξ` as the array `[η, ζ_x, ζ_y, ζ_z]` (the state's order).
fn coords<T: RealField + Copy>(xi: &Quaternion<T>) -> [T; 4] {
    [xi.w, xi.i, xi.j, xi.k]
}

/// One RK4 step of eq. (4) over `h`: the `p_e` increment and the normalised `ξ_{κ+1}`.
pub(crate) fn rk4_step<T: RealField + Copy>(
    robot: &Robot,
    xi: &Quaternion<T>,
    q: &Vector6<T>,
    u: &Vector6<T>,
    h: f64,
) -> (Vector3<T>, Quaternion<T>) {
    let mut v = [Vector3::zeros(); 3];
    let mut w = [Vector3::zeros(); 3];
    for (s, c) in [0.0, 0.5, 1.0].into_iter().enumerate() {
        let twist = robot.jacobian(&(q + u * convert::<f64, T>(c * h))) * u;
        v[s] = twist.fixed_rows::<3>(0).into_owned();
        w[s] = twist.fixed_rows::<3>(3).into_owned();
    }
    let half = convert::<f64, T>(0.5);
    let f = |w: &Vector3<T>, xi: &Quaternion<T>| Quaternion::from_imag(*w) * *xi * half;
    let (h2, h1, h6) = (
        convert::<f64, T>(h / 2.0),
        convert::<f64, T>(h),
        convert::<f64, T>(h / 6.0),
    );
    let two = convert::<f64, T>(2.0);
    let k1 = f(&w[0], xi);
    let k2 = f(&w[1], &(*xi + k1 * h2));
    let k3 = f(&w[1], &(*xi + k2 * h2));
    let k4 = f(&w[2], &(*xi + k3 * h1));
    let next = *xi + (k1 + k2 * two + k3 * two + k4) * h6;
    let dp = (v[0] + v[1] * convert::<f64, T>(4.0) + v[2]) * h6;
    (dp, next / next.norm())
}

/// The outputs of one step as one array (`dp`, then `ξ_{κ+1}`).
pub(crate) fn step_outputs<T: RealField + Copy>(robot: &Robot, z: &[T; STEP_INPUTS], h: f64) -> [T; STEP_OUTPUTS] {
    let xi = Quaternion::new(z[0], z[1], z[2], z[3]);
    let q = Vector6::from_fn(|i, _| z[4 + i]);
    let u = Vector6::from_fn(|i, _| z[10 + i]);
    let (dp, next) = rk4_step(robot, &xi, &q, &u, h);
    let n = coords(&next);
    [dp.x, dp.y, dp.z, n[0], n[1], n[2], n[3]]
}

/// Stage outputs of the direct formulation: the tool pose by forward kinematics of `q` and the
/// wrist point of `q_m`.
pub(crate) fn stage_direct<T: RealField + Copy>(robot: &Robot, q: &[T; 6]) -> [T; STAGE_OUTPUTS] {
    let q = Vector6::from_fn(|i, _| q[i]);
    let pose = robot.forward(&q);
    let (p, xi) = (pose.translation.vector, coords(pose.rotation.quaternion()));
    let w = robot.wrist_point(&q.fixed_rows::<3>(0).into_owned());
    [p.x, p.y, p.z, xi[0], xi[1], xi[2], xi[3], w.x, w.y, w.z]
}

/// Stage outputs of the paper's formulation from the state `[p_e, ξ]`: the wrist point is
/// `p_ζ = p_e - R(ξ) c`, with `c` the constant wrist-to-tool vector in the tool frame.
pub(crate) fn stage_differential<T: RealField + Copy>(c: &Vector3<f64>, s: &[T; 7]) -> [T; STAGE_OUTPUTS] {
    let c = c.map(convert::<f64, T>);
    let zeta = Vector3::new(s[4], s[5], s[6]);
    // R(ξ) c = c + 2η (ζ × c) + 2 ζ × (ζ × c): a rotation for a unit ξ, and smooth everywhere.
    let two = convert::<f64, T>(2.0);
    let t = zeta.cross(&c) * two;
    let rc = c + t * s[3] + zeta.cross(&t);
    [
        s[0],
        s[1],
        s[2],
        s[3],
        s[4],
        s[5],
        s[6],
        s[0] - rc.x,
        s[1] - rc.y,
        s[2] - rc.z,
    ]
}

/// Values, gradients and Hessians of `O` outputs with respect to `N` inputs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Expansion<const N: usize, const O: usize> {
    pub v: [f64; O],
    pub d1: [[f64; N]; O],
    pub d2: [[[f64; N]; N]; O],
}

impl<const N: usize, const O: usize> Expansion<N, O> {
    pub fn zero() -> Self {
        Self {
            v: [0.0; O],
            d1: [[0.0; N]; O],
            d2: [[[0.0; N]; N]; O],
        }
    }
}

/// Evaluates `f` at `x` with second-order dual numbers: every output with its exact gradient and
/// Hessian (forward-mode AD, `num-dual`).
pub(crate) fn expand<const N: usize, const O: usize>(
    x: &[f64; N],
    f: impl FnOnce(&[Dual2SVec64<N>; N]) -> [Dual2SVec64<N>; O],
) -> Expansion<N, O> {
    let vars: [Dual2SVec64<N>; N] = std::array::from_fn(|i| Dual2SVec64::from_re(x[i]).derivative(i));
    let y = f(&vars);
    let mut e = Expansion::zero();
    for (m, ym) in y.iter().enumerate() {
        e.v[m] = ym.re;
        if let Derivative(Some(g)) = &ym.v1 {
            for a in 0..N {
                e.d1[m][a] = g[(0, a)];
            }
        }
        if let Derivative(Some(h)) = &ym.v2 {
            for a in 0..N {
                for b in 0..N {
                    e.d2[m][a][b] = h[(a, b)];
                }
            }
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector6};
    use nmpc_kinematics::orientation_error;

    /// Integrating eq. (4) with the step reproduces forward kinematics along a joint path with
    /// constant speed (RK4's error is O(h⁵) per step).
    #[test]
    fn rk4_step_follows_forward_kinematics() {
        let robot = Robot::staubli_tx2_90();
        let q0 = Vector6::new(0.3, -0.4, 1.2, 0.5, 0.7, -0.2);
        let u = Vector6::new(1.0, -0.8, 1.5, 2.0, -1.2, 2.5);
        let h = 0.01;
        let (mut p, mut xi) = {
            let pose = robot.forward(&q0);
            (pose.translation.vector, *pose.rotation.quaternion())
        };
        for i in 0..20 {
            let q = q0 + u * (i as f64 * h);
            let (dp, next) = rk4_step(&robot, &xi, &q, &u, h);
            p += dp;
            xi = next;
            assert!((xi.norm() - 1.0).abs() < 1e-15);
        }
        let pose = robot.forward(&(q0 + u * (20.0 * h)));
        assert!(
            (p - pose.translation.vector).norm() < 1e-7,
            "{}",
            (p - pose.translation.vector).norm()
        );
        let angle = UnitQuaternion::new_unchecked(xi).angle_to(&pose.rotation);
        assert!(angle < 1e-7, "{angle}");
    }

    /// The wrist point of the state `[p_e, ξ]` is the one of forward kinematics, and the
    /// orientation cost `|ξ|² - (ξ_d·ξ)²` is `|ẽ|²` of eq. (11).
    #[test]
    fn differential_stage_outputs_match_forward_kinematics() {
        let robot = Robot::staubli_tx2_90();
        let c = super::super::problem::wrist_to_tool(&robot);
        let q = Vector6::new(-0.3, 0.4, 0.9, -1.0, 0.6, 2.0);
        let pose = robot.forward(&q);
        let xi = coords(pose.rotation.quaternion());
        let p = pose.translation.vector;
        let y = stage_differential(&c, &[p.x, p.y, p.z, xi[0], xi[1], xi[2], xi[3]]);
        let w = robot.wrist_point(&q.fixed_rows::<3>(0).into_owned());
        assert!((Vector3::new(y[7], y[8], y[9]) - w).norm() < 1e-14);
        let d = robot.forward(&Vector6::new(-0.2, 0.5, 0.8, -0.9, 0.5, 2.2)).rotation;
        let e = orientation_error(&d, &pose.rotation).norm_squared();
        let dot = d.coords.dot(&pose.rotation.coords);
        assert!((e - (1.0 - dot * dot)).abs() < 1e-14);
    }
}
