//! The QP of one SQP iteration of the project's decomposed OCP (`crates/ocp`, `docs/ocp.md`),
//! cast stage-wise: the state `x̃_κ = [p_κ, q_κ, u_{κ−1}, u_{κ−2}]` (wrist point, joints q1..q3,
//! the two previous inputs; nx = 12), the input `u_κ = q̇_κ` (nu = 3), the default grid (10
//! intervals of 10 ms and a coarse tail of 5 of 100 ms, N = 15) and the TX2-90's limits.
//!
//! - dynamics: the linearisation of the OCP's RK4 (Simpson) step,
//!   `p⁺ = p + h/6 Σ_s w_s J(q + c_s h u) u`, `q⁺ = q + h u`, around a trajectory, exact through
//!   the kinematics crate's second derivatives; the two input copies shift;
//! - cost: the OCP's (`μ_u |u|²`, the acceleration term `μ_q̈ w |u_κ − u_{κ−1}|²`, the wrist-point
//!   tracking `μ_p |p − p_des|²`) with its default weights and `cost_scale`;
//! - box bounds on every `u` (speed) and on `q` (joint limits, q3 within the elbow branch);
//! - 6 general rows: acceleration and jerk of the input sequence, with the OCP's grid
//!   coefficients;
//! - soft rows: the spheres' barrier rows linearised at the trajectory (the decay term
//!   `β h_{κ−1}` taken at the linearisation point, so each row stays within its stage) and the
//!   height band on `p_z`, with the OCP's L1 penalties. `spheres + 1` soft rows per stage κ ≥ 1.
//!
//! The first state is known: stage 0 has `nx_0 = 0` and its input enters through `b_0`.

use nalgebra::{DMatrix, DVector, Vector3};
use nmpc_kinematics::Robot;
use nmpc_qp::{Dims, OcpQp, StageDims};

const DT: f64 = 0.01;
const FINE: usize = 10;
const TAIL: usize = 5;
const TAIL_DT: f64 = 0.1;
const MU_U: f64 = 1e4;
const MU_ACC: f64 = 1e2;
const MU_P: f64 = 1e10;
const RHO: f64 = 1e9;
const DECAY: f64 = 0.03;
const WRIST_REACH: f64 = 0.25;

/// The decomposed OCP's QP with `spheres` obstacles (1..=3) near the path, linearised on the
/// motion `q(τ) = q0 + τ v` (the seed varies the start and the speed a little), on the default
/// grid (N = 15).
pub fn decomposed_qp(spheres: usize, seed: u64) -> OcpQp {
    decomposed_qp_grid(spheres, FINE, TAIL, seed)
}

/// As [`decomposed_qp`] on a grid of `fine` intervals of 10 ms and `tail` of 100 ms.
pub fn decomposed_qp_grid(spheres: usize, fine: usize, tail: usize, seed: u64) -> OcpQp {
    let robot = Robot::staubli_tx2_90();
    let lim = robot.limits();
    let n = fine + tail;
    let h: Vec<f64> = (0..n).map(|k| if k < fine { DT } else { TAIL_DT }).collect();
    let wiggle = (seed % 97) as f64 / 97.0 - 0.5;
    let q0 = Vector3::new(0.3 + 0.2 * wiggle, 0.2, 1.4);
    let v = Vector3::new(0.6, -0.4 + 0.2 * wiggle, 0.5);
    let mut tau = vec![0.0; n + 1];
    for k in 0..n {
        tau[k + 1] = tau[k] + h[k];
    }
    let qbar: Vec<Vector3<f64>> = tau.iter().map(|t| q0 + v * *t).collect();
    let pbar: Vec<Vector3<f64>> = qbar.iter().map(|q| robot.wrist_point(q)).collect();
    // The reference runs a little ahead of the linearisation trajectory.
    let pdes: Vec<Vector3<f64>> = tau.iter().map(|t| robot.wrist_point(&(q0 + v * (t * 1.1)))).collect();
    // Spheres near the middle of the path, their surfaces 5 cm beyond the wrist's reach.
    let mid = pbar[n / 2];
    let centres: Vec<Vector3<f64>> = (0..spheres)
        .map(|j| {
            let a = 2.0 * std::f64::consts::PI * j as f64 / spheres.max(1) as f64;
            mid + Vector3::new(0.25 * a.cos(), 0.25 * a.sin(), 0.1)
        })
        .collect();
    let radii: Vec<f64> = centres
        .iter()
        .map(|c| ((mid - c).norm() - WRIST_REACH - 0.05).max(0.02))
        .collect();
    let (z_min, z_max) = (mid.z - 0.3, mid.z + 0.3);

    // The OCP's grid coefficients: c_κ = (h_κ + h_{κ−1}) / 2, e_κ = (c_κ + c_{κ−1}) / 2.
    let hh = |k: isize| if k < 0 { DT } else { h[k as usize] };
    let c = |k: isize| (hh(k) + hh(k - 1)) / 2.0;
    let e = |k: isize| (c(k) + c(k - 1)) / 2.0;
    let cost_scale = 100.0 / (2.0 * DT * MU_P * 0.01);

    let nx = 12;
    let ng_inputs = 6;
    let mut stages = Vec::new();
    for k in 0..=n {
        let nu = if k < n { 3 } else { 0 };
        let nx_k = if k == 0 { 0 } else { nx };
        let idxbx: Vec<usize> = if k == 0 { vec![] } else { vec![3, 4, 5] };
        let ng_in = if k < n { ng_inputs } else { 0 };
        let n_soft = if k == 0 { 0 } else { spheres + 1 };
        let first_soft = nu + idxbx.len() + ng_in;
        let idxs: Vec<usize> = (first_soft..first_soft + n_soft).collect();
        stages.push(
            StageDims::new(nx_k, nu)
                .with_all_box_u()
                .with_box_x(&idxbx)
                .with_general(ng_in + n_soft)
                .with_soft(&idxs),
        );
    }
    let dims = Dims::new(stages).expect("valid dims");
    let mut qp = OcpQp::new(&dims);
    let ubar = v;
    let x_bar = |k: usize| -> DVector<f64> {
        let mut x = DVector::zeros(nx);
        x.rows_mut(0, 3).copy_from(&pbar[k]);
        x.rows_mut(3, 3).copy_from(&qbar[k]);
        x.rows_mut(6, 3).copy_from(&ubar);
        x.rows_mut(9, 3).copy_from(&ubar);
        x
    };
    for k in 0..=n {
        let st = &mut qp.stages[k];
        let ki = k as isize;
        if k < n {
            // Linearised dynamics around (x̄_k, ū).
            let hk = h[k];
            let mut a_pq = nalgebra::Matrix3::zeros();
            let mut b_p = nalgebra::Matrix3::zeros();
            let mut f_p = pbar[k];
            for (cs, ws) in [(0.0, 1.0), (0.5, 4.0), (1.0, 1.0)] {
                let d = robot.wrist_point_derivatives(&(qbar[k] + ubar * (cs * hk)));
                let jac = nalgebra::Matrix3::from_columns(&d.d1);
                let mut hs = nalgebra::Matrix3::zeros();
                for j in 0..3 {
                    let mut col = Vector3::zeros();
                    for i in 0..3 {
                        col += d.d2[i][j] * ubar[i];
                    }
                    hs.set_column(j, &col);
                }
                a_pq += hs * (hk / 6.0 * ws);
                b_p += (jac + hs * (cs * hk)) * (hk / 6.0 * ws);
                f_p += jac * ubar * (hk / 6.0 * ws);
            }
            let mut a = DMatrix::zeros(nx, nx);
            let mut b = DMatrix::zeros(nx, 3);
            for i in 0..3 {
                a[(i, i)] = 1.0;
                a[(3 + i, 3 + i)] = 1.0;
                a[(9 + i, 6 + i)] = 1.0;
                b[(3 + i, i)] = hk;
                b[(6 + i, i)] = 1.0;
            }
            a.view_mut((0, 3), (3, 3)).copy_from(&a_pq);
            b.view_mut((0, 0), (3, 3)).copy_from(&b_p);
            let xk = x_bar(k);
            let mut f = DVector::zeros(nx);
            f.rows_mut(0, 3).copy_from(&f_p);
            f.rows_mut(3, 3).copy_from(&(qbar[k] + ubar * hk));
            f.rows_mut(6, 3).copy_from(&ubar);
            f.rows_mut(9, 3).copy_from(&ubar);
            let bu = &b * DVector::from_column_slice(ubar.as_slice());
            if k == 0 {
                // x̃_0 is known: its part of the dynamics goes into b_0.
                st.b_off = f - bu;
                st.a = DMatrix::zeros(nx, 0);
            } else {
                st.b_off = &f - &a * &xk - bu;
                st.a = a;
            }
            st.b = b;
            // Input cost: h μ_u |u|² + μ_q̈ w |u − u_prev|², w = h / c².
            let w = hk / (c(ki) * c(ki));
            let r = 2.0 * (hk * MU_U + MU_ACC * w) * cost_scale;
            st.r_uu = DMatrix::from_diagonal_element(3, 3, r);
            if k > 0 {
                for i in 0..3 {
                    st.s_xu[(6 + i, i)] = -2.0 * MU_ACC * w * cost_scale;
                }
            } else {
                // u_{−1} is known: the cross term becomes a gradient.
                st.r -= ubar * (2.0 * MU_ACC * w * cost_scale);
            }
            for i in 0..3 {
                st.lbu[i] = -lim.velocity[i];
                st.ubu[i] = lim.velocity[i];
            }
            // Acceleration rows (u − u_prev)/c and jerk rows j0 u + j1 u_prev + j2 u_prev2.
            let j0 = 1.0 / (c(ki) * e(ki));
            let j1 = -(1.0 / c(ki) + 1.0 / c(ki - 1)) / e(ki);
            let j2 = 1.0 / (c(ki - 1) * e(ki));
            for i in 0..3 {
                st.d[(i, i)] = 1.0 / c(ki);
                st.d[(3 + i, i)] = j0;
                let (mut off_a, mut off_j) = (0.0, 0.0);
                if k > 0 {
                    st.c[(i, 6 + i)] = -1.0 / c(ki);
                    st.c[(3 + i, 6 + i)] = j1;
                    st.c[(3 + i, 9 + i)] = j2;
                } else {
                    off_a = -ubar[i] / c(ki);
                    off_j = (j1 + j2) * ubar[i];
                }
                st.lg[i] = -lim.acceleration[i] - off_a;
                st.ug[i] = lim.acceleration[i] - off_a;
                st.lg[3 + i] = -lim.jerk[i] - off_j;
                st.ug[3 + i] = lim.jerk[i] - off_j;
            }
        }
        if k > 0 {
            // Wrist-point tracking, the previous input's share of the acceleration cost.
            let wp = 2.0 * hh(ki - 1) * MU_P * cost_scale;
            let wacc = if k < n {
                2.0 * MU_ACC * hh(ki) / (c(ki) * c(ki)) * cost_scale
            } else {
                0.0
            };
            for i in 0..3 {
                st.q_xx[(i, i)] = wp;
                st.q[i] = -wp * pdes[k][i];
                st.q_xx[(6 + i, 6 + i)] = wacc;
                // A small regularisation of the states the cost does not see (q, u_{κ−2}),
                // as the SQP's Hessian regularisation would add.
                st.q_xx[(3 + i, 3 + i)] = 1e-6;
                st.q_xx[(9 + i, 9 + i)] = 1e-6;
            }
            for i in 0..3 {
                st.lbx[i] = lim.position_min[i];
                st.ubx[i] = lim.position_max[i];
            }
            // The elbow branch (q3 > 0): [0.05, q3_max].
            st.lbx[2] = st.lbx[2].max(0.05);
            // Soft rows: spheres, then the band.
            let ng_in = if k < n { ng_inputs } else { 0 };
            let beta = (1.0 - DECAY).powf(hh(ki - 1) / DT);
            for (j, (cen, rad)) in centres.iter().zip(&radii).enumerate() {
                let r = rad + WRIST_REACH;
                let dp = pbar[k] - cen;
                let hk = dp.norm_squared() - r * r;
                let hprev = (pbar[k - 1] - cen).norm_squared() - r * r;
                // h(p̄) + 2 (p̄ − c)ᵀ (p − p̄) − β h_{κ−1}(p̄_{κ−1}) ≥ 0
                for i in 0..3 {
                    st.c[(ng_in + j, i)] = 2.0 * dp[i];
                }
                st.lg[ng_in + j] = -hk + 2.0 * dp.dot(&pbar[k]) + beta * hprev;
                st.ug[ng_in + j] = f64::INFINITY;
                st.zl[j] = RHO * cost_scale;
                st.zu[j] = RHO * cost_scale;
            }
            let band = ng_in + spheres;
            st.c[(band, 2)] = 1.0;
            st.lg[band] = z_min;
            st.ug[band] = z_max;
            st.zl[spheres] = RHO * cost_scale;
            st.zu[spheres] = RHO * cost_scale;
        }
    }
    qp
}
