"""reference_source node: /rov/odometry stamps in, /rov/reference out (docs/decisions.md, topics,
5).

Thin node: it publishes ``rov_control.reference.reference_at`` for the stamp of every odometry
sample, so that the nominal controller can pair reference and measurement by identical stamp.
The reference's time origin is the first accepted odometry stamp
(:class:`rov_control.reference.ReferenceClock`): against a wall-clock driver the climb starts at
the first sample, not at t = 0 of the system clock.
The reference depends on time only; the odometry content is not used, but a non-finite odometry
message is rejected before its stamp is looked at (a NaN sample with a bogus future stamp must
not move the stamp floor and block every later sample).

Parameters: ``reference.*`` exactly as the scenario's ``reference`` section.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rov_msgs_py import conversions, stamps, topics
from rov_msgs_py.diagnostics import NodeHealth
from rov_msgs_py.node_health import NodeDiagnostics
from rov_msgs_py.node_io import (
    ReceiverClock,
    contract_publisher,
    contract_subscription,
    stamp_rejection_detail,
)
from rov_msgs_py.node_parameters import (
    build,
    check_unknown_overrides,
    declare_dataclass,
    declare_stamp_checks,
    declare_sync_timeout,
)
from rov_msgs_py.node_runtime import node_main, node_options
from rov_msgs_py.runtime_params import RuntimeParameters
from rov_msgs_py.sample_sync import StampSynchronizer

from rov_control.reference import ReferenceClock, ReferenceParams, reference_at

NODE_NAME = "reference_source"


class ReferenceSourceNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        values = declare_dataclass(self, "reference", ReferenceParams)
        check_unknown_overrides(self, ("reference",))
        self.params: ReferenceParams = build("reference", ReferenceParams.from_dict, values)
        timeout = declare_sync_timeout(
            self,
            "sync_timeout_s",
            "odometry refused as out of order for this long (steady clock) with none accepted "
            "resets the stamp floor [s]",
        )
        future_tol_ns, window_ns = declare_stamp_checks(self)
        self.clock = ReceiverClock(self)
        self.reference_clock = ReferenceClock()
        # Key channel only: stamp order, plausibility against the clock, reset when blocked.
        self.sync = StampSynchronizer(
            key="odometry",
            timeout_ns=stamps.seconds_to_ns(timeout),
            future_tolerance_ns=future_tol_ns,
            max_age_ns=window_ns,
        )
        self._pub = contract_publisher(
            self, conversions.MultiDOFJointTrajectory, topics.ROV_REFERENCE
        )
        self.health = NodeHealth({})
        self.diagnostics = NodeDiagnostics(self, "reference", self.health)
        # No runtime parameters (the reference is a function of time fixed at start-up); this
        # refuses use_sim_time at run time.
        self.runtime = RuntimeParameters(self)
        contract_subscription(self, Odometry, topics.ROV_ODOMETRY, self._on_odometry)
        self.get_logger().info(f"reference_source ready: {self.params}")

    def _on_odometry(self, msg: Odometry) -> None:
        t_ns = conversions.stamp_ns(msg)
        if not conversions.is_finite_message(msg):
            self.get_logger().warning(
                f"odometry stamped {t_ns} ns: non-finite message rejected",
                throttle_duration_sec=1.0,
            )
            self.health.reject("odometry", "non-finite")
            return
        clock_ns = self.clock.stamp_ns()
        result = self.sync.add("odometry", t_ns, None, time.monotonic_ns(), clock_ns)
        if not result.accepted:
            detail = stamp_rejection_detail(self.sync, result.reason, t_ns, clock_ns)
            self.get_logger().warning(
                f"odometry stamp {t_ns} ns rejected ({result.reason}{detail})",
                throttle_duration_sec=1.0,
            )
            self.health.reject("odometry", result.reason)
            return
        self.health.seen("odometry", time.monotonic())
        self.sync.poll(time.monotonic_ns())
        first = self.reference_clock.origin_ns is None
        eta, eta_dot, eta_ddot = reference_at(self.params, self.reference_clock.time_s(t_ns))
        if first:
            self.get_logger().info(f"reference time origin: first odometry stamp {t_ns} ns")
        self._pub.publish(conversions.reference_to_cdr(t_ns, eta, eta_dot, eta_ddot))


def main(args: Sequence[str] | None = None) -> None:
    node_main(ReferenceSourceNode, args, NODE_NAME)


if __name__ == "__main__":
    main()
