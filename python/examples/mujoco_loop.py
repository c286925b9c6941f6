"""CES-MPC on a UR5 (or a Panda) simulated by MuJoCo, in your own 500 Hz loop.

The shipped URDF is loaded into MuJoCo (`cesmpc.mujoco_arm.MujocoArm`:
meshes stripped, the URDF's inertias kept), the joint reference comes from
the path by the project's inverse kinematics (`cesmpc.reference`), the
planner's samples stream through a `cesmpc.WindowBuffer`, and the run's
contour error is computed from the loop's own log (`cesmpc.metrics`). No
scenario file, no slicing by hand.

    pip install "./python[test]"        # cesmpc with mujoco
    python python/examples/mujoco_loop.py --robot ur5 --mode terminal

Run from the repository's root folder (it reads scenarios/robots/*.urdf).
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

import cesmpc
from cesmpc.mujoco_arm import MujocoArm

ROBOTS = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "robots"

# The arms and paths of scenarios/ur5-circle.toml and panda-circle.toml.
SETUPS = {
    "ur5": {
        "arm": {
            "model": "urdf", "file": str(ROBOTS / "ur5_robot.urdf"), "base": "world", "tip": "tool0",
            "initial": [0.0, -1.2, 1.6, -0.4, 1.57, 0.0],   # rad: the IK's start and the posture's rest
        },
        "path": {                                         # m: 10 cm in the plane x = 0.598 m
            "shape": "spatial-circle", "center": [0.5975881944552431, 0.10921553768829337, 0.1378762667688322],
            "normal": [1.0, 0.0, 0.0], "radius": 0.1, "start_direction": [0.0, 0.0, 1.0],
        },
        "timing": {"ramp": 0.5, "period": 2.0},           # s
    },
    "panda": {
        "arm": {
            "model": "urdf", "file": str(ROBOTS / "panda.urdf"), "base": "panda_link0", "tip": "panda_hand_tcp",
            "initial": [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8],
        },
        "path": {                                         # m: 8 cm in the plane x = 0.484 m
            "shape": "spatial-circle", "center": [0.48404681539304417, 0.0, 0.3326297754623024],
            "normal": [1.0, 0.0, 0.0], "radius": 0.08, "start_direction": [0.0, 0.0, 1.0],
        },
        "timing": {"ramp": 0.5, "period": 2.5},
    },
}


def run(robot: str = "ur5", mode: str = "single", duration: float = 3.0, initial_error: float = 0.02) -> dict:
    """The closed loop on MuJoCo; returns the run's metrics (cesmpc.metrics) and its log."""
    setup = SETUPS[robot]
    arm, path, timing = setup["arm"], setup["path"], setup["timing"]
    T, horizon = 0.002, 10                                # s, the sampling period; samples
    mujoco_arm = MujocoArm(arm, timestep=T / 4)           # RK4, four steps per period
    reference = cesmpc.reference(arm, path, timing, duration=duration, sample_period=T, look_ahead=horizon,
                                 singularity_margin=0.01)
    # The terminal and dual modes design their terminal set over the reference they will follow.
    table = {"kind": "ces-mpc", "mode": mode, "horizon": horizon}
    controller = cesmpc.Controller.new(arm, table, sample_period=T, reference=reference)
    L = controller.window_len                             # horizon + 1
    buffer = cesmpc.WindowBuffer(L, mujoco_arm.joints, 3)
    buffer.extend(reference, 0, L)
    mujoco_arm.set_state(reference["q"][0] + initial_error, reference["qd"][0])
    log = {"q": [], "position": [], "tau": [], "step_time": []}
    steps = len(reference["q"]) - L                      # duration / T: the last row is only looked ahead at
    for k in range(steps):
        q, qd = mujoco_arm.state()                        # the "encoders"
        start = time.perf_counter()
        torque, _ = controller.step(k, q, qd, buffer.window())
        log["step_time"].append(time.perf_counter() - start)
        log["q"].append(q)
        log["position"].append(mujoco_arm.tip_position())
        log["tau"].append(torque)
        mujoco_arm.step(torque, T)                        # held over the period
        buffer.push_row(reference, k + L)                 # the planner's newest sample
    arrays = {key: np.array(values) for key, values in log.items()}
    metrics = cesmpc.metrics(arrays, reference, path, sample_period=T)
    return {"metrics": metrics, "log": arrays, "reference": reference}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=sorted(SETUPS), default="ur5")
    parser.add_argument("--mode", choices=["single", "terminal", "dual"], default="single")
    parser.add_argument("--duration", type=float, default=3.0, help="s")
    args = parser.parse_args()
    m = cesmpc.short_keys(run(args.robot, args.mode, args.duration)["metrics"])
    print(f"CES-MPC ({args.mode} mode) on the {args.robot} in MuJoCo, {args.duration} s:")
    print(f"  contour error RMS {m['contour_rms'] * 1e3:.4f} mm, max {m['contour_max'] * 1e3:.3f} mm")
    print(f"  after 1 s: RMS {m['contour_rms_settled'] * 1e3:.4f} mm, max {m['contour_max_settled'] * 1e3:.4f} mm")
    print(f"  step time p50 {m['step_time_p50'] * 1e6:.1f} us, p99 {m['step_time_p99'] * 1e6:.1f} us (with Python)")


if __name__ == "__main__":
    main()
