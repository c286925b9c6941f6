"""cesmpc: contour-accurate predictive control of robot manipulators.

The controller of "Dual-Mode Synchronization Predictive Control of Robotic
Manipulator" (CES-MPC) and its baselines, implemented in Rust. From Python:

>>> import cesmpc
>>> scenario = cesmpc.Scenario.load("scenarios/paper-circle.toml")
>>> runs = scenario.run()
>>> runs["ces-mpc"]["metrics"]["contour_rms [m]"]   # doctest: +SKIP

See docs/python.md.
"""

from ._cesmpc import (
    CesmpcError,
    Controller,
    Path,
    Robot,
    Scenario,
    Setup,
    TerminalSet,
    metrics,
    reference,
    step_time_tails,
    sweep,
)
from .replay import replay_html, write_replay
from .window import WindowBuffer

def short_keys(values: dict[str, object]) -> dict[str, object]:
    """The same dict with each name cut before its unit: "contour_rms [m]" is "contour_rms".

    For a run's metrics and log columns, a sweep record, a step report (or pass
    `short_keys=True` to `Controller.step` and `metrics`). The units are in the long
    names and in docs/python.md.
    """
    return {key.split(" [", 1)[0]: value for key, value in values.items()}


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
    "TerminalSet",
    "WindowBuffer",
    "metrics",
    "reference",
    "replay_html",
    "short_keys",
    "step_time_tails",
    "sweep",
    "write_replay",
]
