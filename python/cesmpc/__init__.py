"""cesmpc: contour-accurate predictive control of robot manipulators.

The controller of "Dual-Mode Synchronization Predictive Control of Robotic
Manipulator" (CES-MPC) and its baselines, implemented in Rust. From Python:

>>> import cesmpc
>>> scenario = cesmpc.Scenario.load("scenarios/paper-circle.toml")
>>> runs = scenario.run()
>>> runs["ces-mpc"]["metrics"]["contour_rms [m]"]   # doctest: +SKIP

See docs/python.md.
"""

from ._cesmpc import CesmpcError, Controller, Scenario, Setup, sweep

__all__ = ["CesmpcError", "Controller", "Scenario", "Setup", "sweep"]
