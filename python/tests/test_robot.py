"""cesmpc.Robot: the UR5 and the Panda from their URDF files agree with
Pinocchio's reference values (crates/urdf/tests/data, to 1e-12 relative to
the largest entry, as the Rust tests do), the paper's arm with its closed
form, and bad input raises."""

import json
import pathlib

import numpy as np
import pytest

import cesmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = ROOT / "crates" / "urdf" / "tests" / "data"


def close(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(b))), (a, b)


@pytest.mark.parametrize(
    "urdf, reference, base, tip",
    [
        ("ur5_robot.urdf", "ur5-pinocchio.json", "world", "tool0"),
        ("panda.urdf", "panda-pinocchio.json", "panda_link0", "panda_hand_tcp"),
    ],
)
def test_a_urdf_robot_matches_pinocchio(urdf, reference, base, tip):
    robot = cesmpc.Robot.new({"model": "urdf", "file": str(DATA / urdf), "base": base, "tip": tip})
    states = json.loads((DATA / reference).read_text())["states"]
    assert robot.task_dimension == 3 and robot.joints == len(states[0]["q"])
    assert len(robot.joint_names) == robot.joints and len(robot.torque_limits) == robot.joints
    for s in states:
        q, qd, qdd = (np.array(s[k]) for k in ("q", "qd", "qdd"))
        close(robot.mass_matrix(q), s["M"])
        close(robot.coriolis_matrix(q, qd), s["C"])
        close(robot.gravity(q), s["g"])
        close(robot.inverse_dynamics(q, qd, qdd), s["tau_rnea"])
        close(robot.forward_dynamics(q, qd, np.array(s["tau_rnea"])), qdd)
        close(robot.position(q), s["p"])
        close(robot.jacobian(q), s["J_pos"])
        close(robot.jacobian_dot_qd(q, qd), s["Jdot_qd"])


def test_the_papers_arm_is_its_closed_form_and_bad_input_raises():
    robot = cesmpc.Robot.new(cesmpc.PAPER_ARM)
    assert (robot.joints, robot.task_dimension, robot.joint_names) == (2, 2, ["joint1", "joint2"])
    assert robot.torque_limits is None and robot.position_limits is None
    m1, m2, l1, l2, g = 1.0, 0.25, 0.2, 0.2, 9.8
    q = np.array([0.4, 1.1])
    c2 = np.cos(q[1])
    m22 = l2 * l2 * m2
    m12 = m22 + l1 * l2 * m2 * c2
    m11 = m22 + 2 * l1 * l2 * m2 * c2 + l1 * l1 * (m1 + m2)
    close(robot.mass_matrix(q), [[m11, m12], [m12, m22]])
    close(robot.position(q), [l1 * np.cos(q[0]) + l2 * np.cos(q.sum()), l1 * np.sin(q[0]) + l2 * np.sin(q.sum())])
    g2 = l2 * m2 * g * np.cos(q.sum())
    close(robot.gravity(q), [g2 + (m1 + m2) * l1 * g * np.cos(q[0]), g2])
    with pytest.raises(ValueError, match="3 entries"):
        robot.gravity(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        robot.position(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="arm.m1"):
        cesmpc.Robot.new({**cesmpc.PAPER_ARM, "m1": -1.0})
    with pytest.raises(ValueError, match="no_such_link"):
        cesmpc.Robot.new({"model": "urdf", "file": str(DATA / "ur5_robot.urdf"), "base": "world", "tip": "no_such_link"})
