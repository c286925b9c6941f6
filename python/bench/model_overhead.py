"""The Python overhead of cesmpc.Robot's calls: each model call of the UR5
and the Panda (the chains of scenarios/robots) at one state, timed from
Python as written in a loop (`timeit` of the statement, median of 20
passes of 20 000 calls, ns per call). Run it in the
same minutes as `cargo bench -p cesmpc-urdf --bench chain` (the same calls
in Rust) and subtract.

usage: python python/bench/model_overhead.py   (from the repository root)
"""

import statistics
import timeit

import numpy as np

import cesmpc

ARMS = {
    "ur5": {"model": "urdf", "file": "scenarios/robots/ur5_robot.urdf", "base": "world", "tip": "tool0"},
    "panda": {"model": "urdf", "file": "scenarios/robots/panda.urdf", "base": "panda_link0", "tip": "panda_hand_tcp"},
}

for name, arm in ARMS.items():
    robot = cesmpc.Robot.new(arm)
    n = robot.joints
    q = np.linspace(0.1, 0.7, n)
    qd = np.linspace(-0.5, 0.5, n)
    qdd = np.linspace(0.3, -0.3, n)
    tau = robot.inverse_dynamics(q, qd, qdd)
    calls = {
        "mass_matrix": "robot.mass_matrix(q)",
        "rnea (inverse_dynamics)": "robot.inverse_dynamics(q, qd, qdd)",
        "coriolis_matrix": "robot.coriolis_matrix(q, qd)",
        "forward_dynamics": "robot.forward_dynamics(q, qd, tau)",
        "position": "robot.position(q)",
        "jacobian": "robot.jacobian(q)",
        "(the loop alone)": "pass",
    }
    names = {"robot": robot, "q": q, "qd": qd, "qdd": qdd, "tau": tau}
    for call, statement in calls.items():
        passes = timeit.Timer(statement, globals=names).repeat(repeat=20, number=20_000)
        print(f"{name:6s} {call:24s} {statistics.median(passes) / 20_000 * 1e9:8.1f} ns per call from Python")
