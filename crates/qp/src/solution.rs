//! The primal-dual solution of an OCP-QP (HPIPM's `ocp_qp_sol`).
//!
//! Signs: the Lagrangian is
//! `ℓ = f + Σ_k π_kᵀ (A_k x_k + B_k u_k + b_k − x_{k+1})
//!        − λlᵀ (c − lb + sl) − λuᵀ (ub − c + su) − λslᵀ sl − λsuᵀ su`,
//! with `c` a stage's constraint values, so every inequality multiplier is nonnegative and
//! `π_k` is the costate of `x_{k+1}` (the gradient of the cost-to-go).

use nalgebra::DVector;

use crate::dims::Dims;

/// A primal-dual point. It is the solver's output and, with a warm start, its input.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// `x_k`, `k = 0..=N`.
    pub x: Vec<DVector<f64>>,
    /// `u_k`, `k = 0..=N`.
    pub u: Vec<DVector<f64>>,
    /// Lower slacks of the soft rows, per stage in the order of `idxs`.
    pub sl: Vec<DVector<f64>>,
    /// Upper slacks of the soft rows.
    pub su: Vec<DVector<f64>>,
    /// `π_k`, the multiplier of the dynamics `k → k + 1` (`nx_{k+1}`), `k = 0..N-1`.
    pub pi: Vec<DVector<f64>>,
    /// Multipliers of the lower sides of every constraint (`nc` per stage; 0 where the side is
    /// infinite).
    pub lam_lb: Vec<DVector<f64>>,
    /// Multipliers of the upper sides.
    pub lam_ub: Vec<DVector<f64>>,
    /// Multipliers of `sl ≥ 0`.
    pub lam_sl: Vec<DVector<f64>>,
    /// Multipliers of `su ≥ 0`.
    pub lam_su: Vec<DVector<f64>>,
    /// Slacks of the lower sides, `t = c − lb + sl ≥ 0` (kept for a primal-dual warm start).
    pub t_lb: Vec<DVector<f64>>,
    /// Slacks of the upper sides, `t = ub − c + su ≥ 0`.
    pub t_ub: Vec<DVector<f64>>,
}

impl Solution {
    /// A zero point of these dimensions (multipliers zero, inequality slacks one).
    pub fn new(dims: &Dims) -> Self {
        let per = |f: &dyn Fn(usize) -> usize| -> Vec<DVector<f64>> {
            (0..=dims.horizon()).map(|k| DVector::zeros(f(k))).collect()
        };
        let ones = |f: &dyn Fn(usize) -> usize| -> Vec<DVector<f64>> {
            (0..=dims.horizon()).map(|k| DVector::from_element(f(k), 1.0)).collect()
        };
        Self {
            x: per(&|k| dims.stage(k).nx),
            u: per(&|k| dims.stage(k).nu),
            sl: per(&|k| dims.stage(k).ns()),
            su: per(&|k| dims.stage(k).ns()),
            pi: (0..dims.horizon()).map(|k| DVector::zeros(dims.nx_next(k))).collect(),
            lam_lb: per(&|k| dims.stage(k).nc()),
            lam_ub: per(&|k| dims.stage(k).nc()),
            lam_sl: per(&|k| dims.stage(k).ns()),
            lam_su: per(&|k| dims.stage(k).ns()),
            t_lb: ones(&|k| dims.stage(k).nc()),
            t_ub: ones(&|k| dims.stage(k).nc()),
        }
    }

    /// Whether every vector has the size of `dims`.
    pub fn sizes_match(&self, dims: &Dims) -> bool {
        let n = dims.horizon();
        let all = |v: &[DVector<f64>], f: &dyn Fn(usize) -> usize| {
            v.len() == n + 1 && v.iter().enumerate().all(|(k, e)| e.len() == f(k))
        };
        all(&self.x, &|k| dims.stage(k).nx)
            && all(&self.u, &|k| dims.stage(k).nu)
            && all(&self.sl, &|k| dims.stage(k).ns())
            && all(&self.su, &|k| dims.stage(k).ns())
            && self.pi.len() == n
            && self.pi.iter().enumerate().all(|(k, p)| p.len() == dims.nx_next(k))
            && all(&self.lam_lb, &|k| dims.stage(k).nc())
            && all(&self.lam_ub, &|k| dims.stage(k).nc())
            && all(&self.lam_sl, &|k| dims.stage(k).ns())
            && all(&self.lam_su, &|k| dims.stage(k).ns())
            && all(&self.t_lb, &|k| dims.stage(k).nc())
            && all(&self.t_ub, &|k| dims.stage(k).nc())
    }
}
