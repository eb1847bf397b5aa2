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

use nalgebra::{Matrix6, Point3, Quaternion, RealField, Vector3, Vector6, convert};
use nmpc_kinematics::{JOINTS, Robot};
use num_dual::{Derivative, Dual2SVec64, DualSVec64};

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

/// Offsets of the three RK4 nodes in units of `h`: `q` is linear in time, so the two middle
/// stages share `q + h/2 u`.
const NODES: [f64; 3] = [0.0, 0.5, 1.0];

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
    for (s, c) in NODES.into_iter().enumerate() {
        let twist = robot.jacobian(&(q + u * convert::<f64, T>(c * h))) * u;
        v[s] = twist.fixed_rows::<3>(0).into_owned();
        w[s] = twist.fixed_rows::<3>(3).into_owned();
    }
    let dp = (v[0] + v[1] * convert::<f64, T>(4.0) + v[2]) * convert::<f64, T>(h / 6.0);
    (dp, rk4_quaternion(xi, &w, h))
}

/// Classical RK4 of `ξ̇ = ½ [0, ω] ⊗ ξ` over `h` with `ω` at the three nodes, before the
/// normalisation: linear in `ξ`.
fn rk4_quaternion_linear<T: RealField + Copy>(xi: &Quaternion<T>, w: &[Vector3<T>; 3], h: f64) -> Quaternion<T> {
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
    *xi + (k1 + k2 * two + k3 * two + k4) * h6
}

/// The quaternion part of the step: [`rk4_quaternion_linear`], normalised.
fn rk4_quaternion<T: RealField + Copy>(xi: &Quaternion<T>, w: &[Vector3<T>; 3], h: f64) -> Quaternion<T> {
    let next = rk4_quaternion_linear(xi, w, h);
    next / next.norm()
}

/// The expansion of [`rk4_quaternion_linear`] in `[ξ, ω_0, ω_1, ω_2]` (13 variables). It is
/// linear in `ξ`: the `ω` block by second-order AD in the 9 rates at the given `ξ`, the `ξ`
/// columns and the mixed block by first-order AD in the rates at the four unit quaternions
/// `e_i` (`∂n/∂ξ_i = n(e_i, ω)`), and no `ξ ξ` block.
fn linear_update_expansion(y: &[f64; 13], h: f64) -> Expansion<13, 4> {
    let w0: [f64; 9] = std::array::from_fn(|a| y[4 + a]);
    let in_w = expand(&w0, |w| {
        let c = |v: f64| Dual2SVec64::<9>::from_re(v);
        let xi = Quaternion::new(c(y[0]), c(y[1]), c(y[2]), c(y[3]));
        let w = std::array::from_fn(|s| Vector3::new(w[3 * s], w[3 * s + 1], w[3 * s + 2]));
        coords(&rk4_quaternion_linear(&xi, &w, h))
    });
    let mut e = Expansion::zero();
    for m in 0..4 {
        e.v[m] = in_w.v[m];
        for a in 0..9 {
            e.d1[m][4 + a] = in_w.d1[m][a];
            for b in 0..9 {
                e.d2[m][4 + a][4 + b] = in_w.d2[m][a][b];
            }
        }
    }
    let w: [Vector3<DualSVec64<9>>; 3] =
        std::array::from_fn(|s| Vector3::from_fn(|c, _| DualSVec64::from_re(w0[3 * s + c]).derivative(3 * s + c)));
    for i in 0..4 {
        let unit: [DualSVec64<9>; 4] = std::array::from_fn(|j| DualSVec64::from_re(if i == j { 1.0 } else { 0.0 }));
        let n = coords(&rk4_quaternion_linear(
            &Quaternion::new(unit[0], unit[1], unit[2], unit[3]),
            &w,
            h,
        ));
        for m in 0..4 {
            e.d1[m][i] = n[m].re;
            if let Derivative(Some(g)) = &n[m].eps {
                for a in 0..9 {
                    e.d2[m][i][4 + a] = g[a];
                    e.d2[m][4 + a][i] = g[a];
                }
            }
        }
    }
    e
}

/// The exact values, gradients and Hessians of [`step_outputs`] at `z = [ξ, q, u]`.
///
/// Forward-mode AD over the whole step would carry 16 × 16 Hessians through every operation of
/// three Jacobians. Instead the step is split where its inputs are few: the Jacobian at each node
/// `r = q + c h u` depends on 6 variables ([`jacobian_expansion`]), the twist `J(r) u` follows
/// from it by the product rule in `[q, u]` ([`node_twist`]), the quaternion update depends on `ξ`
/// (linearly) and the three `ω` ([`linear_update_expansion`]), then the normalisation (4
/// variables); the chain rule ([`compose`]) joins them.
pub(crate) fn step_expansion(robot: &Robot, z: &[f64; STEP_INPUTS], h: f64) -> Expansion<STEP_INPUTS, STEP_OUTPUTS> {
    let q: [f64; 6] = std::array::from_fn(|i| z[4 + i]);
    let u: [f64; 6] = std::array::from_fn(|i| z[10 + i]);
    // Inner map z -> [ξ, ω_0, ω_1, ω_2]; the p_e increment is linear in the node velocities.
    let mut inner = Expansion::<STEP_INPUTS, 13>::zero();
    let mut out = Expansion::<STEP_INPUTS, STEP_OUTPUTS>::zero();
    for i in 0..4 {
        inner.v[i] = z[i];
        inner.d1[i][i] = 1.0;
    }
    for (s, c) in NODES.into_iter().enumerate() {
        let twist = node_twist(robot, &q, &u, c * h);
        let weight = [1.0, 4.0, 1.0][s] * h / 6.0;
        for i in 0..3 {
            add_row(&mut out, i, weight, &twist, i);
            add_row(&mut inner, 4 + 3 * s + i, 1.0, &twist, 3 + i);
        }
    }
    let linear = linear_update_expansion(&inner.v, h);
    let normalised = expand(&linear.v, |n| {
        let n = Quaternion::new(n[0], n[1], n[2], n[3]);
        coords(&(n / n.norm()))
    });
    let next = compose(&inner, &compose(&linear, &normalised));
    for m in 0..4 {
        out.v[3 + m] = next.v[m];
        out.d1[3 + m] = next.d1[m];
        out.d2[3 + m] = next.d2[m];
    }
    out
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

/// Number of the variables `[q, u]` of a node twist.
const TWIST_INPUTS: usize = 12;

/// The twist `J(r) u` at the node `r = q + c_h u` with its derivatives in `[q, u]`.
///
/// With `J`, `∂_a J` and `∂_ab J` at `r` (AD in the 6 variables of `r`), the product rule gives
/// `∂t/∂q_a = ∂_a J u`, `∂t/∂u_a = J e_a + c_h ∂_a J u`, `∂²t/∂q_a∂q_b = ∂_ab J u`,
/// `∂²t/∂q_a∂u_b = ∂_a J e_b + c_h ∂_ab J u` and
/// `∂²t/∂u_a∂u_b = c_h (∂_a J e_b + ∂_b J e_a) + c_h² ∂_ab J u`.
fn node_twist(robot: &Robot, q: &[f64; 6], u: &[f64; 6], c_h: f64) -> Expansion<TWIST_INPUTS, 6> {
    let r: [f64; 6] = std::array::from_fn(|i| q[i] + c_h * u[i]);
    let jac = jacobian_expansion(robot, &r);
    // Entry (i, j) of J is jac row i + 6 j (column-major).
    let at = |i: usize, j: usize| i + 6 * j;
    let mut t = Expansion::<TWIST_INPUTS, 6>::zero();
    for i in 0..6 {
        let mut du = [0.0; 6];
        let mut ddu = [[0.0; 6]; 6];
        for j in 0..6 {
            let e = at(i, j);
            t.v[i] += jac.v[e] * u[j];
            for a in 0..6 {
                du[a] += jac.d1[e][a] * u[j];
                for b in 0..6 {
                    ddu[a][b] += jac.d2[e][a][b] * u[j];
                }
            }
        }
        for a in 0..6 {
            t.d1[i][a] = du[a];
            t.d1[i][6 + a] = jac.v[at(i, a)] + c_h * du[a];
            for b in 0..6 {
                let qu = jac.d1[at(i, b)][a] + c_h * ddu[a][b];
                t.d2[i][a][b] = ddu[a][b];
                t.d2[i][a][6 + b] = qu;
                t.d2[i][6 + b][a] = qu;
                t.d2[i][6 + a][6 + b] = c_h * (jac.d1[at(i, b)][a] + jac.d1[at(i, a)][b]) + c_h * c_h * ddu[a][b];
            }
        }
    }
    t
}

/// The geometric Jacobian `J(q)` and its derivatives `∂J/∂q_a` by the rotation rule.
///
/// With `z_j` the (signed) axis of joint `j`, `o_j` a point on it and `d_j = p_e - o_j`, column `j`
/// is `[z_j × d_j; z_j]`. Joint `a` turns everything after it about `z_a`: `∂z_j/∂q_a = z_a × z_j`
/// for `a < j` (0 otherwise), `∂d_j/∂q_a = z_a × d_j` for `a <= j` and `z_a × d_a` for `a > j`
/// (`o_j` stays, `p_e` moves).
fn jacobian_and_derivatives<T: RealField + Copy>(robot: &Robot, q: &Vector6<T>) -> (Matrix6<T>, [Matrix6<T>; 6]) {
    let frames = robot.frames(q);
    let p = (frames[JOINTS] * robot.tool().cast::<T>()).translation.vector;
    let z: [Vector3<T>; 6] =
        std::array::from_fn(|j| frames[j].rotation * Vector3::z() * convert::<f64, T>(robot.dh()[j].direction));
    let d: [Vector3<T>; 6] = std::array::from_fn(|j| p - frames[j].translation.vector);
    let mut jac = Matrix6::zeros();
    let mut djac = [Matrix6::zeros(); 6];
    for j in 0..JOINTS {
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&z[j].cross(&d[j]));
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&z[j]);
        for (a, dj) in djac.iter_mut().enumerate() {
            let dz = if a < j { z[a].cross(&z[j]) } else { Vector3::zeros() };
            let dd = z[a].cross(if a <= j { &d[j] } else { &d[a] });
            dj.fixed_view_mut::<3, 1>(0, j)
                .copy_from(&(dz.cross(&d[j]) + z[j].cross(&dd)));
            dj.fixed_view_mut::<3, 1>(3, j).copy_from(&dz);
        }
    }
    (jac, djac)
}

/// `J`, `∂_a J` and `∂_ab J` at `r` (entry `(i, j)` of `J` is output `i + 6 j`): the second
/// derivatives by first-order forward-mode AD over [`jacobian_and_derivatives`].
fn jacobian_expansion(robot: &Robot, r: &[f64; 6]) -> Expansion<6, 36> {
    let q = Vector6::from_fn(|i, _| DualSVec64::<6>::from_re(r[i]).derivative(i));
    let (jac, djac) = jacobian_and_derivatives(robot, &q);
    let mut e = Expansion::zero();
    for n in 0..36 {
        e.v[n] = jac[n].re;
        for (a, dj) in djac.iter().enumerate() {
            e.d1[n][a] = dj[n].re;
            if let Derivative(Some(g)) = &dj[n].eps {
                for b in 0..6 {
                    e.d2[n][a][b] = g[b];
                }
            }
        }
    }
    e
}

/// Adds `factor` times row `i` of a node twist (variables `[q, u]`) to row `m` of a step
/// expansion (variables `[ξ, q, u]`).
fn add_row<const O: usize>(
    dst: &mut Expansion<STEP_INPUTS, O>,
    m: usize,
    factor: f64,
    src: &Expansion<TWIST_INPUTS, 6>,
    i: usize,
) {
    dst.v[m] += factor * src.v[i];
    for a in 0..TWIST_INPUTS {
        dst.d1[m][4 + a] += factor * src.d1[i][a];
        for b in 0..TWIST_INPUTS {
            dst.d2[m][4 + a][4 + b] += factor * src.d2[i][a][b];
        }
    }
}

/// The chain rule for `f(g(x))` from the expansions of `g` at `x` and of `f` at `g(x)`:
/// `∇(f∘g) = ∇f G`, `∇²(f∘g) = Gᵀ ∇²f G + Σ_p ∂f/∂g_p ∇²g_p`.
fn compose<const N: usize, const P: usize, const O: usize>(
    inner: &Expansion<N, P>,
    outer: &Expansion<P, O>,
) -> Expansion<N, O> {
    let mut e = Expansion::zero();
    for m in 0..O {
        e.v[m] = outer.v[m];
        // (∇²f G) row p, column b.
        let mut hg = [[0.0; N]; P];
        for p in 0..P {
            for r in 0..P {
                let h = outer.d2[m][p][r];
                if h != 0.0 {
                    for b in 0..N {
                        hg[p][b] += h * inner.d1[r][b];
                    }
                }
            }
        }
        for p in 0..P {
            let g = outer.d1[m][p];
            for a in 0..N {
                e.d1[m][a] += g * inner.d1[p][a];
                let gpa = inner.d1[p][a];
                for b in 0..N {
                    e.d2[m][a][b] += g * inner.d2[p][a][b] + gpa * hg[p][b];
                }
            }
        }
    }
    e
}

/// The exact values, gradients and Hessians of [`stage_direct`] at `q`: the gradients by the
/// rotation rule (joint `a` turns `p_e` and, for `a < 3`, `p_ζ` about its axis `z_a` through
/// `o_a`, and `ξ̇ = ½ [0, z_a] ⊗ ξ`), the Hessians by first-order AD in the 6 joints over them.
pub(crate) fn stage_direct_expansion(robot: &Robot, q: &[f64; 6]) -> Expansion<6, STAGE_OUTPUTS> {
    let q = Vector6::from_fn(|i, _| DualSVec64::<6>::from_re(q[i]).derivative(i));
    let frames = robot.frames(&q);
    let pose = frames[JOINTS] * robot.tool().cast();
    let p = pose.translation.vector;
    let xi = *pose.rotation.quaternion();
    let d4 = DualSVec64::from_re(robot.dh()[3].d);
    let wrist = (frames[3] * Point3::new(DualSVec64::from_re(0.0), DualSVec64::from_re(0.0), d4)).coords;
    let half = DualSVec64::from_re(0.5);
    let mut y = [DualSVec64::from_re(0.0); STAGE_OUTPUTS];
    let mut g = [[DualSVec64::from_re(0.0); 6]; STAGE_OUTPUTS];
    let xi_c = coords(&xi);
    for i in 0..3 {
        y[i] = p[i];
        y[7 + i] = wrist[i];
    }
    y[3..7].copy_from_slice(&xi_c);
    for a in 0..JOINTS {
        let o = frames[a].translation.vector;
        let z = frames[a].rotation * Vector3::z() * DualSVec64::from_re(robot.dh()[a].direction);
        let dp = z.cross(&(p - o));
        let dxi = coords(&(Quaternion::from_imag(z) * xi * half));
        let dw = if a < 3 { z.cross(&(wrist - o)) } else { Vector3::zeros() };
        for i in 0..3 {
            g[i][a] = dp[i];
            g[7 + i][a] = dw[i];
        }
        for i in 0..4 {
            g[3 + i][a] = dxi[i];
        }
    }
    let mut e = Expansion::zero();
    for m in 0..STAGE_OUTPUTS {
        e.v[m] = y[m].re;
        for a in 0..6 {
            e.d1[m][a] = g[m][a].re;
            if let Derivative(Some(h)) = &g[m][a].eps {
                for b in 0..6 {
                    e.d2[m][a][b] = h[b];
                }
            }
        }
    }
    e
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

    /// The split expansion of the step equals forward-mode AD over the whole step.
    #[test]
    fn step_expansion_matches_ad_over_the_whole_step() {
        let robot = Robot::staubli_tx2_90();
        for (n, h) in [0.01, 0.1].into_iter().enumerate() {
            let xi = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -1.2, 0.7 + n as f64));
            let mut z = [0.0; STEP_INPUTS];
            z[..4].copy_from_slice(&[xi.w, xi.i, xi.j, xi.k]);
            for i in 0..6 {
                z[4 + i] = 0.4 * i as f64 - 1.1 + 0.3 * n as f64;
                z[10 + i] = 1.7 - 0.6 * i as f64;
            }
            let fast = step_expansion(&robot, &z, h);
            let ad = expand(&z, |z| step_outputs(&robot, z, h));
            for m in 0..STEP_OUTPUTS {
                assert!((fast.v[m] - ad.v[m]).abs() < 1e-14);
                for a in 0..STEP_INPUTS {
                    assert!((fast.d1[m][a] - ad.d1[m][a]).abs() < 1e-12, "d1 {m} {a}");
                    for b in 0..STEP_INPUTS {
                        let (f, d) = (fast.d2[m][a][b], ad.d2[m][a][b]);
                        assert!((f - d).abs() < 1e-11 * d.abs().max(1.0), "d2 {m} {a} {b}: {f} vs {d}");
                    }
                }
            }
        }
    }

    /// The rotation-rule expansion of the direct stage equals second-order AD over it.
    #[test]
    fn direct_stage_expansion_matches_ad() {
        let robot = Robot::staubli_tx2_90();
        for n in 0..3 {
            let q: [f64; 6] = std::array::from_fn(|i| 0.45 * i as f64 - 1.2 + 0.7 * n as f64);
            let fast = stage_direct_expansion(&robot, &q);
            let ad = expand(&q, |q| stage_direct(&robot, q));
            for m in 0..STAGE_OUTPUTS {
                assert!((fast.v[m] - ad.v[m]).abs() < 1e-14, "v {m}");
                for a in 0..6 {
                    assert!((fast.d1[m][a] - ad.d1[m][a]).abs() < 1e-13, "d1 {m} {a}");
                    for b in 0..6 {
                        assert!((fast.d2[m][a][b] - ad.d2[m][a][b]).abs() < 1e-12, "d2 {m} {a} {b}");
                    }
                }
            }
        }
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
