"""reference_source node: /rov/odometry stamps in, /rov/reference out (docs/decisions.md, topics,
5).

Thin node: it publishes ``rov_control.reference.reference_at`` for the stamp of every odometry
sample, so that the nominal controller can pair reference and measurement by identical stamp.
The reference depends on time only; the odometry content is not used, but a non-finite odometry
message is rejected before its stamp is looked at (a NaN sample with a bogus future stamp must
not move the stamp floor and block every later sample).

Parameters: ``reference.*`` exactly as the scenario's ``reference`` section.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rov_msgs_py import conversions, qos, stamps, topics
from rov_msgs_py.node_io import lean_publisher, lean_subscription
from rov_msgs_py.node_parameters import build, check_unknown_overrides, declare_dataclass
from rov_msgs_py.node_runtime import node_options, run_node
from rov_msgs_py.sample_sync import sample_time_s

from rov_control.reference import ReferenceParams, reference_at

NODE_NAME = "reference_source"


class ReferenceSourceNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        values = declare_dataclass(self, "reference", ReferenceParams)
        check_unknown_overrides(self, ("reference",))
        self.params: ReferenceParams = build("reference", ReferenceParams.from_dict, values)
        self._last_stamp_ns: int | None = None
        self._pub = lean_publisher(
            self,
            conversions.MultiDOFJointTrajectory,
            topics.ROV_REFERENCE,
            qos.to_rclpy(qos.qos_for(topics.ROV_REFERENCE)),
        )
        lean_subscription(
            self,
            Odometry,
            topics.ROV_ODOMETRY,
            self._on_odometry,
            qos.to_rclpy(qos.qos_for(topics.ROV_ODOMETRY)),
        )
        self.get_logger().info(f"reference_source ready: {self.params}")

    def _on_odometry(self, msg: Odometry) -> None:
        t_ns = conversions.stamp_ns(msg)
        if not conversions.is_finite_message(msg):
            self.get_logger().warning(
                f"odometry stamped {t_ns} ns: non-finite message rejected",
                throttle_duration_sec=1.0,
            )
            return
        if not stamps.check_stamp_order(self._last_stamp_ns, t_ns):
            self.get_logger().warning(
                f"odometry stamp {t_ns} ns not after {self._last_stamp_ns} ns: rejected",
                throttle_duration_sec=1.0,
            )
            return
        self._last_stamp_ns = t_ns
        eta, eta_dot, eta_ddot = reference_at(self.params, sample_time_s(t_ns))
        self._pub.publish(conversions.reference_to_msg(t_ns, eta, eta_dot, eta_ddot))


def main(args: Sequence[str] | None = None) -> None:
    sys.exit(run_node(ReferenceSourceNode, args, NODE_NAME))


if __name__ == "__main__":
    main()
