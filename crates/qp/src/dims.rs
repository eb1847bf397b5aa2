//! The dimensions of an OCP-QP (HPIPM's `ocp_qp_dim`): per stage `k = 0..=N` the sizes `nx_k`,
//! `nu_k`, which components of `x_k` and `u_k` are box-bounded, how many general rows
//! `lg ≤ C_k x_k + D_k u_k ≤ ug` there are, and which of the stage's constraints are soft.
//!
//! The constraints of a stage are numbered in one list, `nc = nbu + nbx + ng` long: first the
//! bounds on `u_k[idxbu]`, then the bounds on `x_k[idxbx]`, then the general rows. Soft rows name
//! their constraint by this number ([`StageDims::idxs`]).

use crate::Error;

/// The sizes of one stage.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct StageDims {
    /// `nx_k`, the state size. `nx_0 = 0` is allowed (a fixed initial state folded into `b_0`).
    pub nx: usize,
    /// `nu_k`, the input size (`nu_N` may be nonzero; it has no dynamics).
    pub nu: usize,
    /// The components of `u_k` with box bounds, in the order of `lbu`/`ubu`.
    pub idxbu: Vec<usize>,
    /// The components of `x_k` with box bounds, in the order of `lbx`/`ubx`.
    pub idxbx: Vec<usize>,
    /// `ng_k`, the number of general rows.
    pub ng: usize,
    /// The soft constraints, as indices into the stage's constraint list (module docs), ascending.
    pub idxs: Vec<usize>,
}

impl StageDims {
    /// A stage with `nx` states, `nu` inputs and no constraints.
    pub fn new(nx: usize, nu: usize) -> Self {
        Self {
            nx,
            nu,
            ..Self::default()
        }
    }

    /// Bounds on every component of `u_k`.
    pub fn with_all_box_u(mut self) -> Self {
        self.idxbu = (0..self.nu).collect();
        self
    }

    /// Bounds on the components `idx` of `x_k`.
    pub fn with_box_x(mut self, idx: &[usize]) -> Self {
        self.idxbx = idx.to_vec();
        self
    }

    /// Bounds on the components `idx` of `u_k`.
    pub fn with_box_u(mut self, idx: &[usize]) -> Self {
        self.idxbu = idx.to_vec();
        self
    }

    /// `ng` general rows.
    pub fn with_general(mut self, ng: usize) -> Self {
        self.ng = ng;
        self
    }

    /// Makes the constraints `idx` (module docs) soft.
    pub fn with_soft(mut self, idx: &[usize]) -> Self {
        self.idxs = idx.to_vec();
        self
    }

    /// `nbu`, the number of bounded inputs.
    pub fn nbu(&self) -> usize {
        self.idxbu.len()
    }

    /// `nbx`, the number of bounded states.
    pub fn nbx(&self) -> usize {
        self.idxbx.len()
    }

    /// `nc = nbu + nbx + ng`, the number of constraints (each two-sided).
    pub fn nc(&self) -> usize {
        self.idxbu.len() + self.idxbx.len() + self.ng
    }

    /// `ns`, the number of soft constraints.
    pub fn ns(&self) -> usize {
        self.idxs.len()
    }

    /// `nv = nu + nx`, the size of the stage vector `w_k = [u_k; x_k]`.
    pub fn nv(&self) -> usize {
        self.nu + self.nx
    }
}

/// The dimensions of an OCP-QP with `N + 1` stages, validated.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dims {
    stages: Vec<StageDims>,
}

impl Dims {
    /// Validates the stage sizes (`N + 1` stages, `N ≥ 0`).
    ///
    /// # Errors
    /// [`Error::Dims`] when there is no stage, an index is out of range or repeated, or the soft
    /// indices are not ascending.
    pub fn new(stages: Vec<StageDims>) -> Result<Self, Error> {
        if stages.is_empty() {
            return Err(Error::Dims {
                stage: 0,
                what: "a QP needs at least one stage",
            });
        }
        for (k, s) in stages.iter().enumerate() {
            let bad = |what| Err(Error::Dims { stage: k, what });
            if !distinct_below(&s.idxbu, s.nu) {
                return bad("idxbu: an index is out of range or repeated");
            }
            if !distinct_below(&s.idxbx, s.nx) {
                return bad("idxbx: an index is out of range or repeated");
            }
            if !strictly_ascending_below(&s.idxs, s.nc()) {
                return bad("idxs: soft indices must be ascending and below nbu + nbx + ng");
            }
        }
        Ok(Self { stages })
    }

    /// `N + 1` stages of the same size: `nx`, `nu` (none at the last stage), every input
    /// bounded, the states `idxbx` bounded, `ng` general rows, the constraints `idxs` soft.
    ///
    /// # Errors
    /// As [`Dims::new`].
    pub fn uniform(n: usize, nx: usize, nu: usize, idxbx: &[usize], ng: usize, idxs: &[usize]) -> Result<Self, Error> {
        let stage = |nu: usize| {
            StageDims::new(nx, nu)
                .with_all_box_u()
                .with_box_x(idxbx)
                .with_general(ng)
        };
        let mut stages: Vec<StageDims> = (0..n).map(|_| stage(nu).with_soft(idxs)).collect();
        // The last stage has no input: its soft indices shift down by the missing input bounds.
        let last = stage(0);
        let shifted: Vec<usize> = idxs.iter().filter(|&&i| i >= nu).map(|&i| i - nu).collect();
        stages.push(last.with_soft(&shifted));
        Self::new(stages)
    }

    /// `N`, the number of intervals (stages minus one).
    pub fn horizon(&self) -> usize {
        self.stages.len() - 1
    }

    /// The stages, `0..=N`.
    pub fn stages(&self) -> &[StageDims] {
        &self.stages
    }

    /// Stage `k`.
    pub fn stage(&self, k: usize) -> &StageDims {
        &self.stages[k]
    }

    /// `nx_{k+1}`, the size of the state stage `k` maps to (0 for the last stage).
    pub fn nx_next(&self, k: usize) -> usize {
        self.stages.get(k + 1).map_or(0, |s| s.nx)
    }

    /// The total number of primal variables (states, inputs and soft slacks, both sides).
    pub fn num_variables(&self) -> usize {
        self.stages.iter().map(|s| s.nv() + 2 * s.ns()).sum()
    }
}

fn distinct_below(idx: &[usize], n: usize) -> bool {
    idx.iter().all(|&i| i < n) && (1..idx.len()).all(|a| !idx[..a].contains(&idx[a]))
}

fn strictly_ascending_below(idx: &[usize], n: usize) -> bool {
    idx.iter().all(|&i| i < n) && idx.windows(2).all(|w| w[0] < w[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_stage() {
        let bad = vec![StageDims::new(2, 1), StageDims::new(2, 0).with_box_x(&[2])];
        assert!(matches!(Dims::new(bad), Err(Error::Dims { stage: 1, .. })));
        let repeated = vec![StageDims::new(2, 1).with_box_x(&[1, 1])];
        assert!(Dims::new(repeated).is_err());
        let soft = vec![StageDims::new(2, 1).with_all_box_u().with_soft(&[1])];
        assert!(Dims::new(soft).is_err());
        assert!(Dims::new(vec![]).is_err());
    }

    #[test]
    fn uniform_shifts_the_last_stage_soft_rows() {
        let d = Dims::uniform(3, 4, 2, &[0, 1], 2, &[1, 4, 5]).expect("valid");
        assert_eq!(d.horizon(), 3);
        assert_eq!(d.stage(0).nc(), 6);
        assert_eq!(d.stage(3).nc(), 4);
        assert_eq!(d.stage(3).idxs, vec![2, 3]);
        assert_eq!(d.num_variables(), 3 * (6 + 6) + 4 + 4);
    }
}
