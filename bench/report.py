#!/usr/bin/env python3
"""Merge the RESULT lines of benches/sim.rs, bench/scipy and bench/cvode
(target/bench-results/{rust,rust+avx2,rust+avx512,scipy,cvode}.txt) into
work-precision tables:
times at rtol 1e-6, and times at equal accuracy (each contender's time,
interpolated log-log along its tolerance sweep, at the error bgc's RODAS4
reaches at rtol 1e-6), as ratios to bgc RODAS4. Standard library only.

Usage: python3 bench/report.py [results-dir]
"""
import math
import os
import sys
from collections import defaultdict

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
d = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "target", "bench-results")

runs = defaultdict(list)  # (model, tool method) -> [(rtol, secs, err, steps, rhs)]
for f in ("rust.txt", "rust+avx2.txt", "rust+avx512.txt", "scipy.txt", "cvode.txt"):
    p = os.path.join(d, f)
    if not os.path.exists(p):
        if "+" not in f:
            print(f"(no {p})")
        continue
    for line in open(p):
        if not line.startswith("RESULT "):
            continue
        _, model, tool, method, rtol, secs, err, steps, rhs = line.split()
        if math.isnan(float(secs)) or math.isinf(float(err)):
            continue
        runs[(model, f"{tool} {method}")].append(
            (float(rtol), float(secs), float(err), int(steps), int(rhs)))


def time_at(points, err):
    """log-log interpolation of time at `err`; None outside the sweep."""
    pts = sorted((e, s) for _, s, e, _, _ in points if e > 0)
    for (e0, s0), (e1, s1) in zip(pts, pts[1:]):
        if e0 <= err <= e1:
            if e1 == e0:
                return s0
            a = (math.log(err) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(s0) + a * (math.log(s1) - math.log(s0)))
    return None


def fmt(s):
    return f"{s * 1e3:.3f} ms" if s < 1 else f"{s:.2f} s"


for model in sorted({m for m, _ in runs}):
    base = [r for r in runs.get((model, "bgc rodas4"), []) if r[0] == 1e-6]
    if not base:
        continue
    _, bsecs, berr, _, _ = base[0]
    print(f"## {model}: rtol 1e-6, and at equal accuracy (error {berr:.1e} of range, bgc RODAS4's at rtol 1e-6)\n")
    print("| solver | time at rtol 1e-6 | error at rtol 1e-6 | ratio to bgc rodas4 | time at equal error | ratio at equal error |")
    print("|---|---|---|---|---|---|")
    for (m, name), pts in sorted(runs.items(), key=lambda kv: kv[0][1]):
        if m != model:
            continue
        at6 = [r for r in pts if r[0] == 1e-6]
        t6 = f"{fmt(at6[0][1])}" if at6 else "-"
        e6 = f"{at6[0][2]:.1e}" if at6 else "-"
        r6 = f"{at6[0][1] / bsecs:.1f}×" if at6 else "-"
        te = time_at(pts, berr)
        if te is None:
            errs = [r[2] for r in pts]
            note = "more accurate at every tolerance" if max(errs) < berr else "never that accurate in the sweep"
            tes, res = note, "-"
        else:
            tes, res = fmt(te), f"{te / bsecs:.1f}×"
        print(f"| {name} | {t6} | {e6} | {r6} | {tes} | {res} |")
    print()

    # Goals: bgc's fastest at equal error against each other tool's.
    at_eq = {}
    for (m, name), pts in runs.items():
        if m == model:
            te = time_at(pts, berr)
            if te is not None:
                at_eq[name] = te
    # bgc's own builds: the default target and, if run, the CPU's (+avx…)
    groups = sorted({k.split()[0] for k in at_eq if k.startswith("bgc") and not k.startswith("bgc-eval")})
    for group in groups:
        mine = {k: v for k, v in at_eq.items() if k.split()[0] == group}
        if not mine:
            continue
        best = min(mine, key=mine.get)
        others = ", ".join(f"{k} {v / mine[best]:.1f}×" for k, v in sorted(at_eq.items())
                           if k.split()[0] in ("scipy", "diffsol", "cvode"))
        print(f"{model}: fastest {group} at equal error: {best} {fmt(mine[best])}; others' time / this: {others}")
    print()
