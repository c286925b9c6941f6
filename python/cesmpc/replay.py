"""The 3-D replay of runs logged in memory, as one self-contained HTML file.

The same replay as report.html of `cargo xtask run`: the arm's joints and
links (forward kinematics of the logged joint positions) at decimated frames
of every run, the desired path, the tip's trace coloured by its exact contour
error, a ring on a joint at or beyond a position or speed limit; play, pause,
scrub, speed, orbit and zoom. The script is embedded, nothing is fetched: the
file works offline.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _cesmpc


def _column(log: Mapping[str, Any], *names: str) -> Any:
    """The first of `names` that `log` has, or None."""
    for name in names:
        if name in log:
            return log[name]
    return None


def _joint_columns(log: Mapping[str, Any], run: str, short: str, long: str, steps: int) -> npt.NDArray[np.float64]:
    """The (steps, joints) array of a log: its 2-D `short` array, or its per-joint columns `long` (# the joint, from 1)."""
    whole = log.get(short)
    if whole is not None:
        values = np.asarray(whole, dtype=np.float64)
        if values.ndim != 2 or values.shape[0] != steps:
            raise ValueError(f"run `{run}`: `{short}` has shape {values.shape}, not ({steps}, joints)")
        return values
    columns = []
    while True:
        name = long.replace("#", str(len(columns) + 1))
        column = _column(log, name, name.split(" [", 1)[0])
        if column is None:
            break
        columns.append(np.asarray(column, dtype=np.float64))
    if not columns:
        raise ValueError(f"run `{run}`: the log has neither `{short}` nor `{long.replace('#', '1')}`")
    for j, column in enumerate(columns):
        if column.shape != (steps,):
            raise ValueError(f"run `{run}`: `{long.replace('#', str(j + 1))}` has shape {column.shape}, not ({steps},)")
    return np.stack(columns, axis=1)


def _run_arrays(name: str, run: Mapping[str, Any]) -> tuple[str, Any, Any, Any, Any]:
    """A run's name, t, q and qd (flattened row by row) and contour errors (or None)."""
    log = run.get("log", run)
    t = _column(log, "t [s]", "t")
    if t is None:
        raise ValueError(f"run `{name}`: the log has no `t [s]` (or `t`)")
    t = np.ascontiguousarray(t, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"run `{name}`: `t` has shape {t.shape}, not (steps,)")
    steps = t.shape[0]
    q = _joint_columns(log, name, "q", "q#_true [rad]", steps)
    qd = _joint_columns(log, name, "qd", "qd#_true [rad/s]", steps)
    error = _column(log, "contour_error [m]", "contour_error")
    if error is not None:
        error = np.ascontiguousarray(error, dtype=np.float64)
        if error.shape != (steps,):
            raise ValueError(f"run `{name}`: `contour_error` has shape {error.shape}, not ({steps},)")
    flat = (np.ascontiguousarray(a).ravel() for a in (q, qd))
    return (str(name), t, *flat, error)


def replay_html(
    setup: _cesmpc.Setup | _cesmpc.Scenario,
    runs: Mapping[str, Mapping[str, Any]],
    *,
    title: str | None = None,
) -> str:
    """The replay page of `runs` on the arm, path and limits of `setup`, as HTML text.

    `setup` is a built scenario (`Scenario.build()`), or a scenario (built
    here). `runs` maps a controller's name to its run: what `Scenario.run()`
    returns (or a part of it), or a log of the user's own loop. A log is a
    dict with either the columns of a run's log (`"t [s]"`, `"q1_true [rad]"`,
    ..., `"qd1_true [rad/s]"`, ..., and `"contour_error [m]"`; or their
    `short_keys` names) or the arrays `"t"` (s, shape `(steps,)`), `"q"` (rad)
    and `"qd"` (rad/s) of shape `(steps, joints)`, and optionally
    `"contour_error"` (m). Without contour errors, the exact error of the tip
    against the scenario's path is measured (as `cesmpc.metrics` does). Each
    run takes its controller's colour (the same as in report.html).

    Raises ValueError for a missing column, a wrong shape, or times that are
    not finite or go back, naming the run; and for no runs.
    """
    if isinstance(setup, _cesmpc.Scenario):
        title = title if title is not None else f"Replay of {setup.name}"
        setup = setup.build()
    arrays = [_run_arrays(name, run) for name, run in runs.items()]
    return _cesmpc._replay_page(setup, arrays, title if title is not None else "Replay")


def write_replay(
    path: str | os.PathLike[str],
    setup: _cesmpc.Setup | _cesmpc.Scenario,
    runs: Mapping[str, Mapping[str, Any]],
    *,
    title: str | None = None,
) -> Path:
    """Writes the replay page of `runs` (see `replay_html`) to `path`, one HTML file; returns the path."""
    html = replay_html(setup, runs, title=title)
    out = Path(path)
    out.write_text(html, encoding="utf-8")
    return out
