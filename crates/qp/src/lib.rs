//! # nmpc-qp: a stage-structured QP solver
//!
//! Solves the OCP-QP of HPIPM ([`problem`]): stages `k = 0..=N` with linear dynamics, a
//! quadratic stage cost with cross terms, box bounds, general rows and soft rows with exact L1
//! and L2 penalties. The method is a primal-dual interior point with Mehrotra's
//! predictor-corrector ([`ipm`]); each Newton step is one Riccati recursion over the stages
//! ([`riccati`]) after the slacks and inequality multipliers are eliminated stage by stage
//! ([`step`]), so one iteration costs `O(N (nx + nu)³)`.
//!
//! Five types, as in HPIPM: [`Dims`] (sizes), [`OcpQp`] (data), [`Solution`], [`Settings`] and
//! [`Workspace`] (all memory, sized from the dimensions once). [`solve`] is a function of its
//! inputs that allocates nothing, does no I/O and takes no lock; every outcome is a [`Status`]
//! with an [`Info`].
//!
//! ```
//! use nmpc_qp::{Dims, OcpQp, Settings, Solution, StageDims, Status, Workspace, solve};
//! // min ½ (x1² + u0²) s.t. x1 = 1 + u0, |u0| ≤ 0.2: the bound is active, u0 = −0.2.
//! let dims = Dims::new(vec![StageDims::new(0, 1).with_all_box_u(), StageDims::new(1, 0)])?;
//! let mut qp = OcpQp::new(&dims);
//! qp.stages[0].b[(0, 0)] = 1.0;
//! qp.stages[0].b_off[0] = 1.0;
//! qp.stages[0].r_uu[(0, 0)] = 1.0;
//! qp.stages[0].lbu[0] = -0.2;
//! qp.stages[0].ubu[0] = 0.2;
//! qp.stages[1].q_xx[(0, 0)] = 1.0;
//! let mut ws = Workspace::new(&dims, Settings::default())?;
//! let mut sol = Solution::new(&dims);
//! assert_eq!(solve(&mut ws, &qp, &mut sol), Status::Solved);
//! assert!((sol.u[0][0] + 0.2).abs() < 1e-8);
//! assert!((sol.x[1][0] - 0.8).abs() < 1e-8);
//! # Ok::<(), nmpc_qp::Error>(())
//! ```

#![deny(missing_docs)]

mod colsparse;
pub mod dims;
pub mod ipm;
pub mod kkt;
pub mod linalg;
pub mod problem;
mod residuals;
pub mod riccati;
pub mod settings;
pub mod solution;
pub mod sparse;
pub mod status;
pub mod step;
pub mod workspace;

pub use colsparse::SPARSE_DENSITY;
pub use dims::{Dims, StageDims};
pub use ipm::{solve, solve_until};
pub use kkt::{KktResiduals, kkt_residuals};
pub use problem::{OcpQp, StageData};
pub use settings::{Settings, WarmStart};
pub use solution::Solution;
pub use status::{Info, Status};
pub use workspace::Workspace;

/// A set-up error (a solve's outcome is a [`Status`], not an error).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The dimensions are inconsistent.
    #[error("stage {stage}: {what}")]
    Dims {
        /// The stage.
        stage: usize,
        /// What is wrong.
        what: &'static str,
    },
    /// A setting is out of range.
    #[error("setting {field} is out of range")]
    Settings {
        /// The field.
        field: &'static str,
    },
}

// A workspace moves between threads; each solve works on its own.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Workspace>();
    send::<OcpQp>();
    send::<Solution>();
};
