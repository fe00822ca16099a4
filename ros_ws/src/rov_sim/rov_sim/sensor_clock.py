"""A simulated fault of the sensor driver's clock, for fault injection (issue 18, time faults).

The sensors node stamps ``/rov/odometry`` and ``/rov/imu`` with the instant of the measurement
(sim time in lockstep, the system clock in realtime). A real driver's clock can be wrong: offset
from the host's, stepped (an NTP correction, a GPS time fix), or stuck. ``clock_fault.*`` of the
sensors node reproduces that on a running graph (``ros2 param set /sensors clock_fault.offset_s
-5.0``): ``offset_s`` is added to every stamp (setting it is a jump, keeping it an offset),
``freeze`` repeats the last stamp on every message (duplicates). Only the stamps change, the
measurements are the true ones: what the chain, the monitor and the metrics see of a bad clock.
Defaults: no fault, nothing changes (lockstep stays bit-identical). No ROS imports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from rov_msgs_py.param_schema import Section, param

# A clock error beyond an hour is not a clock error but a typo.
MAX_OFFSET_S = 3600.0


@dataclass(frozen=True)
class SensorClockFault(Section):
    """Fault injection: the sensor driver's clock (module docstring)."""

    SECTION: ClassVar[str] = "clock_fault"
    offset_s: float = param(
        0.0, "fault injection: added to every odometry / IMU stamp (a change is a jump)", "s",
        ge=-MAX_OFFSET_S, le=MAX_OFFSET_S, runtime=True,
    )  # fmt: skip
    freeze: bool = param(
        False, "fault injection: every message repeats the last stamp (duplicates)", runtime=True
    )

    @property
    def active(self) -> bool:
        return self.offset_s != 0.0 or self.freeze


@dataclass(frozen=True)
class SensorDropout(Section):
    """Fault injection: the sensor driver stops publishing one stream (a cable, a driver hang).

    ``dropout.odometry`` / ``dropout.imu`` set true at run time (``ros2 param set /sensors
    dropout.imu true``): that topic is not published until the flag is false again; the
    measurements go on being drawn, so the noise stream after the dropout is the one of a run
    without it. Defaults: nothing dropped."""

    SECTION: ClassVar[str] = "dropout"
    odometry: bool = param(False, "fault injection: /rov/odometry is not published", runtime=True)
    imu: bool = param(False, "fault injection: /rov/imu is not published", runtime=True)


class SensorClock:
    """The stamps the faulty clock gives: ``stamp(t_ns)`` for a measurement taken at t_ns."""

    def __init__(self, fault: SensorClockFault | None = None) -> None:
        self.fault = fault or SensorClockFault()
        self._last_ns: int | None = None

    def stamp(self, t_ns: int) -> int:
        if self.fault.freeze and self._last_ns is not None:
            return self._last_ns
        out = int(t_ns) + round(self.fault.offset_s * 1e9)
        self._last_ns = out
        return out
