"""A streamed reference window: a planner pushes one sample per period, the
controller's step reads the latest `rows` samples as its `window` dict."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

KEYS = ("q", "qd", "qdd", "position", "tangent")
"""The arrays of a window, in the order `push` takes them."""


class WindowBuffer:
    """The last `rows` reference samples pushed, oldest (the current sample) first.

    Made for a controller's `window_len` rows, an arm of `joints` joints and a
    path of `task_dimension` coordinates. Push the first window's samples once,
    then the newest sample every period: the oldest drops out. `window()` is
    the dict that `Controller.step` takes; its arrays are views into the buffer,
    valid until the next push. While fewer than `rows` samples are held the
    window is shorter, which a step refuses unless it is given `hold_last=True`.

    >>> buffer = WindowBuffer(rows=3, joints=2, task_dimension=2)
    >>> for k in range(4):
    ...     buffer.push([0.1 * k, 1.0], [0.1, 0.0], [0.0, 0.0], [0.3, 0.01 * k], [0.0, 1.0])
    >>> buffer.window()["q"][:, 0]
    array([0.1, 0.2, 0.3])
    """

    def __init__(self, rows: int, joints: int, task_dimension: int) -> None:
        if rows < 1 or joints < 1 or task_dimension < 1:
            raise ValueError(
                f"rows ({rows}), joints ({joints}) and task_dimension ({task_dimension}) must be at least 1"
            )
        widths = (joints, joints, joints, task_dimension, task_dimension)
        self._arrays = {key: np.zeros((rows, width)) for key, width in zip(KEYS, widths)}
        self._rows = rows
        self._len = 0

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
        parts = []
        for key, value in zip(KEYS, (q, qd, qdd, position, tangent)):
            part = np.asarray(value, dtype=float)
            width = self._arrays[key].shape[1]
            if part.shape != (width,):
                raise ValueError(f"`{key}` has shape {part.shape}; it needs ({width},)")
            if not np.all(np.isfinite(part)):
                raise ValueError(f"`{key}` must be finite")
            parts.append(part)
        full = self._len == self._rows
        for key, part in zip(KEYS, parts):
            array = self._arrays[key]
            if full:
                array[:-1] = array[1:]
            array[self._rows - 1 if full else self._len] = part
        self._len = min(self._len + 1, self._rows)

    def push_row(self, samples: dict[str, npt.NDArray[np.float64]], k: int) -> None:
        """Pushes row `k` of a dict of sample arrays (e.g. `cesmpc.reference`'s)."""
        self.push(*(samples[key][k] for key in KEYS))

    def extend(self, samples: dict[str, npt.NDArray[np.float64]], start: int = 0, stop: int | None = None) -> None:
        """Pushes rows `start` to `stop` (default: the last) of a dict of sample arrays."""
        stop = len(samples["q"]) if stop is None else stop
        for k in range(start, stop):
            self.push_row(samples, k)

    def window(self) -> dict[str, npt.NDArray[np.float64]]:
        """The samples held, as the `window` dict of `Controller.step` (views into the buffer)."""
        if self._len == 0:
            raise ValueError("the buffer holds no sample yet: push one first")
        return {key: array[: self._len] for key, array in self._arrays.items()}

    @property
    def rows(self) -> int:
        """The samples it holds when full."""
        return self._rows

    @property
    def full(self) -> bool:
        """Whether it holds `rows` samples."""
        return self._len == self._rows

    def __len__(self) -> int:
        return self._len
