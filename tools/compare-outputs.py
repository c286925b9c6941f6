#!/usr/bin/env python3
"""Compares two trees of `cargo xtask run` outputs (CSV logs and metrics.csv):
every value equal, or within 1e-12 relative, except the wall-clock columns
(step_time*, qp_time, wall_time). Usage: tools/compare-outputs.py BEFORE_DIR AFTER_DIR.
Exit status 1 on any difference. Used to show that a refactoring preserves behaviour."""
import csv, sys, os, math
before, after = sys.argv[1], sys.argv[2]
TIMING = ("step_time", "qp_time", "wall_time")
bad = 0; files = 0; worst = 0.0
for root, _, names in os.walk(before):
    for n in sorted(names):
        if not n.endswith('.csv'): continue
        b = os.path.join(root, n); a = os.path.join(after, os.path.relpath(b, before))
        if not os.path.exists(a): print("missing", a); bad += 1; continue
        rb = list(csv.reader(open(b))); ra = list(csv.reader(open(a)))
        files += 1
        if rb[0] != ra[0] or len(rb) != len(ra): print("header/rows differ", a); bad += 1; continue
        hdr = rb[0]
        skip = {i for i, h in enumerate(hdr) if h.startswith(TIMING)}
        for x, y in zip(rb[1:], ra[1:]):
            for i, (u, v) in enumerate(zip(x, y)):
                if i in skip or u == v: continue
                try:
                    fu, fv = float(u), float(v)
                    rel = abs(fu - fv) / max(abs(fu), abs(fv), 1e-300)
                    worst = max(worst, rel)
                except ValueError: rel = 1
                if rel > 1e-12:
                    bad += 1
                    if bad < 10: print("differs", a, hdr[i], u, v)
print(f"{files} CSV files compared (timing columns skipped), {bad} differences beyond 1e-12 relative, largest relative difference {worst:.3g}")
sys.exit(1 if bad else 0)
