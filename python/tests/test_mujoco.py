"""MuJoCo as the plant: the shipped UR5 and Panda URDFs loaded into MuJoCo
(cesmpc.mujoco_arm) have cesmpc.Robot's mass matrix, bias forces and tip
position; a scenario's controller closed around MuJoCo follows the
project's own plant's trajectory; the example runs and gives the
scenario's numbers."""

import importlib.util
import pathlib
import tomllib

import numpy as np
import pytest

# MuJoCo is an optional package (the `test` extra): without it these tests
# are skipped, saying so, rather than failing.
pytest.importorskip("mujoco", reason="MuJoCo is not installed: pip install './python[test]'")

import cesmpc
from cesmpc.mujoco_arm import MujocoArm

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def arm_of(name):
    with open(SCENARIOS / name, "rb") as f:
        arm = tomllib.load(f)["arm"]
    arm["file"] = str(SCENARIOS / arm["file"])
    return arm


@pytest.mark.parametrize("name", ["ur5-circle.toml", "panda-circle.toml"])
def test_mujocos_model_is_cesmpcs(name):
    """M(q), C(q, qd) qd + G(q) and the tip position at random states, to
    1e-12 relative (measured: 1e-15)."""
    mujoco_arm = MujocoArm(arm_of(name))
    robot = mujoco_arm.robot
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, qd = rng.uniform(-2.0, 2.0, robot.joints), rng.uniform(-1.5, 1.5, robot.joints)
        m, expected_m = mujoco_arm.mass_matrix(q), robot.mass_matrix(q)
        assert np.abs(m - expected_m).max() <= 1e-12 * np.abs(expected_m).max()
        bias, expected_bias = mujoco_arm.bias_forces(q, qd), robot.inverse_dynamics(q, qd, np.zeros(robot.joints))
        assert np.abs(bias - expected_bias).max() <= 1e-12 * np.abs(expected_bias).max()
        mujoco_arm.set_state(q, qd)
        assert np.abs(mujoco_arm.tip_position() - robot.position(q)).max() <= 1e-12


@pytest.mark.parametrize("controller", ["ces-mpc", "ces-mpc-terminal"])
def test_the_closed_loop_on_mujoco_is_the_projects_plant(controller):
    """ur5-circle's controller stepped on MuJoCo (RK4, four steps per period)
    follows the joint trajectory of the scenario's run on its plant (RK4, four
    substeps) within 1e-9 rad over 3 s (measured: 4e-16 and 8e-14 rad)."""
    scenario = cesmpc.Scenario.load(SCENARIOS / "ur5-circle.toml")
    run = scenario.run()[controller]["log"]
    expected = np.stack([run[f"q{j}_true [rad]"] for j in range(1, 7)], axis=1)
    built = scenario.build()
    reference = built.reference()
    stepped = built.controller(controller)
    mujoco_arm = MujocoArm(arm_of("ur5-circle.toml"))
    mujoco_arm.set_state(reference["q"][0] + 0.02, reference["qd"][0])
    worst = 0.0
    for k in range(len(expected)):
        q, qd = mujoco_arm.state()
        worst = max(worst, np.abs(q - expected[k]).max())
        torque, _ = stepped.step(k, q, qd)
        mujoco_arm.step(torque)
    assert worst < 1e-9, worst


def test_the_example_runs_and_gives_the_scenarios_numbers():
    """python/examples/mujoco_loop.py with no scenario (its own tables, a
    streamed window, the metrics of its own log) gives ur5-circle's terminal
    mode's contour metrics."""
    spec = importlib.util.spec_from_file_location("mujoco_loop", ROOT / "python" / "examples" / "mujoco_loop.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    got = example.run("ur5", "terminal", duration=3.0)["metrics"]
    expected = cesmpc.Scenario.load(SCENARIOS / "ur5-circle.toml").run()["ces-mpc-terminal"]["metrics"]
    for key in ["contour_rms [m]", "contour_max [m]", "contour_rms_settled [m]", "contour_max_settled [m]"]:
        assert got[key] == pytest.approx(expected[key], rel=1e-6), key
    assert got["contour_max_settled [m]"] < 5e-5


def test_a_bad_arm_or_timestep_is_refused():
    with pytest.raises(ValueError, match="URDF arm"):
        MujocoArm(cesmpc.PAPER_ARM)
    with pytest.raises(ValueError, match="timestep"):
        MujocoArm(arm_of("ur5-circle.toml"), timestep=0.0)
    with pytest.raises(ValueError, match="multiple of the timestep"):
        MujocoArm(arm_of("ur5-circle.toml")).step(np.zeros(6), period=0.0013)
