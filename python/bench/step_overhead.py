"""The Python overhead of Controller.step: each controller of the default
scenario stepped from Python on the states of its own closed-loop run, in
order (as `cargo bench -p cesmpc-scenario --bench controllers` does in
Rust). Prints the median per step over 20 passes of the 2750 states, µs.
Run it in the same minutes as that bench and subtract.

usage: python python/bench/step_overhead.py   (from the repository root)
"""

import statistics
import time

import numpy as np

import cesmpc

scenario = cesmpc.Scenario.load("scenarios/paper-circle.toml")
runs = scenario.run()
built = scenario.build()
for name, run in runs.items():
    log = run["log"]
    q = np.stack([log["q1_true [rad]"], log["q2_true [rad]"]], axis=1)
    qd = np.stack([log["qd1_true [rad/s]"], log["qd2_true [rad/s]"]], axis=1)
    rows = [(k, np.ascontiguousarray(q[k]), np.ascontiguousarray(qd[k])) for k in range(len(q))]
    controller = built.controller(name)
    step = controller.step
    passes = []
    for _ in range(20):
        start = time.perf_counter()
        for k, qk, qdk in rows:
            step(k, qk, qdk)
        passes.append((time.perf_counter() - start) / len(rows) * 1e6)
    print(f"{name:16s} {statistics.median(passes):7.3f} µs per step from Python (median of 20 passes)")
