//! Settings of the interior point (HPIPM's `ocp_qp_ipm_arg`, Clarabel's `DefaultSettings`): a
//! plain struct with documented defaults, checked once by [`Settings::validate`].

use std::time::Duration;

use crate::Error;

/// Which part of the [`crate::Solution`] passed to `solve` is the initial point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WarmStart {
    /// Cold start: primal zero, slacks and multipliers from `mu0` (the default).
    #[default]
    None,
    /// The primal point (`x`, `u`, soft slacks); inequality slacks are recomputed from it and the
    /// multipliers start from `mu0`.
    Primal,
    /// The multipliers (`π`, `λ`, pushed at least `warm_min` off zero); the primal point starts
    /// cold.
    Dual,
    /// The primal point and every multiplier (`π`, `λ`), with the inequality slacks and
    /// multipliers pushed at least `warm_min` away from zero.
    PrimalDual,
}

/// The settings of the interior point.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Iteration cap (default 50).
    pub max_iter: usize,
    /// Wall-clock limit of one solve, checked at every iteration (default: none).
    pub time_limit: Option<Duration>,
    /// Stationarity tolerance, relative to `max(1, ‖gradient data‖∞)` (default 1e-8).
    pub tol_stat: f64,
    /// Dynamics (equality) tolerance, relative to `max(1, ‖b‖∞)` (default 1e-8).
    pub tol_eq: f64,
    /// Inequality tolerance, relative to `max(1, ‖finite bounds‖∞)` (default 1e-8).
    pub tol_ineq: f64,
    /// Complementarity tolerance on the mean `μ = λᵀt / m` (default 1e-8).
    pub tol_comp: f64,
    /// The initial complementarity of a cold start: slacks at least 1, multipliers `mu0 / t`
    /// (default 1).
    pub mu0: f64,
    /// Warm start (default [`WarmStart::None`]).
    pub warm_start: WarmStart,
    /// The least slack or multiplier of a primal-dual warm start (default 1e-4).
    pub warm_min: f64,
    /// Fraction to the boundary, `τ` in `α = min(1, τ α_max)` (default 0.995).
    pub tau: f64,
    /// The multiplier size, relative to the gradient data, beyond which the infeasibility
    /// certificate is tested (default 1e8).
    pub infeasibility_threshold: f64,
    /// The certificate's tolerance (OSQP's `eps_prim_inf`): with the multipliers scaled to
    /// `‖(π, λ)‖∞ = 1`, the QP is primal infeasible when `‖Gᵀλ + Eᵀπ‖∞ ≤ tol_infeas` and
    /// `bᵀπ + lbᵀλl − ubᵀλu ≥ tol_infeas` (default 1e-6).
    pub tol_infeas: f64,
    /// Whether the stage kernels skip the zeros of `BA_k` and of the general rows where those are
    /// at most [`SPARSE_DENSITY`](crate::SPARSE_DENSITY) full (default `true`; `false` keeps
    /// the dense kernels everywhere, for comparison).
    pub sparse_kernels: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iter: 50,
            time_limit: None,
            tol_stat: 1e-8,
            tol_eq: 1e-8,
            tol_ineq: 1e-8,
            tol_comp: 1e-8,
            mu0: 1.0,
            warm_start: WarmStart::None,
            warm_min: 1e-4,
            tau: 0.995,
            infeasibility_threshold: 1e8,
            tol_infeas: 1e-6,
            sparse_kernels: true,
        }
    }
}

impl Settings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::Settings`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), Error> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let checks = [
            ("max_iter", self.max_iter > 0),
            ("tol_stat", positive(self.tol_stat)),
            ("tol_eq", positive(self.tol_eq)),
            ("tol_ineq", positive(self.tol_ineq)),
            ("tol_comp", positive(self.tol_comp)),
            ("mu0", positive(self.mu0)),
            ("warm_min", positive(self.warm_min)),
            ("tau", self.tau > 0.0 && self.tau < 1.0),
            ("infeasibility_threshold", positive(self.infeasibility_threshold)),
            ("tol_infeas", positive(self.tol_infeas)),
        ];
        match checks.iter().find(|(_, ok)| !ok) {
            Some((field, _)) => Err(Error::Settings { field }),
            None => Ok(()),
        }
    }
}
