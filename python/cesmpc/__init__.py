"""cesmpc: contour-accurate predictive control of robot manipulators.

The controller of "Dual-Mode Synchronization Predictive Control of Robotic
Manipulator" (CES-MPC) and its baselines, implemented in Rust. From Python:

>>> import cesmpc
>>> scenario = cesmpc.Scenario.load("scenarios/paper-circle.toml")
>>> runs = scenario.run()
>>> runs["ces-mpc"]["metrics"]["contour_rms [m]"]   # doctest: +SKIP

See docs/python.md.
"""

from ._cesmpc import CesmpcError, Controller, Path, Robot, Scenario, Setup, metrics, reference, sweep
from .window import WindowBuffer

PAPER_ARM = {"model": "two-link", "m1": 1.0, "m2": 0.25, "l1": 0.2, "l2": 0.2, "g": 9.8}
"""The paper's two-link arm as an `[arm]` table (kg, m, m/s²), for `Controller.new` and `Robot.new`."""

__all__ = [
    "PAPER_ARM",
    "CesmpcError",
    "Controller",
    "Path",
    "Robot",
    "Scenario",
    "Setup",
    "WindowBuffer",
    "metrics",
    "reference",
    "sweep",
]
