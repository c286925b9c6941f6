#!/usr/bin/env python3
"""Compares two trees of `cargo xtask run` / `sweep` outputs (CSV logs,
metrics.csv, sweep results.csv) to a solver tolerance, for a change of QP
solver: two exact solvers of the same strictly convex QPs give the same
answers up to rounding and their stopping rules, not bit for bit.

A value passes when |a - b| <= TOL * scale, where `scale` is the largest
|value| of its column in the BEFORE file (so that a column of contour errors
in µm is judged in µm and a column of torques in N m in N m). Skipped: the
wall-clock columns (step_time*, qp_time, wall_time) and the columns that
count a solver's own work (qp_iterations*), which differ between methods by
design; their largest difference is printed. Text columns must be equal.

Usage: tools/compare-outputs-tolerance.py BEFORE_DIR AFTER_DIR [TOL]
(TOL default 1e-6). Prints the largest scaled difference per kind of column
and exits with status 1 on any value beyond TOL."""
import csv
import math
import os
import sys

before, after = sys.argv[1], sys.argv[2]
tol = float(sys.argv[3]) if len(sys.argv) > 3 else 1e-6
TIMING = ("step_time", "qp_time", "wall_time")
WORK = ("qp_iterations",)


def number(u):
    try:
        return float(u)
    except ValueError:
        return None


bad = 0
files = 0
worst = {}  # column name (unit stripped) -> (scaled difference, file)
work = 0.0
for root, _, names in os.walk(before):
    for n in sorted(names):
        if not n.endswith(".csv"):
            continue
        b = os.path.join(root, n)
        a = os.path.join(after, os.path.relpath(b, before))
        if not os.path.exists(a):
            print("missing", a)
            bad += 1
            continue
        rb = list(csv.reader(open(b)))
        ra = list(csv.reader(open(a)))
        files += 1
        if rb[0] != ra[0] or len(rb) != len(ra):
            print("header/rows differ", a)
            bad += 1
            continue
        hdr = rb[0]
        for i, h in enumerate(hdr):
            if h.startswith(TIMING):
                continue
            column = [number(r[i]) if i < len(r) else None for r in rb[1:]]
            finite = [abs(v) for v in column if v is not None and math.isfinite(v)]
            scale = max(finite) if finite else 0.0
            for x, y in zip(rb[1:], ra[1:]):
                u, v = x[i], y[i]
                if u == v:
                    continue
                fu, fv = number(u), number(v)
                if fu is None or fv is None or not (math.isfinite(fu) and math.isfinite(fv)):
                    bad += 1
                    if bad < 20:
                        print("differs", a, h, u, v)
                    continue
                if h.startswith(WORK):
                    work = max(work, abs(fu - fv))
                    continue
                d = abs(fu - fv) / scale if scale > 0 else math.inf
                key = h.split(" [")[0]
                if d > worst.get(key, (0.0, ""))[0]:
                    worst[key] = (d, a)
                if d > tol:
                    bad += 1
                    if bad < 20:
                        print(f"beyond {tol:g}: {a} {h} {u} {v} (scaled {d:.3g})")
print(f"{files} CSV files compared to {tol:g} of each column's largest value "
      f"(timing and solver-work columns skipped), {bad} differences beyond it")
for key, (d, a) in sorted(worst.items(), key=lambda kv: -kv[1][0])[:12]:
    print(f"  largest scaled difference {d:.3g} in {key} ({os.path.relpath(a, after)})")
print(f"  largest difference of QP iterations (not compared): {work:g}")
sys.exit(1 if bad else 0)
