"""A terminal set designed once and given to several controllers, saved and
loaded: the torques of designing it in place, bit for bit; a set designed
for something else, or given with a reference, raises ValueError."""

import pathlib
import time
import tomllib

import numpy as np
import pytest

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def ur5():
    with open(SCENARIOS / "ur5-circle.toml", "rb") as f:
        spec = tomllib.load(f)
    spec["arm"]["file"] = str(SCENARIOS / spec["arm"]["file"])
    plan = cesmpc.reference(spec["arm"], spec["path"], spec["timing"], duration=1.0, look_ahead=10,
                            singularity_margin=0.01)
    return spec["arm"], plan


def torques(controller, plan, steps=200):
    keys = ("q", "qd", "qdd", "position", "tangent")
    out = []
    for k in range(steps):
        window = {key: plan[key][k : k + controller.window_len] for key in keys}
        torque, _ = controller.step(k, plan["q"][k] + 0.01, plan["qd"][k], window)
        out.append(torque)
    return np.array(out)


def test_a_set_designed_once_serves_both_modes_and_survives_a_file(tmp_path):
    arm, plan = ur5()
    joints = {key: plan[key] for key in ("q", "qd", "qdd")}
    start = time.perf_counter()
    terminal_set = cesmpc.TerminalSet.design(arm, {"kind": "ces-mpc", "mode": "terminal"}, reference=joints)
    designed_in = time.perf_counter() - start
    assert terminal_set.p.shape == (12, 12) and terminal_set.h.shape == (6, 12)
    assert terminal_set.reference_samples == len(plan["q"]) and terminal_set.joints == 6
    terminal_set.save(tmp_path / "ur5.json")
    loaded = cesmpc.TerminalSet.load(tmp_path / "ur5.json")
    assert np.array_equal(loaded.p, terminal_set.p) and loaded.to_json() == terminal_set.to_json()
    for mode in ("terminal", "dual"):
        table = {"kind": "ces-mpc", "mode": mode}
        in_place = cesmpc.Controller.new(arm, table, reference=joints)
        start = time.perf_counter()
        reused = cesmpc.Controller.new(arm, table, terminal_set=loaded)
        built_in = time.perf_counter() - start
        assert np.array_equal(torques(reused, plan), torques(in_place, plan)), mode
        print(f"{mode}: designed in {designed_in * 1e3:.1f} ms, built with the set in {built_in * 1e3:.2f} ms")


def test_a_set_for_something_else_raises():
    arm, plan = ur5()
    joints = {key: plan[key] for key in ("q", "qd", "qdd")}
    terminal_set = cesmpc.TerminalSet.design(arm, {"kind": "ces-mpc", "mode": "dual"}, reference=joints)
    with pytest.raises(ValueError, match="not both"):
        cesmpc.Controller.new(arm, {"kind": "ces-mpc", "mode": "dual"}, reference=joints, terminal_set=terminal_set)
    with pytest.raises(ValueError, match="terminal_set.q1"):
        cesmpc.Controller.new(arm, {"kind": "ces-mpc", "mode": "dual", "q1": 20.0}, terminal_set=terminal_set)
    with pytest.raises(ValueError, match="terminal_set.torque_limit"):
        cesmpc.Controller.new(arm, {"kind": "ces-mpc", "mode": "dual"}, torque_limit=100.0, terminal_set=terminal_set)
    with pytest.raises(ValueError, match="terminal_set"):
        cesmpc.Controller.new(arm, {"kind": "mpc"}, terminal_set=terminal_set)
    with pytest.raises(ValueError, match="controller.mode"):
        cesmpc.TerminalSet.design(arm, {"kind": "ces-mpc", "mode": "single"}, reference=joints)
    with pytest.raises(ValueError, match="positive definite"):
        cesmpc.TerminalSet.from_json(terminal_set.to_json().replace('"p": [\n    [\n      ', '"p": [\n    [\n      -', 1))
    with pytest.raises(ValueError, match="cannot read"):
        cesmpc.TerminalSet.load(ROOT / "no-such-set.json")
