"""Solves every exported instance with the CasADi peer, checks it against ours, times both.

Input: ``target/peer/*.json`` from ``cargo bench -p nmpc-benches --bench peer_instances``.

Per instance, three checks (each can fail the run, exit code 1):
1. bounds: the peer's bounds, from the documented rules, equal the ones our IPOPT received;
2. model: the peer's objective and constraints at our start point and at our solution equal ours
   (rel. 1e-9 on f, |Δg| <= 1e-9 (1 + |g|));
3. optimum: the peer, started from the same primal-dual point with the same options, converges
   to the same optimum: objective rel. diff <= 1e-6, primal max abs diff <= 1e-5 (the variable
   order is the same in both, so the mapping is the identity). Where that fails, both solutions
   are refined (tol 1e-12, peer's model): they pass as the same KKT point when the refined
   points coincide (1e-6), each solution is within 1e-3 of it and our objective within rel. 1e-5
   of the peer's there; as another local optimum when the refined points differ but each
   solution is within 1e-3 of its own (README.md says why).

Timing: every instance is solved in the order of the closed loop, `repeat` times from the same
start point (as many as the Rust side used, in the JSON), and timed as the fastest of them: the
machine is shared, and the fastest run is the least disturbed one, on both sides. The table gives, per
Table-3 case, formulation and k, our IPOPT solve times on the same instances (measured in the
Rust run), the controller's own closed-loop solve times, and CasADi's (``t_wall_total`` of the
nlpsol call, which includes CasADi's function evaluations).

Issue 15: on the decomposed OCP, more CasADi peers (``PEER_SOLVERS``, a comma list of
``ipopt,fatrop,sqp_qrqp,sqp_piqp``, default all; ``PEER_SOLVERS=ipopt`` is the run of issue 7;
the IPOPT peer always runs, the checks above hang on it) and our SQP backend (exported by the
Rust side next to our IPOPT). Each is started from the same point as our IPOPT and timed the same
way. Success of a peer (and of our SQP) on an instance: its converged status and our IPOPT's
optimum (`optimum_check`: objective rel. 1e-6 at the solutions clamped into their bounds, primal
abs. 1e-5, or the same KKT point by the refinement fallback above); another local optimum is not
a success. The table of these gives per run each peer's success rate, median (p99 from 300
samples) and its median over ours-SQP's on the instances where both succeeded.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import sys

import numpy as np

from ocp_decomposed import IPOPT_INF, PEERS, DecomposedOcp, ExtraPeer, make_grid, cost_scale
from ocp_full import FullOcp, orientation_weight

OBJ_RTOL = 1e-6
X_ATOL = 1e-5
# Fallback when the direct check fails (see the module docs): both solutions must approximate
# KKT points within TERMINATION_ATOL, and those must coincide within REFINED_ATOL.
# Measured with the adaptive barrier update (mu_strategy adaptive): solutions up to 5.5e-4 (the
# decomposed OCP) and 3.1e-4 (the full OCP) from KKT points that coincide to <= 7e-7, with
# objectives equal to <= 1e-9 (README.md).
TERMINATION_ATOL = 1e-3
TERMINATION_ATOL_FULL = 1e-3
REFINED_ATOL = 1e-6
# Our objective against the peer's at the KKT point ours approximates (fallback only): a solution
# 5e-5 off a point with active constraints differs in f by about lambda . dg (measured <= 2.6e-6,
# rel. to max(1, |f|), at the end of the motion).
REFINED_OBJ_RTOL = 1e-5
MODEL_RTOL = 1e-9
BOUND_ATOL = 1e-12


def finite_or_inf(v):
    v = np.array(v, dtype=float)
    v[v >= IPOPT_INF] = np.inf
    v[v <= -IPOPT_INF] = -np.inf
    return v


def same(a, b, atol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
    d[both_inf] = 0.0
    d[np.isnan(d)] = np.inf
    worst = float(np.max(d, initial=0.0))
    return worst <= atol, worst


# The fewest samples a p99 is quoted from (benches/lib.rs, MIN_P99_SAMPLES): below it the p99 is
# the maximum or next to it, and is shown "–".
MIN_P99 = 300


def stats(seconds):
    s = np.sort(np.asarray(seconds, float)) * 1e3
    if len(s) == 0:
        return dict(mean=math.nan, sd=math.nan, median=math.nan, p99=math.nan, max=math.nan)

    def q(p):
        i = min(max(math.ceil(p * len(s)), 1), len(s)) - 1
        return float(s[i])

    p99 = q(0.99) if len(s) >= MIN_P99 else math.nan
    return dict(mean=float(s.mean()), sd=float(s.std()), median=q(0.5), p99=p99, max=float(s[-1]))


def num(x, spec=".2f", unit=""):
    return "–" if x is None or math.isnan(x) else f"{x:{spec}}{unit}"


def fmt(st):
    return f"{st['mean']:.2f} ± {st['sd']:.2f} | {st['median']:.2f} | {num(st['p99'])} | {st['max']:.2f}"


def clamp(x, bounds):
    return np.minimum(np.maximum(x, bounds[0]), bounds[1])


# A peer's solve slower than this (s) is not repeated (see run_file).
SLOW_REPEAT = 0.2


def direct_check(ocp, p, bounds, inst, x):
    """'direct' when `x` is within the direct tolerances of our IPOPT's optimum, else ''."""
    f_peer, _ = ocp.evaluate(clamp(x, bounds), p)
    rel = abs(f_peer - inst["f_x"]) / max(1.0, abs(inst["f_x"]))
    return "direct" if rel <= OBJ_RTOL and float(np.max(np.abs(x - np.array(inst["x"])))) <= X_ATOL else ""


def optimum_check(ocp, p, bounds, inst, x, lam_x, lam_g, cache, term_atol):
    """Whether `x` (a converged solution, our layout) is our IPOPT's optimum: (category, note) with
    category 'direct' (objective rel. 1e-6, primal abs. 1e-5), 'kkt' (the same KKT point within
    termination precision, the fallback of the IPOPT peer), 'kkt_far' (the same KKT point, but the
    solution farther than `term_atol` from it), 'local' (another KKT point) or 'mismatch'. Objectives are compared at the solutions clamped into their bounds: IPOPT relaxes
    its bounds by 1e-8 (``bound_relax_factor``), and a slack at -1e-8 is worth 0.03 of the
    objective with the exact penalties of 1e9 (cost_scale 5e-5), which the SQP methods and our
    SQP, which keep their bounds, do not get. `cache` keeps the refinement of our solution."""
    x_ours = np.array(inst["x"])
    f_ours = inst["f_x"]
    f_peer, _ = ocp.evaluate(clamp(x, bounds), p)
    rel = abs(f_peer - f_ours) / max(1.0, abs(f_ours))
    dx = float(np.max(np.abs(x - x_ours)))
    if rel <= OBJ_RTOL and dx <= X_ATOL:
        return "direct", ""
    if "ours" not in cache:
        lam_ours = (np.array(inst["z_u"]) - np.array(inst["z_l"]), np.array(inst["lambda"]))
        cache["ours"] = ocp.refine(p, bounds, x_ours, *lam_ours)
    r_ours, _, st_o = cache["ours"]
    r_peer, f_r_peer, st_p = ocp.refine(p, bounds, x, lam_x, lam_g)
    d_ours = float(np.max(np.abs(x_ours - r_ours)))
    d_peer = float(np.max(np.abs(x - r_peer)))
    d_kkt = float(np.max(np.abs(r_ours - r_peer)))
    f_star, _ = ocp.evaluate(clamp(r_ours, bounds), p)
    f_ours_rel = abs(f_ours - f_star) / max(1.0, abs(f_star))
    refined = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    refined_ok = st_o in refined and st_p in refined and f_ours_rel <= REFINED_OBJ_RTOL
    f_r_peer, _ = ocp.evaluate(clamp(r_peer, bounds), p)
    note = (f"obj rel {rel:.1e}, |dx| {dx:.1e}; refined: |x_ours - x*| {d_ours:.1e}, |x - x*| {d_peer:.1e}, "
            f"|x*_ours - x*| {d_kkt:.1e}, f at our x* {f_star:.6g} vs its {f_r_peer:.6g}; refine status {st_o} / {st_p}")
    if refined_ok and d_kkt <= REFINED_ATOL and max(d_ours, d_peer) <= term_atol:
        return "kkt", note
    if refined_ok and d_kkt <= REFINED_ATOL:
        # Our KKT point, but the solution is farther from it than the termination fallback allows.
        return "kkt_far", note
    if refined_ok and d_kkt > REFINED_ATOL and d_ours <= term_atol and d_peer <= term_atol:
        return "local", note
    return "mismatch", note


def new_tally():
    return dict(seconds=[], ok=[], converged=0, direct=0, kkt=0, kkt_far=0, local=0, mismatch=0, iterations=[],
                failed={}, unconverged_at_optimum=0, notes=[])


def tally(t, tag, seconds, iterations, converged, status, category, note):
    """One instance of a peer (or of our SQP) into its tally."""
    t["seconds"].append(seconds)
    t["iterations"].append(iterations)
    t["ok"].append(bool(converged and category in ("direct", "kkt")))
    if not converged:
        t["failed"][status] = t["failed"].get(status, 0) + 1
        # Not converged, but within the direct tolerances of our optimum (a stop on a short step).
        t["unconverged_at_optimum"] += int(category == "direct")
        return
    t["converged"] += 1
    t[category] += 1
    if category in ("kkt_far", "local", "mismatch"):
        t["notes"].append(f"{tag}: {category}: {note}")


def run_file(path, failures, precision, local, verbose, extra=()):
    with open(path) as fh:
        data = json.load(fh)
    s, robot = data["settings"], data["robot"]
    mode = data.get("mode", "decomposed")
    ocp = (FullOcp if mode == "full" else DecomposedOcp)(s, robot, data["ipopt_options"])
    name = f"{mode} / {data['case']} / {data['formulation']} / k={data['k']}"
    term_atol = TERMINATION_ATOL_FULL if mode == "full" else TERMINATION_ATOL
    if mode == "full":
        mu_o = orientation_weight(s, robot)
        assert abs(mu_o - data["orientation_weight"]) <= 1e-12 * mu_o, f"{name}: orientation weight"
    repeat = int(data.get("repeat", 1))
    # Static checks: sizes, grid, cost scale.
    assert ocp.n == data["variables"], f"{name}: {ocp.n} variables, ours {data['variables']}"
    assert ocp.m == data["constraint_rows"], f"{name}: {ocp.m} rows, ours {data['constraint_rows']}"
    ok, d = same(make_grid(s).tau, data["stage_times"], 1e-12)
    assert ok, f"{name}: stage times differ by {d}"
    assert abs(cost_scale(s) - data["cost_scale"]) <= 1e-12 * data["cost_scale"], f"{name}: cost scale"

    # Issue 15: the other peers (decomposed OCP only) and our SQP, when the Rust side exported it.
    extra = [name for name in extra if name != "ipopt"] if mode == "decomposed" else []
    peers = {name: ExtraPeer(ocp, name) for name in extra}
    tallies = {name: new_tally() for name in extra}
    sqp_tally = new_tally()
    ipopt_ok, ours_converged = [], []
    n_precision0, n_local0 = len(precision), len(local)
    ours, casadi, casadi_call, iters_ours, iters_casadi = [], [], [], [], []
    worst = dict(obj=0.0, x=0.0, model_f=0.0, model_g=0.0, bounds=0.0, refined_ours=0.0, refined_peer=0.0)
    compared = 0
    for inst in data["instances"]:
        tag = f"{name} solve {inst['index']} (t0 = {inst['t0']:.3f} s)"
        p = ocp.parameters(inst)
        bounds = ocp.bounds(inst)
        for mine, theirs, what in zip(bounds, ("x_l", "x_u", "g_l", "g_u"), ("x_l", "x_u", "g_l", "g_u")):
            ok, d = same(mine, finite_or_inf(inst[theirs]), BOUND_ATOL)
            worst["bounds"] = max(worst["bounds"], d)
            if not ok:
                failures.append(f"{tag}: bounds {what} differ by {d:.3e}")
        for xk, fk, gk in (("x0", "f_x0", "g_x0"), ("x", "f_x", "g_x")):
            f, g = ocp.evaluate(np.array(inst[xk]), p)
            rf = abs(f - inst[fk]) / max(1.0, abs(inst[fk]))
            g_ref = np.array(inst[gk])
            dg = float(np.max(np.abs(g - g_ref) / (1.0 + np.abs(g_ref)), initial=0.0))
            worst["model_f"] = max(worst["model_f"], rf)
            worst["model_g"] = max(worst["model_g"], dg)
            if rf > MODEL_RTOL:
                failures.append(f"{tag}: objective at {xk} {f!r} vs ours {inst[fk]!r} (rel {rf:.2e})")
            if dg > MODEL_RTOL:
                failures.append(f"{tag}: constraints at {xk} differ by {dg:.2e} (scaled)")
        warm = bool(inst["warm"])
        lam_x0 = np.array(inst["z_u0"]) - np.array(inst["z_l0"])
        x, f, lam_x, lam_g, st, wall = ocp.solve(
            inst, p, bounds, np.array(inst["x0"]), lam_x0, np.array(inst["lambda0"]), warm
        )
        best, best_call = st["t_wall_total"], wall
        for _ in range(1, repeat):
            _, _, _, _, st2, wall2 = ocp.solve(
                inst, p, bounds, np.array(inst["x0"]), lam_x0, np.array(inst["lambda0"]), warm
            )
            if st2["iter_count"] != st["iter_count"]:
                failures.append(f"{tag}: a repeated peer solve took {st2['iter_count']} iterations, not {st['iter_count']}")
            best, best_call = min(best, st2["t_wall_total"]), min(best_call, wall2)
        casadi.append(best)
        casadi_call.append(best_call)
        iters_casadi.append(st["iter_count"])
        ours.append(inst["seconds"])
        iters_ours.append(inst["iterations"])
        converged_ours = inst["status"] in ("Converged", "Acceptable")
        converged_peer = st["return_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        ipopt_ok.append(False)
        ours_converged.append(converged_ours)
        if converged_ours and (extra or "sqp" in inst):
            cache = {}
            start = (np.array(inst["x0"]), lam_x0, np.array(inst["lambda0"]))
            if "sqp" in inst:
                q = inst["sqp"]
                xq = np.array(q["x"])
                if q["converged"]:
                    cat, note = optimum_check(ocp, p, bounds, inst, xq, np.array(q["z_u"]) - np.array(q["z_l"]),
                                              np.array(q["lambda"]), cache, term_atol)
                else:
                    cat, note = direct_check(ocp, p, bounds, inst, xq), ""
                tally(sqp_tally, tag, q["seconds"], q["iterations"], q["converged"], q["status"], cat, note)
            for pname, peer in peers.items():
                xe, lxe, lge, conv, status, its, t_best = peer.solve(p, bounds, *start, warm)
                # Repeated as ours, unless the first solve took longer than SLOW_REPEAT (the slowest
                # peer's worst solves take seconds; their fastest of three would change no ratio).
                for _ in range(1, repeat if t_best < SLOW_REPEAT else 1):
                    t_best = min(t_best, peer.solve(p, bounds, *start, warm)[-1])
                if conv:
                    cat, note = optimum_check(ocp, p, bounds, inst, xe, lxe, lge, cache, term_atol)
                else:
                    cat, note = direct_check(ocp, p, bounds, inst, xe), ""
                tally(tallies[pname], tag, t_best, its, conv, status, cat, note)
                if verbose:
                    print(f"  {tag}: {pname} {status} ({its} it, {t_best * 1e3:.2f} ms) {cat} {note}")
        if not converged_ours:
            # Our solve failed (iteration limit, ...): nothing to compare the optimum with.
            print(f"  note: {tag}: our status {inst['status']}, peer {st['return_status']}")
            continue
        if not converged_peer:
            failures.append(f"{tag}: peer status {st['return_status']} where ours converged")
            continue
        compared += 1
        x_ours = np.array(inst["x"])
        # Relative to max(1, |f|), as the model check: at rest the objective falls to 1e-10 and a
        # relative difference of it means nothing (the primal then agrees to 1e-12).
        rel = abs(f - inst["objective"]) / max(1.0, abs(inst["objective"]))
        dx = float(np.max(np.abs(x - x_ours)))
        worst["obj"], worst["x"] = max(worst["obj"], rel), max(worst["x"], dx)
        if verbose:
            print(f"  {tag}: obj rel {rel:.1e}, |dx| {dx:.1e}, iter ours {inst['iterations']} peer {st['iter_count']}")
        if rel <= OBJ_RTOL and dx <= X_ATOL:
            ipopt_ok[-1] = True
            continue
        # Outside the direct tolerances: refine both solutions to the KKT point each approximates
        # (tol 1e-12, in the peer's model) and tell termination precision from a different
        # local optimum.
        lam_ours = (np.array(inst["z_u"]) - np.array(inst["z_l"]), np.array(inst["lambda"]))
        r_ours, f_r_ours, st_o = ocp.refine(p, bounds, x_ours, *lam_ours)
        r_peer, f_r_peer, st_p = ocp.refine(p, bounds, x, lam_x, lam_g)
        d_ours = float(np.max(np.abs(x_ours - r_ours)))
        d_peer = float(np.max(np.abs(x - r_peer)))
        d_kkt = float(np.max(np.abs(r_ours - r_peer)))
        # Our objective must be the peer's objective at the KKT point ours approximates.
        f_ours_rel = abs(inst["objective"] - f_r_ours) / max(1.0, abs(f_r_ours))
        # tol 1e-12 is below what the full OCP's objective scale allows in double precision: IPOPT
        # then stops at its acceptable level, which still pins the point (both refinements meet
        # to ~1e-13 where measured).
        refined = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        refined_ok = st_o in refined and st_p in refined and f_ours_rel <= REFINED_OBJ_RTOL
        worst["refined_ours"] = max(worst["refined_ours"], d_ours)
        worst["refined_peer"] = max(worst["refined_peer"], d_peer)
        note = (
            f"{tag}: direct check obj rel {rel:.1e}, |dx| {dx:.1e}; refined (tol 1e-12): "
            f"|x_ours - x*| {d_ours:.1e}, |x_peer - x*| {d_peer:.1e}, |x*_ours - x*_peer| {d_kkt:.1e}, "
            f"f* {f_r_ours!r} / {f_r_peer!r} (ours vs its f*: rel {f_ours_rel:.1e}); refine status {st_o} / {st_p}"
        )
        if refined_ok and d_kkt <= REFINED_ATOL and max(d_ours, d_peer) <= term_atol:
            precision.append(note)
            ipopt_ok[-1] = True
        elif refined_ok and d_kkt > REFINED_ATOL and d_ours <= term_atol and d_peer <= term_atol:
            # Two KKT points of the same (non-convex) model, reached on different solver paths;
            # ours is a local optimum of the peer's model too.
            local.append(note + f" -> different local optimum, lower: {'ours' if f_r_ours < f_r_peer else 'peer'}")
        else:
            failures.append(note)
    return dict(
        mode=mode,
        case=data["case"],
        formulation=data["formulation"],
        k=data["k"],
        n=len(data["instances"]),
        compared=compared,
        n_precision=len(precision) - n_precision0,
        n_local=len(local) - n_local0,
        ours=stats(ours),
        ours_seconds=ours,
        casadi_seconds=casadi,
        controller=stats(data["controller_seconds"]),
        casadi=stats(casadi),
        casadi_call=stats(casadi_call),
        it_ours=int(np.median(iters_ours)) if iters_ours else 0,
        it_casadi=int(np.median(iters_casadi)) if iters_casadi else 0,
        worst=worst,
        ipopt_ok=ipopt_ok,
        ours_converged=ours_converged,
        sqp=sqp_tally if sqp_tally["seconds"] else None,
        peers=tallies,
    )


PEER_NAMES = {"ipopt": "CasADi IPOPT", "fatrop": "Fatrop", "sqp_qrqp": "sqpmethod + qrqp", "sqp_piqp": "sqpmethod + PIQP"}


# The success rate from which a peer counts as converging in the "fastest robust peer" column.
ROBUST = 0.95


def peer_summary(r):
    """Per run: each peer's (and our SQP's) success rate, median, p99, and its median over our
    SQP's on the instances where both succeeded; the fastest of them against our SQP."""
    sqp = r.get("sqp")
    if not sqp:
        return None
    n = len(sqp["seconds"])
    sq_t, sq_ok = np.array(sqp["seconds"]), np.array(sqp["ok"], bool)
    out = dict(n=n, sqp=dict(success=int(sq_ok.sum()), **stats(sq_t)), ipopt_ours=stats(r["ours_seconds"]), peers={})
    cands = {}
    if len(r.get("ipopt_ok", [])) == len(r["casadi_seconds"]):
        # The peers other than IPOPT solve only where our IPOPT converged.
        mask = np.array(r.get("ours_converged", [True] * len(r["ipopt_ok"])), bool)
        cands["ipopt"] = (np.array(r["casadi_seconds"])[mask], np.array(r["ipopt_ok"], bool)[mask])
    for name, t in r.get("peers", {}).items():
        cands[name] = (np.array(t["seconds"]), np.array(t["ok"], bool))
    for name, (sec, ok) in cands.items():
        if len(sec) != n:
            continue
        both = ok & sq_ok
        ratio = (float(np.median(sec[both]) / np.median(sq_t[both])) if both.any() else math.nan)
        t = r.get("peers", {}).get(name, {})
        out["peers"][name] = dict(success=int(ok.sum()), both=int(both.sum()), ratio=ratio,
                                  failed=t.get("failed", {}), local=t.get("local", 0),
                                  mismatch=t.get("mismatch", 0), kkt_far=t.get("kkt_far", 0),
                                  unconverged_at_optimum=t.get("unconverged_at_optimum", 0),
                                  iterations=int(np.median(t["iterations"])) if t.get("iterations") else None,
                                  **stats(sec))
    with_ratio = [(v["ratio"], k) for k, v in out["peers"].items() if not math.isnan(v["ratio"])]
    out["fastest"] = min(with_ratio) if with_ratio else (math.nan, None)
    # The same among the peers that succeed on at least ROBUST of the instances: a peer that
    # succeeds on the easy half only is timed on the easy half only.
    robust = [(v["ratio"], k) for k, v in out["peers"].items()
              if not math.isnan(v["ratio"]) and v["success"] >= ROBUST * n]
    out["fastest_robust"] = min(robust) if robust else (math.nan, None)
    return out


def peers_table(rows):
    """The table of issue 15 (markdown lines), or [] when no run has our SQP."""
    summaries = [(r, peer_summary(r)) for r in rows]
    summaries = [(r, ps) for r, ps in summaries if ps]
    if not summaries:
        return []
    names = [k for k in PEERS if any(k in ps["peers"] for _, ps in summaries)]
    head = ("| OCP | case | formulation | k | n | ours IPOPT median | ours SQP: success, median | "
            + " | ".join(f"{PEER_NAMES[k]}: success, median, p99, / SQP (n both)" for k in names)
            + " | fastest peer / SQP | fastest peer with ≥ 95% success / SQP |")
    lines = [
        "Our SQP (converged) and the CasADi peers on the same instances from the same start (issue 15);",
        "times in ms, success = converged status and our IPOPT's optimum; a ratio is the peer's",
        "median over ours-SQP's on the instances where both succeeded (n both).",
        "",
        head,
        "|" + "---|" * (9 + len(names)),
    ]
    for r, ps in summaries:
        n = ps["n"]
        cells = []
        for k in names:
            v = ps["peers"].get(k)
            if v is None:
                cells.append("–")
                continue
            cells.append(f"{v['success']}/{n}, {v['median']:.2f}, {num(v['p99'])}, "
                         f"{num(v['ratio'], '.1f', '×')} ({v['both']})")
        fastest = [f"{ratio:.1f}× ({PEER_NAMES[who]})" if who else "–"
                   for ratio, who in (ps["fastest"], ps["fastest_robust"])]
        lines.append(
            f"| {r['mode']} | {r['case']} | {r['formulation']} | {r['k']} | {n} | {ps['ipopt_ours']['median']:.2f} | "
            f"{ps['sqp']['success']}/{n}, {ps['sqp']['median']:.2f} | " + " | ".join(cells)
            + f" | {fastest[0]} | {fastest[1]} |"
        )
    fails = []
    for r, ps in summaries:
        q = r["sqp"]
        parts = [f"{st} {c}" for st, c in sorted(q["failed"].items())]
        for key, what in (("kkt_far", "more than 1e-3 from our IPOPT's KKT point"), ("local", "another local optimum"),
                          ("mismatch", "converged elsewhere")):
            if q[key]:
                parts.append(f"{what} {q[key]}")
        if parts:
            fails.append(f"- {r['case']}, {r['formulation']}, k = {r['k']}, ours SQP: " + ", ".join(parts))
        for k, v in ps["peers"].items():
            parts = [f"{st} {c}" for st, c in sorted(v["failed"].items())]
            if v["unconverged_at_optimum"]:
                parts.append(f"of these not converged {v['unconverged_at_optimum']} within 1e-6/1e-5 of our optimum")
            if v["kkt_far"]:
                parts.append(f"converged near our KKT point but more than 1e-3 from it {v['kkt_far']}")
            if v["local"]:
                parts.append(f"another local optimum {v['local']}")
            if v["mismatch"]:
                parts.append(f"converged elsewhere {v['mismatch']}")
            if parts:
                fails.append(f"- {r['case']}, {r['formulation']}, k = {r['k']}, {PEER_NAMES[k]}: " + ", ".join(parts))
    if fails:
        lines += ["", "Where the peers did not succeed (status when not converged):", ""] + fails
    return lines


CASE_ORDER = {"no obstacle": 0, "one obstacle": 1, "obstacle + band": 2}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", default=os.path.join(os.path.dirname(__file__), "..", "..", "target", "peer"))
    ap.add_argument("--out", default=None, help="also write the markdown table here")
    ap.add_argument("--json", default=None, help="also write the per-run statistics here (for ci/bench.sh)")
    ap.add_argument("-v", "--verbose", action="store_true")
    ap.add_argument(
        "--render",
        default=None,
        metavar="PEER_JSON",
        help="solve nothing: recompute the statistics from the samples of an earlier --json file and write the tables",
    )
    args = ap.parse_args()
    if args.render:
        with open(args.render) as fh:
            old = json.load(fh)
        version, rows = old["casadi"], old["rows"]
        failures, precision, local = old["failures"], old["precision"], old["local"]
        for r in rows:
            r["ours"], r["casadi"] = stats(r["ours_seconds"]), stats(r["casadi_seconds"])
            # Their samples are not kept; they have as many as the run has instances.
            for key in ("controller", "casadi_call"):
                if r["n"] < MIN_P99:
                    r[key]["p99"] = math.nan
    else:
        files = sorted(glob.glob(os.path.join(args.dir, "*.json")))
        if not files:
            print(f"no instances in {args.dir}: run cargo bench -p nmpc-benches --bench peer_instances", file=sys.stderr)
            return 2
        import casadi

        version = casadi.__version__
        selected = [x.strip() for x in os.environ.get("PEER_SOLVERS", ",".join(PEERS)).split(",") if x.strip()]
        unknown = [x for x in selected if x not in PEERS]
        if unknown:
            print(f"PEER_SOLVERS: unknown {unknown} (known: {', '.join(PEERS)})", file=sys.stderr)
            return 2
        print(f"peers: {', '.join(selected)} (the IPOPT peer always runs)")
        failures, precision, local, rows = [], [], [], []
        for path in files:
            print(f"{os.path.basename(path)} ...", flush=True)
            rows.append(run_file(path, failures, precision, local, args.verbose, selected))
    rows.sort(key=lambda r: (r["mode"] == "full", CASE_ORDER.get(r["case"], 9), r["formulation"] != "differential", r["k"]))
    lines = [
        f"CasADi {version} (bundled IPOPT, MUMPS) vs ours (Debian IPOPT 3.11.9, MUMPS); times in ms.",
        "",
        "| OCP | case | formulation | k | solves (optimum compared) | ours: mean ± σ | median | p99 | max | "
        "CasADi: mean ± σ | median | p99 | max | CasADi / ours median, p99 | iterations ours / CasADi (median) | "
        "controller (closed loop) median, p99 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        o, c, cl = r["ours"], r["casadi"], r["controller"]
        lines.append(
            f"| {r['mode']} | {r['case']} | {r['formulation']} | {r['k']} | {r['n']} ({r['compared']}) | {fmt(o)} | {fmt(c)} | "
            f"{c['median'] / o['median']:.1f}×, {num(c['p99'] / o['p99'], '.1f', '×')} | {r['it_ours']} / {r['it_casadi']} | "
            f"{cl['median']:.2f}, {num(cl['p99'])} |"
        )
    lines += [
        "",
        "Largest differences over all instances of a run (peer vs ours):",
        "",
        "| OCP | case | formulation | k | objective (rel.) | primal (abs.) | model f at start/solution (rel.) | "
        "model g (scaled) | bounds (abs.) | outside 1e-6/1e-5: same KKT point / other local optimum | "
        "refined: ours, peer to KKT point (abs.) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        w = r["worst"]
        lines.append(
            f"| {r['mode']} | {r['case']} | {r['formulation']} | {r['k']} | {w['obj']:.1e} | {w['x']:.1e} | {w['model_f']:.1e} | "
            f"{w['model_g']:.1e} | {w['bounds']:.1e} | {r['n_precision']} / {r['n_local']} | "
            f"{w['refined_ours']:.1e}, {w['refined_peer']:.1e} |"
        )
    extra_lines = peers_table(rows)
    if extra_lines:
        lines += [""] + extra_lines
    for r in rows:
        r["peer_summary"] = peer_summary(r)
    table = "\n".join(lines)
    print()
    print(table)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(table + "\n")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                dict(
                    casadi=version,
                    rows=rows,
                    precision=precision,
                    local=local,
                    failures=failures,
                ),
                fh,
                indent=1,
            )
    print()
    for title, notes in (("same KKT point, outside the direct tolerances", precision), ("different local optima", local)):
        if notes:
            print(f"{len(notes)} {title}:")
            for n in notes:
                print("  " + n)
    if failures:
        print(f"{len(failures)} MISMATCHES:", file=sys.stderr)
        for f in failures[:50]:
            print("  " + f, file=sys.stderr)
        return 1
    print(f"all checks passed: tolerances objective rel {OBJ_RTOL}, primal abs {X_ATOL}, model rel {MODEL_RTOL}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
