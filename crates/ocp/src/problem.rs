//! The discretised OCP (10) of the arm: variables, constraints, bounds and the data of one solve.
//!
//! Multiple shooting over `k` intervals of length `dt`, stages `κ = 0..k` at `τ_κ = t_0 + κ dt`.
//!
//! **Variables**, stage by stage (`x_κ` the state, `u_κ` the input, held over interval `κ`):
//! `[x_0, u_0, x_1, u_1, …, x_{k-1}, u_{k-1}, x_k, s_1, …, s_k, b_1, …, b_k]`.
//! * [`Formulation::Differential`] (10d): `x = [p, q_m]` (6);
//! * [`Formulation::Direct`]: `x = q_m` (3), and `p = p_w^ζ(q_m)` by forward kinematics;
//! * `s_κ ≥ 0`: one slack per stage shared by that stage's sphere constraints (exact L1 penalty);
//!   present only when the problem has sphere slots;
//! * `b_κ ≥ 0`: one slack per stage for the two height band rows (exact L1 penalty), present
//!   when the problem has the band.
//!
//! `x_0` is fixed by its bounds to the measured state. `u` is bounded by (10a), `q_m` by (10e);
//! `q_3` also stays `elbow_margin` inside the elbow branch it starts in.
//!
//! **Constraints**, in this row order:
//! 1. dynamics, interval `κ = 0..k-1`: `q_{κ+1} - q_κ - dt u_κ = 0` and, for (10d),
//!    `p_{κ+1} - p_κ - dt/6 [J(q_κ) + 4 J(q_κ + dt/2 u_κ) + J(q_κ + dt u_κ)] u_κ = 0`. That is one RK4
//!    step: `q̇_m = u` is constant on the interval, so `q` is integrated exactly, the two middle
//!    RK4 stages coincide, and the `p` update is Simpson's rule on `J_trans(q(τ)) u`;
//! 2. acceleration (10e), `κ = 0..k-1`: `|(u_κ - u_{κ-1}) / dt| ≤ q̈_max`, with `u_{-1}` the input
//!    applied before the horizon;
//! 3. jerk (10e): `|(u_κ - 2u_{κ-1} + u_{κ-2}) / dt²| ≤ q⃛_max`, with `u_{-1}, u_{-2}` likewise;
//! 4. spheres (10f), `κ = 1..k`, slot `j`, in discrete-time barrier form:
//!    `h_κj - (1 - γ) h_{κ-1,j} + s_κ ≥ 0` with `h_κj = |p_κ - c_j(τ_κ)|² - R_j²`, the widened
//!    radius `R_j = r_j + d_f + sqrt(a_e² + d_e²)` and the centre predicted from its velocity.
//!    With `γ = 1` this is the paper's `h_κ ≥ 0`; with `γ < 1` the distance may shrink only
//!    geometrically, which keeps `h > 0` for all time (not only over the horizon) whenever the
//!    constraint is feasible. An empty slot has both bounds infinite;
//! 5. height band (10g), `κ = 1..k`, in the same barrier form as the spheres, two rows:
//!    `(z_κ - z_min) - β (z_{κ-1} - z_min) + b_κ ≥ 0` and `(z_max - z_κ) - β (z_max - z_{κ-1}) + b_κ ≥ 0`
//!    (with `z` the state `p_z` in (10d), forward kinematics in the direct form), so the wrist
//!    approaches an edge of the band only geometrically, which the grid's nodes cannot skip over,
//!    and a wrist outside the band is brought back at the same rate. Soft like the spheres,
//!    with its own slack (a sphere's, in m², would give the band room whenever a sphere is soft): a hard band can make the OCP infeasible (the wrist cannot always brake
//!    its vertical speed within the horizon once a detour has pushed it to the edge), and an
//!    infeasible OCP stops the arm, which leaves the band anyway.
//!
//! **Cost** (10b)–(10c), the integral by the rectangle rule:
//! `Σ_{κ<k} dt [μ_u |u_κ|² + μ_q̈ |(u_κ - u_{κ-1})/dt|²] + Σ_{κ=1..k} dt μ_p |p_des(τ_κ) - p_κ|² + ρ Σ s_κ`.
//! The second term is the acceleration: the paper's (10c) prints `q̇` there, but labels the
//! weight `μ_q̈` and calls it the "rate change"; we take it from the discrete difference of `u`,
//! including the previously applied input, so that the first move of every solve is smooth too.

use crate::cycle::Wrist;
use crate::error::{Error, Result};
use crate::horizon::HorizonOcp;
use crate::ipopt::{INFINITY, Point};
use crate::reference::Reference;
use crate::settings::{Formulation, OcpSettings};
use nalgebra::{SVector, Vector3, Vector6};
use nmpc_kinematics::{ARM_JOINTS, JointLimits, Robot, WristPointDerivatives, join, split};

const M: usize = ARM_JOINTS;

/// A spherical obstacle: centre at time `time`, constant velocity, radius (not yet widened).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre at `time`, m, in `{w}`.
    pub center: Vector3<f64>,
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Radius `r_i`, m.
    pub radius: f64,
    /// Time at which `center` is valid, s.
    pub time: f64,
}

impl Sphere {
    /// Checks that the sphere is finite with a non-negative radius; `index` names it.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::InvalidObstacle`].
    pub fn check(&self, index: usize) -> Result<()> {
        let finite = self.center.iter().chain(self.velocity.iter()).all(|x| x.is_finite()) && self.time.is_finite();
        if !finite {
            return Err(Error::NotFinite { what: "obstacle" });
        }
        if !(self.radius.is_finite() && self.radius >= 0.0) {
            return Err(Error::InvalidObstacle {
                index,
                radius: self.radius,
            });
        }
        let parts = [
            ("obstacle centre coordinate (m)", self.center.amax()),
            ("obstacle speed component (m/s)", self.velocity.amax()),
            ("obstacle radius (m)", self.radius),
        ];
        match parts.into_iter().find(|(_, v)| *v > MAX_GEOMETRY) {
            Some((what, value)) => Err(Error::OutOfRange {
                what,
                value,
                limit: MAX_GEOMETRY,
            }),
            None => Ok(()),
        }
    }

    /// The centre predicted at time `t` from the constant velocity.
    pub fn center_at(&self, t: f64) -> Vector3<f64> {
        self.center + self.velocity * (t - self.time)
    }
}

/// The largest magnitude of a finite geometric input, m (and m/s for an obstacle's speed): a
/// height band edge, an obstacle's centre coordinate or radius. Far beyond any robot cell, it
/// keeps the OCP's rows and bounds in a range IPOPT can take. A band from 3.5e154 m to 2.6e182 m
/// (found by the C ABI's fuzzer) crashed IPOPT 3.11.9 in `TNLPAdapter::FinalizeSolution`. A band
/// side that is not there is ±∞, not a large number.
pub const MAX_GEOMETRY: f64 = 1e3;

/// Index arithmetic of variables and constraint rows (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layout {
    pub k: usize,
    /// Joints the OCP moves: inputs per interval and rows per acceleration and jerk block (3 for
    /// the decomposed OCP, 6 for the full system of [`crate::full`]).
    pub m: usize,
    /// State size: 6 for (10d), 3 for direct.
    pub nx: usize,
    /// Offset of `q_m` inside a state (0: the direct formulation, whose state is `q_m` only).
    pub q_in_x: usize,
    /// Sphere slots per stage.
    pub spheres: usize,
    /// Whether band rows exist (two per stage: lower and upper).
    pub band_rows: bool,
}

impl Layout {
    fn new(s: &OcpSettings) -> Self {
        let (nx, q_in_x) = match s.formulation {
            Formulation::Differential => (2 * M, M),
            Formulation::Direct => (M, 0),
        };
        Self {
            k: s.intervals + s.tail_intervals,
            m: M,
            nx,
            q_in_x,
            spheres: s.max_spheres,
            band_rows: s.height_band,
        }
    }

    pub fn differential(&self) -> bool {
        self.q_in_x > 0
    }
    /// First variable of stage `κ`'s state.
    pub fn x(&self, kappa: usize) -> usize {
        kappa * (self.nx + self.m)
    }
    /// First variable of `q_m` at stage `κ`.
    pub fn q(&self, kappa: usize) -> usize {
        self.x(kappa) + self.q_in_x
    }
    /// First variable of `p` at stage `κ` ((10d) only).
    pub fn p(&self, kappa: usize) -> usize {
        self.x(kappa)
    }
    /// First variable of `u_κ`, `κ < k`.
    pub fn u(&self, kappa: usize) -> usize {
        self.x(kappa) + self.nx
    }
    /// Whether the problem has sphere slacks (and sphere rows).
    pub fn has_slacks(&self) -> bool {
        self.spheres > 0
    }
    /// The slack of stage `κ = 1..k`.
    pub fn slack(&self, kappa: usize) -> usize {
        self.x(self.k) + self.nx + kappa - 1
    }
    /// The band slack of stage `κ = 1..k` (after the sphere slacks).
    pub fn band_slack(&self, kappa: usize) -> usize {
        self.x(self.k) + self.nx + if self.has_slacks() { self.k } else { 0 } + kappa - 1
    }
    /// The largest sphere slack (m²) or band slack (m) in `x`; 0 without slacks.
    pub fn max_slack(&self, x: &[f64]) -> f64 {
        (1..=self.k)
            .flat_map(|kappa| {
                let sphere = self.has_slacks().then(|| x[self.slack(kappa)]);
                let band = self.band_rows.then(|| x[self.band_slack(kappa)]);
                sphere.into_iter().chain(band)
            })
            .fold(0.0, f64::max)
    }
    pub fn variables(&self) -> usize {
        self.x(self.k) + self.nx + if self.has_slacks() { self.k } else { 0 } + if self.band_rows { self.k } else { 0 }
    }
    pub fn row_dynamics(&self, kappa: usize) -> usize {
        kappa * self.nx
    }
    pub fn row_acceleration(&self, kappa: usize) -> usize {
        self.k * self.nx + kappa * self.m
    }
    pub fn row_jerk(&self, kappa: usize) -> usize {
        self.k * (self.nx + self.m) + kappa * self.m
    }
    /// Row of sphere slot `j` at stage `κ = 1..k`.
    pub fn row_sphere(&self, kappa: usize, j: usize) -> usize {
        self.k * (self.nx + 2 * self.m) + (kappa - 1) * self.spheres + j
    }
    /// Lower band row of stage `κ = 1..k`; the upper one follows it.
    pub fn row_band(&self, kappa: usize) -> usize {
        self.k * (self.nx + 2 * self.m + self.spheres) + 2 * (kappa - 1)
    }
    pub fn constraints(&self) -> usize {
        self.k * (self.nx + 2 * self.m + self.spheres) + if self.band_rows { 2 * self.k } else { 0 }
    }
}

/// The time grid of the horizon and the coefficients of every discrete difference on it.
///
/// `intervals` fine intervals of `dt`, then `tail_intervals` coarse ones of `tail_dt`, so that
/// the prediction can reach past the braking time of the arm without the cost of a fine grid
/// all the way (module docs). On a uniform grid every coefficient reduces to the paper's
/// `1/dt`, `1/dt²`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Grid {
    /// Interval lengths `h_κ`, `κ = 0..k`.
    pub h: Vec<f64>,
    /// Stage offsets `τ_κ - τ_0`, `κ = 0..=k`.
    pub tau: Vec<f64>,
    /// Acceleration row `κ`: `a_κ = (u_κ - u_{κ-1}) / c_κ`, `c_κ = (h_κ + h_{κ-1}) / 2`; this is
    /// `1 / c_κ`.
    pub acc: Vec<f64>,
    /// Jerk row `κ`: `(a_κ - a_{κ-1}) / e_κ`, `e_κ = (c_κ + c_{κ-1}) / 2`, as coefficients of
    /// `[u_κ, u_{κ-1}, u_{κ-2}]`.
    pub jerk: Vec<[f64; 3]>,
    /// Cost weight of `|u_κ - u_{κ-1}|²` per `μ_q̈`: `h_κ a_κ²` gives `h_κ / c_κ²`.
    pub acc_weight: Vec<f64>,
    /// Barrier factor of sphere row `κ = 1..k` (index `κ - 1`): `(1 - γ)^(h_{κ-1} / dt)`.
    pub beta: Vec<f64>,
}

impl Grid {
    pub(crate) fn new(s: &OcpSettings) -> Self {
        let k = s.intervals + s.tail_intervals;
        let h: Vec<f64> = (0..k)
            .map(|kappa| if kappa < s.intervals { s.dt } else { s.tail_dt })
            .collect();
        // Before the horizon the robot ran on the fine grid.
        let h_at = |kappa: isize| if kappa < 0 { s.dt } else { h[kappa as usize] };
        let c_at = |kappa: isize| 0.5 * (h_at(kappa) + h_at(kappa - 1));
        let mut tau = vec![0.0; k + 1];
        for kappa in 0..k {
            tau[kappa + 1] = tau[kappa] + h[kappa];
        }
        let acc = (0..k as isize).map(|kappa| 1.0 / c_at(kappa)).collect();
        let jerk = (0..k as isize)
            .map(|kappa| {
                let (c0, c1) = (c_at(kappa), c_at(kappa - 1));
                let e = 0.5 * (c0 + c1);
                [1.0 / (c0 * e), -(1.0 / c0 + 1.0 / c1) / e, 1.0 / (c1 * e)]
            })
            .collect();
        let acc_weight = (0..k as isize).map(|kappa| h_at(kappa) / c_at(kappa).powi(2)).collect();
        let beta = h.iter().map(|hk| (1.0 - s.sphere_decay).powf(hk / s.dt)).collect();
        Self {
            h,
            tau,
            acc,
            jerk,
            acc_weight,
            beta,
        }
    }
}

/// The data of one solve, overwritten in place between solves (sized at construction).
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Time `τ_0` of stage 0, s.
    pub t0: f64,
    /// Measured arm joints `q_m(τ_0)`, rad.
    pub q0: Vector3<f64>,
    /// Inputs applied before the horizon: `[u_{-1}, u_{-2}]`, rad/s.
    pub u_prev: [Vector3<f64>; 2],
    /// Desired wrist point at stages `1..=k` (index `κ - 1`), m.
    pub reference: Vec<Vector3<f64>>,
    /// Obstacle slots (`None`: empty).
    pub spheres: Vec<Option<Sphere>>,
    /// Height band `[z_min, z_max]` of the wrist point, m (±∞ for none).
    pub band: (f64, f64),
    /// `u_0` fixed by its bounds ([`Problem::fix_first_input`]), or free (`None`).
    pub first_input: Option<Vector3<f64>>,
}

/// The OCP of one controller: settings, robot, layout, the current [`Instance`] and caches.
#[derive(Debug, Clone)]
pub struct Problem {
    pub(crate) robot: Robot,
    pub(crate) settings: OcpSettings,
    pub(crate) layout: Layout,
    pub(crate) grid: Grid,
    /// Widening of every sphere radius, `d_f + sqrt(a_e² + d_e²)`.
    pub(crate) widening: f64,
    pub(crate) data: Instance,
    /// Predicted sphere centres per stage `κ = 0..k` and slot (index `κ * slots + j`), and
    /// squared widened radii per slot; refreshed by [`Problem::set_instance`].
    pub(crate) centers: Vec<Vector3<f64>>,
    pub(crate) radii2: Vec<f64>,
    pub(crate) cache: crate::derivatives::Cache,
    pub(crate) jacobian_slots: Vec<usize>,
    pub(crate) jacobian_pattern: Vec<(usize, usize)>,
    pub(crate) hessian_slots: Vec<usize>,
    pub(crate) hessian_pattern: Vec<(usize, usize)>,
}

impl Problem {
    /// Builds the problem for `robot` with validated `settings`; all buffers and sparsity
    /// structures are sized here, once.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`].
    pub fn new(robot: Robot, settings: OcpSettings) -> Result<Self> {
        settings.validate()?;
        let layout = Layout::new(&settings);
        let grid = Grid::new(&settings);
        let k = layout.k;
        let widening = robot.wrist_reach();
        let mut p = Self {
            robot,
            settings,
            layout,
            grid,
            widening,
            data: Instance {
                t0: 0.0,
                q0: Vector3::zeros(),
                u_prev: [Vector3::zeros(); 2],
                reference: vec![Vector3::zeros(); k],
                spheres: vec![None; settings.max_spheres],
                band: (f64::NEG_INFINITY, f64::INFINITY),
                first_input: None,
            },
            centers: vec![Vector3::zeros(); (k + 1) * settings.max_spheres],
            radii2: vec![0.0; settings.max_spheres],
            cache: crate::derivatives::Cache::new(&layout),
            jacobian_slots: Vec::new(),
            jacobian_pattern: Vec::new(),
            hessian_slots: Vec::new(),
            hessian_pattern: Vec::new(),
        };
        p.build_patterns();
        Ok(p)
    }

    /// The settings.
    pub fn settings(&self) -> &OcpSettings {
        &self.settings
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The current data.
    pub fn instance(&self) -> &Instance {
        &self.data
    }

    /// Stage times relative to `τ_0`, `κ = 0..=k` (fine grid, then the coarse tail), s.
    pub fn stage_times(&self) -> &[f64] {
        &self.grid.tau
    }

    /// Number of intervals `k` of the whole horizon (fine and tail).
    pub fn intervals(&self) -> usize {
        self.layout.k
    }

    /// Number of variables.
    pub fn variables(&self) -> usize {
        self.layout.variables()
    }

    /// Number of constraint rows.
    pub fn constraint_rows(&self) -> usize {
        self.layout.constraints()
    }

    /// Replaces the data of the next solve. `reference` must hold `k` points.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for NaN/inf anywhere, [`Error::TooManyObstacles`],
    /// [`Error::InvalidObstacle`] for a negative radius.
    pub fn set_instance(
        &mut self,
        t0: f64,
        q0: &Vector3<f64>,
        u_prev: &[Vector3<f64>; 2],
        reference: &[Vector3<f64>],
        spheres: &[Sphere],
        band: (f64, f64),
    ) -> Result<()> {
        let reference_ok = reference.len() == self.layout.k && reference.iter().all(|p| finite(p.as_slice()));
        check_instance(t0, q0, u_prev, reference_ok, band, (spheres, self.layout.spheres))?;
        let d = &mut self.data;
        d.t0 = t0;
        d.q0 = *q0;
        d.u_prev = *u_prev;
        d.reference.copy_from_slice(reference);
        for (j, slot) in d.spheres.iter_mut().enumerate() {
            *slot = spheres.get(j).copied();
        }
        d.band = band;
        d.first_input = None;
        predict_spheres(
            &self.data.spheres,
            self.widening,
            &self.grid,
            t0,
            &mut self.centers,
            &mut self.radii2,
        );
        self.cache.invalidate();
        Ok(())
    }

    /// Fixes the first input `u_0` (clamped into the velocity bounds) until the next
    /// [`Problem::set_instance`]. The controller fixes it to the input that continues the
    /// executed command with continuous velocity and acceleration (its B-spline relations,
    /// `crate::nmpc`): a free `u_0` lets every new solution start with a jump in acceleration of
    /// up to `q⃛_max dt`, which at the robot cycle is a jerk of `q⃛_max dt / h`, 2.5 times the
    /// limit, that the limit envelope must then cut.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn fix_first_input(&mut self, u0: &Vector3<f64>) -> Result<()> {
        if !u0.iter().all(|v| v.is_finite()) {
            return Err(Error::NotFinite { what: "first input" });
        }
        let v = self.robot.limits().velocity;
        self.data.first_input = Some(Vector3::from_fn(|i, _| u0[i].clamp(-v[i], v[i])));
        Ok(())
    }

    /// Variable and constraint bounds of the current instance.
    pub(crate) fn fill_bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]) {
        let l = &self.layout;
        let d = &self.data;
        let (v, a) = stage_zero_rates(self.settings.dt, d.first_input.as_ref(), &d.u_prev);
        let elbow = elbow_interval(&self.robot, self.settings.elbow_margin, d.q0[2], v[2], a[2]);
        let bounds = Bounds {
            q0: d.q0.as_slice(),
            first_input: d.first_input.as_ref().map(|u| u.as_slice()),
            elbow,
            band: d.band,
        };
        bounds.fill(
            l,
            &self.grid,
            self.robot.limits(),
            |j| d.spheres[j].is_some(),
            [x_l, x_u, g_l, g_u],
        );
        if l.differential() {
            let p0 = self.robot.wrist_point(&d.q0);
            for i in 0..M {
                x_l[l.p(0) + i] = p0[i];
                x_u[l.p(0) + i] = p0[i];
            }
        }
    }

    /// Records the sparsity patterns by running the evaluation code in recording mode, so the
    /// structure and the values can never disagree; repeated entries share a slot.
    fn build_patterns(&mut self) {
        let x = vec![0.1; self.layout.variables()];
        let lambda = vec![1.0; self.layout.constraints()];
        for hessian in [false, true] {
            let mut recorded = Vec::new();
            let mut sink = crate::derivatives::Sink::Record(&mut recorded);
            if hessian {
                self.hessian_into(&x, 1.0, &lambda, &mut sink);
            } else {
                self.jacobian_into(&x, &mut sink);
            }
            let (pattern, slots) = pattern_of(&recorded);
            if hessian {
                self.hessian_pattern = pattern;
                self.hessian_slots = slots;
            } else {
                self.jacobian_pattern = pattern;
                self.jacobian_slots = slots;
            }
        }
    }

    /// The stage wrist-point derivatives needed at `x` (recomputed only when `x` changed).
    pub(crate) fn derivatives_at(&mut self, x: &[f64]) {
        if self.cache.is_valid_for(x) {
            return;
        }
        let l = self.layout;
        let q = |kappa: usize| Vector3::new(x[l.q(kappa)], x[l.q(kappa) + 1], x[l.q(kappa) + 2]);
        if l.differential() {
            for kappa in 0..l.k {
                let u = Vector3::new(x[l.u(kappa)], x[l.u(kappa) + 1], x[l.u(kappa) + 2]);
                for (s, c) in crate::derivatives::RK_NODES.iter().enumerate() {
                    self.cache.rk[kappa][s] = self
                        .robot
                        .wrist_point_derivatives(&(q(kappa) + u * (c * self.grid.h[kappa])));
                }
            }
        } else {
            for kappa in 0..=l.k {
                self.cache.fk[kappa] = self.robot.wrist_point_derivatives(&q(kappa));
            }
        }
        self.cache.remember(x);
    }
}

impl Problem {
    /// Shifts a primal-dual point by `shift` fine stages (the receding horizon moved by
    /// `shift dt`): stage `κ` takes the old point at time `τ_κ + shift dt`, states linearly
    /// interpolated between the old stages (exact on the fine grid, where the times coincide),
    /// inputs and row multipliers from the old interval that contains that time, slacks and bound
    /// multipliers from the nearest old stage. Past the end of the old horizon the last input is
    /// continued and integrated, so that the tail of the guess satisfies the dynamics instead of
    /// standing still.
    pub fn shift_point(&self, src: &Point, dst: &mut Point, shift: usize) {
        let (l, g) = (&self.layout, &self.grid);
        let lim = self.robot.limits();
        shift_point_on(l, g, self.settings.dt, src, dst, shift, |x, kappa| {
            let q_prev = Vector3::new(x[l.q(kappa - 1)], x[l.q(kappa - 1) + 1], x[l.q(kappa - 1) + 2]);
            let u = Vector3::new(x[l.u(kappa - 1)], x[l.u(kappa - 1) + 1], x[l.u(kappa - 1) + 2]);
            let q = Vector3::from_fn(|i, _| {
                (q_prev[i] + g.h[kappa - 1] * u[i]).clamp(lim.position_min[i], lim.position_max[i])
            });
            self.write_guess(x, kappa, &q, None);
        });
    }

    /// Writes the cold initial guess into `point`: the reference's arm joints from `t` on,
    /// shifted to start at `q0` and kept inside the joint bounds, the inputs from their
    /// differences inside the velocity limits, and zero multipliers.
    pub fn cold_guess(&self, reference: &Reference, t: f64, q0: &Vector3<f64>, point: &mut Point) {
        let k = self.intervals();
        let lim = self.robot().limits();
        let (r0, _) = split(&reference.position(t));
        let tau = self.stage_times();
        point.z_l.fill(0.0);
        point.z_u.fill(0.0);
        point.lambda.fill(0.0);
        let q_at = |kappa: usize| {
            let (r, _) = split(&reference.position(t + tau[kappa]));
            Vector3::from_fn(|i, _| (q0[i] + r[i] - r0[i]).clamp(lim.position_min[i], lim.position_max[i]))
        };
        for kappa in 1..=k {
            let (a, b) = (q_at(kappa - 1), q_at(kappa));
            let h = tau[kappa] - tau[kappa - 1];
            let u = Vector3::from_fn(|i, _| ((b[i] - a[i]) / h).clamp(-lim.velocity[i], lim.velocity[i]));
            self.write_guess(&mut point.x, kappa - 1, &a, Some(&u));
        }
        self.write_guess(&mut point.x, k, &q_at(k), None);
    }

    /// Writes a primal guess for stage `κ`: `q_m`, the wrist point by forward kinematics (10d),
    /// the input (stages `< k`) and a zero slack.
    pub fn write_guess(&self, x: &mut [f64], kappa: usize, q: &Vector3<f64>, u: Option<&Vector3<f64>>) {
        let l = &self.layout;
        x[l.q(kappa)..l.q(kappa) + M].copy_from_slice(q.as_slice());
        if l.differential() {
            x[l.p(kappa)..l.p(kappa) + M].copy_from_slice(self.robot.wrist_point(q).as_slice());
        }
        if let (Some(u), true) = (u, kappa < l.k) {
            x[l.u(kappa)..l.u(kappa) + M].copy_from_slice(u.as_slice());
        }
        if kappa >= 1 && l.has_slacks() {
            x[l.slack(kappa)] = 0.0;
        }
        if kappa >= 1 && l.band_rows {
            x[l.band_slack(kappa)] = 0.0;
        }
    }
}

/// An all-zero derivative record, the initial content of the caches.
pub(crate) fn zero_derivatives() -> WristPointDerivatives {
    WristPointDerivatives {
        p: Vector3::zeros(),
        d1: [Vector3::zeros(); 3],
        d2: [[Vector3::zeros(); 3]; 3],
        d3: [[[Vector3::zeros(); 3]; 3]; 3],
    }
}

/// The body of [`Problem::shift_point`] for any [`Layout`]: `continue_tail(x, κ)` writes the guess
/// of a stage `κ` past the end of the old horizon from stage `κ - 1` (already written).
pub(crate) fn shift_point_on(
    l: &Layout,
    g: &Grid,
    dt: f64,
    src: &Point,
    dst: &mut Point,
    shift: usize,
    mut continue_tail: impl FnMut(&mut [f64], usize),
) {
    let k = l.k;
    let offset = shift as f64 * dt;
    let end = g.tau[k];
    // The old interval `i` that contains time `t` (clamped to the old horizon) and the
    // fraction of it before `t`.
    let locate = |t: f64| -> (usize, f64) {
        if t >= end - 1e-12 {
            return (k - 1, 1.0);
        }
        let i = g
            .tau
            .partition_point(|&tau| tau <= t + 1e-12)
            .saturating_sub(1)
            .min(k - 1);
        (i, ((t - g.tau[i]) / g.h[i]).clamp(0.0, 1.0))
    };
    let nearest = |(i, frac): (usize, f64)| if frac > 0.5 { i + 1 } else { i };
    // The old intervals whose midpoints enclose time `t`, and the weight of the second: the
    // inputs of the fine grid are taken unchanged (a new fine interval is an old one), and those
    // taken from the coarse tail change smoothly instead of in steps of a tail interval, which
    // the fine grid's jerk rows read as a jerk of the step over `dt²`.
    let velocity_at = |t: f64| -> (usize, usize, f64) {
        let mid = |i: usize| g.tau[i] + 0.5 * g.h[i];
        if t <= mid(0) {
            return (0, 0, 0.0);
        }
        if t >= mid(k - 1) {
            return (k - 1, k - 1, 0.0);
        }
        let i = (0..k - 1).rev().find(|&i| mid(i) <= t + 1e-12).unwrap_or(0);
        let w = ((t - mid(i)) / (mid(i + 1) - mid(i))).clamp(0.0, 1.0);
        if w < 1e-9 { (i, i, 0.0) } else { (i, i + 1, w) }
    };
    for (d, s, interpolate) in [
        (&mut dst.x, &src.x, true),
        (&mut dst.z_l, &src.z_l, false),
        (&mut dst.z_u, &src.z_u, false),
    ] {
        for kappa in 0..=k {
            let (i, frac) = locate(g.tau[kappa] + offset);
            let to = l.x(kappa);
            if interpolate && frac > 1e-9 && frac < 1.0 - 1e-9 {
                let (a, b) = (l.x(i), l.x(i + 1));
                for m in 0..l.nx {
                    d[to + m] = s[a + m] * (1.0 - frac) + s[b + m] * frac;
                }
            } else {
                let from = l.x(nearest((i, frac)));
                d[to..to + l.nx].copy_from_slice(&s[from..from + l.nx]);
            }
            if kappa < k {
                let to = l.u(kappa);
                if interpolate {
                    // The old velocity, piecewise linear through its intervals' midpoints, at
                    // the new interval's midpoint.
                    let (a, b, w) = velocity_at(g.tau[kappa] + 0.5 * g.h[kappa] + offset);
                    for m in 0..l.m {
                        d[to + m] = s[l.u(a) + m] * (1.0 - w) + s[l.u(b) + m] * w;
                    }
                } else {
                    let from = l.u(i);
                    d[to..to + l.m].copy_from_slice(&s[from..from + l.m]);
                }
            }
            if kappa >= 1 && l.has_slacks() {
                d[l.slack(kappa)] = s[l.slack(nearest((i, frac)).max(1))];
            }
            if kappa >= 1 && l.band_rows {
                d[l.band_slack(kappa)] = s[l.band_slack(nearest((i, frac)).max(1))];
            }
        }
    }
    // From the first input taken from the coarse tail (or past its end) on, the states are
    // integrated from the inputs, so that the guess satisfies the dynamics there.
    let coarse = |i: usize| (g.h[i] - dt).abs() > 1e-12 * dt;
    let first = (0..k).find(|&kappa| {
        let t = g.tau[kappa] + 0.5 * g.h[kappa] + offset;
        t > end || coarse(locate(t).0)
    });
    for kappa in first.map_or(k + 1, |f| f + 1)..=k {
        let inside = g.tau[kappa] + offset <= end + 1e-12;
        let slacks = (
            l.has_slacks().then(|| dst.x[l.slack(kappa)]),
            l.band_rows.then(|| dst.x[l.band_slack(kappa)]),
        );
        continue_tail(&mut dst.x, kappa);
        if inside {
            if let Some(v) = slacks.0 {
                dst.x[l.slack(kappa)] = v;
            }
            if let Some(v) = slacks.1 {
                dst.x[l.band_slack(kappa)] = v;
            }
        }
    }
    let (d, s) = (&mut dst.lambda, &src.lambda);
    for kappa in 0..k {
        let (i, _) = locate(g.tau[kappa] + offset);
        for (row, n) in [
            (Layout::row_dynamics as fn(&Layout, usize) -> usize, l.nx),
            (Layout::row_acceleration, l.m),
            (Layout::row_jerk, l.m),
        ] {
            let (to, from) = (row(l, kappa), row(l, i));
            d[to..to + n].copy_from_slice(&s[from..from + n]);
        }
    }
    for kappa in 1..=k {
        let from = nearest(locate(g.tau[kappa] + offset)).max(1);
        for j in 0..l.spheres {
            d[l.row_sphere(kappa, j)] = s[l.row_sphere(from, j)];
        }
        if l.band_rows {
            let (to, from) = (l.row_band(kappa), l.row_band(from));
            d[to..to + 2].copy_from_slice(&s[from..from + 2]);
        }
    }
}

/// The interval joint 3 (the elbow) is kept in: `margin` inside the elbow branch it starts in at
/// `q3`, widened to the braking distance from its current speed `v` and acceleration `a`
/// ([`Problem::fill_bounds`]).
pub(crate) fn elbow_interval(robot: &Robot, margin: f64, q3: f64, v: f64, a: f64) -> (f64, f64) {
    // The elbow stays in the branch it starts in (a margin away from the stretched or
    // folded arm, where J_trans is singular): a detour must not flip it, which would leave the
    // wrist joints a different, possibly unreachable, orientation to make up.
    // The bound never asks for more than the joint can brake: where it is moving towards it
    // faster than that, the bound gives way to the braking distance (x 1.25), or the OCP
    // would be infeasible (measured after a detour: q3 at full speed 0.65 rad before it).
    let lim = robot.limits();
    let (lo, hi) = robot.elbow_interval(q3);
    let braking = 1.25 * braking_distance(v, a, lim.acceleration[2], lim.jerk[2]);
    let moving_down = v < 0.0 || (v == 0.0 && a < 0.0);
    let (reach_lo, reach_hi) = if moving_down {
        (q3 - braking, q3)
    } else {
        (q3, q3 + braking)
    };
    ((lo + margin).min(reach_lo), (hi - margin).max(reach_hi))
}

/// An upper bound of the distance a joint at speed `v` and acceleration `a` travels before it
/// rests, braking with at most `a_max` and `j_max` (rad, rad/s², rad/s³).
///
/// An acceleration along the motion is first brought to zero at the jerk limit, while the joint
/// goes on and speeds up by `a² / 2j`; from there the jerk-limited stop takes
/// `v² / 2a_max + v a_max / 2j_max` (exact for `v ≥ a_max² / j_max`, an upper bound below).
/// Without the first part, a joint accelerating towards its bound was given too short a
/// distance: the linearised OCP was infeasible (measured: the SQP's QP, `q_3` at 4.1 rad/s and
/// 9.1 rad/s² towards the elbow bound 1.1 rad away, which takes 1.2 rad to stop).
pub(crate) fn braking_distance(v: f64, a: f64, a_max: f64, j_max: f64) -> f64 {
    let direction = if v < 0.0 || (v == 0.0 && a < 0.0) { -1.0 } else { 1.0 };
    let (v, a) = (direction * v, (direction * a).max(0.0));
    let t = a / j_max;
    let v_peak = v + a * a / (2.0 * j_max);
    let zeroing = v * t + a * t * t / 2.0;
    zeroing + v_peak * v_peak / (2.0 * a_max) + v_peak * a_max / (2.0 * j_max)
}

/// Speed and acceleration of the joints at stage 0: the fixed first input and its difference to
/// the input before it (or, with `u_0` free, the last input and the last difference).
pub(crate) fn stage_zero_rates<const D: usize>(
    dt: f64,
    first_input: Option<&nalgebra::SVector<f64, D>>,
    u_prev: &[nalgebra::SVector<f64, D>; 2],
) -> (nalgebra::SVector<f64, D>, nalgebra::SVector<f64, D>) {
    match first_input {
        Some(u0) => (*u0, (u0 - u_prev[0]) / dt),
        None => (u_prev[0], (u_prev[0] - u_prev[1]) / dt),
    }
}

/// What the variable and row bounds of one solve depend on, for any [`Layout`].
pub(crate) struct Bounds<'a> {
    /// Joints at stage 0 (fixed), `m` of them.
    pub q0: &'a [f64],
    /// `u_0` fixed, or free.
    pub first_input: Option<&'a [f64]>,
    /// Bounds of joint 3 (index 2) after stage 0.
    pub elbow: (f64, f64),
    /// Height band of the wrist point.
    pub band: (f64, f64),
}

impl Bounds<'_> {
    /// Fills `[x_l, x_u, g_l, g_u]`: joints, inputs, slacks, acceleration and jerk rows, sphere
    /// rows (`occupied(j)`: slot `j` holds a sphere) and band rows. States other than the joints
    /// are left free; the caller fixes their stage-0 values.
    pub fn fill(
        &self,
        l: &Layout,
        grid: &Grid,
        lim: &JointLimits,
        occupied: impl Fn(usize) -> bool,
        bounds: [&mut [f64]; 4],
    ) {
        let [x_l, x_u, g_l, g_u] = bounds;
        let (q0, elbow) = (self.q0, self.elbow);
        x_l.fill(-INFINITY);
        x_u.fill(INFINITY);
        for kappa in 0..=l.k {
            for i in 0..l.m {
                let (lo, hi) = if kappa == 0 {
                    (q0[i], q0[i])
                } else if i == 2 {
                    (lim.position_min[i].max(elbow.0), lim.position_max[i].min(elbow.1))
                } else {
                    (lim.position_min[i], lim.position_max[i])
                };
                x_l[l.q(kappa) + i] = lo;
                x_u[l.q(kappa) + i] = hi;
            }
            if kappa < l.k {
                for i in 0..l.m {
                    let (lo, hi) = match (kappa, self.first_input) {
                        (0, Some(u0)) => (u0[i], u0[i]),
                        _ => (-lim.velocity[i], lim.velocity[i]),
                    };
                    x_l[l.u(kappa) + i] = lo;
                    x_u[l.u(kappa) + i] = hi;
                }
            }
            if kappa >= 1 && l.has_slacks() {
                x_l[l.slack(kappa)] = 0.0;
            }
            if kappa >= 1 && l.band_rows {
                x_l[l.band_slack(kappa)] = 0.0;
            }
        }
        g_l.fill(0.0);
        g_u.fill(0.0);
        for kappa in 0..l.k {
            for i in 0..l.m {
                let (ra, rj) = (l.row_acceleration(kappa) + i, l.row_jerk(kappa) + i);
                g_l[ra] = -lim.acceleration[i];
                g_u[ra] = lim.acceleration[i];
                g_l[rj] = -lim.jerk[i];
                g_u[rj] = lim.jerk[i];
            }
        }
        for kappa in 1..=l.k {
            for j in 0..l.spheres {
                let r = l.row_sphere(kappa, j);
                g_l[r] = if occupied(j) { 0.0 } else { -INFINITY };
                g_u[r] = INFINITY;
            }
            if l.band_rows {
                // Barrier form, like the spheres: `z_κ - β z_{κ-1} ≥ (1 - β) z_min` and
                // `≤ (1 - β) z_max`.
                let r = l.row_band(kappa);
                let beta = grid.beta[kappa - 1];
                let (z_min, z_max) = self.band;
                let lo = if z_min.is_finite() {
                    (1.0 - beta) * z_min
                } else {
                    -INFINITY
                };
                let hi = if z_max.is_finite() {
                    (1.0 - beta) * z_max
                } else {
                    INFINITY
                };
                (g_l[r], g_u[r]) = (lo, INFINITY);
                (g_l[r + 1], g_u[r + 1]) = (-INFINITY, hi);
            }
        }
    }
}

/// The sorted, deduplicated sparsity pattern of the `recorded` entries, and each entry's slot in it.
pub(crate) fn pattern_of(recorded: &[(usize, usize)]) -> (Vec<(usize, usize)>, Vec<usize>) {
    let mut pattern = recorded.to_vec();
    pattern.sort_unstable();
    pattern.dedup();
    let slots = recorded
        .iter()
        .map(|rc| {
            pattern
                .binary_search(rc)
                .unwrap_or_else(|_| unreachable!("recorded entry is in the pattern"))
        })
        .collect();
    (pattern, slots)
}

/// Whether every value is finite.
pub(crate) fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The checks of an instance that the decomposed and the full OCP share, in this order: `t0`,
/// `q0`, the previous inputs, the reference (`reference_ok`: its length and values), the band, the
/// spheres against the slots.
///
/// # Errors
/// [`Error::NotFinite`], [`Error::TooManyObstacles`], [`Error::InvalidObstacle`].
pub(crate) fn check_instance<const D: usize>(
    t0: f64,
    q0: &SVector<f64, D>,
    u_prev: &[SVector<f64, D>; 2],
    reference_ok: bool,
    band: (f64, f64),
    (spheres, slots): (&[Sphere], usize),
) -> Result<()> {
    if !t0.is_finite() {
        return Err(Error::NotFinite { what: "t0" });
    }
    if !finite(q0.as_slice()) {
        return Err(Error::NotFinite { what: "q0" });
    }
    if !u_prev.iter().all(|u| finite(u.as_slice())) {
        return Err(Error::NotFinite { what: "previous input" });
    }
    if !reference_ok {
        return Err(Error::NotFinite { what: "reference" });
    }
    if band.0.is_nan() || band.1.is_nan() {
        return Err(Error::NotFinite { what: "height band" });
    }
    check_spheres(spheres, slots)
}

/// Checks an obstacle set against the number of slots.
///
/// # Errors
/// [`Error::TooManyObstacles`], [`Error::NotFinite`], [`Error::InvalidObstacle`].
pub(crate) fn check_spheres(spheres: &[Sphere], slots: usize) -> Result<()> {
    if spheres.len() > slots {
        return Err(Error::TooManyObstacles {
            given: spheres.len(),
            slots,
        });
    }
    for (index, s) in spheres.iter().enumerate() {
        s.check(index)?;
    }
    Ok(())
}

/// Predicted centres of every slot at every stage (index `κ * slots + j`) and squared widened
/// radii, for an instance that starts at `t0`.
pub(crate) fn predict_spheres(
    slots: &[Option<Sphere>],
    widening: f64,
    grid: &Grid,
    t0: f64,
    centers: &mut [Vector3<f64>],
    radii2: &mut [f64],
) {
    let n = slots.len();
    for (j, sphere) in slots.iter().enumerate() {
        radii2[j] = sphere.map_or(0.0, |s| (s.radius + widening).powi(2));
        for (kappa, tau) in grid.tau.iter().enumerate() {
            centers[kappa * n + j] = sphere.map_or(Vector3::zeros(), |s| s.center_at(t0 + tau));
        }
    }
}

/// The decomposed OCP on the receding horizon: the arm joints `q_m` of six-joint vectors; the
/// wrist joints follow eq. (13).
impl HorizonOcp for Problem {
    const WRIST: Wrist = Wrist::Orientation;
    type Target = Vector3<f64>;

    fn build(robot: Robot, settings: OcpSettings) -> Result<Self> {
        Self::new(robot, settings)
    }

    fn robot(&self) -> &Robot {
        &self.robot
    }

    fn stage_times(&self) -> &[f64] {
        &self.grid.tau
    }

    fn blank_target() -> Vector3<f64> {
        Vector3::zeros()
    }

    fn target(robot: &Robot, reference: &Reference, t: f64) -> Vector3<f64> {
        reference.wrist_point(robot, t)
    }

    fn set_instance(
        &mut self,
        t0: f64,
        q0: &Vector6<f64>,
        u_prev: &[Vector6<f64>; 2],
        targets: &[Vector3<f64>],
        spheres: &[Sphere],
        band: (f64, f64),
    ) -> Result<()> {
        let u_prev = [split(&u_prev[0]).0, split(&u_prev[1]).0];
        Problem::set_instance(self, t0, &split(q0).0, &u_prev, targets, spheres, band)
    }

    fn fix_first_input(&mut self, u0: &Vector6<f64>) -> Result<()> {
        Problem::fix_first_input(self, &split(u0).0)
    }

    fn shift_point(&self, src: &Point, dst: &mut Point, shift: usize) {
        Problem::shift_point(self, src, dst, shift);
    }

    fn cold_guess(&self, reference: &Reference, t: f64, q0: &Vector6<f64>, point: &mut Point) {
        Problem::cold_guess(self, reference, t, &split(q0).0, point);
    }

    fn read_solution(&self, x: &[f64], q: &mut [Vector6<f64>], u: &mut [Vector6<f64>]) {
        let l = &self.layout;
        let arm = |i: usize| Vector3::new(x[i], x[i + 1], x[i + 2]);
        for kappa in 0..=l.k {
            q[kappa] = join(&arm(l.q(kappa)), &Vector3::zeros());
            if kappa < l.k {
                u[kappa] = join(&arm(l.u(kappa)), &Vector3::zeros());
            }
        }
    }

    fn max_slack(&self, x: &[f64]) -> f64 {
        self.layout.max_slack(x)
    }

    fn input_before(&self) -> Vector6<f64> {
        join(&self.data.u_prev[0], &Vector3::zeros())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The distance of a time-optimal jerk-limited stop from `(v, a)`, by integration in steps
    /// of 1 µs: the jerk brings the acceleration to `-a_max` (along the motion), and turns to
    /// `+j_max` as soon as ramping the acceleration back to zero from there would end at rest.
    fn simulated_stop(v: f64, a: f64, a_max: f64, j_max: f64) -> f64 {
        let s = if v < 0.0 || (v == 0.0 && a < 0.0) { -1.0 } else { 1.0 };
        let (mut v, mut a, mut x) = (s * v, s * a, 0.0);
        let h = 1e-6;
        let mut releasing = false;
        for _ in 0..100_000_000 {
            // At rest: the release ended (the acceleration is back at zero), or the joint came
            // to a halt while decelerating.
            if (releasing && a >= 0.0) || (v <= 0.0 && a <= 0.0) {
                break;
            }
            // Ramping `a < 0` to zero at `j_max` changes the speed by `a² / 2j`.
            releasing |= a < 0.0 && v <= a * a / (2.0 * j_max);
            let j = if releasing {
                j_max
            } else if a > -a_max {
                -j_max
            } else {
                0.0
            };
            a = (a + j * h).clamp(-a_max, a_max.max(a));
            v += a * h;
            x += v * h;
        }
        x
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// The braking distance bounds the simulated stop, and does not overstate it by more
        /// than the zeroing phase's slack (a factor 2 here).
        #[test]
        fn braking_distance_bounds_the_stop(v in -5.5f64..5.5, a in -13.7f64..13.7) {
            let (a_max, j_max) = (13.744, 137.44);
            let stop = simulated_stop(v, a, a_max, j_max);
            let bound = braking_distance(v, a, a_max, j_max);
            prop_assert!(bound >= stop - 1e-4, "bound {bound} < simulated {stop} at v {v}, a {a}");
            prop_assert!(bound <= 2.0 * stop + 0.02, "bound {bound} against simulated {stop} at v {v}, a {a}");
        }
    }

    /// A guess shifted by four fine stages keeps the old fine grid's inputs, satisfies the joint
    /// dynamics everywhere, and takes the coarse tail's inputs onto the fine grid without steps:
    /// the fine grid's jerk rows read it as about the motion's own jerk. Before, each new fine
    /// interval in the old tail took that tail interval's input, a step of `u̇ · 0.1 s` between
    /// fine intervals, a jerk of `u̇ · 0.1 / dt²` (1e3 times `u̇` here).
    #[test]
    fn shifted_guess_is_smooth_where_the_tail_meets_the_fine_grid() {
        let robot = Robot::staubli_tx2_90();
        let p = Problem::new(robot, OcpSettings::default()).expect("settings");
        let (l, g) = (&p.layout, &p.grid);
        let k = l.k;
        // The inputs u(t) = a sin(ω t) at each interval's midpoint, the joints integrated.
        let (amp, w) = (0.5, 3.0);
        let u_at = |t: f64| Vector3::from_fn(|i, _| amp * (w * t + i as f64).sin());
        let mut src = Point::zeros(crate::ipopt::Nlp::sizes(&p));
        let mut q = Vector3::new(0.1, -0.4, 1.2);
        for kappa in 0..=k {
            let u = (kappa < k).then(|| u_at(g.tau[kappa] + 0.5 * g.h[kappa]));
            p.write_guess(&mut src.x, kappa, &q, u.as_ref());
            if let Some(u) = u {
                q += g.h[kappa] * u;
            }
        }
        let mut dst = Point::zeros(crate::ipopt::Nlp::sizes(&p));
        let shift = 4;
        p.shift_point(&src, &mut dst, shift);
        let input = |x: &[f64], kappa: usize| Vector3::from_fn(|i, _| x[l.u(kappa) + i]);
        let joints = |x: &[f64], kappa: usize| Vector3::from_fn(|i, _| x[l.q(kappa) + i]);
        let fine = p.settings.intervals;
        for kappa in 0..fine - shift {
            assert_eq!(input(&dst.x, kappa), input(&src.x, kappa + shift), "input {kappa}");
        }
        for kappa in 0..k {
            let step = joints(&dst.x, kappa) + g.h[kappa] * input(&dst.x, kappa) - joints(&dst.x, kappa + 1);
            assert!(step.amax() < 1e-12, "dynamics {kappa}: {step}");
        }
        // The motion's own jerk is at most a ω² = 4.5 rad/s³; the interpolated inputs bend at the
        // old tail's midpoints, a jerk of up to a ω² · 0.1 s / dt = 45 there (14.2 measured), far
        // from the ~1e3 of steps.
        let mut worst: f64 = 0.0;
        for kappa in 2..fine {
            let [c0, c1, c2] = g.jerk[kappa];
            let j = c0 * input(&dst.x, kappa) + c1 * input(&dst.x, kappa - 1) + c2 * input(&dst.x, kappa - 2);
            worst = worst.max(j.amax());
        }
        assert!(worst < 10.0 * amp * w * w, "jerk {worst} on the fine grid");
    }

    /// The instance the SQP's QP found infeasible: `q_3` 1.147 rad at 4.12 rad/s and 9.09 rad/s²
    /// towards the elbow bound at 0.05 rad. The interval now reaches as far as the joint needs.
    #[test]
    fn elbow_interval_reaches_the_stop_of_an_accelerating_joint() {
        let robot = Robot::staubli_tx2_90();
        let lim = robot.limits();
        let (q3, v, a) = (1.1473, -4.1159, -9.0879);
        let (lo, _) = elbow_interval(&robot, 0.05, q3, v, a);
        let stop = simulated_stop(v, a, lim.acceleration[2], lim.jerk[2]);
        assert!(q3 - stop > lo, "stops at {} below the bound {lo}", q3 - stop);
        // Before, the speed alone gave 1.25 (v² / 2a + |v| a / 2j): short of the stop.
        let old = 1.25 * (v * v / (2.0 * lim.acceleration[2]) + v.abs() * lim.acceleration[2] / (2.0 * lim.jerk[2]));
        assert!(q3 - old > q3 - stop, "the old interval already reached the stop");
    }
}
