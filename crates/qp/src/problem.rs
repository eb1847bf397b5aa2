//! The data of an OCP-QP (HPIPM's `ocp_qp`), stages `k = 0..=N`:
//!
//! ```text
//! min  Σ_k ½ [x_k; u_k]ᵀ [Q_k S_k; S_kᵀ R_k] [x_k; u_k] + q_kᵀ x_k + r_kᵀ u_k
//!        + Σ_soft ½ Zl sl² + zl sl + ½ Zu su² + zu su
//! s.t. x_{k+1} = A_k x_k + B_k u_k + b_k                       k = 0..N-1
//!      lbu - sl ≤ u_k[idxbu] ≤ ubu + su,  lbx - sl ≤ x_k[idxbx] ≤ ubx + su
//!      lg - sl ≤ C_k x_k + D_k u_k ≤ ug + su,  sl, su ≥ 0     (slacks on soft rows only)
//! ```
//!
//! An infinite bound removes that side of the row. With `zl` (`zu`) above the row's multiplier
//! in the hard QP, the L1 penalty is exact: the slack stays zero whenever the hard QP is feasible.

use nalgebra::{DMatrix, DVector};

use crate::dims::Dims;

/// The data of one stage. The sizes follow [`crate::StageDims`]; `nx1` is `nx_{k+1}` (0 at the
/// last stage).
#[derive(Clone, Debug, PartialEq)]
pub struct StageData {
    /// `A_k`, `nx1 × nx`.
    pub a: DMatrix<f64>,
    /// `B_k`, `nx1 × nu`.
    pub b: DMatrix<f64>,
    /// `b_k`, `nx1`.
    pub b_off: DVector<f64>,
    /// `Q_k`, `nx × nx`, symmetric.
    pub q_xx: DMatrix<f64>,
    /// `S_k`, `nx × nu`: the cross term `x_kᵀ S_k u_k`.
    pub s_xu: DMatrix<f64>,
    /// `R_k`, `nu × nu`, symmetric.
    pub r_uu: DMatrix<f64>,
    /// `q_k`, `nx`.
    pub q: DVector<f64>,
    /// `r_k`, `nu`.
    pub r: DVector<f64>,
    /// Lower bounds on `u_k[idxbu]` (`-∞` for none).
    pub lbu: DVector<f64>,
    /// Upper bounds on `u_k[idxbu]` (`+∞` for none).
    pub ubu: DVector<f64>,
    /// Lower bounds on `x_k[idxbx]`.
    pub lbx: DVector<f64>,
    /// Upper bounds on `x_k[idxbx]`.
    pub ubx: DVector<f64>,
    /// `C_k`, `ng × nx`.
    pub c: DMatrix<f64>,
    /// `D_k`, `ng × nu`.
    pub d: DMatrix<f64>,
    /// `lg`, `ng`.
    pub lg: DVector<f64>,
    /// `ug`, `ng`.
    pub ug: DVector<f64>,
    /// L1 weights of the lower slacks, `ns`, in the order of `idxs`.
    pub zl: DVector<f64>,
    /// L1 weights of the upper slacks, `ns`.
    pub zu: DVector<f64>,
    /// L2 (diagonal) weights of the lower slacks, `ns`.
    pub zl2: DVector<f64>,
    /// L2 (diagonal) weights of the upper slacks, `ns`.
    pub zu2: DVector<f64>,
}

/// An OCP-QP: its dimensions and the data of every stage.
#[derive(Clone, Debug, PartialEq)]
pub struct OcpQp {
    dims: Dims,
    /// The stages `0..=N`. Their matrices have the sizes of [`OcpQp::dims`]; the solver checks them
    /// and answers a mismatch with [`crate::Status::InvalidData`].
    pub stages: Vec<StageData>,
}

impl OcpQp {
    /// A QP of these dimensions with zero data and infinite bounds (no constraint active), which
    /// the caller then fills in. This is the only allocation: a re-solve overwrites values.
    pub fn new(dims: &Dims) -> Self {
        let n = dims.horizon();
        let stages = (0..=n)
            .map(|k| {
                let s = dims.stage(k);
                let nx1 = dims.nx_next(k);
                let inf = |m| DVector::from_element(m, f64::INFINITY);
                StageData {
                    a: DMatrix::zeros(nx1, s.nx),
                    b: DMatrix::zeros(nx1, s.nu),
                    b_off: DVector::zeros(nx1),
                    q_xx: DMatrix::zeros(s.nx, s.nx),
                    s_xu: DMatrix::zeros(s.nx, s.nu),
                    r_uu: DMatrix::zeros(s.nu, s.nu),
                    q: DVector::zeros(s.nx),
                    r: DVector::zeros(s.nu),
                    lbu: -inf(s.nbu()),
                    ubu: inf(s.nbu()),
                    lbx: -inf(s.nbx()),
                    ubx: inf(s.nbx()),
                    c: DMatrix::zeros(s.ng, s.nx),
                    d: DMatrix::zeros(s.ng, s.nu),
                    lg: -inf(s.ng),
                    ug: inf(s.ng),
                    zl: DVector::zeros(s.ns()),
                    zu: DVector::zeros(s.ns()),
                    zl2: DVector::zeros(s.ns()),
                    zu2: DVector::zeros(s.ns()),
                }
            })
            .collect();
        Self {
            dims: dims.clone(),
            stages,
        }
    }

    /// The dimensions.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }

    /// Whether every matrix and vector has the size its dimensions say.
    pub fn sizes_match(&self) -> bool {
        let d = &self.dims;
        self.stages.len() == d.horizon() + 1
            && self.stages.iter().enumerate().all(|(k, st)| {
                let s = d.stage(k);
                let nx1 = d.nx_next(k);
                st.a.shape() == (nx1, s.nx)
                    && st.b.shape() == (nx1, s.nu)
                    && st.b_off.len() == nx1
                    && st.q_xx.shape() == (s.nx, s.nx)
                    && st.s_xu.shape() == (s.nx, s.nu)
                    && st.r_uu.shape() == (s.nu, s.nu)
                    && st.q.len() == s.nx
                    && st.r.len() == s.nu
                    && st.lbu.len() == s.nbu()
                    && st.ubu.len() == s.nbu()
                    && st.lbx.len() == s.nbx()
                    && st.ubx.len() == s.nbx()
                    && st.c.shape() == (s.ng, s.nx)
                    && st.d.shape() == (s.ng, s.nu)
                    && st.lg.len() == s.ng
                    && st.ug.len() == s.ng
                    && [&st.zl, &st.zu, &st.zl2, &st.zu2].iter().all(|v| v.len() == s.ns())
            })
    }

    /// Whether the data are usable: every matrix entry, vector entry and weight is finite, every
    /// bound is finite or an infinity of its side (`lb < +∞`, `ub > -∞`), `lb ≤ ub` on hard rows,
    /// and the slack weights are nonnegative.
    pub fn data_valid(&self) -> bool {
        let finite = |m: &[f64]| m.iter().all(|v| v.is_finite());
        self.stages.iter().enumerate().all(|(k, st)| {
            let s = self.dims.stage(k);
            let mats = [
                st.a.as_slice(),
                st.b.as_slice(),
                st.b_off.as_slice(),
                st.q_xx.as_slice(),
                st.s_xu.as_slice(),
                st.r_uu.as_slice(),
                st.q.as_slice(),
                st.r.as_slice(),
                st.c.as_slice(),
                st.d.as_slice(),
            ];
            let weights = [&st.zl, &st.zu, &st.zl2, &st.zu2];
            mats.iter().all(|m| finite(m))
                && weights.iter().all(|w| w.iter().all(|v| v.is_finite() && *v >= 0.0))
                && (0..s.nc()).all(|i| {
                    let (lb, ub) = self.bounds(k, i);
                    let soft = s.idxs.binary_search(&i).is_ok();
                    !lb.is_nan() && !ub.is_nan() && lb < f64::INFINITY && ub > f64::NEG_INFINITY && (soft || lb <= ub)
                })
        })
    }

    /// The bounds `(lb, ub)` of constraint `i` of stage `k` (numbered as in [`crate::dims`]).
    pub fn bounds(&self, k: usize, i: usize) -> (f64, f64) {
        let s = self.dims.stage(k);
        let st = &self.stages[k];
        let (nbu, nbx) = (s.nbu(), s.nbx());
        if i < nbu {
            (st.lbu[i], st.ubu[i])
        } else if i < nbu + nbx {
            (st.lbx[i - nbu], st.ubx[i - nbu])
        } else {
            (st.lg[i - nbu - nbx], st.ug[i - nbu - nbx])
        }
    }

    /// The value of constraint `i` of stage `k` at `(x, u)`.
    pub fn constraint_value(&self, k: usize, i: usize, x: &DVector<f64>, u: &DVector<f64>) -> f64 {
        let s = self.dims.stage(k);
        let st = &self.stages[k];
        let (nbu, nbx) = (s.nbu(), s.nbx());
        if i < nbu {
            u[s.idxbu[i]]
        } else if i < nbu + nbx {
            x[s.idxbx[i - nbu]]
        } else {
            let r = i - nbu - nbx;
            st.c.row(r).dot(&x.transpose()) + st.d.row(r).dot(&u.transpose())
        }
    }

    /// The objective at a primal point (`x`, `u`, and the slacks `sl`, `su` of the soft rows).
    pub fn objective(&self, x: &[DVector<f64>], u: &[DVector<f64>], sl: &[DVector<f64>], su: &[DVector<f64>]) -> f64 {
        self.stages
            .iter()
            .enumerate()
            .map(|(k, st)| {
                let (x, u) = (&x[k], &u[k]);
                0.5 * (x.dot(&(&st.q_xx * x)) + u.dot(&(&st.r_uu * u)))
                    + x.dot(&(&st.s_xu * u))
                    + st.q.dot(x)
                    + st.r.dot(u)
                    + (0..sl[k].len())
                        .map(|j| {
                            let (l, h) = (sl[k][j], su[k][j]);
                            0.5 * st.zl2[j] * l * l + st.zl[j] * l + 0.5 * st.zu2[j] * h * h + st.zu[j] * h
                        })
                        .sum::<f64>()
            })
            .sum()
    }
}
