//! The stage-wise regularisation of the exact Lagrangian Hessian (acados' `PROJECT`): each
//! stage's block `H_κ = [Q S; Sᵀ R]` that has an eigenvalue below `−ε_κ` is replaced by
//! `V max(Λ, ε_κ) Vᵀ`, its projection onto the matrices with no eigenvalue below `ε_κ`.
//!
//! Afterwards no stage block has an eigenvalue below `−ε_κ`, and the QP's Hessian, the sum of the
//! blocks (the stages' variables are disjoint; copies carried between stages are tied by identity
//! rows of the dynamics), has no negative curvature beyond that either. Only the blocks that need
//! it change: a block whose smallest eigenvalue is above `−ε_κ` (Cholesky of `H_κ + ε_κ I`) is
//! left as it is, which keeps the exact curvature of the cost, and the flat directions of the
//! slacks, in every other stage. `ε_κ = 1e-8 max(1, max |H_κ[i, i]|)`.
//!
//! Why: when the exact Hessian's QP is not convex (the band's and the spheres' rows curve the
//! wrong way), the SQP used the cost's Hessian alone, which drops all the rows' curvature and
//! converges only linearly (`docs/ocp.md`, "The Hessian's regularisation").

use nalgebra::DMatrix;
use nmpc_qp::{Dims, OcpQp, linalg};

/// The relative floor `ε_κ` of a stage's eigenvalues (module docs).
const FLOOR: f64 = 1e-8;

/// The memory of one stage's regularisation.
struct StageWork {
    nx: usize,
    nu: usize,
    h: DMatrix<f64>,
    v: DMatrix<f64>,
    w: Vec<f64>,
    /// The Cholesky test of `H + ε I`, then `Vᵀ`.
    chol: DMatrix<f64>,
    /// `V max(Λ, ε)`.
    scaled: DMatrix<f64>,
}

/// The stage-wise projection of one QP's Hessian (module docs), with its memory.
pub(crate) struct Regularizer {
    stages: Vec<StageWork>,
}

impl Regularizer {
    /// The regulariser of QPs of the dimensions `dims` (allocates; nothing after).
    pub(crate) fn new(dims: &Dims) -> Self {
        let stages = dims
            .stages()
            .iter()
            .map(|d| {
                let n = d.nx + d.nu;
                StageWork {
                    nx: d.nx,
                    nu: d.nu,
                    h: DMatrix::zeros(n, n),
                    v: DMatrix::zeros(n, n),
                    w: vec![0.0; n],
                    chol: DMatrix::zeros(n, n),
                    scaled: DMatrix::zeros(n, n),
                }
            })
            .collect();
        Self { stages }
    }

    /// Projects every stage block of `qp`'s Hessian with an eigenvalue below `−ε_κ` (module
    /// docs). Returns how many blocks changed, or `None` when an eigen-decomposition did not
    /// converge (a non-finite block). No allocation.
    pub(crate) fn project(&mut self, qp: &mut OcpQp) -> Option<usize> {
        let mut changed = 0;
        for (st, wk) in qp.stages.iter_mut().zip(&mut self.stages) {
            let (nx, nu) = (wk.nx, wk.nu);
            let n = nx + nu;
            if n == 0 {
                continue;
            }
            // H = [Q S; Sᵀ R].
            wk.h.view_mut((0, 0), (nx, nx)).copy_from(&st.q_xx);
            wk.h.view_mut((0, nx), (nx, nu)).copy_from(&st.s_xu);
            wk.h.view_mut((nx, 0), (nu, nx)).tr_copy_from(&st.s_xu);
            wk.h.view_mut((nx, nx), (nu, nu)).copy_from(&st.r_uu);
            let eps = FLOOR * (0..n).fold(1.0f64, |a, i| a.max(wk.h[(i, i)].abs()));
            wk.chol.copy_from(&wk.h);
            for i in 0..n {
                wk.chol[(i, i)] += eps;
            }
            if linalg::cholesky_partial(&mut wk.chol, n) {
                continue;
            }
            linalg::sym_eigen_jacobi(&mut wk.h, &mut wk.v, &mut wk.w)?;
            // H = V max(Λ, ε) Vᵀ as (V D) Vᵀ, the lower triangle, then mirrored.
            for j in 0..n {
                let d = wk.w[j].max(eps);
                for i in 0..n {
                    wk.scaled[(i, j)] = wk.v[(i, j)] * d;
                }
            }
            wk.v.transpose_to(&mut wk.chol);
            wk.h.fill(0.0);
            linalg::gemm_nn_lower_add(&wk.scaled, &wk.chol, &mut wk.h);
            linalg::symmetrize_trailing(&mut wk.h, 0);
            st.q_xx.copy_from(&wk.h.view((0, 0), (nx, nx)));
            st.s_xu.copy_from(&wk.h.view((0, nx), (nx, nu)));
            st.r_uu.copy_from(&wk.h.view((nx, nx), (nu, nu)));
            changed += 1;
        }
        Some(changed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nmpc_qp::StageDims;

    /// A QP of two stages whose second block `[Q S; Sᵀ R]` is indefinite and whose first is
    /// positive semidefinite with a flat direction.
    fn qp() -> (Dims, OcpQp, DMatrix<f64>) {
        let dims = Dims::new(vec![StageDims::new(0, 2), StageDims::new(3, 2)]).expect("dims");
        let mut qp = OcpQp::new(&dims);
        qp.stages[0].r_uu = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        let h = DMatrix::from_row_slice(
            5,
            5,
            &[
                4.0, 1.0, 0.0, 0.5, 0.0, //
                1.0, -2.0, 0.3, 0.0, 1.0, //
                0.0, 0.3, 1.0, 0.0, 0.0, //
                0.5, 0.0, 0.0, 2.0, -0.7, //
                0.0, 1.0, 0.0, -0.7, -1.0,
            ],
        );
        qp.stages[1].q_xx = h.view((0, 0), (3, 3)).into_owned();
        qp.stages[1].s_xu = h.view((0, 3), (3, 2)).into_owned();
        qp.stages[1].r_uu = h.view((3, 3), (2, 2)).into_owned();
        (dims, qp, h)
    }

    #[test]
    fn only_the_indefinite_block_is_projected_onto_its_nearest_semidefinite_matrix() {
        let (dims, mut qp, h) = qp();
        let flat = qp.stages[0].r_uu.clone();
        let mut reg = Regularizer::new(&dims);
        assert_eq!(reg.project(&mut qp), Some(1));
        assert_eq!(qp.stages[0].r_uu, flat, "a semidefinite block is left alone");
        let st = &qp.stages[1];
        let mut got = DMatrix::zeros(5, 5);
        got.view_mut((0, 0), (3, 3)).copy_from(&st.q_xx);
        got.view_mut((0, 3), (3, 2)).copy_from(&st.s_xu);
        got.view_mut((3, 0), (2, 3)).copy_from(&st.s_xu.transpose());
        got.view_mut((3, 3), (2, 2)).copy_from(&st.r_uu);
        // The oracle: nalgebra's eigen-decomposition, negative eigenvalues raised to ε.
        let eig = nalgebra::SymmetricEigen::new(h.clone());
        let eps = FLOOR * 4.0;
        let want = &eig.eigenvectors
            * DMatrix::from_diagonal(&eig.eigenvalues.map(|l| l.max(eps)))
            * eig.eigenvectors.transpose();
        assert!((&got - &want).amax() < 1e-12, "{got} against {want}");
        assert!(got.clone().symmetric_eigenvalues().min() >= eps * (1.0 - 1e-6));
    }

    #[test]
    fn a_non_finite_block_is_refused() {
        let (dims, mut qp, _) = qp();
        qp.stages[1].q_xx[(0, 0)] = f64::NAN;
        assert_eq!(Regularizer::new(&dims).project(&mut qp), None);
    }
}
