//! The stage-wise form of an OCP's NLP: the map from the NLP's variables, rows and derivative
//! entries to the blocks of an OCP-QP ([`nmpc_qp::OcpQp`]), built once from the sparsity patterns
//! the OCP hands IPOPT (`docs/ocp.md`, "The stage-wise form").
//!
//! Every variable has a home stage (a state `x_κ`, an input `u_κ`, or a slack of stage `κ`,
//! which is an input there). A row or a Hessian entry that couples stages is put at the latest
//! stage it touches, and each earlier variable it needs is carried to that stage as a copy in the
//! state, with an identity row of the dynamics. That is how the acceleration and jerk rows get
//! their input history `u_{κ−1}, u_{κ−2}`, and how the barrier rows of the spheres and the band,
//! which couple `p_κ` with `p_{κ−1}`, become rows of stage `κ`. Variables fixed by their bounds
//! (`x_0`, and `u_0` while the first input is fixed) take no step and are left out.
//!
//! In the QP the unknowns are the steps `Δ` from the linearisation point `x̄`:
//! a dynamics row `x_{κ+1,i} − F_i(x_κ, u_κ) = 0` gives `Δx_{κ+1,i} = −∇F_i… Δ − g_r(x̄)`, a general
//! row `g_l ≤ g(x) ≤ g_u` gives `g_l − g(x̄) ≤ ∇g Δ ≤ g_u − g(x̄)`, a bound gives a box of its own
//! stage, and the Lagrangian Hessian's entries go into the `Q`, `S`, `R` of their stage.

use crate::ipopt::{INFINITY, Nlp, Point};
use crate::problem::Layout;
use nmpc_qp::{Dims, OcpQp, Solution, StageDims};

/// Where a variable of the NLP lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Home {
    pub stage: usize,
    /// An input of its stage (else a state).
    pub input: bool,
}

/// The homes of the variables and, for each row, the interval whose dynamics it is (if it is).
pub(crate) fn homes(l: &Layout) -> (Vec<Home>, Vec<Option<usize>>) {
    let mut vars = vec![Home { stage: 0, input: true }; l.variables()];
    for kappa in 0..=l.k {
        for i in 0..l.nx {
            vars[l.x(kappa) + i] = Home {
                stage: kappa,
                input: false,
            };
        }
        if kappa < l.k {
            for i in 0..l.m {
                vars[l.u(kappa) + i] = Home {
                    stage: kappa,
                    input: true,
                };
            }
        }
    }
    for kappa in 1..=l.k {
        let slack = Home {
            stage: kappa,
            input: true,
        };
        if l.has_slacks() {
            vars[l.slack(kappa)] = slack;
        }
        if l.band_rows {
            vars[l.band_slack(kappa)] = slack;
        }
    }
    let mut rows = vec![None; l.constraints()];
    for kappa in 0..l.k {
        for i in 0..l.nx {
            rows[l.row_dynamics(kappa) + i] = Some(kappa);
        }
    }
    (vars, rows)
}

/// A position in a stage's vector: `x[i]` or `u[i]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Slot {
    X(usize),
    U(usize),
}

/// Where one Jacobian entry goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum JacTarget {
    /// A fixed variable, a row of fixed variables only, or the `+1` of a dynamics row.
    Skip,
    /// `A_k[i, j]` (negated: the row is `x⁺ − F`).
    A(usize, usize, usize),
    /// `B_k[i, j]` (negated).
    B(usize, usize, usize),
    /// `C_k[i, j]`.
    C(usize, usize, usize),
    /// `D_k[i, j]`.
    D(usize, usize, usize),
}

/// Where a row's value and multiplier go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowTarget {
    /// A row of fixed variables only (its value cannot change; it is not in the QP).
    None,
    /// Dynamics of interval `k`, component `i` of `x_{k+1}`.
    Dynamics(usize, usize),
    /// General row `i` of stage `k`.
    General(usize, usize),
}

/// A write of one Hessian entry: `(stage, block, i, j)`, block 0 `Q`, 1 `S`, 2 `R`.
type HessWrite = Option<(usize, u8, usize, usize)>;

/// The map of one pattern of fixed variables (module docs).
pub(crate) struct Staging {
    /// The variables fixed when this map was built (their bounds are equal).
    fixed: Vec<bool>,
    /// The home slot of every free variable.
    own: Vec<Option<(usize, Slot)>>,
    rows: Vec<RowTarget>,
    jac: Vec<JacTarget>,
    /// Hessian entry `n`: up to two `(stage, block, i, j)` writes (block 0 Q, 1 S, 2 R).
    hess: Vec<[HessWrite; 2]>,
    /// The identity rows that carry copies: `(stage, i, slot at the stage)`.
    carries: Vec<(usize, usize, Slot)>,
    dims: Dims,
}

impl Staging {
    /// The map for the NLP `nlp` whose variables `fixed` are fixed.
    pub(crate) fn new<P: Nlp>(nlp: &P, homes: &[Home], dynamics: &[Option<usize>], fixed: &[bool]) -> Self {
        let sizes = nlp.sizes();
        let (n, m) = (sizes.variables, sizes.constraints);
        let stages = homes.iter().map(|h| h.stage).max().unwrap_or(0) + 1;
        let mut jr = vec![0i32; sizes.jacobian_nonzeros];
        let mut jc = vec![0i32; sizes.jacobian_nonzeros];
        nlp.jacobian_structure(&mut jr, &mut jc);
        let mut hr = vec![0i32; sizes.hessian_nonzeros];
        let mut hc = vec![0i32; sizes.hessian_nonzeros];
        nlp.hessian_structure(&mut hr, &mut hc);
        let idx = |v: i32| usize::try_from(v).unwrap_or(0);
        let free = |v: usize| !fixed[v];

        // The variable each dynamics row defines: its state of the next stage.
        let mut defined: Vec<Option<usize>> = vec![None; m];
        for e in 0..jr.len() {
            let (r, v) = (idx(jr[e]), idx(jc[e]));
            if let Some(kappa) = dynamics[r]
                && homes[v].stage == kappa + 1
                && !homes[v].input
                && free(v)
            {
                debug_assert!(defined[r].is_none(), "dynamics row {r} defines two states");
                defined[r] = Some(v);
            }
        }
        // A state that no row defines is an input of its stage.
        let mut is_defined = vec![false; n];
        for v in defined.iter().flatten() {
            is_defined[*v] = true;
        }
        let input = |v: usize| homes[v].input || !is_defined[v];

        // The stage each row is put at, and how long each variable must be carried.
        let mut need: Vec<usize> = homes.iter().map(|h| h.stage).collect();
        let mut row_stage: Vec<Option<usize>> = vec![None; m];
        for e in 0..jr.len() {
            let (r, v) = (idx(jr[e]), idx(jc[e]));
            if free(v) {
                let s = match (dynamics[r], defined[r]) {
                    (Some(kappa), Some(_)) => kappa,
                    _ => homes[v].stage,
                };
                row_stage[r] = Some(row_stage[r].map_or(s, |t| t.max(s)));
            }
        }
        for e in 0..jr.len() {
            let (r, v) = (idx(jr[e]), idx(jc[e]));
            if free(v)
                && defined[r] != Some(v)
                && let Some(s) = row_stage[r]
            {
                need[v] = need[v].max(s);
            }
        }
        for e in 0..hr.len() {
            let (i, j) = (idx(hr[e]), idx(hc[e]));
            if free(i) && free(j) {
                let s = homes[i].stage.max(homes[j].stage);
                need[i] = need[i].max(s);
                need[j] = need[j].max(s);
            }
        }

        // Stage vectors: x = [own states, copies], u = [own inputs], in variable order.
        let mut at: Vec<Vec<Option<Slot>>> = vec![vec![None; n]; stages];
        let mut own = vec![None; n];
        let mut nx = vec![0usize; stages];
        let mut nu = vec![0usize; stages];
        let mut n_own_x = vec![0usize; stages];
        for v in (0..n).filter(|&v| free(v)) {
            let s = homes[v].stage;
            let slot = if input(v) {
                nu[s] += 1;
                Slot::U(nu[s] - 1)
            } else {
                nx[s] += 1;
                Slot::X(nx[s] - 1)
            };
            at[s][v] = Some(slot);
            own[v] = Some((s, slot));
        }
        n_own_x.copy_from_slice(&nx);
        let mut carries = Vec::new();
        for v in (0..n).filter(|&v| free(v)) {
            for s in homes[v].stage + 1..=need[v] {
                nx[s] += 1;
                let slot = Slot::X(nx[s] - 1);
                at[s][v] = Some(slot);
                // The copy in x_s comes from v's slot at s − 1.
                if let Some(from) = at[s - 1][v] {
                    carries.push((s - 1, nx[s] - 1, from));
                }
            }
        }

        // Rows: dynamics rows by the slot of the state they define; general rows numbered.
        let mut ng = vec![0usize; stages];
        let rows: Vec<RowTarget> = (0..m)
            .map(|r| match (row_stage[r], defined[r]) {
                (Some(kappa), Some(v)) => match at[kappa + 1][v] {
                    Some(Slot::X(i)) => RowTarget::Dynamics(kappa, i),
                    _ => RowTarget::None,
                },
                (Some(s), None) => {
                    ng[s] += 1;
                    RowTarget::General(s, ng[s] - 1)
                }
                _ => RowTarget::None,
            })
            .collect();
        let jac = (0..jr.len())
            .map(|e| {
                let (r, v) = (idx(jr[e]), idx(jc[e]));
                if !free(v) || defined[r] == Some(v) {
                    return JacTarget::Skip;
                }
                match rows[r] {
                    RowTarget::Dynamics(kappa, i) => match at[kappa][v] {
                        Some(Slot::X(j)) => JacTarget::A(kappa, i, j),
                        Some(Slot::U(j)) => JacTarget::B(kappa, i, j),
                        None => JacTarget::Skip,
                    },
                    RowTarget::General(s, i) => match at[s][v] {
                        Some(Slot::X(j)) => JacTarget::C(s, i, j),
                        Some(Slot::U(j)) => JacTarget::D(s, i, j),
                        None => JacTarget::Skip,
                    },
                    RowTarget::None => JacTarget::Skip,
                }
            })
            .collect();
        let hess = (0..hr.len())
            .map(|e| {
                let (i, j) = (idx(hr[e]), idx(hc[e]));
                if !(free(i) && free(j)) {
                    return [None, None];
                }
                let s = homes[i].stage.max(homes[j].stage);
                match (at[s][i], at[s][j]) {
                    (Some(Slot::X(a)), Some(Slot::X(b))) if a == b => [Some((s, 0, a, a)), None],
                    (Some(Slot::X(a)), Some(Slot::X(b))) => [Some((s, 0, a, b)), Some((s, 0, b, a))],
                    (Some(Slot::X(a)), Some(Slot::U(b))) | (Some(Slot::U(b)), Some(Slot::X(a))) => {
                        [Some((s, 1, a, b)), None]
                    }
                    (Some(Slot::U(a)), Some(Slot::U(b))) if a == b => [Some((s, 2, a, a)), None],
                    (Some(Slot::U(a)), Some(Slot::U(b))) => [Some((s, 2, a, b)), Some((s, 2, b, a))],
                    _ => [None, None],
                }
            })
            .collect();
        let stage_dims = (0..stages)
            .map(|s| {
                let boxed_x: Vec<usize> = (0..n_own_x[s]).collect();
                StageDims::new(nx[s], nu[s])
                    .with_all_box_u()
                    .with_box_x(&boxed_x)
                    .with_general(ng[s])
            })
            .collect();
        let dims = Dims::new(stage_dims).unwrap_or_else(|e| unreachable!("stage-wise dimensions: {e}"));
        Self {
            fixed: fixed.to_vec(),
            own,
            rows,
            jac,
            hess,
            carries,
            dims,
        }
    }

    /// Whether this map was built for the variables `fixed`.
    pub(crate) fn fixes(&self, fixed: &[bool]) -> bool {
        self.fixed == fixed
    }

    /// The QP's dimensions.
    pub(crate) fn dims(&self) -> &Dims {
        &self.dims
    }

    /// Writes the QP of the step from `x` into `qp`: the gradient `grad`, the row values `g` and
    /// their Jacobian `jac` (values in the NLP's pattern), the Hessian `hess` (likewise) plus
    /// `delta` on the diagonal, and the bounds. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn fill(
        &self,
        qp: &mut OcpQp,
        x: &[f64],
        bounds: [&[f64]; 4],
        grad: &[f64],
        g: &[f64],
        jac: &[f64],
        hess: &[f64],
        delta: f64,
    ) {
        self.fill_matrices(qp, jac, hess, delta);
        self.fill_vectors(qp, x, bounds, grad, g);
    }

    /// The matrices of [`fill`](Self::fill): the dynamics, the rows' Jacobian and the Hessian
    /// (the preparation phase of a real-time iteration). No allocation.
    pub(crate) fn fill_matrices(&self, qp: &mut OcpQp, jac: &[f64], hess: &[f64], delta: f64) {
        for st in &mut qp.stages {
            st.a.fill(0.0);
            st.b.fill(0.0);
            st.q_xx.fill(0.0);
            st.s_xu.fill(0.0);
            st.r_uu.fill(0.0);
            st.c.fill(0.0);
            st.d.fill(0.0);
            st.q_xx.fill_diagonal(delta);
            st.r_uu.fill_diagonal(delta);
        }
        for &(s, i, from) in &self.carries {
            match from {
                Slot::X(j) => qp.stages[s].a[(i, j)] = 1.0,
                Slot::U(j) => qp.stages[s].b[(i, j)] = 1.0,
            }
        }
        for (e, t) in self.jac.iter().enumerate() {
            match *t {
                JacTarget::Skip => {}
                JacTarget::A(s, i, j) => qp.stages[s].a[(i, j)] -= jac[e],
                JacTarget::B(s, i, j) => qp.stages[s].b[(i, j)] -= jac[e],
                JacTarget::C(s, i, j) => qp.stages[s].c[(i, j)] += jac[e],
                JacTarget::D(s, i, j) => qp.stages[s].d[(i, j)] += jac[e],
            }
        }
        for (e, targets) in self.hess.iter().enumerate() {
            for &(s, block, i, j) in targets.iter().flatten() {
                let st = &mut qp.stages[s];
                match block {
                    0 => st.q_xx[(i, j)] += hess[e],
                    1 => st.s_xu[(i, j)] += hess[e],
                    _ => st.r_uu[(i, j)] += hess[e],
                }
            }
        }
    }

    /// The vectors of [`fill`](Self::fill) at `x`: the gradient, the rows' residuals and the
    /// bounds (the feedback phase of a real-time iteration). No allocation.
    pub(crate) fn fill_vectors(&self, qp: &mut OcpQp, x: &[f64], bounds: [&[f64]; 4], grad: &[f64], g: &[f64]) {
        let [x_l, x_u, g_l, g_u] = bounds;
        let finite = |b: f64| {
            if b <= -INFINITY * 0.5 {
                f64::NEG_INFINITY
            } else if b >= INFINITY * 0.5 {
                f64::INFINITY
            } else {
                b
            }
        };
        for st in &mut qp.stages {
            st.b_off.fill(0.0);
            st.q.fill(0.0);
            st.r.fill(0.0);
        }
        for (r, t) in self.rows.iter().enumerate() {
            match *t {
                RowTarget::None => {}
                RowTarget::Dynamics(s, i) => qp.stages[s].b_off[i] = -g[r],
                RowTarget::General(s, i) => {
                    let st = &mut qp.stages[s];
                    st.lg[i] = finite(g_l[r]) - g[r];
                    st.ug[i] = finite(g_u[r]) - g[r];
                }
            }
        }
        for (v, o) in self.own.iter().enumerate() {
            let Some((s, slot)) = *o else { continue };
            let st = &mut qp.stages[s];
            let (lb, ub) = (finite(x_l[v]) - x[v], finite(x_u[v]) - x[v]);
            match slot {
                Slot::X(j) => {
                    st.q[j] = grad[v];
                    st.lbx[j] = lb;
                    st.ubx[j] = ub;
                }
                Slot::U(j) => {
                    st.r[j] = grad[v];
                    st.lbu[j] = lb;
                    st.ubu[j] = ub;
                }
            }
        }
    }

    /// Writes the QP's start at the step `Δ = 0` into `sol`, for a primal-dual warm start of the
    /// interior point: the multipliers are the point's (`read`'s map backwards; the copies'
    /// identity rows, which the NLP does not have, start at zero), and every inequality slack is
    /// its side's distance at the point (`qp`'s bounds, filled by [`fill_vectors`](Self::fill_vectors)).
    /// The interior point pushes both off zero itself (`warm_min`). No allocation.
    pub(crate) fn write_start(&self, qp: &OcpQp, point: &Point, sol: &mut Solution) {
        for (k, st) in qp.stages.iter().enumerate() {
            sol.x[k].fill(0.0);
            sol.u[k].fill(0.0);
            let (nbu, nbx) = (self.dims.stage(k).nbu(), self.dims.stage(k).nbx());
            let (t_l, t_u) = (&mut sol.t_lb[k], &mut sol.t_ub[k]);
            for j in 0..nbu {
                t_l[j] = -st.lbu[j];
                t_u[j] = st.ubu[j];
            }
            for j in 0..nbx {
                t_l[nbu + j] = -st.lbx[j];
                t_u[nbu + j] = st.ubx[j];
            }
            for i in 0..st.lg.len() {
                t_l[nbu + nbx + i] = -st.lg[i];
                t_u[nbu + nbx + i] = st.ug[i];
            }
            // An infinite side is masked out by the interior point; keep its slack finite.
            for t in t_l.iter_mut().chain(t_u.iter_mut()) {
                if !t.is_finite() {
                    *t = 1.0;
                }
            }
        }
        for p in &mut sol.pi {
            p.fill(0.0);
        }
        for (v, o) in self.own.iter().enumerate() {
            let Some((s, slot)) = *o else { continue };
            let nbu = self.dims.stage(s).nbu();
            let b = match slot {
                Slot::X(j) => nbu + j,
                Slot::U(j) => j,
            };
            sol.lam_lb[s][b] = point.z_l[v];
            sol.lam_ub[s][b] = point.z_u[v];
        }
        for (r, t) in self.rows.iter().enumerate() {
            match *t {
                RowTarget::None => {}
                RowTarget::Dynamics(s, i) => sol.pi[s][i] = -point.lambda[r],
                RowTarget::General(s, i) => {
                    let c = self.dims.stage(s).nbu() + self.dims.stage(s).nbx() + i;
                    let l = point.lambda[r];
                    sol.lam_ub[s][c] = l.max(0.0);
                    sol.lam_lb[s][c] = (-l).max(0.0);
                }
            }
        }
    }

    /// Reads the step `dx` (zero on fixed variables) and the QP's multipliers, in the NLP's signs
    /// (`∇f + ∇gᵀλ − z_l + z_u = 0`), into `out`.
    pub(crate) fn read(&self, sol: &Solution, dx: &mut [f64], out: &mut Point) {
        out.z_l.fill(0.0);
        out.z_u.fill(0.0);
        for (v, o) in self.own.iter().enumerate() {
            let Some((s, slot)) = *o else {
                dx[v] = 0.0;
                continue;
            };
            let nbu = self.dims.stage(s).nbu();
            let (d, b) = match slot {
                Slot::X(j) => (sol.x[s][j], nbu + j),
                Slot::U(j) => (sol.u[s][j], j),
            };
            dx[v] = d;
            out.z_l[v] = sol.lam_lb[s][b];
            out.z_u[v] = sol.lam_ub[s][b];
        }
        for (r, t) in self.rows.iter().enumerate() {
            out.lambda[r] = match *t {
                RowTarget::None => 0.0,
                RowTarget::Dynamics(s, i) => -sol.pi[s][i],
                RowTarget::General(s, i) => {
                    let c = self.dims.stage(s).nbu() + self.dims.stage(s).nbx() + i;
                    sol.lam_ub[s][c] - sol.lam_lb[s][c]
                }
            };
        }
    }
}
