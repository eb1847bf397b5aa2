"""The full 6-DOF OCP of nmpc-decomp (paper Section 4.1), written again in CasADi (issue 7).

Every equation follows the module docs of ``crates/ocp/src/full/{problem,model,derivatives}.rs``;
nothing is read from the Rust evaluation code at run time. The exported JSON
(``benches/benches/peer_instances.rs``, files ``full_*.json``) gives *data* only: DH rows, base,
tool and limits, the settings, and per solve the instance (t0, q0, u_prev, u_0, the reference
tool poses, spheres, band, the elbow branch interval of q0).

Variables, in the Rust layout order (the mapping is the identity):
``[x_0, u_0, ..., x_{k-1}, u_{k-1}, x_k, s_1..s_k (spheres), b_1..b_k (band)]`` with six inputs
per interval and

* ``differential`` (the paper's full system): ``x = [p_e, xi, q]`` (13): tool point, unit
  quaternion ``xi = [eta, zeta]`` of ``R_w^e``, joints; one RK4 step of eq. (4) per interval:
  ``p_e' = J_v(q) u``, ``xi' = 1/2 [0, omega] (x) xi``, ``omega = J_omega(q) u`` (world frame),
  ``q' = u``; the two middle stages share ``q + h/2 u`` (so the ``p_e`` update is Simpson's
  rule) and the RK4 result is normalised;
* ``direct``: ``x = q`` (6), the tool pose by forward kinematics.

Rows: dynamics (``nx`` per interval: ``p_e``, ``xi``, ``q`` / ``q``), acceleration and jerk (six
each), spheres on the wrist point in barrier form with one slack per stage, the height band of the
wrist point in barrier form with its own slack. The wrist point is ``p_w(q_m)`` (direct) or
``p_e - R(xi) c`` (paper's), ``c`` the constant wrist-to-tool vector in the tool frame.

Cost: the decomposed OCP's input and acceleration terms over six joints and, for stages 1..k,
``h [mu_p |p_e - p_des|^2 + mu_o (|xi|^2 - (xi_des . xi)^2)]`` with ``mu_o = mu_p (2 L)^2``,
``L`` the wrist reach; in the direct formulation the orientation term is written with rotation
matrices, ``(3 - tr(R_des^T R(q))) / 4``, which is the same number for the unit quaternion of
``R(q)`` (and sign-free). All times ``cost_scale``.

Instances enter through the parameter vector
``p = [u_{-1}, u_{-2}, p_des (3k), xi_des (4k), centres (3 (k+1) S), R_j^2 (S)]`` and the
bounds; one ``nlpsol('ipopt')`` per warm/cold is built once per file.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ocp_decomposed import DecomposedOcp, _base, _dh, _matmul, cost_scale, make_grid, wrist_point

N = 6  # joints


# ----------------------------------------------------------------------------------------------
# Kinematics of the whole chain
# ----------------------------------------------------------------------------------------------

def _tool(robot):
    w, x, y, z = robot["tool_quaternion_wxyz"]
    R = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    t = robot["tool_translation"]
    return [R[0] + [t[0]], R[1] + [t[1]], R[2] + [t[2]], [0.0, 0.0, 0.0, 1.0]]


def frames(robot, q, lib=ca):
    """DH frames {0}..{6} in {w} as 4x4 nested lists (base first, flange last)."""
    H = [_base(robot)]
    for i in range(N):
        H.append(_matmul(H[-1], _dh(robot["dh"][i], q[i], lib)))
    return H


def tool_pose(robot, q, lib=ca):
    """H_w^e(q) = base * prod DH * tool (4x4 nested list)."""
    return _matmul(frames(robot, q, lib)[-1], _tool(robot))


def twist(robot, q, u, lib=ca):
    """The geometric Jacobian of the tool frame (eq. (4)) times u: (v, omega) in {w}.
    Joint i turns about z of frame i-1 with d theta / d q = direction."""
    H = frames(robot, q, lib)
    pe = _matmul(H[-1], _tool(robot))
    p = [pe[r][3] for r in range(3)]
    v = [0.0, 0.0, 0.0]
    w = [0.0, 0.0, 0.0]
    for i in range(N):
        z = [H[i][r][2] for r in range(3)]
        o = [H[i][r][3] for r in range(3)]
        d = [p[r] - o[r] for r in range(3)]
        s = robot["dh"][i]["direction"] * u[i]
        cr = [z[1] * d[2] - z[2] * d[1], z[2] * d[0] - z[0] * d[2], z[0] * d[1] - z[1] * d[0]]
        for r in range(3):
            v[r] = v[r] + cr[r] * s
            w[r] = w[r] + z[r] * s
    return v, w


def _qmul(a, b):
    """Quaternion product a (x) b, [w, x, y, z]."""
    return [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]


def tool_quaternion(robot, q):
    """The unit quaternion of R_w^e(q) as the product of the base's, the DH rows' (each
    Rz(theta) Rx(alpha)) and the tool's: the sign our forward kinematics gives (numeric)."""
    r = list(robot["base_quaternion_wxyz"])
    for i in range(N):
        row = robot["dh"][i]
        theta = row["direction"] * q[i] + row["theta_offset"]
        st, ct = math.sin(theta / 2), math.cos(theta / 2)
        sa, ca_ = math.sin(row["alpha"] / 2), math.cos(row["alpha"] / 2)
        r = _qmul(r, [ct * ca_, ct * sa, st * sa, st * ca_])
    return _qmul(r, list(robot["tool_quaternion_wxyz"]))


def wrist_to_tool(robot):
    """c with p_e - p_w = R_w^e c, from the pose at q = 0."""
    H = tool_pose(robot, [0.0] * N, math)
    R = np.array([[H[r][c] for c in range(3)] for r in range(3)])
    pe = np.array([H[r][3] for r in range(3)])
    pw = np.array(wrist_point(robot, [0.0, 0.0, 0.0], math))
    return R.T @ (pe - pw)


def orientation_weight(settings, robot):
    return settings["mu_p"] * (2.0 * robot["wrist_reach"]) ** 2


# ----------------------------------------------------------------------------------------------
# The OCP
# ----------------------------------------------------------------------------------------------

class FullOcp(DecomposedOcp):
    """The full OCP for one settings/robot pair (solve, refine, evaluate as DecomposedOcp)."""

    def __init__(self, settings: dict, robot: dict, ipopt_options: dict | None = None):
        self.s, self.robot = settings, robot
        s = settings
        self.differential = s["formulation"] == "differential"
        self.grid = g = make_grid(s)
        self.k = k = s["intervals"] + s["tail_intervals"]
        self.S = S = s["max_spheres"]
        self.band = s["height_band"]
        self.nx = 13 if self.differential else N
        self.q_in_x = 7 if self.differential else 0
        self.mu_o = orientation_weight(s, robot)
        c = wrist_to_tool(robot)

        X = [ca.SX.sym(f"x{kappa}", self.nx) for kappa in range(k + 1)]
        U = [ca.SX.sym(f"u{kappa}", N) for kappa in range(k)]
        Sl = ca.SX.sym("s", k) if S > 0 else ca.SX(0, 1)
        B = ca.SX.sym("b", k) if self.band else ca.SX(0, 1)
        blocks = []
        for kappa in range(k):
            blocks += [X[kappa], U[kappa]]
        blocks += [X[k], Sl, B]
        w = ca.vertcat(*blocks)
        self.n = w.shape[0]

        up = ca.SX.sym("u_prev", 2 * N)
        ref = ca.SX.sym("ref", 3 * k)
        rxi = ca.SX.sym("ref_xi", 4 * k)
        cen = ca.SX.sym("centers", 3 * (k + 1) * S)
        rad2 = ca.SX.sym("radii2", S)
        par = ca.vertcat(up, ref, rxi, cen, rad2)
        self.np = par.shape[0]

        # Stage outputs as CasADi functions of a stage's variables.
        qs, us = ca.SX.sym("q", N), ca.SX.sym("u", N)
        xd = ca.SX.sym("xi_des", 4)
        if self.differential:
            ss = ca.SX.sym("s7", 7)
            pe, xi = ss[0:3], ss[3:7]
            zeta = xi[1:4]
            cc = ca.DM(c)
            t = 2 * ca.cross(zeta, cc)
            rc = cc + t * xi[0] + ca.cross(zeta, t)
            self.stage = ca.Function("stage", [ss], [pe, pe - rc])
            orient = ca.sumsqr(xi) - ca.dot(xd, xi) ** 2
            self.orient = ca.Function("orient", [ss, xd], [orient])
            # One RK4 step of eq. (4): inputs xi, q, u; outputs dp, normalised xi'.
            xis, hs = ca.SX.sym("xi", 4), ca.SX.sym("h")
            vw = [twist(robot, [qs[i] + cst * hs * us[i] for i in range(N)], us) for cst in (0.0, 0.5, 1.0)]
            V = [ca.vertcat(*a) for a, _ in vw]
            W = [ca.vertcat(*b) for _, b in vw]

            def f(om, x):
                return 0.5 * ca.vertcat(*_qmul([0, om[0], om[1], om[2]], [x[0], x[1], x[2], x[3]]))

            k1 = f(W[0], xis)
            k2 = f(W[1], xis + hs / 2 * k1)
            k3 = f(W[1], xis + hs / 2 * k2)
            k4 = f(W[2], xis + hs * k3)
            nxt = xis + (k1 + 2 * k2 + 2 * k3 + k4) * (hs / 6)
            dp = (V[0] + 4 * V[1] + V[2]) * (hs / 6)
            self.step = ca.Function("step", [xis, qs, us, hs], [dp, nxt / ca.norm_2(nxt)])
        else:
            H = tool_pose(robot, [qs[i] for i in range(N)])
            pe = ca.vertcat(*[H[r][3] for r in range(3)])
            R = ca.vertcat(*[ca.horzcat(*[H[r][cc_] for cc_ in range(3)]) for r in range(3)])
            pw = ca.vertcat(*wrist_point(robot, [qs[0], qs[1], qs[2]]))
            self.stage = ca.Function("stage", [qs], [pe, pw])
            # R_des from xi_des, then (3 - tr(R_des^T R)) / 4 = |xi|^2 - (xi_des . xi)^2 for the
            # unit quaternion xi of R.
            a, b, cq, d = xd[0], xd[1], xd[2], xd[3]
            Rd = ca.vertcat(
                ca.horzcat(1 - 2 * (cq * cq + d * d), 2 * (b * cq - a * d), 2 * (b * d + a * cq)),
                ca.horzcat(2 * (b * cq + a * d), 1 - 2 * (b * b + d * d), 2 * (cq * d - a * b)),
                ca.horzcat(2 * (b * d - a * cq), 2 * (cq * d + a * b), 1 - 2 * (b * b + cq * cq)),
            )
            self.orient = ca.Function("orient", [qs, xd], [(3 - ca.trace(ca.mtimes(Rd.T, R))) / 4])

        def q_of(kappa):
            return X[kappa][self.q_in_x:self.q_in_x + N]

        def svars(kappa):
            return X[kappa][0:7] if self.differential else q_of(kappa)

        def u_of(kappa):
            if kappa == -1:
                return up[0:N]
            if kappa == -2:
                return up[N:2 * N]
            return U[kappa]

        outs = [self.stage(svars(kappa)) for kappa in range(k + 1)]
        pe_of = [o[0] for o in outs]
        pw_of = [o[1] for o in outs]

        f = 0
        for kappa in range(k):
            u, du = u_of(kappa), u_of(kappa) - u_of(kappa - 1)
            f += g.h[kappa] * s["mu_u"] * ca.sumsqr(u) + s["mu_qdd"] * g.acc_weight[kappa] * ca.sumsqr(du)
        for kappa in range(1, k + 1):
            e = pe_of[kappa] - ref[3 * (kappa - 1):3 * kappa]
            o = self.orient(svars(kappa), rxi[4 * (kappa - 1):4 * kappa])
            f += g.h[kappa - 1] * (s["mu_p"] * ca.sumsqr(e) + self.mu_o * o)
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
                xk, xn = X[kappa], X[kappa + 1]
                dp, nxt = self.step(xk[3:7], q_of(kappa), u, hk)
                dyn += [xn[0:3] - xk[0:3] - dp, xn[3:7] - nxt, dq]
            else:
                dyn += [dq]
            u1, u2 = u_of(kappa - 1), u_of(kappa - 2)
            acc += [(u - u1) * g.acc[kappa]]
            j0, j1, j2 = g.jerk[kappa]
            jerk += [u * j0 + u1 * j1 + u2 * j2]
        for kappa in range(1, k + 1):
            beta = g.beta[kappa - 1]
            p, before = pw_of[kappa], pw_of[kappa - 1]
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

    # Layout helpers (problem.rs Layout with m = 6).
    def ix_x(self, kappa):
        return kappa * (self.nx + N)

    def ix_u(self, kappa):
        return self.ix_x(kappa) + self.nx

    def parameters(self, inst) -> np.ndarray:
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
        rxi = np.array(inst["reference_xi"]).reshape(-1)
        return np.concatenate([up, ref, rxi, cen, rad2])

    def bounds(self, inst):
        """Variable and row bounds of full/problem.rs `fill_bounds` (the decomposed rules over six
        joints; x_0's p_e and xi fixed by forward kinematics of q_0)."""
        return self._bounds(inst, N, self._fix_pose)

    def _fix_pose(self, lbx, ubx, q0):
        if not self.differential:
            return
        H = tool_pose(self.robot, list(q0), math)
        x0 = [H[r][3] for r in range(3)] + tool_quaternion(self.robot, list(q0))
        lbx[0:7] = x0
        ubx[0:7] = x0
