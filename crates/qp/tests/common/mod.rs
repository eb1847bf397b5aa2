//! Shared by the QP tests and the QP benchmarks (which include these files by `#[path]`):
//! random OCP-QPs that are feasible by construction, and Clarabel, the independent oracle, on the
//! same QPs in their sparse form.

#![allow(dead_code)] // each test file uses a subset

pub mod decomposed;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
use nalgebra::{DMatrix, DVector};
use nmpc_qp::sparse::{Csc, SparseQp};
use nmpc_qp::{Dims, OcpQp, Settings, Solution, StageDims};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The default settings with every tolerance at 1e-10, for comparisons with the oracle.
pub fn tight() -> Settings {
    Settings {
        tol_stat: 1e-10,
        tol_eq: 1e-10,
        tol_ineq: 1e-10,
        tol_comp: 1e-10,
        max_iter: 100,
        ..Settings::default()
    }
}

/// The shape of a random QP.
#[derive(Clone, Debug)]
pub struct Shape {
    /// Intervals.
    pub n: usize,
    /// State size per stage (`nx_0` may be 0), or `None` for random 1..=5 per stage.
    pub nx: Option<usize>,
    /// Input size, or `None` for random 0..=3 per stage.
    pub nu: Option<usize>,
    /// Whether `x_0` is a variable (else `nx_0 = 0`).
    pub free_x0: bool,
    /// General rows per stage (at most).
    pub ng: usize,
    /// The probability that a constraint is soft.
    pub p_soft: f64,
    /// The probability that a bound side is infinite.
    pub p_inf: f64,
    /// The probability that a soft row's bounds exclude the reference (the hard row would be
    /// violated there).
    pub p_violated: f64,
    /// The smallest eigenvalue added to each stage Hessian (0 gives semidefinite costs).
    pub delta: f64,
}

impl Default for Shape {
    fn default() -> Self {
        Self {
            n: 5,
            nx: None,
            nu: None,
            free_x0: true,
            ng: 2,
            p_soft: 0.3,
            p_inf: 0.2,
            p_violated: 0.3,
            delta: 0.1,
        }
    }
}

/// A random OCP-QP of `shape`: random dynamics, a random positive definite (or semidefinite)
/// cost, and bounds around a random trajectory of the dynamics, so that the hard rows are
/// strictly feasible.
pub fn random_qp(shape: &Shape, seed: u64) -> OcpQp {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut stages = Vec::new();
    for k in 0..=shape.n {
        let nx = if k == 0 && !shape.free_x0 {
            0
        } else {
            shape.nx.unwrap_or_else(|| rng.random_range(1..=5))
        };
        let nu = if k == shape.n {
            0
        } else {
            shape.nu.unwrap_or_else(|| rng.random_range(0..=3))
        };
        let idxbu: Vec<usize> = (0..nu).filter(|_| rng.random_bool(0.7)).collect();
        let idxbx: Vec<usize> = (0..nx).filter(|_| rng.random_bool(0.5)).collect();
        let ng = rng.random_range(0..=shape.ng);
        let nc = idxbu.len() + idxbx.len() + ng;
        let idxs: Vec<usize> = (0..nc).filter(|_| rng.random_bool(shape.p_soft)).collect();
        stages.push(
            StageDims::new(nx, nu)
                .with_box_u(&idxbu)
                .with_box_x(&idxbx)
                .with_general(ng)
                .with_soft(&idxs),
        );
    }
    let dims = Dims::new(stages).expect("valid dims");
    let mut qp = OcpQp::new(&dims);
    let uni = |rng: &mut StdRng, r: f64| rng.random_range(-r..r);
    // A reference trajectory of the dynamics.
    let mut xs: Vec<DVector<f64>> = Vec::new();
    let mut us: Vec<DVector<f64>> = Vec::new();
    for k in 0..=shape.n {
        let s = dims.stage(k).clone();
        let x = if k == 0 {
            DVector::from_fn(s.nx, |_, _| uni(&mut rng, 1.0))
        } else {
            let prev = &qp.stages[k - 1];
            &prev.a * &xs[k - 1] + &prev.b * &us[k - 1] + &prev.b_off
        };
        let u = DVector::from_fn(s.nu, |_, _| uni(&mut rng, 1.0));
        let st = &mut qp.stages[k];
        let nx1 = dims.nx_next(k);
        st.a = DMatrix::from_fn(nx1, s.nx, |i, j| {
            (if i == j { 1.0 } else { 0.0 }) + 0.3 * uni(&mut rng, 1.0)
        });
        st.b = DMatrix::from_fn(nx1, s.nu, |_, _| uni(&mut rng, 1.0));
        st.b_off = DVector::from_fn(nx1, |_, _| uni(&mut rng, 0.5));
        let nv = s.nv();
        let f = DMatrix::from_fn(nv, nv, |_, _| uni(&mut rng, 1.0));
        let mut h = &f * f.transpose() * 0.5;
        for i in 0..nv {
            h[(i, i)] += shape.delta;
        }
        st.r_uu = h.view((0, 0), (s.nu, s.nu)).into_owned();
        st.s_xu = h.view((s.nu, 0), (s.nx, s.nu)).into_owned();
        st.q_xx = h.view((s.nu, s.nu), (s.nx, s.nx)).into_owned();
        st.q = DVector::from_fn(s.nx, |_, _| uni(&mut rng, 2.0));
        st.r = DVector::from_fn(s.nu, |_, _| uni(&mut rng, 2.0));
        st.c = DMatrix::from_fn(s.ng, s.nx, |_, _| uni(&mut rng, 1.0));
        st.d = DMatrix::from_fn(s.ng, s.nu, |_, _| uni(&mut rng, 1.0));
        xs.push(x);
        us.push(u);
    }
    for k in 0..=shape.n {
        let s = dims.stage(k).clone();
        let mut lb = Vec::new();
        let mut ub = Vec::new();
        for i in 0..s.nc() {
            let v = qp.constraint_value(k, i, &xs[k], &us[k]);
            let soft = s.idxs.contains(&i);
            let mut l = v - rng.random_range(0.05..1.0);
            let mut h = v + rng.random_range(0.05..1.0);
            if soft && rng.random_bool(shape.p_violated) {
                // A hard row here would be violated at the reference (and maybe everywhere).
                if rng.random_bool(0.5) {
                    l = v + rng.random_range(0.1..0.5);
                    h = l + rng.random_range(0.0..0.3);
                } else {
                    h = v - rng.random_range(0.1..0.5);
                    l = h - rng.random_range(0.0..0.3);
                }
            }
            if rng.random_bool(shape.p_inf) {
                l = f64::NEG_INFINITY;
            } else if rng.random_bool(shape.p_inf) {
                h = f64::INFINITY;
            }
            lb.push(l);
            ub.push(h);
        }
        let st = &mut qp.stages[k];
        let (nbu, nbx) = (s.nbu(), s.nbx());
        for i in 0..s.nc() {
            if i < nbu {
                st.lbu[i] = lb[i];
                st.ubu[i] = ub[i];
            } else if i < nbu + nbx {
                st.lbx[i - nbu] = lb[i];
                st.ubx[i - nbu] = ub[i];
            } else {
                st.lg[i - nbu - nbx] = lb[i];
                st.ug[i - nbu - nbx] = ub[i];
            }
        }
        for j in 0..s.ns() {
            st.zl[j] = rng.random_range(0.1..10.0);
            st.zu[j] = rng.random_range(0.1..10.0);
            st.zl2[j] = if rng.random_bool(0.5) {
                rng.random_range(0.0..2.0)
            } else {
                0.0
            };
            st.zu2[j] = if rng.random_bool(0.5) {
                rng.random_range(0.0..2.0)
            } else {
                0.0
            };
        }
    }
    qp
}

fn to_clarabel(m: &Csc) -> CscMatrix<f64> {
    CscMatrix::new(m.nrows, m.ncols, m.colptr.clone(), m.rowval.clone(), m.nzval.clone())
}

/// A Clarabel solver set up on the sparse form of `qp`, tolerances tight for an oracle.
pub fn clarabel_solver(qp: &OcpQp, tol: f64) -> (DefaultSolver<f64>, SparseQp) {
    let sp = SparseQp::from_ocp(qp);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol)
        .max_iter(400)
        .build()
        .expect("settings");
    let cones = [ZeroConeT(sp.n_eq), NonnegativeConeT(sp.n_ineq)];
    let solver = DefaultSolver::new(&to_clarabel(&sp.p), &sp.c, &to_clarabel(&sp.a), &sp.b, &cones, settings)
        .expect("clarabel set-up");
    (solver, sp)
}

/// Clarabel's optimum of `qp`: its status, objective and primal solution.
pub fn clarabel_optimum(qp: &OcpQp) -> (SolverStatus, f64, Solution) {
    let (mut solver, sp) = clarabel_solver(qp, 1e-11);
    solver.solve();
    let mut sol = Solution::new(qp.dims());
    sp.primal_into(&solver.solution.x, qp, &mut sol);
    (solver.solution.status, solver.solution.obj_val, sol)
}

/// The largest difference of the primal points, relative to `max(1, ‖·‖∞)`.
pub fn primal_distance(a: &Solution, b: &Solution) -> f64 {
    let mut diff: f64 = 0.0;
    let mut size: f64 = 1.0;
    for (va, vb) in [(&a.x, &b.x), (&a.u, &b.u)] {
        for (x, y) in va.iter().zip(vb.iter()) {
            if !x.is_empty() {
                diff = diff.max((x - y).amax());
                size = size.max(y.amax());
            }
        }
    }
    diff / size
}
