"""The last hop's command watchdog: which wrench the thrusters get when commands stop or go stale.

The last hop before the thrusters (the simulator here, a vehicle driver on a vehicle:
docs/interface.md, vehicle driver contract) applies ``/rov/wrench`` only while it is fresh:

* **Age of a command.** The header stamp of a ``/rov/wrench`` is the sample time t_k it answers
  (the odometry stamp). Against the wall clock (realtime, a vehicle) a command stamped more than
  ``max_command_age_s`` before the receiver's clock, or more than ``future_tolerance_s`` after
  it, is dropped; in lockstep the simulator takes only the command stamped for the sample it
  waits for, so the sample index is the age. A command stamped at or before the last applied
  one is dropped too: a queued backlog or a replayed message is never applied (a command is
  applied once, in stamp order).
* **Fallback.** No fresh command for ``timeout_s`` (on the arrival clock: the steady clock in
  realtime, sim time in lockstep) starts the retreat: ``retreat_force_n`` along body -x, away from
  the structure (+x body points at the pile: docs/decisions.md, the jet D14), for
  ``retreat_duration_s``, then the hold, ``hold_force_n`` along -x, until a fresh command comes.
  Every other DOF gets zero. The previous command is never held past ``timeout_s``: a held push
  toward the pile is the worst thing a dead controller can leave behind.

Why these defaults (measured with ``scripts/retreat_check.py`` on the paper's case, seed 2024:
the plant replayed bit for bit with the closed loop's commands up to the fault, then the stream
cut, six fault times from 5 s to 240 s, jet on and off, 120 s after each; docs/interface.md,
vehicle driver contract):

* the environment's largest push toward the structure (waves, current and tether; the jet pushes
  away) is +21 N before the jet starts (20 m depth) and +75 N near the end of the climb (5 m
  depth, larger wave forces); the mean is away from the pile (-17 N: the tether pulls toward its
  topside end, the current comes from the North-West). With zero thrust from the band the
  vehicle passed delta_1 in 4 of the 12 cases, once through the face (x1 = +0.082 m);
* 200 N beats the largest push by more than 2x and stays well inside the surge thrust limit
  (500 N); held for 3 s it opened 2.0-3.1 m of clearance in every case;
* the hold is zero: after the retreat the vehicle never came back closer than 2.03 m in 120 s.
  A constant force along body -x is not a safer hold: without attitude control the vehicle
  tumbles within some 10 s, body -x stops pointing away, and a 30 N hold brought it back to
  -0.61 m. Zero is safe only after the retreat (from the band it is what crossed the face);
* 0.2 s timeout (3 samples at 15 Hz): a stall of a sample or two keeps the last command (the
  zero-order hold the controller is designed for), and no longer: the sampled-data filter's
  backup condition lets a command act for one sample before the retreat, and it commands up to
  the full 500 N toward the structure to bring the vehicle back from delta_2. With 0.5 s the
  fault campaign measured the filter SIGSTOPped at its last command and the vehicle 23 mm past
  delta_1 (the paper's filter, which never commands that hard, stayed at -0.094 m in the cases
  above with 0.5 s; with 0.2 s, `scripts/retreat_check.py`: worst -0.0935 m with the watchdog,
  the hold never closer than 2.00 m, zero thrust up to +0.097 m).

No ROS imports; times are integer nanoseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .param_schema import Section, param

__all__ = [
    "DROP_FUTURE",
    "DROP_REPLAYED",
    "DROP_STALE",
    "MODE_COMMAND",
    "MODE_HOLD",
    "MODE_RETREAT",
    "CommandWatchdog",
    "CommandWatchdogParams",
    "ModeTransitions",
    "fallback_wrench",
]

# Why a command was dropped.
DROP_STALE = "stale"  # stamped more than max_command_age_s before the clock
DROP_FUTURE = "future"  # stamped more than future_tolerance_s after the clock
DROP_REPLAYED = "replayed"  # stamped at or before the last applied command
# What the thrusters get.
MODE_COMMAND = "command"  # the last fresh command
MODE_RETREAT = "retreat"  # retreat_force_n along -x
MODE_HOLD = "hold"  # hold_force_n along -x


@dataclass(frozen=True)
class CommandWatchdogParams(Section):
    """The last hop's command watchdog (docs/interface.md, vehicle driver contract)."""

    SECTION: ClassVar[str] = "command_watchdog"
    timeout_s: float = param(
        0.2, "no fresh command for this long (arrival clock) starts the retreat", "s", gt=0
    )
    max_command_age_s: float = param(
        0.5, "realtime: a command stamped more than this before the clock is dropped", "s", gt=0
    )
    future_tolerance_s: float = param(
        0.05, "realtime: a command stamped more than this after the clock is dropped", "s", ge=0
    )
    retreat_force_n: float = param(
        200.0, "retreat: force along body -x (away from the structure)", "N", ge=0
    )
    retreat_duration_s: float = param(3.0, "how long the retreat lasts", "s", ge=0)
    hold_force_n: float = param(
        0.0, "after the retreat, until a fresh command: force along body -x", "N", ge=0
    )

    def check(self) -> None:
        if self.hold_force_n > self.retreat_force_n:
            raise ValueError(
                f"command_watchdog.hold_force_n = {self.hold_force_n!r}: must be <= "
                f"command_watchdog.retreat_force_n = {self.retreat_force_n!r}"
            )


def fallback_wrench(force_n: float) -> NDArray[np.float64]:
    """The fallback wrench: ``force_n`` along body -x (away from the structure), zero elsewhere."""
    tau = np.zeros(6)
    tau[0] = -abs(float(force_n))
    return tau


class ModeTransitions:
    """A fallback mode as last reported, so that its user logs one line per transition instead
    of one per sample: the last hop's watchdog mode (the simulator's command gate, a vehicle
    driver) and the safety filter's retreat / hold (None while its inputs are trusted)."""

    def __init__(self, mode: str | None) -> None:
        self.mode = mode
        self.previous = mode

    def to(self, mode: str | None) -> bool:
        """Record ``mode``; True when it differs from the one before (now ``previous``)."""
        self.previous, self.mode = self.mode, mode
        return mode != self.previous


class CommandWatchdog:
    """Fresh commands in, the wrench to apply out (see the module docstring).

    ``offer`` judges a command by its stamp against ``clock_ns`` (the receiver's clock, the one
    the stamps come from; None: the caller has already judged the age, lockstep); ``wrench``
    gives what to apply at ``arrival_ns`` (the arrival clock: steady in realtime, sim time in
    lockstep). ``start(arrival_ns)`` arms the timeout before the first command: a stream that
    never starts is a stream that stopped.
    """

    def __init__(self, params: CommandWatchdogParams | None = None) -> None:
        self.params = params or CommandWatchdogParams()
        self._tau = np.zeros(6)
        self._last_stamp_ns: int | None = None
        self._last_arrival_ns: int | None = None
        self._retreat_from_ns: int | None = None
        self.mode = MODE_COMMAND
        self.dropped: dict[str, int] = {}
        self.retreats = 0  # how many times the retreat started

    def start(self, arrival_ns: int) -> None:
        """Arm the timeout from ``arrival_ns`` if no command came yet."""
        if self._last_arrival_ns is None:
            self._last_arrival_ns = int(arrival_ns)

    @property
    def last_stamp_ns(self) -> int | None:
        return self._last_stamp_ns

    def judge(self, stamp_ns: int, clock_ns: int | None) -> str | None:
        """Why a command stamped ``stamp_ns`` would be dropped now, or None if it is fresh."""
        if clock_ns is not None:
            age_ns = int(clock_ns) - int(stamp_ns)
            if age_ns > round(self.params.max_command_age_s * 1e9):
                return DROP_STALE
            if -age_ns > round(self.params.future_tolerance_s * 1e9):
                return DROP_FUTURE
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            return DROP_REPLAYED
        return None

    def offer(
        self,
        stamp_ns: int,
        tau: NDArray[np.float64],
        arrival_ns: int,
        clock_ns: int | None = None,
    ) -> str | None:
        """Take a command if it is fresh (return None) or drop it (return the reason)."""
        reason = self.judge(stamp_ns, clock_ns)
        if reason is not None:
            self.dropped[reason] = self.dropped.get(reason, 0) + 1
            return reason
        values = np.asarray(tau, dtype=float).reshape(6)
        if not np.all(np.isfinite(values)):
            raise ValueError("the command must be 6 finite numbers (check before offering)")
        self._tau = values.copy()
        self._last_stamp_ns = int(stamp_ns)
        self._last_arrival_ns = int(arrival_ns)
        self._retreat_from_ns = None
        self.mode = MODE_COMMAND
        return None

    def wrench(self, arrival_ns: int) -> NDArray[np.float64]:
        """The wrench to apply at ``arrival_ns``: the last command while fresh, else the
        retreat for ``retreat_duration_s``, then the hold."""
        p = self.params
        last = self._last_arrival_ns
        if last is None:  # not armed and no command yet: nothing to hold, thrusters idle
            return np.zeros(6)
        now = int(arrival_ns)
        timeout_ns = round(p.timeout_s * 1e9)
        if now - last <= timeout_ns:
            return self._tau.copy()
        if self._retreat_from_ns is None:
            self._retreat_from_ns = last + timeout_ns
            self.retreats += 1
        if now - self._retreat_from_ns < round(p.retreat_duration_s * 1e9):
            self.mode = MODE_RETREAT
            return fallback_wrench(p.retreat_force_n)
        self.mode = MODE_HOLD
        return fallback_wrench(p.hold_force_n)

    def command_age_s(self, arrival_ns: int) -> float:
        """Seconds since the last fresh command arrived (inf before any)."""
        if self._last_arrival_ns is None or self._last_stamp_ns is None:
            return math.inf
        return (int(arrival_ns) - self._last_arrival_ns) * 1e-9
