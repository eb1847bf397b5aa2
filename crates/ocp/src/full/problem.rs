//! The discretised OCP of the full system (paper Section 4.1): all six joints in one NMPC, the
//! decomposed OCP's grid, bounds, constraints and input cost over six joints, and a pose cost.
//!
//! **Variables**, in the order of [`crate::problem`] with six inputs per interval:
//! `[x_0, u_0, …, x_{k-1}, u_{k-1}, x_k, s_1, …, s_k, b_1, …, b_k]`, with
//! * [`Formulation::Differential`] (the paper's): `x = [p_e, ξ, q]` (13): tool point, unit
//!   quaternion `ξ = [η, ζ]` of `R_w^e`, joints; integrated through eq. (4)
//!   ([`crate::full::model`]);
//! * [`Formulation::Direct`]: `x = q` (6); the pose by forward kinematics in cost and constraints.
//!
//! `x_0` is fixed by its bounds (`p_e`, `ξ` by forward kinematics of `q_0`); `u` is bounded by
//! the velocity limits, `q` by the joint bounds and `q_3` by the elbow branch bound, exactly as in
//! the decomposed OCP.
//!
//! **Constraints**, in the row order of [`crate::problem`]: dynamics (`nx` rows per interval:
//! `p_e`, `ξ`, `q` for the paper's; `q` for the direct), acceleration and jerk (six rows each),
//! spheres on the wrist point `p_ζ` in barrier form with the same widening, the height band of
//! `p_ζ,z` in barrier form. The wrist point is `p_ζ(q_m)` in the direct formulation and
//! `p_e - R(ξ) c` in the paper's, with `c` the constant wrist-to-tool vector in the tool frame.
//!
//! **Cost**: the decomposed OCP's input and acceleration terms over six joints, and for stages
//! `κ = 1..k`
//! `h_{κ-1} [μ_p |p_e,des(τ_κ) - p_e,κ|² + μ_o |ẽ(ξ_des(τ_κ), ξ_κ)|²]`, with `ẽ` of eq. (11), whose
//! square is `|ξ|² - (ξ_des·ξ)²` for a unit `ξ_des` (a quadratic form in the state, the same for
//! `ξ_des` and `-ξ_des`). The weight is `μ_o = μ_p (2 L)²`, `L` the wrist reach (0.25 m): a small
//! rotation by `θ`, `|ẽ| ≈ θ/2`, costs as much as moving a point at the wrist reach by `L θ`
//! ([`orientation_weight`]).

use crate::cycle::Wrist;
use crate::error::{Error, Result};
use crate::horizon::HorizonOcp;
use crate::ipopt::Point;
use crate::problem::{
    Bounds, Grid, Layout, Sphere, check_instance, elbow_interval, finite, predict_spheres, shift_point_on,
    stage_zero_rates,
};
use crate::reference::Reference;
use crate::settings::{Formulation, OcpSettings};
use nalgebra::{Matrix4, UnitQuaternion, Vector3, Vector4, Vector6};
use nmpc_kinematics::{JOINTS, Robot};

/// Joints of the full system.
pub(crate) const N: usize = JOINTS;

/// `μ_o` for `settings` and `robot`: `μ_p (2 L)²` with `L` the wrist reach (module docs).
pub fn orientation_weight(robot: &Robot, settings: &OcpSettings) -> f64 {
    settings.weights.mu_p * (2.0 * robot.wrist_reach()).powi(2)
}

/// The constant vector `c` from the wrist point to the tool point, in the tool frame:
/// `p_e - p_ζ = R_w^e c` in every configuration.
pub(crate) fn wrist_to_tool(robot: &Robot) -> Vector3<f64> {
    let q = Vector6::zeros();
    let pose = robot.forward(&q);
    let wrist = robot.wrist_point(&Vector3::zeros());
    pose.rotation.inverse() * (pose.translation.vector - wrist)
}

/// The data of one solve of the full OCP.
#[derive(Debug, Clone, PartialEq)]
pub struct FullInstance {
    /// Time `τ_0` of stage 0, s.
    pub t0: f64,
    /// Joints at `τ_0`, rad.
    pub q0: Vector6<f64>,
    /// Inputs applied before the horizon `[u_{-1}, u_{-2}]`, rad/s.
    pub u_prev: [Vector6<f64>; 2],
    /// Desired tool poses at stages `1..=k` (index `κ - 1`): position and orientation.
    pub reference: Vec<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Obstacle slots (`None`: empty).
    pub spheres: Vec<Option<Sphere>>,
    /// Height band of the wrist point `[z_min, z_max]`, m.
    pub band: (f64, f64),
    /// `u_0` fixed by its bounds, or free.
    pub first_input: Option<Vector6<f64>>,
}

/// The full OCP of one controller (module docs).
#[derive(Debug, Clone)]
pub struct FullProblem {
    pub(crate) robot: Robot,
    pub(crate) settings: OcpSettings,
    pub(crate) layout: Layout,
    pub(crate) grid: Grid,
    pub(crate) widening: f64,
    pub(crate) mu_o: f64,
    /// [`wrist_to_tool`].
    pub(crate) c: Vector3<f64>,
    pub(crate) data: FullInstance,
    pub(crate) centers: Vec<Vector3<f64>>,
    pub(crate) radii2: Vec<f64>,
    /// `I - ξ_des ξ_desᵀ` per stage `κ = 1..k` (index `κ - 1`): `|ẽ|² = ξᵀ Q ξ`.
    pub(crate) orientation_forms: Vec<Matrix4<f64>>,
    pub(crate) cache: super::derivatives::FullCache,
    pub(crate) jacobian_slots: Vec<usize>,
    pub(crate) jacobian_pattern: Vec<(usize, usize)>,
    pub(crate) hessian_slots: Vec<usize>,
    pub(crate) hessian_pattern: Vec<(usize, usize)>,
}

impl FullProblem {
    /// Builds the full OCP for `robot` with validated `settings` (`settings.formulation` selects
    /// the paper's or the direct formulation); buffers and sparsity structures are sized here.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`].
    pub fn new(robot: Robot, settings: OcpSettings) -> Result<Self> {
        settings.validate()?;
        let (nx, q_in_x) = match settings.formulation {
            Formulation::Differential => (13, 7),
            Formulation::Direct => (N, 0),
        };
        let k = settings.intervals + settings.tail_intervals;
        let layout = Layout {
            k,
            m: N,
            nx,
            q_in_x,
            spheres: settings.max_spheres,
            band_rows: settings.height_band,
        };
        let reference = (Vector3::zeros(), UnitQuaternion::identity());
        let mut p = Self {
            widening: robot.wrist_reach(),
            mu_o: orientation_weight(&robot, &settings),
            c: wrist_to_tool(&robot),
            grid: Grid::new(&settings),
            data: FullInstance {
                t0: 0.0,
                q0: Vector6::zeros(),
                u_prev: [Vector6::zeros(); 2],
                reference: vec![reference; k],
                spheres: vec![None; settings.max_spheres],
                band: (f64::NEG_INFINITY, f64::INFINITY),
                first_input: None,
            },
            centers: vec![Vector3::zeros(); (k + 1) * settings.max_spheres],
            radii2: vec![0.0; settings.max_spheres],
            orientation_forms: vec![Matrix4::identity(); k],
            cache: super::derivatives::FullCache::new(&layout),
            jacobian_slots: Vec::new(),
            jacobian_pattern: Vec::new(),
            hessian_slots: Vec::new(),
            hessian_pattern: Vec::new(),
            robot,
            settings,
            layout,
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
    pub fn instance(&self) -> &FullInstance {
        &self.data
    }

    /// The orientation weight `μ_o` ([`orientation_weight`]).
    pub fn orientation_weight(&self) -> f64 {
        self.mu_o
    }

    /// Stage times relative to `τ_0`, `κ = 0..=k`, s.
    pub fn stage_times(&self) -> &[f64] {
        &self.grid.tau
    }

    /// Number of intervals `k` (fine and tail).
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

    /// Replaces the data of the next solve; `reference` holds the desired tool poses of stages
    /// `1..=k`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::TooManyObstacles`], [`Error::InvalidObstacle`].
    pub fn set_instance(
        &mut self,
        t0: f64,
        q0: &Vector6<f64>,
        u_prev: &[Vector6<f64>; 2],
        reference: &[(Vector3<f64>, UnitQuaternion<f64>)],
        spheres: &[Sphere],
        band: (f64, f64),
    ) -> Result<()> {
        let reference_ok = reference.len() == self.layout.k
            && reference
                .iter()
                .all(|(p, r)| finite(p.as_slice()) && finite(r.coords.as_slice()));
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
        for (form, (_, r)) in self.orientation_forms.iter_mut().zip(reference) {
            let xi = Vector4::new(r.w, r.i, r.j, r.k);
            *form = Matrix4::identity() - xi * xi.transpose();
        }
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

    /// Fixes `u_0` (clamped into the velocity bounds) until the next
    /// [`FullProblem::set_instance`], as [`crate::Problem::fix_first_input`] does.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn fix_first_input(&mut self, u0: &Vector6<f64>) -> Result<()> {
        if !u0.iter().all(|v| v.is_finite()) {
            return Err(Error::NotFinite { what: "first input" });
        }
        let v = self.robot.limits().velocity;
        self.data.first_input = Some(Vector6::from_fn(|i, _| u0[i].clamp(-v[i], v[i])));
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
            let pose = self.robot.forward(&d.q0);
            let r = pose.rotation;
            let x0 = pose.translation.vector.iter().copied().chain([r.w, r.i, r.j, r.k]);
            for (i, v) in x0.enumerate() {
                x_l[l.x(0) + i] = v;
                x_u[l.x(0) + i] = v;
            }
        }
    }

    /// Records the sparsity patterns by running the evaluation code in recording mode.
    fn build_patterns(&mut self) {
        let mut x = vec![0.1; self.layout.variables()];
        if self.layout.differential() {
            for kappa in 0..=self.layout.k {
                x[self.layout.x(kappa) + 3] = 1.0;
            }
        }
        let lambda = vec![1.0; self.layout.constraints()];
        for hessian in [false, true] {
            let mut recorded = Vec::new();
            let mut sink = crate::derivatives::Sink::Record(&mut recorded);
            if hessian {
                self.hessian_into(&x, 1.0, &lambda, &mut sink);
            } else {
                self.jacobian_into(&x, &mut sink);
            }
            let (pattern, slots) = crate::problem::pattern_of(&recorded);
            if hessian {
                self.hessian_pattern = pattern;
                self.hessian_slots = slots;
            } else {
                self.jacobian_pattern = pattern;
                self.jacobian_slots = slots;
            }
        }
    }

    /// Shifts a primal-dual point by `shift` fine stages, as [`crate::Problem::shift_point`]
    /// does; past the old horizon the last input is continued and integrated.
    pub fn shift_point(&self, src: &Point, dst: &mut Point, shift: usize) {
        let (l, g) = (&self.layout, &self.grid);
        let lim = self.robot.limits();
        shift_point_on(l, g, self.settings.dt, src, dst, shift, |x, kappa| {
            let (qp, up) = (l.q(kappa - 1), l.u(kappa - 1));
            let q = Vector6::from_fn(|i, _| {
                (x[qp + i] + g.h[kappa - 1] * x[up + i]).clamp(lim.position_min[i], lim.position_max[i])
            });
            self.write_guess(x, kappa, &q, None);
        });
    }

    /// Writes the cold initial guess into `point`: the reference's joints from `t` on, shifted to
    /// start at `q0` and kept inside the joint bounds, the inputs from their differences inside
    /// the velocity limits, and zero multipliers.
    pub fn cold_guess(&self, reference: &Reference, t: f64, q0: &Vector6<f64>, point: &mut Point) {
        let k = self.intervals();
        let lim = self.robot().limits();
        let r0 = reference.position(t);
        let tau = self.stage_times();
        point.z_l.fill(0.0);
        point.z_u.fill(0.0);
        point.lambda.fill(0.0);
        let q_at = |kappa: usize| {
            let r = reference.position(t + tau[kappa]);
            Vector6::from_fn(|i, _| (q0[i] + r[i] - r0[i]).clamp(lim.position_min[i], lim.position_max[i]))
        };
        for kappa in 0..=k {
            let q = q_at(kappa);
            let u = (kappa < k).then(|| {
                let next = q_at(kappa + 1);
                let h = tau[kappa + 1] - tau[kappa];
                Vector6::from_fn(|i, _| ((next[i] - q[i]) / h).clamp(-lim.velocity[i], lim.velocity[i]))
            });
            self.write_guess(&mut point.x, kappa, &q, u.as_ref());
        }
    }

    /// Writes a primal guess for stage `κ`: the joints, the pose by forward kinematics (the
    /// paper's formulation; `ξ` on the hemisphere of stage `κ - 1`'s, so that the guess is
    /// continuous along the horizon as the integrated quaternion is), the input (stages `< k`) and
    /// zero slacks.
    pub fn write_guess(&self, x: &mut [f64], kappa: usize, q: &Vector6<f64>, u: Option<&Vector6<f64>>) {
        let l = &self.layout;
        x[l.q(kappa)..l.q(kappa) + N].copy_from_slice(q.as_slice());
        if l.differential() {
            let pose = self.robot.forward(q);
            let r = pose.rotation;
            let mut xi = [r.w, r.i, r.j, r.k];
            if kappa > 0 {
                let before = l.x(kappa - 1) + 3;
                let dot: f64 = (0..4).map(|i| xi[i] * x[before + i]).sum();
                if dot < 0.0 {
                    xi.iter_mut().for_each(|v| *v = -*v);
                }
            }
            let at = l.x(kappa);
            x[at..at + 3].copy_from_slice(pose.translation.vector.as_slice());
            x[at + 3..at + 7].copy_from_slice(&xi);
        }
        if let (Some(u), true) = (u, kappa < l.k) {
            x[l.u(kappa)..l.u(kappa) + N].copy_from_slice(u.as_slice());
        }
        if kappa >= 1 && l.has_slacks() {
            x[l.slack(kappa)] = 0.0;
        }
        if kappa >= 1 && l.band_rows {
            x[l.band_slack(kappa)] = 0.0;
        }
    }
}

/// The full OCP on the receding horizon: all six joints.
impl HorizonOcp for FullProblem {
    const WRIST: Wrist = Wrist::Planned;
    type Target = (Vector3<f64>, UnitQuaternion<f64>);

    fn build(robot: Robot, settings: OcpSettings) -> Result<Self> {
        Self::new(robot, settings)
    }

    fn robot(&self) -> &Robot {
        &self.robot
    }

    fn stage_times(&self) -> &[f64] {
        &self.grid.tau
    }

    fn blank_target() -> Self::Target {
        (Vector3::zeros(), UnitQuaternion::identity())
    }

    fn target(robot: &Robot, reference: &Reference, t: f64) -> Self::Target {
        let pose = reference.tool_pose(robot, t);
        (pose.translation.vector, pose.rotation)
    }

    fn set_instance(
        &mut self,
        t0: f64,
        q0: &Vector6<f64>,
        u_prev: &[Vector6<f64>; 2],
        targets: &[Self::Target],
        spheres: &[Sphere],
        band: (f64, f64),
    ) -> Result<()> {
        FullProblem::set_instance(self, t0, q0, u_prev, targets, spheres, band)
    }

    fn fix_first_input(&mut self, u0: &Vector6<f64>) -> Result<()> {
        FullProblem::fix_first_input(self, u0)
    }

    fn shift_point(&self, src: &Point, dst: &mut Point, shift: usize) {
        FullProblem::shift_point(self, src, dst, shift);
    }

    fn cold_guess(&self, reference: &Reference, t: f64, q0: &Vector6<f64>, point: &mut Point) {
        FullProblem::cold_guess(self, reference, t, q0, point);
    }

    fn read_solution(&self, x: &[f64], q: &mut [Vector6<f64>], u: &mut [Vector6<f64>]) {
        let l = &self.layout;
        for kappa in 0..=l.k {
            q[kappa] = Vector6::from_column_slice(&x[l.q(kappa)..l.q(kappa) + N]);
            if kappa < l.k {
                u[kappa] = Vector6::from_column_slice(&x[l.u(kappa)..l.u(kappa) + N]);
            }
        }
    }

    fn max_slack(&self, x: &[f64]) -> f64 {
        self.layout.max_slack(x)
    }

    fn input_before(&self) -> Vector6<f64> {
        self.data.u_prev[0]
    }
}
