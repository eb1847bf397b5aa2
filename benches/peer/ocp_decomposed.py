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

        def q_of(kappa):
            return X[kappa][self.q_in_x:self.q_in_x + M]

        def p_of(kappa):
            return X[kappa][0:M] if self.differential else self.fk(q_of(kappa))

        def u_of(kappa):
            if kappa == -1:
                return up[0:M]
            if kappa == -2:
                return up[M:2 * M]
            return U[kappa]

        wts = s
        f = 0
        for kappa in range(k):
            u, du = u_of(kappa), u_of(kappa) - u_of(kappa - 1)
            f += g.h[kappa] * wts["mu_u"] * ca.sumsqr(u) + wts["mu_qdd"] * g.acc_weight[kappa] * ca.sumsqr(du)
        for kappa in range(1, k + 1):
            e = p_of(kappa) - ref[3 * (kappa - 1):3 * kappa]
            f += g.h[kappa - 1] * wts["mu_p"] * ca.sumsqr(e)
            if S > 0:
                f += s["sphere_penalty"] * g.h[kappa - 1] / s["dt"] * Sl[kappa - 1]
            if self.band:
                f += s["band_penalty"] * g.h[kappa - 1] / s["dt"] * B[kappa - 1]
        self.scale = cost_scale(s)
        f = self.scale * f

        dyn, acc, jerk, sph, band = [], [], [], [], []
        for kappa in range(k):
            hk = g.h[kappa]
            u = u_of(kappa)
            dq = q_of(kappa + 1) - q_of(kappa) - hk * u
            if self.differential:
                q = q_of(kappa)
                flow = self.ju(q, u) + 4 * self.ju(q + 0.5 * hk * u, u) + self.ju(q + hk * u, u)
                dyn += [p_of(kappa + 1) - p_of(kappa) - flow * (hk / 6.0), dq]
            else:
                dyn += [dq]
            u1, u2 = u_of(kappa - 1), u_of(kappa - 2)
            acc += [(u - u1) * g.acc[kappa]]
            j0, j1, j2 = g.jerk[kappa]
            jerk += [u * j0 + u1 * j1 + u2 * j2]
        for kappa in range(1, k + 1):
            beta = g.beta[kappa - 1]
            p, before = p_of(kappa), p_of(kappa - 1)
            for j in range(S):
                c_now = cen[3 * (kappa * S + j):3 * (kappa * S + j) + 3]
                c_before = cen[3 * ((kappa - 1) * S + j):3 * ((kappa - 1) * S + j) + 3]
                h_now = ca.sumsqr(p - c_now) - rad2[j]
                h_before = ca.sumsqr(before - c_before) - rad2[j]
                sph += [h_now - beta * h_before + Sl[kappa - 1]]
            if self.band:
                z = p[2] - beta * before[2]
                band += [z + B[kappa - 1], z - B[kappa - 1]]
        gexpr = ca.vertcat(*dyn, *acc, *jerk, *sph, *band)
        self.m = gexpr.shape[0]
        self._build(w, par, f, gexpr, ipopt_options)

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
        # Elbow branch, a margin inside it, giving way to the braking distance of joint 3.
        lo, hi = inst["elbow_interval"]
        v = (first if first is not None else inst["u_prev"][0])[2]
        a, j = accl[2], jrk[2]
        braking = 1.25 * (v * v / (2.0 * a) + abs(v) * a / (2.0 * j))
        reach = (q0[2] - braking, q0[2]) if v < 0.0 else (q0[2], q0[2] + braking)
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
