#!/usr/bin/env python3
"""Start anywhere: runs a scenario's controllers from random starting postures
and summarises their limit use and how soon they reach the path.

Usage (after `cargo build --release -p xtask`, from the repository root):
    tools/start-anywhere.py scenarios/ur5-real.toml ces-mpc-deployable,mpc-deployable 20 1 [approach]

With the fifth argument `approach`, the copy gets an `[approach]` table (the
defaults): the arm starts at rest and the reference first moves it to the
path, as in crates/scenario/tests/start_anywhere.rs.

Each start offsets the path's start by a random direction (Gaussian, seeded)
of norm uniform in [0.3, 0.8] rad, written as `run.initial_error` into a copy
of the scenario beside it (so that its relative paths resolve; removed at the
end) with only the named controllers; starts outside the limits are refused
by the scenario and reported. Per controller: the starts within every
position and speed limit, the worst speed use and the most steps beyond a
limit, how many reached the 1 mm contour tube and when (settle time), the
largest settled contour RMS and the largest step time. Results go to
/tmp/anywhere/<k>.
"""
import csv, math, random, re, subprocess, sys, os
base, keep, count, seed = sys.argv[1], sys.argv[2].split(','), int(sys.argv[3]), int(sys.argv[4])
approach = len(sys.argv) > 5 and sys.argv[5] == 'approach'
src = open(base).read()
# keep only the named controllers
heads = [m.start() for m in re.finditer(r'^\[controller\.', src, re.M)]
pre = src[:heads[0]]
blocks = [src[a:b] for a, b in zip(heads, heads[1:] + [len(src)])]
blocks = [b for b in blocks if re.match(r'\[controller\.([^\]]+)\]', b).group(1) in keep]
rng = random.Random(seed)
n = len(re.search(r'^initial = \[([^\]]*)\]', src, re.M).group(1).split(','))
rows = []
for k in range(count):
    d = [rng.gauss(0, 1) for _ in range(n)]
    norm = math.sqrt(sum(x * x for x in d))
    r = rng.uniform(0.3, 0.8)
    err = [r * x / norm for x in d]
    text = re.sub(r'^initial_error = .*$', 'initial_error = [%s]' % ', '.join('%.4f' % e for e in err), pre, flags=re.M) + ('[approach]\n\n' if approach else '') + ''.join(blocks)
    path = os.path.join(os.path.dirname(base), 'tmp-anywhere.toml')
    open(path, 'w').write(text.replace('name = "', 'name = "anywhere-', 1))
    out = '/tmp/anywhere/%d' % k
    p = subprocess.run(['./target/release/xtask', 'run', path, '--out', out, '--force'], capture_output=True, text=True)
    if p.returncode != 0:
        print('start', k, 'refused:', p.stderr.strip().splitlines()[-1][:150]); continue
    m = list(csv.DictReader(open(out + '/metrics.csv')))
    for row in m:
        rows.append((k, r, row['controller'], float(row['velocity_limit_use [-]']), int(float(row['velocity_limit_steps [-]'])),
                     float(row['position_limit_use [-]']), int(float(row['position_limit_steps [-]'])), float(row['settle_time [s]']),
                     float(row['contour_rms_settled [m]']), float(row['step_time_max [s]'])))
os.remove(path)
for c in keep:
    rs = [x for x in rows if x[2] == c]
    if not rs: continue
    within = sum(1 for x in rs if x[4] == 0 and x[6] == 0)
    settle = [x[7] for x in rs]
    never = sum(1 for s in settle if math.isnan(s))
    fin = sorted(s for s in settle if not math.isnan(s))
    print(f"{c}: {len(rs)} starts, within limits {within}, worst speed use {max(x[3] for x in rs):.3f} (steps beyond max {max(x[4] for x in rs)}), worst position use {max(x[5] for x in rs):.3f}, 1 mm reached in {len(fin)} (never {never}), settle median {fin[len(fin)//2] if fin else float('nan'):.3f} s worst {fin[-1] if fin else float('nan'):.3f} s, settled RMS max {max(x[8] for x in rs)*1e3:.4f} mm, step max {max(x[9] for x in rs)*1e3:.2f} ms")
