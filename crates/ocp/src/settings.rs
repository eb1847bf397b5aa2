//! Settings of the OCP (10): a plain struct with documented defaults that reproduce the paper,
//! validated once when a problem is built.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Which state the multiple-shooting OCP carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// The paper's (10d): states `x = [p_w^ζ, q_m]`, `ṗ = J_trans(q_m) u`, `q̇_m = u`, integrated
    /// by one RK4 step per interval. Cost and constraints are simple in `p`; the dynamics carry
    /// the kinematics.
    Differential,
    /// States `q_m` only, `q̇_m = u` (exact, linear); the wrist point comes from forward
    /// kinematics inside the cost and the constraints.
    Direct,
}

/// Which method solves the OCP.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// IPOPT 3.11 with MUMPS (the paper's solver and the default).
    #[default]
    Ipopt,
    /// The structure-exploiting SQP on the Riccati interior point of `nmpc-qp`
    /// ([`crate::sqp`]).
    Sqp,
}

/// How far one SQP solve goes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpMode {
    /// Iterate to IPOPT's tolerances (the default).
    #[default]
    Converged,
    /// The real-time iteration: one QP per solve, the full step.
    Rti,
}

/// The Hessian of the SQP's QPs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpHessian {
    /// The exact Hessian of the Lagrangian; where its QP is not strictly convex, the cost's, then
    /// the cost's with the inertia correction (the default).
    #[default]
    Exact,
    /// The exact Hessian, regularised stage by stage: where its QP is not strictly convex, or
    /// the line search cuts its step below `α = 0.1` with `dᵀHd < −1e-8 dᵀd` along it, the stage
    /// blocks with an eigenvalue below `−ε` are projected (acados' `PROJECT`); then as `Exact`.
    /// Fewer solves at the iteration limit on the decomposed OCP, more on the full (paper) OCP
    /// (`docs/ocp.md`, "The Hessian's regularisation").
    Projected,
    /// The cost's Hessian only, without the rows' curvature: Gauss–Newton for the differential
    /// formulation, whose cost is quadratic in the variables.
    Cost,
}

/// Settings of the SQP backend (`[ocp.sqp]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct SqpSettings {
    /// Converged or real-time iteration.
    pub mode: SqpMode,
    /// The QP's Hessian.
    pub hessian: SqpHessian,
    /// The initial complementarity of each QP's interior point (`nmpc_qp::Settings::mu0`).
    /// Default 1e8: on the paper's motion with a sphere, 1 left the QP in numerical trouble
    /// (its multipliers diverged) and took 24-37 interior-point iterations per QP, 1e4 took 14-15,
    /// 1e8 at most 8 SQP iterations per solve (`docs/ocp.md`, "The SQP backend").
    pub qp_mu0: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            mode: SqpMode::Converged,
            hessian: SqpHessian::Exact,
            qp_mu0: 1e8,
        }
    }
}

/// The weights `μ = [μ_u, μ_q̈, μ_p]` of the running cost (10c), in SI units.
///
/// The paper gives `μ = [1e4, 1e2, 1e4]`. Its positions are in millimetres: with `μ_p = 1e4`
/// per m² the position term would be ten orders of magnitude below the input term, and the arm
/// would not move. So `μ_p = 1e4 mm⁻² = 1e10 m⁻²`, while `μ_u` stays `1e4 (rad/s)⁻²` and `μ_q̈`
/// `1e2 (rad/s²)⁻²`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Weights {
    /// Weight of `uᵀu` (joint speeds), `(rad/s)⁻²`.
    pub mu_u: f64,
    /// Weight of `q̈ᵀq̈`, the discrete acceleration `(u_κ - u_{κ-1}) / dt`, `(rad/s²)⁻²`.
    pub mu_qdd: f64,
    /// Weight of the wrist-point tracking error, `m⁻²`.
    pub mu_p: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            mu_u: 1e4,
            mu_qdd: 1e2,
            mu_p: 1e10,
        }
    }
}

/// Settings of one OCP.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct OcpSettings {
    /// State representation; default [`Formulation::Differential`] (the paper's).
    pub formulation: Formulation,
    /// Interval length `dt`, s. Default 0.010 (the paper's).
    pub dt: f64,
    /// Number of intervals `k` of length `dt` (the paper's prediction horizon is `k dt`).
    /// Default 10 (the paper's N1).
    pub intervals: usize,
    /// Coarse intervals of `tail_dt` appended after the `intervals` fine ones. The paper's 0.1 s
    /// horizon is shorter than the arm's braking time (about 0.5 s at full speed within the
    /// acceleration and jerk limits): once the arm is far from its reference (after a detour)
    /// a short horizon accelerates towards it and cannot see that it must brake in time, and it
    /// overshoots. A coarse tail lets the prediction see the braking at a fraction of the cost
    /// of a fine grid all the way. Default 5 (0 is the paper's uniform grid).
    pub tail_intervals: usize,
    /// Length of a tail interval, s; at least `dt`. Default 0.1.
    pub tail_dt: f64,
    /// Joint 3 is kept this far inside the elbow branch it starts in, rad (bounds on `q_3`).
    /// Default 0.05 (2.9°).
    pub elbow_margin: f64,
    /// Cost weights.
    pub weights: Weights,
    /// Number of sphere slots the problem is built with; obstacles beyond it are refused.
    /// Every slot costs `k` constraint rows in every solve, occupied or not. Default 4 (the
    /// paper's largest scene).
    pub max_spheres: usize,
    /// Whether the wrist height band (10g) rows exist. Default true (bounds may still be ±∞).
    pub height_band: bool,
    /// Weight of the exact L1 penalty on the sphere slack (per m² of violation of the squared
    /// distance, per interval). Large enough that the slack stays zero whenever the hard
    /// constraint is feasible. Default 1e9.
    pub sphere_penalty: f64,
    /// Weight of the exact L1 penalty on the height band slack (per m of violation, per fine
    /// interval). Default 1e9.
    pub band_penalty: f64,
    /// Decay `γ` of the discrete-time barrier form of (10f): `h_κ ≥ (1 - γ) h_{κ-1}` with
    /// `h = |p - c|² - R²`. `γ = 1` is the paper's plain `h_κ ≥ 0`; a smaller `γ` lets the
    /// wrist point approach a sphere only as fast as it can still brake within the limits, which
    /// a 0.1 s horizon cannot see by itself. It also drives a wrist point that is inside a sphere
    /// out at the same rate. Also used to relax the height band from a start outside it.
    /// Default 0.03 per interval.
    pub sphere_decay: f64,
    /// IPOPT `tol` (and the SQP backend's, with the same meaning). Default 1e-8 (the paper's).
    pub tol: f64,
    /// IPOPT `max_iter`. Default 300 (100 missed the goal by 17 mm in one scene, `docs/ocp.md`).
    /// The SQP backend's iteration cap too.
    pub max_iter: u32,
    /// The solver: IPOPT (default) or the SQP backend.
    pub solver: SolverKind,
    /// Settings of the SQP backend.
    pub sqp: SqpSettings,
}

impl Default for OcpSettings {
    fn default() -> Self {
        Self {
            formulation: Formulation::Differential,
            dt: 0.010,
            intervals: 10,
            tail_intervals: 5,
            tail_dt: 0.1,
            elbow_margin: 0.05,
            weights: Weights::default(),
            max_spheres: 4,
            height_band: true,
            sphere_penalty: 1e9,
            band_penalty: 1e9,
            sphere_decay: 0.03,
            tol: 1e-8,
            max_iter: 300,
            solver: SolverKind::Ipopt,
            sqp: SqpSettings::default(),
        }
    }
}

impl OcpSettings {
    /// The prediction horizon, s: `intervals dt + tail_intervals tail_dt`.
    pub fn horizon(&self) -> f64 {
        self.intervals as f64 * self.dt + self.tail_intervals as f64 * self.tail_dt
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidSettings`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, problem: String| Err(Error::InvalidSettings { field, problem });
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("ocp.dt", format!("{} s must be positive", self.dt));
        }
        if !(1..=200).contains(&self.intervals) {
            return bad("ocp.intervals", format!("{} must be in 1..=200", self.intervals));
        }
        if self.tail_intervals > 200 {
            return bad(
                "ocp.tail_intervals",
                format!("{} must be at most 200", self.tail_intervals),
            );
        }
        if !(self.tail_dt.is_finite() && self.tail_dt >= self.dt) {
            return bad(
                "ocp.tail_dt",
                format!("{} s must be at least dt ({} s)", self.tail_dt, self.dt),
            );
        }
        if !(self.elbow_margin.is_finite() && (0.0..1.0).contains(&self.elbow_margin)) {
            return bad(
                "ocp.elbow_margin",
                format!("{} rad must be in [0, 1)", self.elbow_margin),
            );
        }
        if self.max_spheres > 64 {
            return bad("ocp.max_spheres", format!("{} must be at most 64", self.max_spheres));
        }
        for (field, v) in [
            ("ocp.weights.mu_u", self.weights.mu_u),
            ("ocp.weights.mu_qdd", self.weights.mu_qdd),
            ("ocp.weights.mu_p", self.weights.mu_p),
            ("ocp.sphere_penalty", self.sphere_penalty),
            ("ocp.band_penalty", self.band_penalty),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("{v} must be finite and non-negative"));
            }
        }
        if !(self.sphere_decay > 0.0 && self.sphere_decay <= 1.0) {
            return bad("ocp.sphere_decay", format!("{} must be in (0, 1]", self.sphere_decay));
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return bad("ocp.tol", format!("{} must be positive", self.tol));
        }
        if self.max_iter == 0 {
            return bad("ocp.max_iter", "must be at least 1".into());
        }
        if !(self.sqp.qp_mu0.is_finite() && self.sqp.qp_mu0 > 0.0) {
            return bad("ocp.sqp.qp_mu0", format!("{} must be positive", self.sqp.qp_mu0));
        }
        Ok(())
    }
}
