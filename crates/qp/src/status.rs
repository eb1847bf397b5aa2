//! The outcome of a solve: a [`Status`] and an [`Info`] (Clarabel's `SolverStatus` and
//! `DefaultInfo`). A solver outcome is not an error; the caller decides what to print.

use std::time::Duration;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Status {
    /// Every residual is within its tolerance.
    Solved,
    /// The iteration cap was reached; the solution holds the last iterate.
    MaxIterations,
    /// The wall-clock limit passed; the solution holds the last iterate.
    DeadlineHit,
    /// The multipliers diverged along a certificate of primal infeasibility (a nonnegative
    /// combination of the hard rows and the dynamics that no point satisfies).
    PrimalInfeasible,
    /// A reduced stage Hessian (`R_k + B_kᵀ P_{k+1} B_k` with the barrier terms, or the first
    /// stage's full block) is not positive definite: the QP is not strictly convex on the
    /// subspace the dynamics leave free. The solution holds the last iterate before it.
    NotPositiveDefinite,
    /// The iteration broke down (a step that makes no progress, or a non-finite iterate); the
    /// solution holds the last finite iterate.
    NumericalTrouble,
    /// The input was refused before any work: a non-finite entry, a bound of the wrong side, a
    /// negative slack weight, or a size that does not match the workspace. The solution is
    /// unchanged.
    #[default]
    InvalidData,
}

/// What a solve did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Info {
    /// The status (the same as `solve` returned).
    pub status: Status,
    /// Interior-point iterations (Newton steps taken).
    pub iterations: usize,
    /// Stationarity residual at exit, `‖∇ℓ‖∞`.
    pub res_stat: f64,
    /// Dynamics residual at exit, `‖A x + B u + b − x⁺‖∞`.
    pub res_eq: f64,
    /// Inequality residual at exit.
    pub res_ineq: f64,
    /// Mean complementarity `μ` at exit.
    pub mu: f64,
    /// The objective at exit.
    pub objective: f64,
    /// Wall time of the whole solve.
    pub solve_time: Duration,
    /// Wall time spent building and factorizing the Riccati recursion.
    pub factor_time: Duration,
    /// Wall time spent in the Riccati solves (predictor and corrector).
    pub riccati_solve_time: Duration,
}
