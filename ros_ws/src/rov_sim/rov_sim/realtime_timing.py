"""Realtime timing that reproduces the scenario's latency (docs/running.md, realtime timing).

In lockstep a measurement of the state at t is published at t + D (D =
``actuation.measurement_delay_s``) and the command that answers it acts from t + D: the latency the
safety filter is told. In realtime the chain (sensors -> observer -> nominal -> filter ->
simulator) also takes wall time, 7 ms at the median and 20 ms at the 99th percentile on this
machine, and before these schedules that time was added to D unannounced, with the phase of the
sensors' own timer (0-17 ms) on top: measured in the fault campaign's 600 s soak, 0.91 of the
samples in band against 1.00 in-process, the bounds crossed on 56 % of the samples; the in-process
loop with 33 ms of unannounced command delay gives the same numbers (0.92, 40 %).

So realtime is time-triggered, as a vehicle's control loop with a fixed latency budget is:

* the sensors take a sample on the truth stream's own 15 Hz grid (the truth stamp is the instant
  of the state) and publish it ``lead`` before t + D (``MeasurementSchedule``), so the chain has
  ``lead`` of wall time to answer;
* the simulator applies a command stamped t from its first physics step at or after t + D
  (``CommandSchedule``), not on arrival; a command that arrives after t + D acts on arrival (late,
  counted).

The end-to-end latency is then D, as modelled, whenever the chain answers within ``lead``. No ROS
imports: numbers in, numbers out.
"""

from __future__ import annotations

from collections import deque
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

T = TypeVar("T")


class MeasurementSchedule(Generic[T]):
    """Which truth stamps are sample instants, and when each taken sample is published.

    ``sample_period_ns`` the sensors' period; ``publish_delay_ns`` from the sample's instant to its
    publication (D - lead, >= 0); ``tolerance_ns`` (half a physics step) absorbs the rounding of
    stamps to nanoseconds.
    """

    def __init__(self, sample_period_ns: int, publish_delay_ns: int, tolerance_ns: int) -> None:
        if sample_period_ns <= 0 or publish_delay_ns < 0 or tolerance_ns < 0:
            raise ValueError(
                f"MeasurementSchedule({sample_period_ns}, {publish_delay_ns}, {tolerance_ns}): "
                "the period must be > 0, the delay and the tolerance >= 0"
            )
        self.sample_period_ns = sample_period_ns
        self.publish_delay_ns = publish_delay_ns
        self.tolerance_ns = tolerance_ns
        self._next_ns: int | None = None
        self._pending: deque[tuple[int, T]] = deque()

    def is_sample(self, t_ns: int) -> bool:
        """True if the truth stamped t_ns is the next sample instant (then the grid advances)."""
        if self._next_ns is not None and t_ns < self._next_ns - self.tolerance_ns:
            return False
        if self._next_ns is None or t_ns > self._next_ns + self.sample_period_ns:
            # The first truth, or the stream resumed after a gap (a stalled simulator): the grid
            # restarts at this stamp rather than taking a burst of catch-up samples.
            self._next_ns = t_ns
        self._next_ns += self.sample_period_ns
        return True

    def push(self, t_ns: int, item: T) -> None:
        """A sample taken at t_ns, to be published at t_ns + publish_delay_ns."""
        self._pending.append((t_ns + self.publish_delay_ns, item))

    def due(self, now_ns: int) -> list[T]:
        """The samples whose publication time has come by the truth stamped now_ns, in order."""
        out: list[T] = []
        while self._pending and self._pending[0][0] <= now_ns + self.tolerance_ns:
            out.append(self._pending.popleft()[1])
        return out


class CommandSchedule:
    """Commands stamped with the measurement they answer, applied from stamp + ``delay_ns``.

    ``take(step_ns)`` is called once per physics step with the step's stamp and returns the wrench
    to apply on that step: the newest command that is due, else the one applied before (zero until
    the first). ``offer`` says whether the command came too late to act at its due step.
    """

    def __init__(self, delay_ns: int, tolerance_ns: int, max_pending: int = 64) -> None:
        if delay_ns < 0 or tolerance_ns < 0 or max_pending < 1:
            raise ValueError(
                f"CommandSchedule({delay_ns}, {tolerance_ns}, {max_pending}): the delay and the "
                "tolerance must be >= 0, max_pending >= 1"
            )
        self.delay_ns = delay_ns
        self.tolerance_ns = tolerance_ns
        self._pending: deque[tuple[int, NDArray[np.float64]]] = deque(maxlen=max_pending)
        self._applied: NDArray[np.float64] = np.zeros(6)
        self._last_step_ns: int | None = None
        self.late = 0

    def offer(self, stamp_ns: int, tau: NDArray[np.float64]) -> bool:
        """Queue a command the watchdog took (fresh, in stamp order); True if it is late: its due
        step has already been integrated, so it acts from the next step."""
        due_ns = stamp_ns + self.delay_ns
        late = self._last_step_ns is not None and due_ns <= self._last_step_ns + self.tolerance_ns
        if late:
            self.late += 1
        self._pending.append((due_ns, np.array(tau, dtype=float)))
        return late

    def take(self, step_ns: int) -> NDArray[np.float64]:
        """The wrench for the physics step stamped step_ns."""
        while self._pending and self._pending[0][0] <= step_ns + self.tolerance_ns:
            self._applied = self._pending.popleft()[1]
        self._last_step_ns = step_ns
        return self._applied


__all__ = ["CommandSchedule", "MeasurementSchedule"]
