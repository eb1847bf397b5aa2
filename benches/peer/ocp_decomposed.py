"""The decomposed OCP (10) of nmpc-decomp, written again in CasADi (the peer of issue 7).

Every equation follows the module docs of ``crates/ocp/src/problem.rs`` and
``crates/ocp/src/derivatives.rs`` (and ``docs/ocp.md``); nothing is read from the Rust
evaluation code at run time. What comes from the exported JSON (``benches/benches/peer_instances.rs``)
is *data*: the robot's DH rows, base and limits, the settings, and per solve the instance
(t0, q0, u_prev, u_0, reference points, spheres, band, the elbow branch interval of q0).

Variables, in the Rust layout order (so no permutation is needed to compare solutions):
``[x_0, u_0, x_1, u_1, ..., x_{k-1}, u_{k-1}, x_k, s_1..s_k (spheres), b_1..b_k (band)]`` with
``x = [p, q_m]`` (differential, (10d)) or ``x = q_m`` (direct).

Rows: dynamics, acceleration, jerk, spheres (barrier form, one slack per stage), band (barrier
form, two rows per stage, own slack). Cost: ``cost_scale * f`` with the exact-penalty slacks.

One ``nlpsol('ipopt')`` object per (settings, warm/cold) is built once; instances enter through
the parameter vector ``p = [u_{-1}, u_{-2}, reference (3k), centres (3 (k+1) S), R_j^2 (S)]`` and
the bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

M = 3  # arm joints
IPOPT_INF = 1e19  # |bound| >= this is infinite for IPOPT (the Rust side writes 2e19)


# ----------------------------------------------------------------------------------------------
# Kinematics: the wrist point p_w(q_m) = base * H_0^1(q1) H_1^2(q2) H_2^3(q3) * (0, 0, d_4)
# ----------------------------------------------------------------------------------------------

def _dh(row, q, lib):
    """Standard DH row R_z(theta) T_z(d) T_x(a) R_x(alpha), theta = direction q + offset."""
    th = row["direction"] * q + row["theta_offset"]
    ct, st = lib.cos(th), lib.sin(th)
    ca_, sa = math.cos(row["alpha"]), math.sin(row["alpha"])
    a, d = row["a"], row["d"]
    return [
        [ct, -st * ca_, st * sa, a * ct],
        [st, ct * ca_, -ct * sa, a * st],
        [0.0, sa, ca_, d],
        [0.0, 0.0, 0.0, 1.0],
    ]


def _matmul(A, B):
    return [[sum(A[i][l] * B[l][j] for l in range(4)) for j in range(4)] for i in range(4)]


def _base(robot):
    w, x, y, z = robot["base_quaternion_wxyz"]
    R = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    t = robot["base_translation"]
    return [R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]], [0.0, 0.0, 0.0, 1.0]]


def wrist_point(robot, q, lib=ca):
    """p_w(q_m) for symbolic (lib=ca) or numeric (lib=np/math) joints."""
    H = _base(robot)
    for i in range(3):
        H = _matmul(H, _dh(robot["dh"][i], q[i], lib))
    d4 = robot["dh"][3]["d"]
    return [H[r][2] * d4 + H[r][3] for r in range(3)]


# ----------------------------------------------------------------------------------------------
# The grid of problem.rs (Grid::new): fine intervals, coarse tail, non-uniform coefficients
# ----------------------------------------------------------------------------------------------

@dataclass
class Grid:
    h: list
    tau: list
    acc: list
    jerk: list
    acc_weight: list
    beta: list


def make_grid(s) -> Grid:
    k = s["intervals"] + s["tail_intervals"]
    h = [s["dt"] if kappa < s["intervals"] else s["tail_dt"] for kappa in range(k)]

    def h_at(kappa):
        return s["dt"] if kappa < 0 else h[kappa]

    def c_at(kappa):
        return 0.5 * (h_at(kappa) + h_at(kappa - 1))

    tau = [0.0] * (k + 1)
    for kappa in range(k):
        tau[kappa + 1] = tau[kappa] + h[kappa]
    acc = [1.0 / c_at(kappa) for kappa in range(k)]
    jerk = []
    for kappa in range(k):
        c0, c1 = c_at(kappa), c_at(kappa - 1)
        e = 0.5 * (c0 + c1)
        jerk.append([1.0 / (c0 * e), -(1.0 / c0 + 1.0 / c1) / e, 1.0 / (c1 * e)])
    acc_weight = [h_at(kappa) / c_at(kappa) ** 2 for kappa in range(k)]
    beta = [(1.0 - s["sphere_decay"]) ** (hk / s["dt"]) for hk in h]
    return Grid(h, tau, acc, jerk, acc_weight, beta)


def cost_scale(s) -> float:
    mu_p = s["mu_p"] if s["mu_p"] > 0 else max(s["mu_u"], 1.0)
    return 100.0 / (2.0 * s["dt"] * mu_p * 0.01)


# ----------------------------------------------------------------------------------------------
# The OCP
# ----------------------------------------------------------------------------------------------

class DecomposedOcp:
    """The decomposed OCP for one settings/robot pair; `solve` re-uses one nlpsol per warm/cold."""

    def __init__(self, settings: dict, robot: dict, ipopt_options: dict | None = None):
        self.s, self.robot = settings, robot
        s = settings
        self.differential = s["formulation"] == "differential"
        self.grid = g = make_grid(s)
        self.k = k = s["intervals"] + s["tail_intervals"]
        self.S = S = s["max_spheres"]
        self.band = s["height_band"]
        self.nx = 2 * M if self.differential else M
        self.q_in_x = M if self.differential else 0

        # Decision variables, one symbol per block, concatenated in the Rust layout order.
        X = [ca.SX.sym(f"x{kappa}", self.nx) for kappa in range(k + 1)]
        U = [ca.SX.sym(f"u{kappa}", M) for kappa in range(k)]
        Sl = ca.SX.sym("s", k) if S > 0 else ca.SX(0, 1)
        B = ca.SX.sym("b", k) if self.band else ca.SX(0, 1)
        blocks = []
        for kappa in range(k):
            blocks += [X[kappa], U[kappa]]
        blocks += [X[k], Sl, B]
        w = ca.vertcat(*blocks)
        self.n = w.shape[0]

        # Parameters.
        up = ca.SX.sym("u_prev", 2 * M)
        ref = ca.SX.sym("ref", 3 * k)
        cen = ca.SX.sym("centers", 3 * (k + 1) * S)
        rad2 = ca.SX.sym("radii2", S)
        par = ca.vertcat(up, ref, cen, rad2)
        self.np = par.shape[0]

        qs, us = ca.SX.sym("q", M), ca.SX.sym("u", M)
        pw = ca.vertcat(*wrist_point(robot, [qs[0], qs[1], qs[2]]))
        self.fk = ca.Function("fk", [qs], [pw])
        self.ju = ca.Function("ju", [qs, us], [ca.jtimes(pw, qs, us)])
        self.symbols = (X, U, Sl, B, up, ref, cen, rad2)
        self.scale = cost_scale(s)

        def u_of(kappa):
            if kappa == -1:
                return up[0:M]
            if kappa == -2:
                return up[M:2 * M]
            return U[kappa]

        # In this (the Rust) layout, stage kappa reads the inputs and the state before it
        # directly; the stage-wise copy for Fatrop (`StagewiseOcp`) reads copies instead.
        f, rows = self.expressions(X, U, Sl, B, up, ref, cen, rad2,
                                   lambda kappa, lag: u_of(kappa - lag), lambda kappa: X[kappa - 1])
        dyn = [r for st in rows for r in st["dyn"]]
        acc = [r for st in rows for r in st["acc"]]
        jerk = [r for st in rows for r in st["jerk"]]
        sph = [r for st in rows for r in st["sph"]]
        band = [r for st in rows for r in st["band"]]
        gexpr = ca.vertcat(*dyn, *acc, *jerk, *sph, *band)
        self.m = gexpr.shape[0]
        self._build(w, par, f, gexpr, ipopt_options)

    def expressions(self, X, U, Sl, B, up, ref, cen, rad2, u_before, x_before):
        """The cost and the rows, stage by stage. `u_before(kappa, lag)` is u_{kappa-lag} as stage
        kappa reads it (lag 1, 2; u_{-1}, u_{-2} are parameters), `x_before(kappa)` is
        x_{kappa-1} as the sphere and band rows of stage kappa read it. Returns (f, rows) with
        rows[kappa] = dict(dyn, acc, jerk, sph, band) of stage kappa (dyn: the interval kappa ->
        kappa + 1; sph, band: the rows of stage kappa >= 1)."""
        s, g, k, S = self.s, self.grid, self.k, self.S

        def q_of(x):
            return x[self.q_in_x:self.q_in_x + M]

        def p_of(x):
            return x[0:M] if self.differential else self.fk(q_of(x))

        f = 0
        for kappa in range(k):
            u, du = U[kappa], U[kappa] - u_before(kappa, 1)
            f += g.h[kappa] * s["mu_u"] * ca.sumsqr(u) + s["mu_qdd"] * g.acc_weight[kappa] * ca.sumsqr(du)
        for kappa in range(1, k + 1):
            e = p_of(X[kappa]) - ref[3 * (kappa - 1):3 * kappa]
            f += g.h[kappa - 1] * s["mu_p"] * ca.sumsqr(e)
            if S > 0:
                f += s["sphere_penalty"] * g.h[kappa - 1] / s["dt"] * Sl[kappa - 1]
            if self.band:
                f += s["band_penalty"] * g.h[kappa - 1] / s["dt"] * B[kappa - 1]
        f = self.scale * f

        rows = [dict(dyn=[], acc=[], jerk=[], sph=[], band=[]) for _ in range(k + 1)]
        for kappa in range(k):
            hk = g.h[kappa]
            u = U[kappa]
            dq = q_of(X[kappa + 1]) - q_of(X[kappa]) - hk * u
            if self.differential:
                q = q_of(X[kappa])
                flow = self.ju(q, u) + 4 * self.ju(q + 0.5 * hk * u, u) + self.ju(q + hk * u, u)
                rows[kappa]["dyn"] += [p_of(X[kappa + 1]) - p_of(X[kappa]) - flow * (hk / 6.0), dq]
            else:
                rows[kappa]["dyn"] += [dq]
            u1, u2 = u_before(kappa, 1), u_before(kappa, 2)
            rows[kappa]["acc"] += [(u - u1) * g.acc[kappa]]
            j0, j1, j2 = g.jerk[kappa]
            rows[kappa]["jerk"] += [u * j0 + u1 * j1 + u2 * j2]
        for kappa in range(1, k + 1):
            beta = g.beta[kappa - 1]
            p, before = p_of(X[kappa]), p_of(x_before(kappa))
            for j in range(S):
                c_now = cen[3 * (kappa * S + j):3 * (kappa * S + j) + 3]
                c_before = cen[3 * ((kappa - 1) * S + j):3 * ((kappa - 1) * S + j) + 3]
                h_now = ca.sumsqr(p - c_now) - rad2[j]
                h_before = ca.sumsqr(before - c_before) - rad2[j]
                rows[kappa]["sph"] += [h_now - beta * h_before + Sl[kappa - 1]]
            if self.band:
                z = p[2] - beta * before[2]
                rows[kappa]["band"] += [z + B[kappa - 1], z - B[kappa - 1]]
        return f, rows

    def _build(self, w, par, f, gexpr, ipopt_options):
        """The NLP, its evaluation function and one nlpsol per warm/cold (shared with ocp_full)."""
        s = self.s
        self.nlp = {"x": w, "p": par, "f": f, "g": gexpr}
        self.eval = ca.Function("eval", [w, par], [f, gexpr])

        base = {
            "tol": s["tol"],
            "max_iter": s["max_iter"],
            "hessian_approximation": "exact",
            "nlp_scaling_method": "none",
            "warm_start_bound_push": 1e-9,
            "warm_start_bound_frac": 1e-9,
            "warm_start_slack_bound_push": 1e-9,
            "warm_start_slack_bound_frac": 1e-9,
            "warm_start_mult_bound_push": 1e-9,
            "min_refinement_steps": 0,
            "mumps_scaling": 0,
            "linear_solver": "mumps",
            "print_level": 0,
            "sb": "yes",
        }
        if ipopt_options:
            # Every option our solver got (exported by peer_instances.rs) overrides the above, so
            # an option added on the Rust side reaches the peer without a change here.
            base.update(ipopt_options)
        self.solvers = {}
        for warm in (False, True):
            o = dict(base)
            # As `Solver::set_warm_start` in crates/ocp/src/ipopt.rs.
            o["warm_start_init_point"] = "yes" if warm else "no"
            o["mu_init"] = 1e-6 if warm else 0.1
            self.solvers[warm] = ca.nlpsol(
                "peer_warm" if warm else "peer_cold",
                "ipopt",
                self.nlp,
                {"ipopt": o, "print_time": False, "record_time": True, "calc_lam_p": False},
            )

    def refiner(self):
        """A second nlpsol with tol 1e-12, warm-started at a given primal-dual point: it moves a
        solution to the KKT point it approximates, to tell a solver's termination precision from
        a different local optimum (used by compare.py only, never timed)."""
        if not hasattr(self, "_refiner"):
            push = 1e-12
            o = {
                "tol": 1e-12,
                "max_iter": 200,
                "nlp_scaling_method": "none",
                "warm_start_init_point": "yes",
                "mu_init": 1e-9,
                "warm_start_bound_push": push,
                "warm_start_bound_frac": push,
                "warm_start_slack_bound_push": push,
                "warm_start_slack_bound_frac": push,
                "warm_start_mult_bound_push": push,
                "print_level": 0,
                "sb": "yes",
            }
            self._refiner = ca.nlpsol("peer_refine", "ipopt", self.nlp, {"ipopt": o, "print_time": False})
        return self._refiner

    def refine(self, p, bounds, x, lam_x, lam_g):
        """(x, f, status) of the tol-1e-12 solve started at (x, lam_x, lam_g)."""
        lbx, ubx, lbg, ubg = bounds
        r = self.refiner()(x0=x, lam_x0=lam_x, lam_g0=lam_g, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        return np.array(r["x"]).reshape(-1), float(r["f"]), self.refiner().stats()["return_status"]

    # ------------------------------------------------------------------------------------------
    # Layout helpers (problem.rs Layout)
    # ------------------------------------------------------------------------------------------
    def ix_x(self, kappa):
        return kappa * (self.nx + M)

    def ix_q(self, kappa):
        return self.ix_x(kappa) + self.q_in_x

    def ix_u(self, kappa):
        return self.ix_x(kappa) + self.nx

    def ix_slack(self, kappa):
        return self.ix_x(self.k) + self.nx + kappa - 1

    def ix_band_slack(self, kappa):
        return self.ix_x(self.k) + self.nx + (self.k if self.S > 0 else 0) + kappa - 1

    # ------------------------------------------------------------------------------------------
    # Instance data
    # ------------------------------------------------------------------------------------------
    def parameters(self, inst) -> np.ndarray:
        """p from the instance: sphere centres predicted along the horizon, widened radii."""
        k, S, g = self.k, self.S, self.grid
        cen = np.zeros(3 * (k + 1) * S)
        rad2 = np.zeros(S)
        widening = self.robot["wrist_reach"]
        for j in range(S):
            if j >= len(inst["spheres"]):
                continue
            sp = inst["spheres"][j]
            rad2[j] = (sp["radius"] + widening) ** 2
            for kappa in range(k + 1):
                c = np.array(sp["center"]) + np.array(sp["velocity"]) * (inst["t0"] + g.tau[kappa] - sp["time"])
                cen[3 * (kappa * S + j):3 * (kappa * S + j) + 3] = c
        up = np.concatenate([inst["u_prev"][0], inst["u_prev"][1]])
        ref = np.array(inst["reference"]).reshape(-1)
        return np.concatenate([up, ref, cen, rad2])

    def bounds(self, inst):
        """Variable and row bounds of problem.rs `fill_bounds`, from the documented rules."""
        return self._bounds(inst, M, self._fix_p0)

    def _fix_p0(self, lbx, ubx, q0):
        if self.differential:
            p0 = wrist_point(self.robot, q0, math)
            lbx[0:M] = p0
            ubx[0:M] = p0

    def _bounds(self, inst, M, fix_stage0):
        """The rules of `Bounds::fill` for M joints; `fix_stage0` fixes the rest of x_0."""
        k, S, g, s, rb = self.k, self.S, self.grid, self.s, self.robot
        inf = np.inf
        lbx, ubx = np.full(self.n, -inf), np.full(self.n, inf)
        q0 = np.array(inst["q0"])
        pmin, pmax = rb["position_min"], rb["position_max"]
        vel, accl, jrk = rb["velocity"], rb["acceleration"], rb["jerk"]
        first = inst["first_input"]
        # Elbow branch, a margin inside it, giving way to the braking distance of joint 3 from
        # its speed and acceleration at stage 0 (problem.rs `stage_zero_rates`, `elbow_interval`,
        # `braking_distance`: an acceleration along the motion is first brought to zero at the
        # jerk limit).
        lo, hi = inst["elbow_interval"]
        up0, up1 = inst["u_prev"][0][2], inst["u_prev"][1][2]
        if first is not None:
            v, acc0 = first[2], (first[2] - up0) / s["dt"]
        else:
            v, acc0 = up0, (up0 - up1) / s["dt"]
        a_max, j_max = accl[2], jrk[2]
        down = v < 0.0 or (v == 0.0 and acc0 < 0.0)
        sign = -1.0 if down else 1.0
        vv, aa = sign * v, max(sign * acc0, 0.0)
        t = aa / j_max
        v_peak = vv + aa * aa / (2.0 * j_max)
        braking = 1.25 * (vv * t + aa * t * t / 2.0 + v_peak * v_peak / (2.0 * a_max) + v_peak * a_max / (2.0 * j_max))
        reach = (q0[2] - braking, q0[2]) if down else (q0[2], q0[2] + braking)
        elbow = (min(lo + s["elbow_margin"], reach[0]), max(hi - s["elbow_margin"], reach[1]))
        for kappa in range(k + 1):
            for i in range(M):
                if kappa == 0:
                    b = (q0[i], q0[i])
                elif i == 2:
                    b = (max(pmin[i], elbow[0]), min(pmax[i], elbow[1]))
                else:
                    b = (pmin[i], pmax[i])
                lbx[self.ix_q(kappa) + i], ubx[self.ix_q(kappa) + i] = b
            if kappa == 0:
                fix_stage0(lbx, ubx, q0)
            if kappa < k:
                for i in range(M):
                    if kappa == 0 and first is not None:
                        b = (first[i], first[i])
                    else:
                        b = (-vel[i], vel[i])
                    lbx[self.ix_u(kappa) + i], ubx[self.ix_u(kappa) + i] = b
            if kappa >= 1 and S > 0:
                lbx[self.ix_slack(kappa)] = 0.0
            if kappa >= 1 and self.band:
                lbx[self.ix_band_slack(kappa)] = 0.0
        lbg, ubg = [], []
        lbg += [0.0] * (k * self.nx)
        ubg += [0.0] * (k * self.nx)
        for lim in (accl, jrk):
            for kappa in range(k):
                lbg += [-lim[i] for i in range(M)]
                ubg += [lim[i] for i in range(M)]
        for kappa in range(1, k + 1):
            for jj in range(S):
                lbg.append(0.0 if jj < len(inst["spheres"]) else -inf)
                ubg.append(inf)
        if self.band:
            z_min, z_max = inst["band"]
            for kappa in range(1, k + 1):
                beta = g.beta[kappa - 1]
                lbg += [(1.0 - beta) * z_min if math.isfinite(z_min) else -inf, -inf]
                ubg += [inf, (1.0 - beta) * z_max if math.isfinite(z_max) else inf]
        return lbx, ubx, np.array(lbg), np.array(ubg)

    def evaluate(self, x, p):
        """(f, g) of the CasADi model at x."""
        f, gv = self.eval(x, p)
        return float(f), np.array(gv).reshape(-1)

    def solve(self, inst, p, bounds, x0, lam_x0=None, lam_g0=None, warm=False):
        """One solve; returns (x, f, lam_x, lam_g, stats, python wall seconds)."""
        import time

        lbx, ubx, lbg, ubg = bounds
        args = {"x0": x0, "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if warm:
            args["lam_x0"] = lam_x0
            args["lam_g0"] = lam_g0
        solver = self.solvers[warm]
        t = time.perf_counter()
        r = solver(**args)
        wall = time.perf_counter() - t
        st = solver.stats()
        return (
            np.array(r["x"]).reshape(-1),
            float(r["f"]),
            np.array(r["lam_x"]).reshape(-1),
            np.array(r["lam_g"]).reshape(-1),
            st,
            wall,
        )


# ----------------------------------------------------------------------------------------------
# The same OCP stage by stage, for Fatrop (issue 15)
# ----------------------------------------------------------------------------------------------

class StagewiseOcp:
    """The decomposed OCP of `ocp` rewritten stage-wise for Fatrop, which needs every row and cost
    term to belong to one stage and the stages to be linked by ``x_{k+1} - F(x_k, u_k) = 0`` only.

    Three things of (10) reach across stages: the acceleration and jerk rows (and the
    acceleration cost) read ``u_{kappa-1}``, ``u_{kappa-2}``, and the sphere and band rows read
    ``x_{kappa-1}``. The state of stage ``kappa >= 1`` therefore carries copies of them,
    ``[x_kappa, a_kappa = u_{kappa-1}, b_kappa = u_{kappa-2}, c_kappa = x_{kappa-1}]`` (stage 0 is
    ``x_0`` alone; ``b_1 = u_{-1}`` is a parameter), linked by the gap rows
    ``a_{kappa+1} - u_kappa``, ``b_{kappa+1} - a_kappa``, ``c_{kappa+1} - x_kappa``. The controls of
    stage ``kappa`` are ``[u_kappa (kappa < k), s_kappa, b_kappa (band) (kappa >= 1)]``. The
    expressions are those of `DecomposedOcp.expressions` (one code path), with the copies read
    where the Rust layout reads the other stages. Variables ``[x~_0, u~_0, ..., x~_k, u~_k]``, rows
    ``[gap_0, path_0, ..., gap_{k-1}, path_{k-1}, path_k]`` (the order CasADi's Fatrop interface
    reads with `structure_detection` 'manual'). A solution maps back to the Rust layout by
    `to_ours` (the copies equal their originals at any feasible point)."""

    def __init__(self, ocp: DecomposedOcp):
        self.base = ocp
        X, U, Sl, B, up, ref, cen, rad2 = ocp.symbols
        k, nx = ocp.k, ocp.nx
        A = [None] + [ca.SX.sym(f"a{kappa}", M) for kappa in range(1, k + 1)]
        Bu = [None] + [ca.SX.sym(f"bu{kappa}", M) for kappa in range(1, k + 1)]
        C = [None] + [ca.SX.sym(f"c{kappa}", nx) for kappa in range(1, k + 1)]

        def u_before(kappa, lag):
            if kappa - lag == -1:
                return up[0:M]
            if kappa - lag == -2:
                return up[M:2 * M]
            return A[kappa] if lag == 1 else Bu[kappa]

        f, rows = ocp.expressions(X, U, Sl, B, up, ref, cen, rad2, u_before, lambda kappa: C[kappa])
        # Variables, and where each comes from in the Rust layout (-1: the parameter u_{-1}).
        blocks, source, nxs, nus, ngs = [], [], [], [], []

        def ours(kappa_x=None, kappa_u=None):
            if kappa_x is not None:
                return list(range(ocp.ix_x(kappa_x), ocp.ix_x(kappa_x) + nx))
            return list(range(ocp.ix_u(kappa_u), ocp.ix_u(kappa_u) + M))

        for kappa in range(k + 1):
            st = [X[kappa]]
            src = ours(kappa_x=kappa)
            if kappa >= 1:
                st += [A[kappa], Bu[kappa], C[kappa]]
                src += ours(kappa_u=kappa - 1)
                src += ours(kappa_u=kappa - 2) if kappa >= 2 else [-1] * M
                src += ours(kappa_x=kappa - 1)
            ctl, csrc = [], []
            if kappa < k:
                ctl.append(U[kappa])
                csrc += ours(kappa_u=kappa)
            if kappa >= 1 and ocp.S > 0:
                ctl.append(Sl[kappa - 1])
                csrc.append(ocp.ix_slack(kappa))
            if kappa >= 1 and ocp.band:
                ctl.append(B[kappa - 1])
                csrc.append(ocp.ix_band_slack(kappa))
            nxs.append(len(src))
            nus.append(len(csrc))
            blocks += st + ctl
            source += src + csrc
        z = ca.vertcat(*blocks)
        # Rows: per stage the gap to the next (in the next state's order), then its path rows.
        g, row_source = [], []
        # Where each of our rows is in the Rust order: dyn, acc, jerk, sph, band (scalar rows).
        def size(exprs):
            return ca.vertcat(*exprs).shape[0] if exprs else 0

        keys = ("dyn", "acc", "jerk", "sph", "band")
        sizes = {key: [size(r[key]) for r in rows] for key in keys}
        offs, start = {}, 0
        for key in keys:
            offs[key] = start
            start += sum(sizes[key])

        def our_rows(key, kappa):
            first = offs[key] + sum(sizes[key][:kappa])
            return list(range(first, first + sizes[key][kappa]))

        for kappa in range(k + 1):
            if kappa < k:
                b_next = up[0:M] if kappa == 0 else A[kappa]
                gap = rows[kappa]["dyn"] + [A[kappa + 1] - U[kappa], Bu[kappa + 1] - b_next, C[kappa + 1] - X[kappa]]
                g += gap
                row_source += our_rows("dyn", kappa) + [-1] * (2 * M + nx)
            path = []
            src = []
            for key in ("acc", "jerk", "sph", "band"):
                path += rows[kappa][key]
                src += our_rows(key, kappa)
            ngs.append(size(path))
            g += path
            row_source += src
        gexpr = ca.vertcat(*g)
        assert z.shape[0] == len(source) and gexpr.shape[0] == len(row_source)
        self.n, self.m = z.shape[0], gexpr.shape[0]
        self.source = np.array(source)
        self.row_source = np.array(row_source)
        self.N, self.nxs, self.nus, self.ngs = k, nxs, nus, ngs
        self.nlp = {"x": z, "p": ca.vertcat(up, ref, cen, rad2), "f": f, "g": gexpr}
        # Where each of our variables is in z (its first occurrence, the original).
        self.of_ours = np.full(ocp.n, -1)
        seen = set()
        pos = 0
        for kappa in range(k + 1):
            n_stage = nxs[kappa] + nus[kappa]
            for i in range(n_stage):
                j = source[pos + i]
                is_copy = kappa >= 1 and nx <= i < nxs[kappa]
                if j >= 0 and not is_copy and j not in seen:
                    self.of_ours[j] = pos + i
                    seen.add(j)
            pos += n_stage
        assert (self.of_ours >= 0).all(), "every variable of ours has its place in the stage-wise vector"

    def from_ours(self, x, p):
        """Our vector (Rust layout) lifted into the stage-wise one (the copies take their originals'
        values, u_{-1} from the parameters)."""
        src = self.source
        z = np.where(src >= 0, np.asarray(x, float)[np.maximum(src, 0)], 0.0)
        z[src == -1] = np.repeat(np.asarray(p[0:M], float)[None, :], (src == -1).sum() // M, 0).reshape(-1)
        return z

    def to_ours(self, z):
        return np.asarray(z, float)[self.of_ours]

    def bounds(self, bounds):
        """Our bounds on the stage-wise vector: the originals keep theirs, the copies are free;
        the gap rows are equalities, the path rows keep ours."""
        lbx, ubx, lbg, ubg = bounds
        zl, zu = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        zl[self.of_ours], zu[self.of_ours] = lbx, ubx
        gl, gu = np.zeros(self.m), np.zeros(self.m)
        mask = self.row_source >= 0
        gl[mask], gu[mask] = np.asarray(lbg)[self.row_source[mask]], np.asarray(ubg)[self.row_source[mask]]
        return zl, zu, gl, gu

    def duals_from_ours(self, lam_x, lam_g):
        """Our multipliers on the stage-wise problem (the copies' rows and bounds get 0)."""
        lx = np.zeros(self.n)
        lx[self.of_ours] = lam_x
        lg = np.zeros(self.m)
        mask = self.row_source >= 0
        lg[mask] = np.asarray(lam_g)[self.row_source[mask]]
        return lx, lg


# ----------------------------------------------------------------------------------------------
# The other CasADi peers of issue 15: Fatrop and sqpmethod (qrqp, PIQP)
# ----------------------------------------------------------------------------------------------

PEERS = ("ipopt", "fatrop", "sqp_qrqp", "sqp_piqp")


class ExtraPeer:
    """One more CasADi solver of the decomposed OCP: ``fatrop`` (on `StagewiseOcp`), ``sqp_qrqp``
    or ``sqp_piqp`` (CasADi's ``sqpmethod`` with the QP solver qrqp or PIQP, on the NLP itself).
    Options, as close to our IPOPT's (tol 1e-8, max_iter, exact Hessian) as each solver allows:

    - fatrop (1.1.8 in CasADi 3.8.2): ``tol`` = our tol, ``max_iter`` = ours, exact Hessian (the
      interface's default), structure given manually (`StagewiseOcp`). It takes a primal start
      only: its C interface has no dual warm start (no ``warm_start_init_point``); ``mu_init`` is
      left at its default (1e-6 with pushes of 1e-9, as our warm solves, took more iterations and
      failed more on the obstacle + band instances tried).
    - sqpmethod: ``hessian_approximation`` exact, no convexification, ``tol_pr`` = ``tol_du`` =
      our tol (absolute; IPOPT's tol scales the dual error by s_d >= 1, so this is at least as
      strict), ``max_iter`` = ours, ``min_step_size`` its default 1e-10 (at 1e-16 the PIQP variant
      ran into the iteration limit more often on the instances tried), started from our primal
      and, when our start is warm, our multipliers (``lam_x0 = z_u - z_l``, ``lam_g0 = lambda``).
      qrqp: ``min_lam`` 1e-5, since an interior point's multipliers are never zero and qrqp takes
      every nonzero one as an active constraint (with 0 its QPs started singular and ended at
      their 1000-iteration limit); PIQP: its defaults (eps_abs 1e-8, eps_rel 1e-9).
    """

    def __init__(self, ocp: DecomposedOcp, name: str):
        self.ocp, self.name = ocp, name
        s = ocp.s
        common = {"print_time": False, "record_time": True, "error_on_fail": False, "calc_lam_p": False}
        if name == "fatrop":
            self.sw = sw = StagewiseOcp(ocp)
            opts = dict(common, structure_detection="manual", N=sw.N, nx=sw.nxs, nu=sw.nus, ng=sw.ngs,
                        fatrop={"tol": s["tol"], "max_iter": s["max_iter"], "print_level": 0})
            # The interface saves its Hessian function into the working directory when it is built.
            import os
            import tempfile

            here = os.getcwd()
            with tempfile.TemporaryDirectory() as tmp:
                os.chdir(tmp)
                try:
                    self.solver = ca.nlpsol("peer_fatrop", "fatrop", sw.nlp, opts)
                finally:
                    os.chdir(here)
        elif name in ("sqp_qrqp", "sqp_piqp"):
            self.sw = None
            qp = name[4:]
            if qp == "qrqp":
                qp_opts = {"print_iter": False, "print_header": False, "print_info": False,
                           "error_on_fail": False, "min_lam": 1e-5}
            else:
                qp_opts = {"error_on_fail": False}
            opts = dict(common, qpsol=qp, qpsol_options=qp_opts, hessian_approximation="exact",
                        max_iter=s["max_iter"], tol_pr=s["tol"], tol_du=s["tol"],
                        print_header=False, print_iteration=False, print_status=False)
            self.solver = ca.nlpsol("peer_" + name, "sqpmethod", ocp.nlp, opts)
        else:
            raise ValueError(f"unknown peer {name!r} (known: {', '.join(PEERS)})")

    def solve(self, p, bounds, x0, lam_x0, lam_g0, warm):
        """(x, lam_x, lam_g in our layout, converged, status, iterations, t_wall_total s)."""
        if self.sw is not None:
            sw = self.sw
            args = dict(x0=sw.from_ours(x0, p), p=p)
            args["lbx"], args["ubx"], args["lbg"], args["ubg"] = sw.bounds(bounds)
        else:
            lbx, ubx, lbg, ubg = bounds
            args = dict(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            if warm:
                args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
        r = self.solver(**args)
        st = self.solver.stats()
        z = np.array(r["x"]).reshape(-1)
        lx, lg = np.array(r["lam_x"]).reshape(-1), np.array(r["lam_g"]).reshape(-1)
        if self.sw is not None:
            x = self.sw.to_ours(z)
            lam_x = lx[self.sw.of_ours]
            lam_g = np.zeros(self.ocp.m)
            mask = self.sw.row_source >= 0
            lam_g[self.sw.row_source[mask]] = lg[mask]
            status = f"return flag {st.get('return_status')}"
        else:
            x, lam_x, lam_g = z, lx, lg
            status = st["return_status"]
        converged = bool(st["success"]) if self.sw is not None else status == "Solve_Succeeded"
        return x, lam_x, lam_g, converged, status, int(st["iter_count"]), float(st["t_wall_total"])
