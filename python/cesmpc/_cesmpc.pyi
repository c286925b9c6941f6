"""Type stubs of the native module."""

from os import PathLike
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

class CesmpcError(Exception):
    """A valid scenario that cannot be built or run (e.g. an unreachable path)."""

class Scenario:
    """A parsed and validated scenario (the TOML schema of docs/scenarios.md)."""

    @staticmethod
    def load(path: str | PathLike[str]) -> Scenario:
        """Reads, parses and validates a scenario file (ValueError if it is bad)."""
    @staticmethod
    def from_toml(text: str, source: str = "<string>") -> Scenario:
        """Parses and validates scenario text; `source` names it in errors."""
    @staticmethod
    def from_dict(scenario: dict[str, Any], source: str = "<dict>") -> Scenario:
        """A scenario given as a dict with the TOML schema."""
    @property
    def name(self) -> str:
        """The scenario's name."""
    @property
    def controller_names(self) -> list[str]:
        """The controllers' names, in run order."""
    def build(self) -> Setup:
        """Builds the models, the reference, the terminal sets and every controller once."""
    def run(self, progress: Callable[[int, int, str], object] | None = None) -> dict[str, dict[str, Any]]:
        """Runs every controller: name -> {"log": {column: array}, "metrics": {name: float}}.

        Columns and metrics are named as in `cargo xtask run`'s CSV logs and
        metrics.csv, with units in brackets. The GIL is released while it runs;
        `progress(done, total, name)` is called after each controller (an
        exception it raises stops the run).
        """

class Setup:
    """A built scenario: its reference and its controllers, for the user's own loop."""

    def reference(self) -> dict[str, npt.NDArray[np.float64]]:
        """The reference as arrays, one row per sample: q, qd, qdd (rad, rad/s, rad/s²), position, tangent."""
    def controller(self, name: str) -> Controller:
        """A fresh controller of the scenario by name (ValueError if there is none)."""

class Controller:
    """A controller, stepped once per sample, in order: a built scenario's, or one built by `new`."""

    @staticmethod
    def new(
        arm: dict[str, Any],
        controller: dict[str, Any],
        *,
        name: str | None = None,
        sample_period: float | None = None,
        torque_limit: float | Sequence[float] | None = None,
        plane: dict[str, Any] | None = None,
        reference: dict[str, npt.NDArray[np.float64]] | None = None,
        guard: dict[str, Any] | None = None,
        terminal_set: TerminalSet | None = None,
        limits: dict[str, Any] | None = None,
    ) -> Controller:
        """A controller for a robot without a scenario: `arm` an [arm] table, `controller` a controller table.

        `sample_period` in s (default 0.002), `torque_limit` in N m (one value or one per joint;
        default a URDF file's efforts), `plane` as [path.plane] for a two-joint URDF chain. The dual
        and terminal modes design their terminal set over `reference`: arrays q, qd, qdd (L x N).
        `guard` ([guard] as a dict) runs it in the guard. `terminal_set` (designed before, or
        loaded) replaces `reference`: no SDP runs. `limits` ([limits] as a dict) replaces the
        arm's position and speed limits and margins the controller keeps. Its steps need `window`. ValueError for bad values (naming the field); CesmpcError when the
        terminal set cannot be designed.
        """

    @property
    def name(self) -> str: ...
    @property
    def joints(self) -> int: ...
    @property
    def samples(self) -> int:
        """Samples of the scenario's reference it follows (0 when built by `new`)."""
    @property
    def window_len(self) -> int:
        """Reference samples a step reads (Z + 1 for a horizon Z)."""
    def step(
        self,
        k: int,
        q: npt.NDArray[np.float64],
        qd: npt.NDArray[np.float64],
        window: dict[str, npt.NDArray[np.float64]] | None = None,
        *,
        hold_last: bool = False,
        short_keys: bool = False,
    ) -> tuple[npt.NDArray[np.float64], dict[str, float]]:
        """The torque (N m) for sample k from the measured q (rad) and qd (rad/s), and the step report.

        The reference window is the scenario's at k, or `window`: arrays q, qd, qdd (L x N) and
        position, tangent (L x D), row 0 at time k T, `window_len` rows; fewer rows are a
        ValueError unless `hold_last` (the trajectory stops at the last row). `short_keys`: report
        keys without their units (qp_status, qp_time, ...). ValueError for wrong shapes and for input the
        controller refuses (a non-finite reading; a guarded controller replaces it instead);
        CesmpcError when the controller fails.
        """

def sweep(
    path: str | PathLike[str],
    threads: int | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> list[dict[str, Any]]:
    """Runs a sweep file on `threads` workers (all cores by default), GIL released.

    One record per row of `cargo xtask sweep`'s results.csv (pandas.DataFrame takes the list).
    `progress(done, total)` is called after each point; an exception it raises stops the sweep.
    """

class Robot:
    """A robot model (the paper's arm or a URDF chain): its dynamics and kinematics, SI units."""

    @staticmethod
    def new(arm: dict[str, Any], *, plane: dict[str, Any] | None = None) -> Robot:
        """The robot of `arm`, an [arm] table (`cesmpc.PAPER_ARM`, or model "urdf" with file, base, tip).

        A two-joint URDF chain moves in `plane` ([path.plane]). ValueError for bad values or files.
        """
    @property
    def joints(self) -> int: ...
    @property
    def task_dimension(self) -> int: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def torque_limits(self) -> list[float] | None:
        """N m, a URDF file's efforts; None for the paper's arm."""
    @property
    def position_limits(self) -> list[tuple[float, float]] | None:
        """(lower, upper) per joint, rad; None for the paper's arm."""
    def mass_matrix(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """M(q), N x N."""
    def coriolis_matrix(self, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """C(q, qd), N x N, with M' - 2C skew-symmetric."""
    def gravity(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """G(q), N m."""
    def inverse_dynamics(
        self, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64], qdd: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """M(q) qdd + C(q, qd) qd + G(q), N m."""
    def forward_dynamics(
        self, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64], tau: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """M(q)^-1 (tau - C(q, qd) qd - G(q)), rad/s²."""
    def position(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The tip position, m (D values)."""
    def jacobian(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The position Jacobian, D x N."""
    def jacobian_dot_qd(self, q: npt.NDArray[np.float64], qd: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """J'(q, qd) qd, m/s²."""

class Path:
    """A desired path of the scenario schema ([path]): points, tangents, the exact contour error."""

    @staticmethod
    def new(path: dict[str, Any]) -> Path:
        """The path of a [path] dict: planar without `plane`, in space when spatial or placed by `plane`.

        A two-joint URDF chain's tip is in its plane's coordinates: give its shape without `plane`.
        ValueError for bad values (naming the field).
        """
    @property
    def dimension(self) -> int:
        """2 or 3."""
    @property
    def closed(self) -> bool:
        """Whether s in [0, 1] is one lap."""
    def point(self, s: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The points d(s), m, one row per parameter."""
    def tangent(self, s: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The unit tangents at s, one row per parameter."""
    def contour_error(self, points: npt.NDArray[np.float64], *, resolution: int = 4096) -> npt.NDArray[np.float64]:
        """The exact contour error of each row of points (L x D, m): the distance to the whole path, m."""
    def nearest(
        self, points: npt.NDArray[np.float64], *, resolution: int = 4096
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(distance, s) of each row of points: the contour error (m) and the nearest point's parameter."""

def reference(
    arm: dict[str, Any],
    path: dict[str, Any],
    timing: dict[str, Any],
    *,
    duration: float,
    sample_period: float = 0.002,
    look_ahead: int = 0,
    singularity_margin: float = 0.1,
    start: float | Sequence[float] | None = None,
    approach: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The joint reference of `arm` along `path` with `timing` ([arm], [path], [timing] dicts).

    Rows at t = k sample_period over `duration` s and `look_ahead` rows beyond (a controller's
    window_len - 1): arrays t (s), q, qd, qdd (L x N: rad, rad/s, rad/s²), position, tangent
    (L x D: m, unit). The project's inverse kinematics (the URDF chain's with the posture term).
    With `start` (rad per joint), the rows begin with an approach from that posture at rest to
    the path, within the arm's limits (`approach`: speed_fraction, acceleration, as the
    [approach] table), and the key `approach_steps` (an int, only with a start) is the path's
    first row.
    ValueError for bad values; CesmpcError when the path leaves the arm's reach or limits.
    """

def metrics(
    log: dict[str, npt.NDArray[Any]],
    reference: dict[str, npt.NDArray[np.float64]],
    path: Path | dict[str, Any],
    *,
    sample_period: float = 0.002,
    settling_window: float = 1.0,
    contour_tolerance: float = 1e-3,
    path_resolution: int = 4096,
    short_keys: bool = False,
) -> dict[str, float]:
    """The metrics of cargo xtask run (metrics.csv's names, units in brackets) of any log.

    `log`: q (L x N, rad) and position (L x D, m), optionally tau (L x N, N m), saturated (L bools)
    and step_time (L, s), row k at t = k sample_period; `reference` at least as long, row k at the
    same time (cesmpc.reference's or Setup.reference()'s dict).
    """

class TerminalSet:
    """A dual- or terminal-mode CES-MPC's terminal set (P, H) and what it was designed for."""

    @staticmethod
    def design(
        arm: dict[str, Any],
        controller: dict[str, Any],
        *,
        reference: dict[str, npt.NDArray[np.float64]],
        sample_period: float | None = None,
        torque_limit: float | Sequence[float] | None = None,
        plane: dict[str, Any] | None = None,
        limits: dict[str, Any] | None = None,
    ) -> TerminalSet:
        """The set the controller designs over `reference` (q, qd, qdd, L x N), for Controller.new(terminal_set=...)."""
    @staticmethod
    def load(path: str | PathLike[str]) -> TerminalSet:
        """A set saved by `save` (ValueError if unreadable or malformed)."""
    @staticmethod
    def from_json(text: str) -> TerminalSet: ...
    def save(self, path: str | PathLike[str]) -> None:
        """Writes the set as JSON (numbers that read back to the same bits)."""
    def to_json(self) -> str: ...
    @property
    def p(self) -> npt.NDArray[np.float64]:
        """P, 2N x 2N."""
    @property
    def h(self) -> npt.NDArray[np.float64]:
        """H, N x 2N, rad/s² per unit of delta."""
    @property
    def joints(self) -> int: ...
    @property
    def sample_period(self) -> float: ...
    @property
    def torque_limit(self) -> list[float]: ...
    @property
    def reference_samples(self) -> int: ...
    @property
    def reference_digest(self) -> str: ...

class WindowArrays:
    """The control crate's streamed window: the last `rows` samples, oldest first (`cesmpc.WindowBuffer` wraps it)."""

    def __init__(self, rows: int, joints: int, task_dimension: int) -> None: ...
    def push(
        self,
        q: npt.NDArray[np.float64],
        qd: npt.NDArray[np.float64],
        qdd: npt.NDArray[np.float64],
        position: npt.NDArray[np.float64],
        tangent: npt.NDArray[np.float64],
    ) -> None: ...
    def arrays(self) -> list[npt.NDArray[np.float64]]:
        """q, qd, qdd (len x joints), position, tangent (len x task_dimension), new arrays."""
    def __len__(self) -> int: ...
    @property
    def rows(self) -> int: ...
    @property
    def full(self) -> bool: ...

def step_time_tails(values: npt.NDArray[np.float64]) -> dict[str, float]:
    """Nearest-rank p50, p99, p999, p9999, the max and the count of `values` (NaN for none)."""

def _replay_page(
    setup: Setup,
    runs: Sequence[
        tuple[
            str,
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.float64] | None,
        ]
    ],
    title: str,
) -> str:
    """The replay page of (name, t, q, qd flattened row by row, contour error or None) runs; see `cesmpc.replay_html`."""
