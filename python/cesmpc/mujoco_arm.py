"""A URDF arm in MuJoCo as cesmpc models it, to run a controller against
another simulator. Needs the `mujoco` package (`pip install mujoco`, or the
package's `test` extra).

MuJoCo reads URDF itself. What this module changes so that its dynamics are
the project's model of the same chain (docs/python.md):

- meshes are stripped (`<visual>`, `<collision>`): no mesh files are needed,
  and without geometry there is no contact;
- `<dynamics>` is stripped: the project's model has no joint damping or
  friction (a scenario's plant adds its own);
- every moving joint off the chain from `base` to `tip` is fixed (locked at 0,
  as the project's loader locks a gripper's fingers);
- the compiler keeps the URDF's inertias as written (`inertiafromgeom`,
  `balanceinertia` and `fusestatic` off) and joint limits are not enforced;
- gravity is the arm's (in the base frame, default `[0, 0, -9.81]`), turned
  into MuJoCo's world frame; the integrator is RK4.

Positions are the tip link's origin in the base link's frame, as
`cesmpc.Robot.position`.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import numpy.typing as npt

from ._cesmpc import Robot

MOVING = ("revolute", "continuous", "prismatic")
"""URDF joint types that move."""


def mjcf_text(urdf: str | os.PathLike[str], joint_names: list[str]) -> str:
    """The URDF text as MuJoCo should read it: meshes and joint dynamics stripped,
    moving joints other than `joint_names` fixed, the compiler options set."""
    tree = ET.parse(urdf)
    robot = tree.getroot()
    for link in robot.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for joint in robot.iter("joint"):
        for element in joint.findall("dynamics"):
            joint.remove(element)
        if joint.get("type") in MOVING and joint.get("name") not in joint_names:
            joint.set("type", "fixed")
    for element in robot.findall("mujoco"):
        robot.remove(element)
    extension = ET.SubElement(robot, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        discardvisual="true",
        fusestatic="false",
        inertiafromgeom="false",
        balanceinertia="false",
        angle="radian",
    )
    return ET.tostring(robot, encoding="unicode")


class MujocoArm:
    """The arm of `arm` (an `[arm]` dict with model "urdf") in MuJoCo, stepped with a torque held per period.

    `timestep` is MuJoCo's RK4 step, s (default 0.5 ms: four per 2 ms period, as the
    UR5 scenarios' plant).
    """

    def __init__(self, arm: dict[str, Any], *, timestep: float = 0.0005) -> None:
        import mujoco

        if arm.get("model") != "urdf":
            raise ValueError("MujocoArm takes a URDF arm: {'model': 'urdf', 'file': ..., 'base': ..., 'tip': ...}")
        if not (np.isfinite(timestep) and timestep > 0.0):
            raise ValueError(f"timestep must be finite and > 0, not {timestep}")
        self.robot = Robot.new(arm)
        self.joint_names = self.robot.joint_names
        self._mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(mjcf_text(arm["file"], self.joint_names))
        names = [self.model.joint(j).name for j in range(self.model.njnt)]
        if names != self.joint_names or self.model.nq != len(names) or self.model.nv != len(names):
            raise ValueError(f"MuJoCo's joints {names} are not the chain's {self.joint_names}")
        self.model.opt.timestep = timestep
        self.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.model.jnt_limited[:] = 0
        self.data = mujoco.MjData(self.model)
        self._base = self.model.body(arm["base"]).id
        self._tip = self.model.body(arm["tip"]).id
        mujoco.mj_kinematics(self.model, self.data)
        base_rotation = self.data.xmat[self._base].reshape(3, 3)
        gravity = np.asarray(arm.get("gravity", [0.0, 0.0, -9.81]), dtype=float)
        self.model.opt.gravity[:] = base_rotation @ gravity

    @property
    def joints(self) -> int:
        """Number of joints (the chain's)."""
        return len(self.joint_names)

    def set_state(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> None:
        """Puts the arm at q (rad) with the velocity qd (rad/s), time 0."""
        self.data.qpos[:] = q
        self.data.qvel[:] = qd
        self.data.time = 0.0
        self._mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(q, qd), copies."""
        return self.data.qpos.copy(), self.data.qvel.copy()

    def step(self, torque: npt.ArrayLike, period: float = 0.002) -> None:
        """Holds `torque` (N m) over `period` s: `period / timestep` RK4 steps."""
        steps = round(period / self.model.opt.timestep)
        if steps < 1 or abs(steps * self.model.opt.timestep - period) > 1e-12:
            raise ValueError(f"period {period} s is not a multiple of the timestep {self.model.opt.timestep} s")
        self.data.qfrc_applied[:] = torque
        for _ in range(steps):
            self._mujoco.mj_step(self.model, self.data)

    def tip_position(self) -> npt.NDArray[np.float64]:
        """The tip link's origin in the base frame, m (as `Robot.position`)."""
        rotation = self.data.xmat[self._base].reshape(3, 3)
        return rotation.T @ (self.data.xpos[self._tip] - self.data.xpos[self._base])

    def mass_matrix(self, q: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """MuJoCo's M(q), N x N."""
        self.set_state(q, np.zeros(self.joints))
        m = np.zeros((self.model.nv, self.model.nv))
        if hasattr(self.data, "qM"):  # MuJoCo 3: mj_fullM(model, dst, qM)
            self._mujoco.mj_fullM(self.model, m, self.data.qM)
        else:  # MuJoCo 4: mj_fullM(model, data, dst)
            self._mujoco.mj_fullM(self.model, self.data, m)
        return m

    def bias_forces(self, q: npt.ArrayLike, qd: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """MuJoCo's C(q, qd) qd + G(q), N m."""
        self.set_state(q, qd)
        return self.data.qfrc_bias.copy()
