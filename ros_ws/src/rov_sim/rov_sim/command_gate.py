"""The simulator's last hop: fresh ``/rov/wrench`` commands in, the wrench for the thrusters out.

A thin layer over :class:`rov_msgs_py.command_watchdog.CommandWatchdog` (the same logic the
vehicle driver template uses, docs/interface.md, vehicle driver contract) that adds the
simulator's bookkeeping: one log line per fallback transition (not per step), the drop counts
by reason and the numbers of ``/sim/status``. No ROS imports: the node passes its logger's
``warning`` / ``info`` in.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rov_msgs_py.command_watchdog import (
    DROP_FUTURE,
    DROP_REPLAYED,
    DROP_STALE,
    MODE_COMMAND,
    MODE_HOLD,
    MODE_RETREAT,
    CommandWatchdog,
    CommandWatchdogParams,
    ModeTransitions,
)

Log = Callable[[str], None]


class CommandGate:
    """Judges each command, tells the node what to apply, logs each fallback transition."""

    def __init__(self, params: CommandWatchdogParams, warn: Log, info: Log, drop: Log) -> None:
        """``warn`` / ``info``: one line per fallback transition; ``drop``: a dropped command
        (the node throttles it, a backlog can be many)."""
        self.watchdog = CommandWatchdog(params)
        self.params = params
        self._warn = warn
        self._info = info
        self._drop = drop
        self._transitions = ModeTransitions(MODE_COMMAND)
        self.last_drop: str | None = None

    def start(self, arrival_ns: int) -> None:
        """The run started: a command stream that never begins counts as one that stopped."""
        self.watchdog.start(arrival_ns)

    def offer(
        self, stamp_ns: int, tau: NDArray[np.float64], arrival_ns: int, clock_ns: int | None
    ) -> str | None:
        """None if the command is taken, else why it was dropped (also in a log line)."""
        reason = self.watchdog.offer(stamp_ns, tau, arrival_ns, clock_ns)
        if reason is None:
            return None
        self.last_drop = reason
        if reason in (DROP_STALE, DROP_FUTURE) and clock_ns is not None:
            age_s = (clock_ns - stamp_ns) * 1e-9
            p = self.params
            limit = (
                f"max_command_age_s = {p.max_command_age_s:g} s"
                if reason == DROP_STALE
                else f"future_tolerance_s = {p.future_tolerance_s:g} s"
            )
            detail = f"age {age_s:+.3f} s, limit {limit}"
        elif reason == DROP_REPLAYED:
            last = self.watchdog.last_stamp_ns
            detail = f"stamped {stamp_ns} ns, not after the last applied {last} ns"
        else:
            detail = f"stamped {stamp_ns} ns"
        self._drop(f"/rov/wrench dropped ({reason}: {detail}); never applied late")
        return reason

    def wrench(self, arrival_ns: int) -> NDArray[np.float64]:
        """The wrench to apply now; logs a transition into or out of the fallback once."""
        tau = self.watchdog.wrench(arrival_ns)
        mode = self.watchdog.mode
        if self._transitions.to(mode):
            p = self.params
            if mode == MODE_RETREAT:
                self._warn(
                    f"no fresh /rov/wrench for {p.timeout_s:g} s: retreat, {p.retreat_force_n:g} N "
                    f"along body -x (away from the structure) for {p.retreat_duration_s:g} s"
                )
            elif mode == MODE_HOLD:
                self._warn(
                    f"still no fresh /rov/wrench: hold, {p.hold_force_n:g} N along body -x until "
                    "a fresh command arrives"
                )
            else:
                previous = self._transitions.previous
                self._info(f"fresh /rov/wrench again: commands applied (after the {previous})")
        return tau

    @property
    def mode(self) -> str:
        return self.watchdog.mode

    def status(self) -> dict[str, Any]:
        """The watchdog's part of ``/sim/status``."""
        return {
            "command_mode": self.watchdog.mode,
            "command_retreats": self.watchdog.retreats,
            "commands_dropped": dict(sorted(self.watchdog.dropped.items())),
        }


__all__ = ["MODE_HOLD", "MODE_RETREAT", "CommandGate"]
