#!/usr/bin/env python3
"""Writes docs/benchmarks.md from the machine-readable outputs of one ``bash ci/bench.sh`` run.

Inputs (all written by ci/bench.sh in the same run):
  target/bench/table3.json      every Table-3 closed-loop run with its samples (benches/benches/table3.rs)
  target/peer/peer.json         CasADi peer vs ours on identical instances (benches/peer/compare.py)
  target/peer/table.md          the peer's full tables
  target/bench/scaling.json     the scaling points (benches/benches/scaling.rs)
  target/criterion/             kinematics and planner medians (criterion's estimates.json)
  target/bench/rt_step.txt      the C API's rt_step output
  target/bench/machine_*.json, commit.txt, seconds.txt

The static text (what is measured, where the time goes) is in benches/benchmarks_template.md;
every number in the output comes from the files above. Standard library only.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import re

PAPER = {  # Table 3 of the paper, mean solve time in ms: (decomposed, full)
    ("no obstacle", 10): (26, 130),
    ("no obstacle", 20): (30, 216),
    ("one obstacle", 10): (27, 153),
    ("one obstacle", 20): (33, 209),
    ("obstacle + band", 10): (29, 230),
    ("obstacle + band", 20): (36, 284),
}
CASES = ["no obstacle", "one obstacle", "obstacle + band"]
DEC = "decomposed (differential)"
DEC_DIRECT = "decomposed (direct)"
FULL_PAPER = "full (paper)"
FULL_DIRECT = "full (direct)"


def quantile(s, p):
    s = sorted(s)
    if not s:
        return math.nan
    i = min(max(math.ceil(p * len(s)), 1), len(s)) - 1
    return s[i]


MIN_P99 = 300  # fewest samples a p99 is quoted from (benches/lib.rs, MIN_P99_SAMPLES)


def st(seconds):
    """Statistics in ms; the p99 is NaN (shown "–") below MIN_P99 samples, where it is the maximum."""
    ms = [x * 1e3 for x in seconds]
    n = max(len(ms), 1)
    mean = sum(ms) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in ms) / n)
    p99 = quantile(ms, 0.99) if len(ms) >= MIN_P99 else math.nan
    return dict(mean=mean, sd=sd, median=quantile(ms, 0.5), p99=p99, max=max(ms, default=math.nan), n=len(ms))


IPOPT, SQP, RTI = "IPOPT", "SQP", "SQP (RTI)"


def solver_of(row):
    return row.get("solver", IPOPT)


def f2(x):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


def f3(x):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


def f1(x):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.1f}"


def span(rows, i, digits, unit=""):
    """The range of column ``i`` of ``rows``, "lo–hi" with ``digits`` decimals, each with ``unit``."""
    values = [r[i] for r in rows if not math.isnan(r[i])]
    if not values:
        return "–"
    return f"{min(values):.{digits}f}{unit}–{max(values):.{digits}f}{unit}"


def ratio_text(a, b, digits=2):
    """``a / b`` as "0.00×", or "–" where either is missing (a p99 of fewer than MIN_P99 samples)."""
    r = a / b if b else math.nan
    return "–" if math.isnan(r) else f"{r:.{digits}f}×"


def nanmax(values):
    """The largest of ``values``, NaN if any is NaN (a p99 not quoted: a target on it is not met)."""
    values = list(values)
    return math.nan if any(math.isnan(v) for v in values) else max(values)


def count_span(counts):
    """"63" or "60–63"."""
    lo, hi = min(counts), max(counts)
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def met(ok):
    return "**met**" if ok else "**not met**"


def load(path, default=None):
    if not os.path.exists(path):
        return default
    with open(path) as fh:
        return json.load(fh)


def table3_section(t3, peer_rows):
    runs = {(r["case"], r["k"], r["controller"]): r for r in t3 if solver_of(r) == IPOPT}
    peer = {(r["mode"], r["case"], r["formulation"], r["k"]): r for r in peer_rows}
    out = [
        "IPOPT, median / p99 per OCP solve in ms (closed loops with the deadline off; every solve one",
        "sample at its wall time, failed ones included; sample counts in the table of all runs below);",
        "the paper's column is its mean. CasADi: the peer on the same instances as ours (the shadow",
        "solves of `peer_instances`, see below); its ratio is CasADi / ours on those identical instances.",
        "",
        "| case | k | paper: decomposed / full (mean) | decomposed (differential) | decomposed (direct) | "
        "full (paper) | full (direct) | full (paper) / decomposed, median / p99 | full (direct) / decomposed | "
        "CasADi decomposed (differential) | CasADi / ours, decomposed | CasADi full (paper) | CasADi / ours, full (paper) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ratios = dict(full_paper=[], full_direct=[], peer_dec=[], p99_dec_k10=[])
    for case in CASES:
        for k in (10, 20):
            s = {c: st(runs[(case, k, c)]["seconds"]) if (case, k, c) in runs else None
                 for c in (DEC, DEC_DIRECT, FULL_PAPER, FULL_DIRECT)}
            if s[DEC] is None:
                continue

            def mp(x):
                return "–" if x is None else f"{f2(x['median'])} / {f2(x['p99'])}"

            def ratio(a, b):
                if a is None or b is None:
                    return None
                return (a["median"] / b["median"], a["p99"] / b["p99"])

            rp, rd = ratio(s[FULL_PAPER], s[DEC]), ratio(s[FULL_DIRECT], s[DEC])
            if rp:
                ratios["full_paper"].append((case, k) + rp)
            if rd:
                ratios["full_direct"].append((case, k) + rd)
            if k == 10:
                for c in (DEC, DEC_DIRECT):
                    if s[c]:
                        ratios["p99_dec_k10"].append((case, c, s[c]["p99"]))
            pd = peer.get(("decomposed", case, "differential", k))
            pf = peer.get(("full", case, "differential", k))

            def peer_cells(p):
                if p is None:
                    return "–", "–"
                c, o = p["casadi"], p["ours"]
                return (f"{f2(c['median'])} / {f2(c['p99'])}",
                        f"{c['median'] / o['median']:.2f}× / {ratio_text(c['p99'], o['p99'])}")

            pdc, pdr = peer_cells(pd)
            pfc, pfr = peer_cells(pf)
            paper = PAPER.get((case, k), ("–", "–"))
            out.append(
                f"| {case} | {k} | {paper[0]} / {paper[1]} | {mp(s[DEC])} | {mp(s[DEC_DIRECT])} | {mp(s[FULL_PAPER])} | "
                f"{mp(s[FULL_DIRECT])} | {'–' if not rp else f'{f1(rp[0])} / {f1(rp[1])}'} | "
                f"{'–' if not rd else f'{f1(rd[0])} / {f1(rd[1])}'} | {pdc} | {pdr} | {pfc} | {pfr} |"
            )
    for r in peer_rows:
        if r["mode"] == "decomposed":
            c, o = r["casadi"], r["ours"]
            ratios["peer_dec"].append((r["case"], r["formulation"], r["k"], c["median"] / o["median"], c["p99"] / o["p99"], r["n"]))
    return "\n".join(out), ratios


def table3_full(t3):
    out = [
        "| case | k | controller | solver | solves (failed) | mean ± σ [ms] | median [ms] | p99 [ms] | max [ms] | "
        "iterations median / max | ms per iteration (median) | median / decomposed (differential), IPOPT |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    base = {}
    for r in t3:
        s = st(r["seconds"])
        if r["controller"] == DEC and solver_of(r) == IPOPT:
            base[(r["case"], r["k"])] = s["median"]
        it = sorted(r["iterations"])
        it_med = it[len(it) // 2] if it else 0
        per = [sec * 1e3 / i for sec, i in zip(r["seconds"], r["iterations"]) if i > 0]
        b = base.get((r["case"], r["k"]))
        out.append(
            f"| {r['case']} | {r['k']} | {r['controller']} | {solver_of(r)} | {s['n']} ({r['failed']}) | "
            f"{f2(s['mean'])} ± {f2(s['sd'])} | {f3(s['median'])} | {f3(s['p99'])} | {f3(s['max'])} | "
            f"{it_med} / {max(it, default=0)} | {f3(quantile(per, 0.5))} | {f2(s['median'] / b) if b else '–'} |"
        )
    return "\n".join(out)


def sqp_section(t3):
    """The SQP backend against IPOPT (issue 15): per case and k, the four controllers, the three
    solvers' medians and p99s, the speed-ups, and the targets."""
    rows = {(r["case"], r["k"], r["controller"], solver_of(r)): st(r["seconds"]) for r in t3}
    fails = {(r["case"], r["k"], r["controller"], solver_of(r)): (r["failed"], len(r["seconds"])) for r in t3}
    preparation = {(r["case"], r["k"], r["controller"], solver_of(r)): st(r["preparation"])
                   for r in t3 if r.get("preparation")}
    if not any(k[3] == SQP for k in rows):
        return "The SQP rows did not run.", ""
    out = [
        "Median / p99 per OCP solve in ms (closed loops with the deadline off, every solve one sample at its",
        "wall time, failed ones included), and IPOPT's median over the SQP's median on the same closed loops",
        "(not identical instances: each backend follows its own solutions):",
        "",
        "| case | k | controller | IPOPT | SQP | SQP (RTI) | IPOPT / SQP (median) | IPOPT / RTI (median) | failed: IPOPT, SQP, RTI |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def mp(x):
        return "–" if x is None else f"{f3(x['median'])} / {f3(x['p99'])}"

    speed = []
    for case in CASES:
        for k in (10, 20):
            for c in (DEC, DEC_DIRECT, FULL_PAPER, FULL_DIRECT):
                i, q, r = (rows.get((case, k, c, sv)) for sv in (IPOPT, SQP, RTI))
                if i is None and q is None:
                    continue
                sq = i["median"] / q["median"] if i and q else None
                sr = i["median"] / r["median"] if i and r else None
                if sq:
                    speed.append((case, k, c, sq))
                fl = ", ".join(
                    f"{fails[(case, k, c, sv)][0]}" if (case, k, c, sv) in fails else "–" for sv in (IPOPT, SQP, RTI))
                out.append(
                    f"| {case} | {k} | {c} | {mp(i)} | {mp(q)} | {mp(r)} | {f1(sq) if sq else '–'}× | "
                    f"{f1(sr) if sr else '–'}× | {fl} |")

    # The targets of issue 15.
    def get(case, k, c, sv):
        return rows.get((case, k, c, sv))

    t = ["| target (issue 15) | measured in this run | status |", "|---|---|---|"]
    dec10 = [(case, get(case, 10, DEC, SQP)) for case in CASES if get(case, 10, DEC, SQP)]
    if dec10:
        med = max(x["median"] for _, x in dec10)
        p99 = nanmax(x["p99"] for _, x in dec10)
        cells = ", ".join(f"{case} {f3(x['median'])} / {f3(x['p99'])}" for case, x in dec10)
        t.append(f"| decomposed (differential), SQP, k = 10: median ≤ 0.5 ms and p99 ≤ 2 ms, every case | "
                 f"median / p99 [ms]: {cells} | {met(med <= 0.5 and not math.isnan(p99) and p99 <= 2.0)} |")
    dec20 = [(case, get(case, 20, DEC, SQP)) for case in CASES if get(case, 20, DEC, SQP)]
    if dec20:
        p99 = nanmax(x["p99"] for _, x in dec20)
        cells = ", ".join(f"{case} {f3(x['p99'])}" for case, x in dec20)
        t.append(f"| decomposed (differential), SQP, k = 20: p99 ≤ 3 ms | p99 [ms]: {cells} | "
                 f"{met(not math.isnan(p99) and p99 <= 3.0)} |")
    rti = [(case, k, get(case, k, DEC, RTI)) for case in CASES for k in (10, 20) if get(case, k, DEC, RTI)]
    if rti:
        p99 = nanmax(x["p99"] for _, _, x in rti)
        cells = ", ".join(f"{case} k={k} {f3(x['p99'])}" for case, k, x in rti)
        prep = ", ".join(f"{case} k={k} {f3(x['median'])} / {f3(x['p99'])}" for case, k, x in
                         ((case, k, preparation.get((case, k, DEC, RTI))) for case, k, _ in rti) if x)
        t.append(f"| decomposed (differential), RTI: p99 ≤ 0.3 ms per control horizon | feedback phase (the "
                 f"solve's latency), p99 [ms]: {cells}; preparation phase (after the previous feedback), "
                 f"median / p99 [ms]: {prep or '–'} | {met(not math.isnan(p99) and p99 <= 0.3)} |")
    if speed:
        lo = min(speed, key=lambda x: x[3])
        t.append(f"| SQP ≥ 10× faster than IPOPT by median, every case | IPOPT / SQP {min(x[3] for x in speed):.1f}×–"
                 f"{max(x[3] for x in speed):.1f}× over {len(speed)} rows (lowest: {lo[2]}, {lo[0]}, k = {lo[1]}) | "
                 f"{met(all(x[3] >= 10 for x in speed))} |")
    fp = []
    for case in CASES:
        for k in (10, 20):
            a, b = get(case, k, FULL_PAPER, SQP), get(case, k, DEC, SQP)
            if a and b:
                fp.append((case, k, a["median"] / b["median"]))
    if fp:
        lo = min(fp, key=lambda x: x[2])
        t.append(f"| full (paper) / decomposed ≥ 5 with the SQP for both (median) | {min(x[2] for x in fp):.1f}–"
                 f"{max(x[2] for x in fp):.1f} (lowest: {lo[0]}, k = {lo[1]}) | {met(all(x[2] >= 5 for x in fp))} |")
    return "\n".join(out), "\n".join(t)


def targets_section(ratios):
    out = ["| target (issue 7) | measured in this run | status |", "|---|---|---|"]
    fp = ratios["full_paper"]
    if fp:
        lo_m = min(fp, key=lambda r: r[2])
        lo_p = min(fp, key=lambda r: math.inf if math.isnan(r[3]) else r[3])
        ok = all(r[2] >= 5 and r[3] >= 5 for r in fp)
        out.append(
            f"| full (paper) / decomposed ≥ 5 | median ratio {span(fp, 2, 1)} "
            f"(lowest: {lo_m[0]}, k = {lo_m[1]}), p99 ratio {span(fp, 3, 1)} "
            f"(lowest: {lo_p[0]}, k = {lo_p[1]}), over {len(fp)} case × k rows | {met(ok)} |"
        )
    pd = ratios["peer_dec"]
    if pd:
        worst_m = min(pd, key=lambda r: r[3])
        with_p99 = [r for r in pd if not math.isnan(r[4])]
        if with_p99:
            worst_p = min(with_p99, key=lambda r: r[4])
            p99_text = (f", p99 {span(with_p99, 4, 2, '×')}; lowest p99 {worst_p[4]:.2f}× ({worst_p[0]}, "
                        f"{worst_p[1]}, k = {worst_p[2]})")
            worst = min(worst_m[3], worst_p[4])
        else:
            p99_text = f"; p99 not quoted: {count_span([r[5] for r in pd])} samples per run (< {MIN_P99})"
            worst = worst_m[3]
        ok = len(with_p99) == len(pd) and all(r[3] >= 5 and r[4] >= 5 for r in pd)
        out.append(
            f"| decomposed ≥ 5× faster than the CasADi peer (median and p99) | CasADi / ours: median "
            f"{span(pd, 3, 2, '×')} over {len(pd)} runs (both formulations, k = 10, 20); lowest median "
            f"{worst_m[3]:.2f}× ({worst_m[0]}, {worst_m[1]}, k = {worst_m[2]}){p99_text}: "
            f"short of 5× by a factor {5 / worst:.1f} at worst | {met(ok)} |"
        )
    p99 = ratios["p99_dec_k10"]
    if p99:
        d = [r for r in p99 if r[1] == DEC]
        worst = max(d or p99, key=lambda r: r[2])
        ok = all(r[2] <= 4.0 for r in d or p99)
        cells = ", ".join(f"{r[0]} {f2(r[2])}" for r in d)
        direct = ", ".join(f"{r[0]} {f2(r[2])}" for r in p99 if r[1] == DEC_DIRECT)
        out.append(
            f"| decomposed p99 ≤ 4 ms at k = 10, every case | decomposed (differential) p99 [ms]: {cells} "
            f"(worst {worst[2] / 4.0:.1f}× the target); decomposed (direct): {direct} | {met(ok)} |"
        )
    return "\n".join(out)


def peer_summary(peer):
    if not peer:
        return "The peer did not run."
    rows = peer["rows"]
    lines = []
    for mode in ("decomposed", "full"):
        rs = [r for r in rows if r["mode"] == mode]
        if not rs:
            continue
        n = sum(r["n"] for r in rs)
        compared = sum(r["compared"] for r in rs)
        prec = sum(r["n_precision"] for r in rs)
        loc = sum(r["n_local"] for r in rs)
        ratio_m = [r["casadi"]["median"] / r["ours"]["median"] for r in rs]
        ratio_p = [r["casadi"]["p99"] / r["ours"]["p99"] for r in rs]
        ratio_p = [x for x in ratio_p if not math.isnan(x)]
        p99_text = (f"p99 {min(ratio_p):.2f}×–{max(ratio_p):.2f}×" if ratio_p
                    else f"p99 not quoted ({count_span([r['n'] for r in rs])} samples per run, < {MIN_P99})")
        worst_f = max(r["worst"]["model_f"] for r in rs)
        worst_g = max(r["worst"]["model_g"] for r in rs)
        lines.append(
            f"- **{mode}**: {n} solves in {len(rs)} runs, {compared} with both converged and compared: "
            f"{compared - prec - loc} within the direct tolerances (objective rel. 1e-6, primal 1e-5), {prec} at the same "
            f"KKT point within termination precision, {loc} at another local optimum; models agree to "
            f"{worst_f:.1e} (objective, rel.) and {worst_g:.1e} (constraints, scaled). CasADi / ours: median "
            f"{min(ratio_m):.2f}×–{max(ratio_m):.2f}×, {p99_text}."
        )
    lines.append(f"- Mismatches (check failures): {len(peer['failures'])}.")
    for note in peer.get("local", []):
        lines.append(f"- Other local optimum: {note}")
    lines += peers_of_issue15(rows)
    return "\n".join(lines)


PEER_NAMES = {"ipopt": "CasADi IPOPT", "fatrop": "Fatrop", "sqp_qrqp": "sqpmethod + qrqp", "sqp_piqp": "sqpmethod + PIQP"}


def peers_of_issue15(rows):
    """A small table of the peers of issue 15 (compare.py's `peer_summary` per run): success
    rates and medians over our converged SQP's on the instances where both succeeded."""
    rs = [r for r in rows if r.get("peer_summary")]
    if not rs:
        return []
    names = [k for k in PEER_NAMES if any(k in r["peer_summary"]["peers"] for r in rs)]
    out = [
        "",
        "Our converged SQP and the CasADi peers of issue 15 (success: converged and our IPOPT's optimum; "
        "ratio: the peer's median over ours-SQP's where both succeeded; `target/peer/table.md` has the times):",
        "",
        "| case | formulation | k | ours SQP success | " + " | ".join(f"{PEER_NAMES[k]} success, / SQP" for k in names)
        + " | fastest peer / SQP | the same, peers with ≥ 95% success (target ≥ 5×) |",
        "|" + "---|" * (6 + len(names)),
    ]
    for r in rs:
        ps = r["peer_summary"]
        n = ps["n"]
        cells = []
        for k in names:
            v = ps["peers"].get(k)
            cells.append("–" if v is None else f"{v['success']}/{n}, "
                         + ("–" if v["ratio"] is None or math.isnan(v["ratio"]) else f"{v['ratio']:.1f}×"))
        fastest = ["–" if who is None else f"{ratio:.1f}× ({PEER_NAMES[who]}) {'met' if ratio >= 5 else 'not met'}"
                   for ratio, who in (ps["fastest"], ps.get("fastest_robust", (math.nan, None)))]
        out.append(f"| {r['case']} | {r['formulation']} | {r['k']} | {ps['sqp']['success']}/{n} | "
                   + " | ".join(cells) + f" | {fastest[0]} | {fastest[1]} |")
    return out


def scaling_section(rows, img):
    if not rows:
        return "The scaling curves did not run."
    out = [f"![solve time against k]({img}/scaling_k.svg)", "", f"![solve time against spheres]({img}/scaling_spheres.svg)", ""]
    for axis, label in (("k", "fine intervals k"), ("spheres", "sphere slots (k = 10)")):
        out += [f"| controller | {label} | solves | median [ms] | p99 [ms] | iterations median |", "|---|---|---|---|---|---|"]
        for r in rows:
            if r["axis"] == axis:
                p99 = f2(r["p99_ms"]) if r["solves"] >= MIN_P99 else "– (< 300 samples)"
                out.append(f"| {r['controller']} | {r['value']} | {r['solves']} | {f2(r['median_ms'])} | {p99} | {r['iterations_median']} |")
        out.append("")
    return "\n".join(out)


def qp_section(qp, img):
    """The QP solver (issue 14): distributions, warm starts, scaling, targets."""
    if not qp:
        return "The QP benchmark did not run."

    def us(x):
        return f"{x * 1e6:.1f}"

    def table(rows):
        # A p99 needs at least 300 samples: rows with fewer (the scaling sweeps) show none.
        out = ["| row | samples | not solved | median [µs] | p99 [µs] | max [µs] | iterations (median) |", "|---|---|---|---|---|---|---|"]
        for r in rows:
            p99 = us(r["p99"]) if r["count"] >= 300 else "– (< 300 samples)"
            out.append(f"| {r['name']} | {r['count']} | {r['unsolved']} | {us(r['median'])} | {p99} | {us(r['max'])} | {r['iterations_median']} |")
        return out

    dec = qp["decomposed"]
    ours = [r for r in dec if r["name"].startswith("ours")]
    cl = [r for r in dec if r["name"].startswith("Clarabel")]
    speedups = [c["median"] / o["median"] for o, c in zip(ours, cl)]
    med_max = max(r["median"] for r in ours)
    p99_max = max(r["p99"] for r in ours)
    lin = qp["linear_ratio"]
    hor = {r["name"]: r for r in qp["horizon"]}
    o10, o100 = hor.get("ours, N = 10"), hor.get("ours, N = 100")
    per_it = ""
    if o10 and o100:
        pi = (o100["median"] / o100["iterations_median"]) / (o10["median"] / o10["iterations_median"])
        per_it = f"; per iteration {pi:.1f}"
    out = [
        "| target (issue 14) | measured | met |",
        "|---|---|---|",
        f"| decomposed OCP QP to 1e-8: median ≤ 100 µs | {us(min(r['median'] for r in ours))}–{us(med_max)} µs | {met(med_max <= 100e-6)} |",
        f"| decomposed OCP QP to 1e-8: p99 ≤ 300 µs | {us(min(r['p99'] for r in ours))}–{us(p99_max)} µs | {met(p99_max <= 300e-6)} |",
        f"| ≥ 10× faster than Clarabel by median | {min(speedups):.1f}–{max(speedups):.1f}× | {met(min(speedups) >= 10)} |",
        f"| linear in N: t(N = 100) / t(N = 10) ≤ 12 | {lin:.1f}{per_it} | {met(lin <= 12)} |",
        "",
        "Decomposed OCP QP (N = 15, nx = 12, nu = 3; 2 to 4 soft rows per stage; cold starts):",
        "",
    ]
    out += table(dec)
    out += ["", "Warm starts (each QP of a sequence started from the previous one's solution):", ""]
    out += table(qp["warm"])
    out += ["", f"![solve time against N]({img}/qp_n.svg)", "", f"![solve time against nx]({img}/qp_nx.svg)", ""]
    out += table(qp["horizon"])
    out += [""]
    out += table(qp["states"])
    return "\n".join(out)


CRITERION_TARGETS = {
    "forward (tool pose)": 300.0,
    "inverse (all branches)": 2000.0,
    "plan with selection (paper motion, T = 1.5 s)": 50000.0,
}


def criterion_section(root):
    rows = []
    for path in sorted(glob.glob(os.path.join(root, "*", "*", "new", "estimates.json"))):
        bench = load(path.replace("estimates.json", "benchmark.json"))
        if bench is None or bench["group_id"] not in ("kinematics", "planner"):
            continue
        est = load(path)
        rows.append((bench["group_id"], bench["function_id"], est["median"]["point_estimate"]))
    if not rows:
        return "The criterion benchmarks did not run."

    def fmt(ns):
        return f"{ns / 1e6:.2f} ms" if ns >= 1e6 else f"{ns / 1e3:.2f} µs" if ns >= 1e3 else f"{ns:.0f} ns"

    out = ["| group | benchmark | median | target | median / target |", "|---|---|---|---|---|"]
    for g, name, ns in rows:
        t = CRITERION_TARGETS.get(name)
        out.append(f"| {g} | {name} | {fmt(ns)} | {'≤ ' + fmt(t) if t else ''} | {f'{ns / t:.2f}' if t else ''} |")
    return "\n".join(out)


def rt_section(path):
    if not os.path.exists(path):
        return "rt_step did not run."
    text = open(path).read()

    def grab(pattern):
        m = re.search(pattern, text, re.M)
        return m.groups() if m else None

    lat = grab(r"latency p50 ([\d.]+) us, p99 ([\d.]+) us, max ([\d.]+) us")
    calls = grab(r"(\d+) calls after (\d+) warm-up, ([\d.]+) s wall")
    set_obstacles = grab(r"set_obstacles\(\) max ([\d.]+) us")
    verdict = grab(r"^(passed|FAILED)$")
    heap = grab(r"inside step\(\): (\d+)")
    status = grab(r"statuses: (.*)")
    fifo = grab(r"calling thread: (.*)")
    machine = grab(r"^the machine: wake-up lateness of the calling thread (.*)$")
    judged = grab(r"^latency targets \(p99 <= 50 us, max <= 1 ms\): (.*)$")
    out = ["| quantity | value | target |", "|---|---|---|"]
    if calls:
        out.append(
            f"| calls (after warm-up) | {int(calls[0]):,} (after {int(calls[1]):,}), {calls[2]} s wall, "
            "paced at the 4 ms cycle, obstacles re-sent every cycle | |"
        )
    if fifo:
        out.append(f"| calling thread | {fifo[0]} | |")
    if heap:
        out.append(f"| heap calls inside `step()` | **{heap[0]}** | 0 |")
    if lat:
        out += [f"| latency p50 | {lat[0]} µs | |", f"| latency p99 | {lat[1]} µs | ≤ 50 µs |", f"| latency max | {lat[2]} µs | ≤ 1 ms |"]
    if status:
        out.append(f"| statuses | {status[0]} | no stop while no deadline is missed |")
    if set_obstacles:
        out.append(f"| `set_obstacles()` max (not a `step()`; allocates on a new set-up) | {set_obstacles[0]} µs | |")
    if machine:
        out.append(f"| the machine's wake-up lateness (calling thread) | {machine[0]} | |")
    if judged:
        out.append(f"| latency targets | {judged[0]} | judged when the machine's jitter is within them |")
    if verdict:
        out.append(f"| verdict of `rt_step` | {verdict[0]} | |")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", required=True)
    ap.add_argument("--peer", required=True)
    ap.add_argument("--criterion", required=True)
    ap.add_argument("--command", required=True)
    ap.add_argument("--img", default="img")
    ap.add_argument("--out", required=True)
    ap.add_argument("--note", default="", help="a sentence on how this run deviates from the plain command")
    a = ap.parse_args()
    d = a.dir
    t3 = load(os.path.join(d, "table3.json"), [])
    peer = load(a.peer)
    m0 = load(os.path.join(d, "machine_start.json"), {})
    m1 = load(os.path.join(d, "machine_end.json"), {})
    commit = open(os.path.join(d, "commit.txt")).read().split()
    seconds = int(open(os.path.join(d, "seconds.txt")).read())
    peer_table_path = os.path.join(os.path.dirname(a.peer), "table.md")
    peer_table = open(peer_table_path).read().strip() if os.path.exists(peer_table_path) else ""
    t3_side, ratios = table3_section(t3, peer["rows"] if peer else [])
    sqp_table, sqp_targets = sqp_section(t3)
    img = a.img
    if os.path.isabs(img):
        img = os.path.relpath(img, os.path.dirname(os.path.abspath(a.out)))
    else:
        img = os.path.relpath(os.path.abspath(img), os.path.dirname(os.path.abspath(a.out)))
    values = {
        "command": a.command,
        "date": m0.get("date", "?"),
        "date_end": m1.get("date", "?"),
        "runtime": f"{seconds // 60} min {seconds % 60} s",
        "commit": commit[0][:12] + (" (with uncommitted changes)" if "dirty" in commit else ""),
        "cpu": m0.get("cpu", "?"),
        "nproc": str(m0.get("nproc", "?")),
        "load_start": m0.get("loadavg", "?"),
        "load_end": m1.get("loadavg", "?"),
        "casadi": peer.get("casadi", "?") if peer else "?",
        "note": f"\n>\n> **Note.** {a.note}" if a.note else "",
        "targets": targets_section(ratios),
        "table3": t3_side,
        "table3_full": table3_full(t3),
        "sqp": sqp_table,
        "sqp_targets": sqp_targets,
        "peer_summary": peer_summary(peer),
        "peer_table": peer_table,
        "scaling": scaling_section(load(os.path.join(d, "scaling.json"), []), img),
        "qp": qp_section(load(os.path.join(d, "qp.json")), img),
        "criterion": criterion_section(a.criterion),
        "rt_step": rt_section(os.path.join(d, "rt_step.txt")),
    }
    template = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "benchmarks_template.md")).read()

    def sub(m):
        return values[m.group(1)]

    text = re.sub(r"\{\{(\w+)\}\}", sub, template)
    with open(a.out, "w") as fh:
        fh.write(text)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
