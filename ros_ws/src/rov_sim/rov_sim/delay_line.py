"""Pure transport delay on a fixed time grid (docs/model_actuation.md, "Delays").

A ``DelayLine(n)`` is a FIFO of n slots: each ``push(x)`` returns the item pushed n calls earlier
(``fill`` for the first n calls). Called once per grid step h, it delays a series by exactly n h.
n = 0 is an exact pass-through: ``push(x)`` returns x itself (no copy, no arithmetic).

numpy arrays are copied on entry, so a caller that reuses its buffer cannot change what is queued.
No ROS imports.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

__all__ = ["DelayLine", "delay_steps"]

_TILING_TOLERANCE_S = 1e-9


def delay_steps(name: str, delay_s: float, step_s: float, step_name: str) -> int:
    """delay_s as a whole number of grid steps, or ``ValueError`` in the scenario's error form.

    A delay must be a non-negative multiple of the grid step to 1e-9 s: the delay line works on
    the grid, and rounding a delay silently to the grid would change the experiment.
    """
    if isinstance(delay_s, bool) or not isinstance(delay_s, int | float):
        raise ValueError(f"{name} = {delay_s!r}: must be a finite number >= 0")
    d = float(delay_s)
    if not math.isfinite(d) or d < 0.0:
        raise ValueError(f"{name} = {delay_s!r}: must be a finite number >= 0")
    n = round(d / step_s)
    if abs(n * step_s - d) > _TILING_TOLERANCE_S:
        raise ValueError(
            f"{name} = {delay_s!r}: must be a non-negative multiple of {step_name} = {step_s} s "
            "(to 1e-9 s)"
        )
    return int(n)


class DelayLine:
    """Fixed-length FIFO: output(k) = input(k - n), ``fill`` for k < n."""

    def __init__(self, n: int, fill: Any = None) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"n = {n!r}: must be an integer >= 0")
        self._n = n
        self._fill = fill
        self._queue: deque[Any] = deque(_copy(fill) for _ in range(n))

    @property
    def length(self) -> int:
        """Delay in grid steps."""
        return self._n

    def push(self, x: Any) -> Any:
        """Enqueue x and return the item pushed ``length`` calls ago (x itself when length = 0)."""
        if self._n == 0:
            return x
        self._queue.append(_copy(x))
        return self._queue.popleft()

    def reset(self) -> None:
        """Empty the line (every slot back to ``fill``)."""
        self._queue = deque(_copy(self._fill) for _ in range(self._n))


def _copy(x: Any) -> Any:
    return x.copy() if isinstance(x, np.ndarray) else x
