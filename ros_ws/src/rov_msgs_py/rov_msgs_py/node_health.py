"""``/diagnostics`` of a graph node and the sim-time clock watchdog; thin ROS side of
:mod:`rov_msgs_py.diagnostics`.

Each node publishes one ``diagnostic_msgs/DiagnosticStatus`` (name ``"<node>: <what>"``,
hardware_id ``rov``) in a ``DiagnosticArray`` on ``/diagnostics``: once a second and at once when
the level changes (:meth:`NodeDiagnostics.update`, called by the node after it changed a
condition). Both timers run on the steady clock, so that they fire with ``use_sim_time`` and no
``/clock`` too; the node's clock is only read for the header stamp.

Clock watchdog: a node on sim time whose clock still reads 0 half a second after start-up (no
``/clock`` message with a non-zero time yet) logs one warning and reports the condition
``clock_missing`` (WARN) until its clock moves; then one info line. In a lockstep launch the
nodes start before the simulator, so this WARN is normal during the start-up wait.

Nothing here touches the samples, the synchronisers or the parameters of the math.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from . import topics
from .diagnostics import CLOCK_MISSING, NodeHealth, Report
from .node_io import lean_publisher

PERIOD_S = 1.0  # periodic report
TICK_S = 0.25  # clock watchdog and periodic-report check
CLOCK_GRACE_S = 0.5  # no /clock this long after start-up: warn (within one second)
HARDWARE_ID = "rov"


def to_msg(report: Report, name: str, stamp: Any, hardware_id: str = HARDWARE_ID) -> Any:
    """A DiagnosticArray holding the one status of ``report``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    status = DiagnosticStatus(
        level=bytes([report.level]),
        name=name,
        message=report.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in report.values],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


class NodeDiagnostics:
    """The ``/diagnostics`` publisher and clock watchdog of one node."""

    def __init__(
        self,
        node: Any,
        what: str,
        health: NodeHealth,
        refresh: Callable[[float], None] | None = None,
    ) -> None:
        """``refresh(now_s)``, if given, updates the node's conditions and values from its own
        counters at each tick (steady time ``now_s``), before the report is made."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        from . import qos

        self.node = node
        self.health = health
        # "<node>: <what>", the node's namespace in front under a namespaced graph
        # ("rov2/cbf_safety_filter: ..."): /diagnostics is shared by every graph of a domain.
        self.name = f"{node.get_fully_qualified_name().lstrip('/')}: {what}"
        self.sim_time = bool(node.get_parameter("use_sim_time").value)
        self._clock_seen = not self.sim_time
        self._t0 = time.monotonic()
        self._last_publish = -float("inf")
        self._last_level: int | None = None
        self.published = 0
        self._refresh = refresh
        self._pub = lean_publisher(
            node, DiagnosticArray, topics.DIAGNOSTICS, qos.to_rclpy(qos.DIAGNOSTIC)
        )
        self._timer = node.create_timer(
            TICK_S, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _check_clock(self, now: float) -> None:
        if self._clock_seen:
            return
        if self.node.get_clock().now().nanoseconds > 0:
            self._clock_seen = True
            if self.health.active.get(CLOCK_MISSING):
                self.health.set(CLOCK_MISSING, False)
                self.node.get_logger().info("/clock received: sim time runs")
            return
        if now - self._t0 >= CLOCK_GRACE_S and not self.health.active.get(CLOCK_MISSING):
            self.health.set(CLOCK_MISSING, True)
            self.node.get_logger().warning(
                f"use_sim_time is true and no /clock received {now - self._t0:.1f} s after "
                "start-up: sim time stands at 0 and the sim-time timeouts do not run"
            )

    def _tick(self) -> None:
        now = time.monotonic()
        self._check_clock(now)
        if self._refresh is not None:
            self._refresh(now)
        if now - self._last_publish >= PERIOD_S - 0.5 * TICK_S:
            self._publish(now, periodic=True)
        else:
            self.update()

    def set(self, name: str, on: bool) -> None:
        """Switch a condition; publish at once if that changes the level."""
        if self.health.active.get(name) != on:
            self.health.set(name, on)
            self.update()

    def update(self) -> None:
        """Publish now if the level changed since the last report."""
        now = time.monotonic()
        if self.health.level(now) != self._last_level:
            self._publish(now, report=self.health.report(now))

    def _publish(self, now: float, periodic: bool = False, report: Report | None = None) -> None:
        if report is None or periodic:
            report = self.health.report(now, periodic=periodic)
        self._last_level = report.level
        self._last_publish = now
        self.published += 1
        self._pub.publish(to_msg(report, self.name, self.node.get_clock().now().to_msg()))
