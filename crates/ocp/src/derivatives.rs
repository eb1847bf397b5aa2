//! Exact derivatives of the OCP (10): objective, gradient, constraints, constraint Jacobian and
//! Lagrangian Hessian, analytic, from the wrist-point derivative tensor of
//! [`Robot::wrist_point_derivatives`](nmpc_kinematics::Robot::wrist_point_derivatives).
//!
//! The (10d) dynamics contain `G_s(q, u) = λᵀ J(y) u` with `y = q + h_s u` at the RK4 nodes
//! `h_s ∈ {0, dt/2, dt}`. With `C_ij = λᵀ ∂_i∂_j p(y)` and `B_jl = Σ_i u_i λᵀ ∂_i∂_j∂_l p(y)`:
//! `∂²G/∂q_j∂q_l = B_jl`, `∂²G/∂q_j∂u_i = C_ij + h B_ji`, `∂²G/∂u_i∂u_l = 2h C_il + h² B_il`.
//!
//! The sparsity structures are not written down separately: `Problem::jacobian_into` and
//! `Problem::hessian_into` run once in recording mode at construction, and every later call
//! emits its values in the same order into the recorded slots.

use crate::problem::{Layout, Problem, zero_derivatives};
use nalgebra::Vector3;
use nmpc_kinematics::WristPointDerivatives;

const M: usize = 3;

/// RK4 nodes of one interval, as fractions of `dt`, and Simpson weights (over 6).
pub(crate) const RK_NODES: [f64; 3] = [0.0, 0.5, 1.0];
const RK_WEIGHTS: [f64; 3] = [1.0, 4.0, 1.0];

/// Wrist-point derivatives at the points the current `x` needs.
#[derive(Debug, Clone)]
pub(crate) struct Cache {
    /// (10d): at the three RK nodes of each interval.
    pub rk: Vec<[WristPointDerivatives; 3]>,
    /// Direct: at `q_κ`, `κ = 0..k`.
    pub fk: Vec<WristPointDerivatives>,
    x: Vec<f64>,
    valid: bool,
}

impl Cache {
    pub fn new(l: &Layout) -> Self {
        let z = zero_derivatives();
        Self {
            rk: if l.differential() {
                vec![[z; 3]; l.k]
            } else {
                Vec::new()
            },
            fk: if l.differential() { Vec::new() } else { vec![z; l.k + 1] },
            x: vec![f64::NAN; l.variables()],
            valid: false,
        }
    }
    pub fn is_valid_for(&self, x: &[f64]) -> bool {
        self.valid && self.x.as_slice() == x
    }
    pub fn remember(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
        self.valid = true;
    }
    pub fn invalidate(&mut self) {
        self.valid = false;
    }
}

/// Destination of sparse entries: record the pattern, or add values into recorded slots.
pub(crate) enum Sink<'a> {
    Record(&'a mut Vec<(usize, usize)>),
    Values {
        slots: &'a [usize],
        values: &'a mut [f64],
        next: usize,
    },
}

impl Sink<'_> {
    #[inline]
    pub(crate) fn add(&mut self, row: usize, col: usize, v: f64) {
        match self {
            Sink::Record(list) => list.push((row, col)),
            Sink::Values { slots, values, next } => {
                values[slots[*next]] += v;
                *next += 1;
            }
        }
    }
    /// A Hessian entry, stored in the lower triangle.
    #[inline]
    pub(crate) fn add_sym(&mut self, a: usize, b: usize, v: f64) {
        self.add(a.max(b), a.min(b), v);
    }
}

fn vec3(x: &[f64], at: usize) -> Vector3<f64> {
    Vector3::new(x[at], x[at + 1], x[at + 2])
}

/// `J(y) u = Σ_i u_i ∂_i p(y)`.
fn directional(d: &WristPointDerivatives, u: &Vector3<f64>) -> Vector3<f64> {
    d.d1[0] * u[0] + d.d1[1] * u[1] + d.d1[2] * u[2]
}

impl Problem {
    fn u_at(&self, x: &[f64], kappa: isize) -> Vector3<f64> {
        match kappa {
            -1 => self.data.u_prev[0],
            -2 => self.data.u_prev[1],
            k => vec3(x, self.layout.u(k as usize)),
        }
    }

    /// The wrist point at stage `κ` for the current `x` (state or forward kinematics).
    fn wrist(&self, x: &[f64], kappa: usize) -> Vector3<f64> {
        if self.layout.differential() {
            vec3(x, self.layout.p(kappa))
        } else {
            self.cache.fk[kappa].p
        }
    }

    /// `(1 - γ)^(h/dt)`: how much of the barrier value `h` may be lost over the interval that
    /// ends at stage `κ = 1..k`.
    fn beta(&self, kappa: usize) -> f64 {
        self.grid.beta[kappa - 1]
    }

    /// Centre of slot `j` at stage `κ`.
    fn center(&self, kappa: usize, j: usize) -> Vector3<f64> {
        self.centers[kappa * self.layout.spheres + j]
    }

    /// Objective of the current instance at `x`.
    pub fn objective_at(&mut self, x: &[f64]) -> f64 {
        self.derivatives_at(x);
        let (l, s) = (self.layout, &self.settings);
        let (g, w) = (&self.grid, s.weights);
        let mut f = self.input_cost().value(|kappa| self.u_at(x, kappa));
        for kappa in 1..=l.k {
            f += g.h[kappa - 1] * w.mu_p * (self.wrist(x, kappa) - self.data.reference[kappa - 1]).norm_squared();
            if l.has_slacks() {
                f += s.sphere_penalty * g.h[kappa - 1] / s.dt * x[l.slack(kappa)];
            }
            if l.band_rows {
                f += s.band_penalty * g.h[kappa - 1] / s.dt * x[l.band_slack(kappa)];
            }
        }
        f
    }

    /// Gradient of the objective at `x`.
    pub fn gradient_at(&mut self, x: &[f64], grad: &mut [f64]) {
        self.derivatives_at(x);
        let (l, s) = (self.layout, &self.settings);
        let (g, w) = (&self.grid, s.weights);
        grad.fill(0.0);
        self.input_cost().add_gradient(grad, |kappa| self.u_at(x, kappa));
        for kappa in 1..=l.k {
            let e = self.wrist(x, kappa) - self.data.reference[kappa - 1];
            let w_p = 2.0 * g.h[kappa - 1] * w.mu_p;
            if l.differential() {
                for i in 0..M {
                    grad[l.p(kappa) + i] += w_p * e[i];
                }
            } else {
                let d = &self.cache.fk[kappa];
                for j in 0..M {
                    grad[l.q(kappa) + j] += w_p * e.dot(&d.d1[j]);
                }
            }
        }
    }

    /// Constraint values at `x`.
    pub fn constraints_at(&mut self, x: &[f64], g: &mut [f64]) {
        self.derivatives_at(x);
        let l = self.layout;
        for kappa in 0..l.k {
            let dt = self.grid.h[kappa];
            let u = self.u_at(x, kappa as isize);
            let r = l.row_dynamics(kappa);
            let dq = vec3(x, l.q(kappa + 1)) - vec3(x, l.q(kappa)) - u * dt;
            if l.differential() {
                let mut flow = Vector3::zeros();
                for (s, w) in RK_WEIGHTS.iter().enumerate() {
                    flow += directional(&self.cache.rk[kappa][s], &u) * *w;
                }
                let dp = vec3(x, l.p(kappa + 1)) - vec3(x, l.p(kappa)) - flow * (dt / 6.0);
                g[r..r + M].copy_from_slice(dp.as_slice());
                g[r + M..r + 2 * M].copy_from_slice(dq.as_slice());
            } else {
                g[r..r + M].copy_from_slice(dq.as_slice());
            }
            input_rows(&l, &self.grid, kappa, |kappa| self.u_at(x, kappa), g);
        }
        for kappa in 1..=l.k {
            let beta = self.beta(kappa);
            let (p, before) = (self.wrist(x, kappa), self.wrist(x, kappa - 1));
            let slack = if l.has_slacks() { x[l.slack(kappa)] } else { 0.0 };
            for j in 0..l.spheres {
                let h = (p - self.center(kappa, j)).norm_squared() - self.radii2[j];
                let h_before = (before - self.center(kappa - 1, j)).norm_squared() - self.radii2[j];
                g[l.row_sphere(kappa, j)] = h - beta * h_before + slack;
            }
            if l.band_rows {
                let (b, z) = (x[l.band_slack(kappa)], p.z - beta * before.z);
                g[l.row_band(kappa)] = z + b;
                g[l.row_band(kappa) + 1] = z - b;
            }
        }
    }

    /// Emits the constraint Jacobian at `x` into `sink`, always in the same order.
    pub(crate) fn jacobian_into(&mut self, x: &[f64], sink: &mut Sink<'_>) {
        self.derivatives_at(x);
        let l = self.layout;
        for kappa in 0..l.k {
            let dt = self.grid.h[kappa];
            let r = l.row_dynamics(kappa);
            let qr = if l.differential() { r + M } else { r };
            for i in 0..M {
                sink.add(qr + i, l.q(kappa + 1) + i, 1.0);
                sink.add(qr + i, l.q(kappa) + i, -1.0);
                sink.add(qr + i, l.u(kappa) + i, -dt);
            }
            if l.differential() {
                let u = vec3(x, l.u(kappa));
                let (mut dq, mut du) = ([Vector3::zeros(); M], [Vector3::zeros(); M]);
                for (s, (c, w)) in RK_NODES.iter().zip(RK_WEIGHTS).enumerate() {
                    let d = &self.cache.rk[kappa][s];
                    let h = c * dt;
                    for j in 0..M {
                        let m_j = d.d2[0][j] * u[0] + d.d2[1][j] * u[1] + d.d2[2][j] * u[2];
                        dq[j] += m_j * w;
                        du[j] += (d.d1[j] + m_j * h) * w;
                    }
                }
                for i in 0..M {
                    sink.add(r + i, l.p(kappa + 1) + i, 1.0);
                    sink.add(r + i, l.p(kappa) + i, -1.0);
                    for j in 0..M {
                        sink.add(r + i, l.q(kappa) + j, -dt / 6.0 * dq[j][i]);
                        sink.add(r + i, l.u(kappa) + j, -dt / 6.0 * du[j][i]);
                    }
                }
            }
            input_rows_jacobian(&l, &self.grid, kappa, sink);
        }
        for kappa in 1..=l.k {
            let beta = self.beta(kappa);
            for j in 0..l.spheres {
                let r = l.row_sphere(kappa, j);
                for (stage, factor) in [(kappa, 1.0), (kappa - 1, -beta)] {
                    let e = (self.wrist(x, stage) - self.center(stage, j)) * (2.0 * factor);
                    if l.differential() {
                        for i in 0..M {
                            sink.add(r, l.p(stage) + i, e[i]);
                        }
                    } else {
                        let d = &self.cache.fk[stage];
                        for i in 0..M {
                            sink.add(r, l.q(stage) + i, e.dot(&d.d1[i]));
                        }
                    }
                }
                sink.add(r, l.slack(kappa), 1.0);
            }
            if l.band_rows {
                for (row, sign) in [(l.row_band(kappa), 1.0), (l.row_band(kappa) + 1, -1.0)] {
                    for (stage, factor) in [(kappa, 1.0), (kappa - 1, -beta)] {
                        if l.differential() {
                            sink.add(row, l.p(stage) + 2, factor);
                        } else {
                            let d = &self.cache.fk[stage];
                            for i in 0..M {
                                sink.add(row, l.q(stage) + i, factor * d.d1[i].z);
                            }
                        }
                    }
                    sink.add(row, l.band_slack(kappa), sign);
                }
            }
        }
    }

    /// Emits `σ ∇²f + Σ λ_r ∇²g_r` at `x` (lower triangle) into `sink`, always in the same order.
    pub(crate) fn hessian_into(&mut self, x: &[f64], sigma: f64, lambda: &[f64], sink: &mut Sink<'_>) {
        self.derivatives_at(x);
        let (l, s) = (self.layout, &self.settings);
        let (g, w) = (&self.grid, s.weights);
        // Cost: inputs and their differences.
        self.input_cost().hessian_into(sigma, sink);
        // Cost and constraints on the wrist point of each stage: the cost (stages 1..k), the
        // barrier rows κ (coefficient 1) and κ + 1 (coefficient -β) of every sphere, the band.
        for kappa in 0..=l.k {
            let p = self.wrist(x, kappa);
            let (mut weight_pp, mut first) = if kappa >= 1 {
                let w_p = sigma * 2.0 * g.h[kappa - 1] * w.mu_p;
                (w_p, (p - self.data.reference[kappa - 1]) * w_p)
            } else {
                (0.0, Vector3::zeros())
            };
            for j in 0..l.spheres {
                let own = if kappa >= 1 {
                    lambda[l.row_sphere(kappa, j)]
                } else {
                    0.0
                };
                let next = if kappa < l.k {
                    lambda[l.row_sphere(kappa + 1, j)]
                } else {
                    0.0
                };
                let next = if kappa < l.k { self.beta(kappa + 1) * next } else { 0.0 };
                let lam = own - next;
                weight_pp += 2.0 * lam;
                first += (p - self.center(kappa, j)) * (2.0 * lam);
            }
            if l.differential() {
                for i in 0..M {
                    sink.add_sym(l.p(kappa) + i, l.p(kappa) + i, weight_pp);
                }
            } else {
                // ∇²_q φ(p(q)) = J^T (∇²φ) J + Σ_m (∇φ)_m ∇² p_m with ∇²φ = weight_pp I.
                let d = &self.cache.fk[kappa];
                let band_rows = |kappa: usize| lambda[l.row_band(kappa)] + lambda[l.row_band(kappa) + 1];
                let band = if l.band_rows {
                    let own = if kappa >= 1 { band_rows(kappa) } else { 0.0 };
                    let next = if kappa < l.k {
                        self.beta(kappa + 1) * band_rows(kappa + 1)
                    } else {
                        0.0
                    };
                    own - next
                } else {
                    0.0
                };
                for a in 0..M {
                    for b in 0..=a {
                        let v = weight_pp * d.d1[a].dot(&d.d1[b]) + first.dot(&d.d2[a][b]) + band * d.d2[a][b].z;
                        sink.add_sym(l.q(kappa) + a, l.q(kappa) + b, v);
                    }
                }
            }
        }
        // (10d) dynamics: λᵀ g_p = ... - dt/6 Σ_s w_s G_s.
        if l.differential() {
            for kappa in 0..l.k {
                let dt = g.h[kappa];
                let u = vec3(x, l.u(kappa));
                let lam = vec3(lambda, l.row_dynamics(kappa));
                let (mut hqq, mut hqu, mut huu) = ([[0.0; M]; M], [[0.0; M]; M], [[0.0; M]; M]);
                for (st, (c, wt)) in RK_NODES.iter().zip(RK_WEIGHTS).enumerate() {
                    let d = &self.cache.rk[kappa][st];
                    let h = c * dt;
                    let f = -dt / 6.0 * wt;
                    let cc = |i: usize, j: usize| lam.dot(&d.d2[i][j]);
                    let bb = |j: usize, m: usize| (0..M).map(|i| u[i] * lam.dot(&d.d3[i][j][m])).sum::<f64>();
                    for a in 0..M {
                        for b in 0..M {
                            let (b_ab, c_ab) = (bb(a, b), cc(a, b));
                            hqq[a][b] += f * b_ab;
                            // ∂²/∂q_a ∂u_b = C_ba + h B_ab.
                            hqu[a][b] += f * (c_ab + h * b_ab);
                            huu[a][b] += f * (2.0 * h * c_ab + h * h * b_ab);
                        }
                    }
                }
                for a in 0..M {
                    for b in 0..=a {
                        sink.add_sym(l.q(kappa) + a, l.q(kappa) + b, hqq[a][b]);
                        sink.add_sym(l.u(kappa) + a, l.u(kappa) + b, huu[a][b]);
                    }
                    for b in 0..M {
                        sink.add_sym(l.q(kappa) + a, l.u(kappa) + b, hqu[a][b]);
                    }
                }
            }
        }
    }
}

impl Problem {
    fn input_cost(&self) -> InputCost<'_> {
        InputCost {
            layout: &self.layout,
            grid: &self.grid,
            settings: &self.settings,
        }
    }

    /// The factor IPOPT's objective carries: a wrist-point error of 1 cm at one stage then has a
    /// gradient of 100. IPOPT's own gradient-based scaling is switched off (`nlp_scaling_method
    /// none`): it would shrink the whole objective by the largest gradient, which is the exact
    /// penalty's (1e9 unscaled), and the tracking terms would drown under the barrier term.
    pub fn cost_scale(&self) -> f64 {
        cost_scale(&self.settings)
    }
}

/// The acceleration and jerk rows of interval `κ` (the same in the decomposed and the full OCP):
/// their values from `u_κ`, `u_{κ−1}`, `u_{κ−2}` (`u(κ)` for `κ >= -2`) into `g`.
pub(crate) fn input_rows<const D: usize>(
    l: &Layout,
    grid: &crate::problem::Grid,
    kappa: usize,
    u: impl Fn(isize) -> nalgebra::SVector<f64, D>,
    g: &mut [f64],
) {
    let (u0, u1, u2) = (u(kappa as isize), u(kappa as isize - 1), u(kappa as isize - 2));
    let acc = (u0 - u1) * grid.acc[kappa];
    let [j0, j1, j2] = grid.jerk[kappa];
    let jerk = u0 * j0 + u1 * j1 + u2 * j2;
    g[l.row_acceleration(kappa)..l.row_acceleration(kappa) + D].copy_from_slice(acc.as_slice());
    g[l.row_jerk(kappa)..l.row_jerk(kappa) + D].copy_from_slice(jerk.as_slice());
}

/// The Jacobian entries of [`input_rows`] (constant) into `sink`.
pub(crate) fn input_rows_jacobian(l: &Layout, grid: &crate::problem::Grid, kappa: usize, sink: &mut Sink<'_>) {
    for i in 0..l.m {
        let (ra, rj) = (l.row_acceleration(kappa) + i, l.row_jerk(kappa) + i);
        let (a, [j0, j1, j2]) = (grid.acc[kappa], grid.jerk[kappa]);
        sink.add(ra, l.u(kappa) + i, a);
        sink.add(rj, l.u(kappa) + i, j0);
        if kappa >= 1 {
            sink.add(ra, l.u(kappa - 1) + i, -a);
            sink.add(rj, l.u(kappa - 1) + i, j1);
        }
        if kappa >= 2 {
            sink.add(rj, l.u(kappa - 2) + i, j2);
        }
    }
}

/// The parts of the cost that the decomposed and the full OCP share:
/// `Σ_{κ<k} h_κ μ_u |u_κ|² + μ_q̈ w_κ |u_κ − u_{κ−1}|²` (eq. (10a)), with `u_{−1}` from the
/// instance (`u(κ)` returns `u_κ` for `κ >= -1`), and, for the gradient, the linear slack
/// penalties `h_{κ−1}/dt (ρ_s s_κ + ρ_b b_κ)` (their values stay in each objective's stage loop,
/// in its order of summation).
pub(crate) struct InputCost<'a> {
    pub layout: &'a Layout,
    pub grid: &'a crate::problem::Grid,
    pub settings: &'a crate::settings::OcpSettings,
}

impl InputCost<'_> {
    /// The input terms' value.
    pub fn value<const D: usize>(&self, u: impl Fn(isize) -> nalgebra::SVector<f64, D>) -> f64 {
        let (l, g) = (self.layout, self.grid);
        let w = self.settings.weights;
        let mut f = 0.0;
        for kappa in 0..l.k {
            let u_k = u(kappa as isize);
            let du = u_k - u(kappa as isize - 1);
            f += g.h[kappa] * w.mu_u * u_k.norm_squared() + w.mu_qdd * g.acc_weight[kappa] * du.norm_squared();
        }
        f
    }

    /// Adds the gradient of the input terms into `grad` and writes that of the slack penalties.
    pub fn add_gradient<const D: usize>(&self, grad: &mut [f64], u: impl Fn(isize) -> nalgebra::SVector<f64, D>) {
        let (l, g, s) = (self.layout, self.grid, self.settings);
        let w = s.weights;
        for kappa in 0..l.k {
            let u_k = u(kappa as isize);
            let du = u_k - u(kappa as isize - 1);
            let w_a = 2.0 * w.mu_qdd * g.acc_weight[kappa];
            for i in 0..D {
                grad[l.u(kappa) + i] += 2.0 * g.h[kappa] * w.mu_u * u_k[i] + w_a * du[i];
                if kappa >= 1 {
                    grad[l.u(kappa - 1) + i] -= w_a * du[i];
                }
            }
        }
        for kappa in 1..=l.k {
            if l.has_slacks() {
                grad[l.slack(kappa)] = s.sphere_penalty * g.h[kappa - 1] / s.dt;
            }
            if l.band_rows {
                grad[l.band_slack(kappa)] = s.band_penalty * g.h[kappa - 1] / s.dt;
            }
        }
    }

    /// Emits `σ` times its Hessian (constant; lower triangle) into `sink`.
    pub fn hessian_into(&self, sigma: f64, sink: &mut Sink<'_>) {
        let (l, g) = (self.layout, self.grid);
        let w = self.settings.weights;
        for kappa in 0..l.k {
            let next = if kappa + 1 < l.k { g.acc_weight[kappa + 1] } else { 0.0 };
            for i in 0..l.m {
                let diag = 2.0 * g.h[kappa] * w.mu_u + 2.0 * w.mu_qdd * (g.acc_weight[kappa] + next);
                sink.add_sym(l.u(kappa) + i, l.u(kappa) + i, sigma * diag);
                if kappa >= 1 {
                    sink.add_sym(
                        l.u(kappa) + i,
                        l.u(kappa - 1) + i,
                        -sigma * 2.0 * w.mu_qdd * g.acc_weight[kappa],
                    );
                }
            }
        }
    }
}

/// [`Problem::cost_scale`] of any OCP built from `settings`.
pub(crate) fn cost_scale(settings: &crate::settings::OcpSettings) -> f64 {
    let w = settings.weights;
    let reference = if w.mu_p > 0.0 { w.mu_p } else { w.mu_u.max(1.0) };
    100.0 / (2.0 * settings.dt * reference * 0.01)
}

/// A panic injected into the next Jacobian evaluation of this thread's OCPs (unit tests only).
#[cfg(test)]
pub(crate) mod test_hooks {
    use std::cell::Cell;

    thread_local! {
        static PANIC_NEXT: Cell<bool> = const { Cell::new(false) };
    }

    /// The next Jacobian evaluation on this thread panics.
    pub fn panic_next() {
        PANIC_NEXT.with(|p| p.set(true));
    }

    pub(crate) fn maybe_panic() {
        if PANIC_NEXT.with(|p| p.replace(false)) {
            panic!("injected panic in the Jacobian");
        }
    }
}

/// Implements [`crate::ipopt::Nlp`] for an OCP type with the fields and evaluation methods of [`Problem`]
/// (`layout`, the recorded patterns and slots, `fill_bounds`, `objective_at`, `gradient_at`,
/// `constraints_at`, `jacobian_into`, `hessian_into`, `cost_scale`): the decomposed and the full
/// OCP hand themselves to IPOPT the same way.
macro_rules! impl_nlp {
    ($problem:ty) => {
        impl $crate::sqp::Staged for $problem {
            fn stage_homes(&self) -> $crate::sqp::StageHomes {
                $crate::sqp::StageHomes::of(&self.layout)
            }
        }

        impl $crate::ipopt::Nlp for $problem {
            fn sizes(&self) -> $crate::ipopt::Sizes {
                $crate::ipopt::Sizes {
                    variables: self.layout.variables(),
                    constraints: self.layout.constraints(),
                    jacobian_nonzeros: self.jacobian_pattern.len(),
                    hessian_nonzeros: self.hessian_pattern.len(),
                }
            }

            fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
                self.fill_bounds(x_l, x_u, g_l, g_u);
            }

            fn objective(&mut self, x: &[f64]) -> f64 {
                self.cost_scale() * self.objective_at(x)
            }

            fn gradient(&mut self, x: &[f64], grad: &mut [f64]) {
                self.gradient_at(x, grad);
                let scale = self.cost_scale();
                grad.iter_mut().for_each(|g| *g *= scale);
            }

            fn constraints(&mut self, x: &[f64], g: &mut [f64]) {
                self.constraints_at(x, g);
            }

            fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
                for (n, (r, c)) in self.jacobian_pattern.iter().enumerate() {
                    rows[n] = *r as i32;
                    cols[n] = *c as i32;
                }
            }

            fn jacobian_values(&mut self, x: &[f64], values: &mut [f64]) {
                values.fill(0.0);
                // The slots are lent out of `self` for the evaluation and put back even when it
                // panics (the callback boundary catches the panic; a lost pattern would fail
                // every later solve, reset or not).
                let slots = std::mem::take(&mut self.jacobian_slots);
                let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    #[cfg(test)]
                    $crate::derivatives::test_hooks::maybe_panic();
                    self.jacobian_into(
                        x,
                        &mut $crate::derivatives::Sink::Values {
                            slots: &slots,
                            values,
                            next: 0,
                        },
                    )
                }));
                self.jacobian_slots = slots;
                if let Err(payload) = out {
                    std::panic::resume_unwind(payload);
                }
            }

            fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
                for (n, (r, c)) in self.hessian_pattern.iter().enumerate() {
                    rows[n] = *r as i32;
                    cols[n] = *c as i32;
                }
            }

            fn hessian_values(&mut self, x: &[f64], sigma: f64, lambda: &[f64], values: &mut [f64]) {
                values.fill(0.0);
                let slots = std::mem::take(&mut self.hessian_slots);
                let sigma = sigma * self.cost_scale();
                let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    self.hessian_into(
                        x,
                        sigma,
                        lambda,
                        &mut $crate::derivatives::Sink::Values {
                            slots: &slots,
                            values,
                            next: 0,
                        },
                    );
                }));
                self.hessian_slots = slots;
                if let Err(payload) = out {
                    std::panic::resume_unwind(payload);
                }
            }
        }
    };
}
pub(crate) use impl_nlp;

impl_nlp!(Problem);
