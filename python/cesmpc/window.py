"""A streamed reference window: a planner pushes one sample per period, the
controller's step reads the latest `rows` samples as its `window` dict."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from . import _cesmpc

KEYS = ("q", "qd", "qdd", "position", "tangent")
"""The arrays of a window, in the order `push` takes them."""


class WindowBuffer:
    """The last `rows` reference samples pushed, oldest (the current sample) first.

    Made for a controller's `window_len` rows, an arm of `joints` joints and a
    path of `task_dimension` coordinates. Push the first window's samples once,
    then the newest sample every period: the oldest drops out. `window()` is
    the dict that `Controller.step` takes. The buffer is the control crate's
    `WindowArrays` (as the C ABI's `CesmpcWindowBuffer` is). While fewer than
    `rows` samples are held the
    window is shorter, which a step refuses unless it is given `hold_last=True`.

    >>> buffer = WindowBuffer(rows=3, joints=2, task_dimension=2)
    >>> for k in range(4):
    ...     buffer.push([0.1 * k, 1.0], [0.1, 0.0], [0.0, 0.0], [0.3, 0.01 * k], [0.0, 1.0])
    >>> buffer.window()["q"][:, 0]
    array([0.1, 0.2, 0.3])
    """

    def __init__(self, rows: int, joints: int, task_dimension: int) -> None:
        self._native = _cesmpc.WindowArrays(rows, joints, task_dimension)

    def push(
        self,
        q: npt.ArrayLike,
        qd: npt.ArrayLike,
        qdd: npt.ArrayLike,
        position: npt.ArrayLike,
        tangent: npt.ArrayLike,
    ) -> None:
        """Appends one sample: q, qd, qdd (rad, rad/s, rad/s²), position (m) and the unit tangent.

        ValueError for a part of the wrong length or a non-finite value (the buffer is unchanged).
        """
        parts = [np.asarray(value, dtype=float) for value in (q, qd, qdd, position, tangent)]
        for key, part in zip(KEYS, parts):
            if part.ndim != 1:
                raise ValueError(f"`{key}` has shape {part.shape}; it needs one value per joint or coordinate")
        self._native.push(*parts)

    def push_row(self, samples: dict[str, npt.NDArray[np.float64]], k: int) -> None:
        """Pushes row `k` of a dict of sample arrays (e.g. `cesmpc.reference`'s)."""
        self.push(*(samples[key][k] for key in KEYS))

    def extend(self, samples: dict[str, npt.NDArray[np.float64]], start: int = 0, stop: int | None = None) -> None:
        """Pushes rows `start` to `stop` (default: the last) of a dict of sample arrays."""
        stop = len(samples["q"]) if stop is None else stop
        for k in range(start, stop):
            self.push_row(samples, k)

    def window(self) -> dict[str, npt.NDArray[np.float64]]:
        """The samples held, as the `window` dict of `Controller.step` (new arrays)."""
        if len(self._native) == 0:
            raise ValueError("the buffer holds no sample yet: push one first")
        return dict(zip(KEYS, self._native.arrays()))

    @property
    def rows(self) -> int:
        """The samples it holds when full."""
        return self._native.rows

    @property
    def full(self) -> bool:
        """Whether it holds `rows` samples."""
        return self._native.full

    def __len__(self) -> int:
        return len(self._native)
