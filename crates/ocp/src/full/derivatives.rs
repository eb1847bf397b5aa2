//! Exact derivatives of the full OCP ([`crate::full::problem`]): objective, gradient,
//! constraints, constraint Jacobian and Lagrangian Hessian.
//!
//! The nonlinear pieces are the pose outputs of each stage `y = [p_e, ξ, p_ζ]`
//! (`model::stage_direct`, `model::stage_differential`) and, in the paper's formulation, the
//! RK4 step of eq. (4) (`model::step_outputs`). Their gradients and Hessians come from
//! forward-mode AD with second-order dual numbers (`num-dual`) over the same generic code that
//! gives their values, once per new `x` (`FullCache`). The cost and the constraints are simple
//! functions `φ(y)` of those outputs, and the chain rule
//! `∇²_x φ(y(x)) = Gᵀ ∇²φ G + Σ_m ∂φ/∂y_m ∇²y_m` (with `G = ∂y/∂x`) assembles the Lagrangian
//! Hessian from them. No finite differences anywhere.
//!
//! As in [`crate::derivatives`], the sparsity structures are recorded by running the same code.

use super::model::{self, Expansion, STAGE_OUTPUTS, STEP_INPUTS, STEP_OUTPUTS};
use super::problem::{FullProblem, N};
use crate::derivatives::{InputCost, Sink, input_rows, input_rows_jacobian};
use crate::problem::Layout;
use nalgebra::{Vector3, Vector4, Vector6};

/// Variables of a stage's pose outputs: `q` (6, direct) or `[p_e, ξ]` (7, the paper's); always
/// the first ones of the stage's state.
const STAGE_VARS: usize = 7;

/// Stage and step expansions at the last `x` they were computed for.
#[derive(Debug, Clone)]
pub(crate) struct FullCache {
    /// Stage outputs, `κ = 0..=k`.
    stage: Vec<Expansion<STAGE_VARS, STAGE_OUTPUTS>>,
    /// RK4 steps, `κ = 0..k` (the paper's formulation only).
    step: Vec<Expansion<STEP_INPUTS, STEP_OUTPUTS>>,
    x: Vec<f64>,
    valid: bool,
}

impl FullCache {
    pub fn new(l: &Layout) -> Self {
        Self {
            stage: vec![Expansion::zero(); l.k + 1],
            step: if l.differential() {
                vec![Expansion::zero(); l.k]
            } else {
                Vec::new()
            },
            x: vec![f64::NAN; l.variables()],
            valid: false,
        }
    }
    pub fn invalidate(&mut self) {
        self.valid = false;
    }
}

/// The multipliers a stage's pose outputs carry in the Lagrangian: `σ` on the cost, `μ_j` on
/// `h_j = |p_ζ - c_j|² - R_j²`, `μ_b` on `p_ζ,z`.
struct StageMultipliers<'a> {
    sigma: f64,
    sphere: &'a [f64],
    band: f64,
}

impl FullProblem {
    /// Stage `κ`'s pose-output variables: first index and count.
    fn stage_vars(&self, kappa: usize) -> (usize, usize) {
        (self.layout.x(kappa), if self.layout.differential() { 7 } else { N })
    }

    fn u_at(&self, x: &[f64], kappa: isize) -> Vector6<f64> {
        match kappa {
            -1 => self.data.u_prev[0],
            -2 => self.data.u_prev[1],
            k => Vector6::from_column_slice(&x[self.layout.u(k as usize)..self.layout.u(k as usize) + N]),
        }
    }

    /// Pose outputs of stage `κ` at `x` (values only).
    fn stage_values(&self, x: &[f64], kappa: usize) -> [f64; STAGE_OUTPUTS] {
        let (at, _) = self.stage_vars(kappa);
        if self.layout.differential() {
            model::stage_differential(&self.c, &std::array::from_fn(|i| x[at + i]))
        } else {
            model::stage_direct(&self.robot, &std::array::from_fn(|i| x[at + i]))
        }
    }

    /// First variable of RK4 step `κ`'s inputs `[ξ_κ, q_κ, u_κ]` (contiguous in `x`).
    fn step_vars(&self, kappa: usize) -> usize {
        self.layout.x(kappa) + 3
    }

    /// Computes the expansions at `x` unless they are cached.
    fn expansions_at(&mut self, x: &[f64]) {
        if self.cache.valid && self.cache.x.as_slice() == x {
            return;
        }
        for kappa in 0..=self.layout.k {
            let (at, n) = self.stage_vars(kappa);
            self.cache.stage[kappa] = if self.layout.differential() {
                let c = self.c;
                model::expand(&std::array::from_fn(|i| x[at + i]), |s| {
                    model::stage_differential(&c, s)
                })
            } else {
                let robot = &self.robot;
                let e = model::stage_direct_expansion(robot, &std::array::from_fn(|i| x[at + i]));
                pad(&e, n)
            };
        }
        if self.layout.differential() {
            for kappa in 0..self.layout.k {
                let (at, h, robot) = (self.step_vars(kappa), self.grid.h[kappa], &self.robot);
                self.cache.step[kappa] = model::step_expansion(robot, &std::array::from_fn(|i| x[at + i]), h);
            }
        }
        self.cache.x.copy_from_slice(x);
        self.cache.valid = true;
    }

    /// Centre of slot `j` at stage `κ`.
    fn center(&self, kappa: usize, j: usize) -> Vector3<f64> {
        self.centers[kappa * self.layout.spheres + j]
    }

    fn beta(&self, kappa: usize) -> f64 {
        self.grid.beta[kappa - 1]
    }

    /// The stage cost `h_{κ-1} [μ_p |p_e - p_des|² + μ_o ξᵀ Q ξ]` of stage `κ = 1..k`.
    fn stage_cost(&self, y: &[f64; STAGE_OUTPUTS], kappa: usize) -> f64 {
        let h = self.grid.h[kappa - 1];
        let (p_des, _) = self.data.reference[kappa - 1];
        let xi = Vector4::new(y[3], y[4], y[5], y[6]);
        let e = Vector3::new(y[0], y[1], y[2]) - p_des;
        h * (self.settings.weights.mu_p * e.norm_squared()
            + self.mu_o * xi.dot(&(self.orientation_forms[kappa - 1] * xi)))
    }

    /// `∂φ/∂y` and `∂²φ/∂y²` (dense 10 × 10) of the stage Lagrangian `φ(y)` of stage `κ`.
    fn stage_lagrangian(
        &self,
        y: &[f64; STAGE_OUTPUTS],
        kappa: usize,
        m: &StageMultipliers<'_>,
    ) -> ([f64; STAGE_OUTPUTS], [[f64; STAGE_OUTPUTS]; STAGE_OUTPUTS]) {
        let (mut g, mut hh) = ([0.0; STAGE_OUTPUTS], [[0.0; STAGE_OUTPUTS]; STAGE_OUTPUTS]);
        if kappa >= 1 && m.sigma != 0.0 {
            let h = self.grid.h[kappa - 1];
            let (p_des, _) = self.data.reference[kappa - 1];
            let (w_p, w_o) = (
                2.0 * m.sigma * h * self.settings.weights.mu_p,
                2.0 * m.sigma * h * self.mu_o,
            );
            let form = &self.orientation_forms[kappa - 1];
            let xi = Vector4::new(y[3], y[4], y[5], y[6]);
            let qxi = form * xi;
            for i in 0..3 {
                g[i] = w_p * (y[i] - p_des[i]);
                hh[i][i] = w_p;
            }
            for i in 0..4 {
                g[3 + i] = w_o * qxi[i];
                for j in 0..4 {
                    hh[3 + i][3 + j] = w_o * form[(i, j)];
                }
            }
        }
        let wrist = Vector3::new(y[7], y[8], y[9]);
        let mut total = 0.0;
        for (j, mu) in m.sphere.iter().enumerate() {
            let e = (wrist - self.center(kappa, j)) * (2.0 * mu);
            for i in 0..3 {
                g[7 + i] += e[i];
            }
            total += 2.0 * mu;
        }
        for i in 0..3 {
            hh[7 + i][7 + i] += total;
        }
        g[9] += m.band;
        (g, hh)
    }

    /// The multipliers of stage `κ`'s outputs from the row multipliers `λ`: rows `κ` (factor 1)
    /// and `κ + 1` (factor `-β`) of every barrier row.
    fn stage_multipliers(&self, lambda: &[f64], kappa: usize, sphere: &mut [f64]) -> f64 {
        let l = &self.layout;
        let row = |r: usize| if l.band_rows { lambda[r] + lambda[r + 1] } else { 0.0 };
        for (j, mu) in sphere.iter_mut().enumerate() {
            let own = if kappa >= 1 {
                lambda[l.row_sphere(kappa, j)]
            } else {
                0.0
            };
            let next = if kappa < l.k {
                self.beta(kappa + 1) * lambda[l.row_sphere(kappa + 1, j)]
            } else {
                0.0
            };
            *mu = own - next;
        }
        let own = if kappa >= 1 { row(l.row_band(kappa)) } else { 0.0 };
        let next = if kappa < l.k && l.band_rows {
            self.beta(kappa + 1) * row(l.row_band(kappa + 1))
        } else {
            0.0
        };
        own - next
    }

    /// Objective at `x`.
    pub fn objective_at(&mut self, x: &[f64]) -> f64 {
        let (l, s) = (self.layout, &self.settings);
        let g = &self.grid;
        let mut f = self.input_cost().value(|kappa| self.u_at(x, kappa));
        for kappa in 1..=l.k {
            f += self.stage_cost(&self.stage_values(x, kappa), kappa);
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
        self.expansions_at(x);
        let l = self.layout;
        grad.fill(0.0);
        self.input_cost().add_gradient(grad, |kappa| self.u_at(x, kappa));
        let none = StageMultipliers {
            sigma: 1.0,
            sphere: &[],
            band: 0.0,
        };
        for kappa in 1..=l.k {
            let e = &self.cache.stage[kappa];
            let (gy, _) = self.stage_lagrangian(&e.v, kappa, &none);
            let (at, n) = self.stage_vars(kappa);
            for a in 0..n {
                grad[at + a] += (0..STAGE_OUTPUTS).map(|m| gy[m] * e.d1[m][a]).sum::<f64>();
            }
        }
    }

    /// Constraint values at `x`.
    pub fn constraints_at(&mut self, x: &[f64], gv: &mut [f64]) {
        let l = self.layout;
        let mut y_before = self.stage_values(x, 0);
        for kappa in 0..l.k {
            let h = self.grid.h[kappa];
            let u = self.u_at(x, kappa as isize);
            let r = l.row_dynamics(kappa);
            let q = |kappa: usize| Vector6::from_column_slice(&x[l.q(kappa)..l.q(kappa) + N]);
            let dq = q(kappa + 1) - q(kappa) - u * h;
            if l.differential() {
                let at = self.step_vars(kappa);
                let o = model::step_outputs(&self.robot, &std::array::from_fn(|i| x[at + i]), h);
                let (now, next) = (l.x(kappa), l.x(kappa + 1));
                for i in 0..3 {
                    gv[r + i] = x[next + i] - x[now + i] - o[i];
                }
                for i in 3..7 {
                    gv[r + i] = x[next + i] - o[i];
                }
                gv[r + 7..r + 13].copy_from_slice(dq.as_slice());
            } else {
                gv[r..r + N].copy_from_slice(dq.as_slice());
            }
            input_rows(&l, &self.grid, kappa, |kappa| self.u_at(x, kappa), gv);
        }
        for kappa in 1..=l.k {
            let beta = self.beta(kappa);
            let y = self.stage_values(x, kappa);
            let (p, before) = (
                Vector3::new(y[7], y[8], y[9]),
                Vector3::new(y_before[7], y_before[8], y_before[9]),
            );
            let slack = if l.has_slacks() { x[l.slack(kappa)] } else { 0.0 };
            for j in 0..l.spheres {
                let h = (p - self.center(kappa, j)).norm_squared() - self.radii2[j];
                let h_before = (before - self.center(kappa - 1, j)).norm_squared() - self.radii2[j];
                gv[l.row_sphere(kappa, j)] = h - beta * h_before + slack;
            }
            if l.band_rows {
                let (b, z) = (x[l.band_slack(kappa)], p.z - beta * before.z);
                gv[l.row_band(kappa)] = z + b;
                gv[l.row_band(kappa) + 1] = z - b;
            }
            y_before = y;
        }
    }

    /// Emits the constraint Jacobian at `x` into `sink`, always in the same order.
    pub(crate) fn jacobian_into(&mut self, x: &[f64], sink: &mut Sink<'_>) {
        self.expansions_at(x);
        let l = self.layout;
        for kappa in 0..l.k {
            let h = self.grid.h[kappa];
            let r = l.row_dynamics(kappa);
            let qr = if l.differential() { r + 7 } else { r };
            for i in 0..N {
                sink.add(qr + i, l.q(kappa + 1) + i, 1.0);
                sink.add(qr + i, l.q(kappa) + i, -1.0);
                sink.add(qr + i, l.u(kappa) + i, -h);
            }
            if l.differential() {
                let (e, at) = (&self.cache.step[kappa], self.step_vars(kappa));
                for m in 0..STEP_OUTPUTS {
                    sink.add(r + m, l.x(kappa + 1) + m, 1.0);
                    if m < 3 {
                        sink.add(r + m, l.x(kappa) + m, -1.0);
                    }
                    for a in 0..STEP_INPUTS {
                        sink.add(r + m, at + a, -e.d1[m][a]);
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
                    let e = &self.cache.stage[stage];
                    let wrist = Vector3::new(e.v[7], e.v[8], e.v[9]);
                    let d = (wrist - self.center(stage, j)) * (2.0 * factor);
                    let (at, n) = self.stage_vars(stage);
                    for a in 0..n {
                        sink.add(r, at + a, (0..3).map(|i| d[i] * e.d1[7 + i][a]).sum());
                    }
                }
                sink.add(r, l.slack(kappa), 1.0);
            }
            if l.band_rows {
                for (row, sign) in [(l.row_band(kappa), 1.0), (l.row_band(kappa) + 1, -1.0)] {
                    for (stage, factor) in [(kappa, 1.0), (kappa - 1, -beta)] {
                        let e = &self.cache.stage[stage];
                        let (at, n) = self.stage_vars(stage);
                        for a in 0..n {
                            sink.add(row, at + a, factor * e.d1[9][a]);
                        }
                    }
                    sink.add(row, l.band_slack(kappa), sign);
                }
            }
        }
    }

    /// Emits `σ ∇²f + Σ λ_r ∇²g_r` at `x` (lower triangle) into `sink`, always in the same order.
    pub(crate) fn hessian_into(&mut self, x: &[f64], sigma: f64, lambda: &[f64], sink: &mut Sink<'_>) {
        self.expansions_at(x);
        let l = self.layout;
        self.input_cost().hessian_into(sigma, sink);
        let mut sphere = [0.0; 64];
        for kappa in 0..=l.k {
            let band = self.stage_multipliers(lambda, kappa, &mut sphere[..l.spheres]);
            let m = StageMultipliers {
                sigma,
                sphere: &sphere[..l.spheres],
                band,
            };
            let e = &self.cache.stage[kappa];
            let (gy, hy) = self.stage_lagrangian(&e.v, kappa, &m);
            let (at, n) = self.stage_vars(kappa);
            for a in 0..n {
                for b in 0..=a {
                    let mut v = 0.0;
                    for (mi, row) in hy.iter().enumerate() {
                        v += gy[mi] * e.d2[mi][a][b];
                        for (ni, phi) in row.iter().enumerate() {
                            if *phi != 0.0 {
                                v += e.d1[mi][a] * phi * e.d1[ni][b];
                            }
                        }
                    }
                    sink.add_sym(at + a, at + b, v);
                }
            }
        }
        if l.differential() {
            for kappa in 0..l.k {
                let (e, at, r) = (&self.cache.step[kappa], self.step_vars(kappa), l.row_dynamics(kappa));
                for a in 0..STEP_INPUTS {
                    for b in 0..=a {
                        let v: f64 = (0..STEP_OUTPUTS).map(|m| -lambda[r + m] * e.d2[m][a][b]).sum();
                        sink.add_sym(at + a, at + b, v);
                    }
                }
            }
        }
    }
}

/// An expansion in `n < STAGE_VARS` variables, padded with zeros.
fn pad<const M: usize>(e: &Expansion<M, STAGE_OUTPUTS>, n: usize) -> Expansion<STAGE_VARS, STAGE_OUTPUTS> {
    let mut out = Expansion::zero();
    for m in 0..STAGE_OUTPUTS {
        out.v[m] = e.v[m];
        for a in 0..n {
            out.d1[m][a] = e.d1[m][a];
            for b in 0..n {
                out.d2[m][a][b] = e.d2[m][a][b];
            }
        }
    }
    out
}

impl FullProblem {
    fn input_cost(&self) -> InputCost<'_> {
        InputCost {
            layout: &self.layout,
            grid: &self.grid,
            settings: &self.settings,
        }
    }

    /// The factor IPOPT's objective carries, the decomposed OCP's ([`crate::Problem::cost_scale`]).
    pub fn cost_scale(&self) -> f64 {
        crate::derivatives::cost_scale(&self.settings)
    }
}

crate::derivatives::impl_nlp!(FullProblem);
