"""rclpy node ``live_view``: serves the graph's topics over the Foxglove WebSocket protocol with
the official Foxglove SDK (``foxglove-sdk``), for Foxglove's live view (docs/ros_tools.md).

``ros2 run rov_bringup live_view --ros-args -p port:=8765`` or ``run_scenario.py ... --live-view``.
Thin node: the channels and their schemas come from ``rov_bringup.live_view``; here the SDK's
server is started, one channel per topic advertised at once (a client lists every topic of the
graph, with its ``ros2msg`` schema), and each ROS message is handed to its channel as the raw CDR
bytes rclpy received (``raw=True``: no decoding, no re-encoding; the same bytes the recorder writes
to the bag).

A ROS subscription exists only while a client is subscribed to its channel (``has_sinks``, looked
at every ``SYNC_PERIOD_S`` on the executor's thread): with no client connected the live view adds
no load to the graph, and a client that watches three plots makes the node receive three topics.
The publishers' histories are never held up by it: every subscription is volatile and keeps only
the latest ``qos_depth`` messages.

Parameters (validated at start; a bad value: one line naming it, exit status 2):
  host (string, '127.0.0.1')  address to bind; another address exposes the graph's data to that
                              network (the protocol has no authentication)
  port (int, 8765, 0..65535)  TCP port; 0 = any free port (logged, and written to port_file)
  topics (string[], all graph topics, /diagnostics and /rosout)  contract names or
                              'name:pkg/msg/Type'
  namespace (string, '')      namespace of the contract topics ('' = the node's own)
  qos_depth (int, 10, >= 1)   subscription queue depth
  port_file (string, '')      file that receives the bound port (for scripts and tests)
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rov_msgs_py import mcap_io, qos
from rov_msgs_py.node_parameters import check_int_at_least, check_string, declare_value
from rov_msgs_py.node_runtime import node_options, run_node

from rov_bringup import live_view

NODE_NAME = "live_view"
SYNC_PERIOD_S = 0.2


def _topics(value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(t, str) and t for t in value):
        raise ValueError("must be a list of topic names ('/name' or '/name:pkg/msg/Type')")
    return list(value)


class LiveViewNode(Node):
    """The Foxglove WebSocket server of the graph."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        host = declare_value(
            self, "host", live_view.DEFAULT_HOST, "address to bind", live_view.check_host
        )
        port = declare_value(
            self, "port", live_view.DEFAULT_PORT, "TCP port, 0 = any free", live_view.check_port
        )
        entries = declare_value(
            self, "topics", live_view.default_topics(), "topics to serve", _topics
        )
        namespace = declare_value(
            self, "namespace", "", "namespace of the contract topics", check_string
        )
        self.qos_depth = declare_value(
            self, "qos_depth", 10, "subscription queue depth", check_int_at_least(1)
        )
        port_file = declare_value(self, "port_file", "", "file for the bound port", check_string)
        if not namespace and self.get_namespace() != "/":
            namespace = self.get_namespace()  # inside a namespace: serve that graph
        self.specs = live_view.channel_specs(entries, namespace)
        import foxglove  # the SDK's native module: imported once the parameters are valid

        self._foxglove = foxglove
        try:
            self.server = foxglove.start_server(name="rov graph", host=host, port=port)
        except (RuntimeError, OSError) as exc:  # a port in use: a user error, one line
            raise ValueError(f"port = {port}: cannot serve on {host}:{port}: {exc}") from None
        self.port = int(self.server.port)
        self.channels = {
            s.topic: foxglove.Channel(
                s.topic,
                message_encoding="cdr",
                schema=foxglove.Schema(
                    name=s.msg_type, encoding="ros2msg", data=s.schema.encode("utf-8")
                ),
            )
            for s in self.specs
        }
        self._spec_of = {s.topic: s for s in self.specs}
        self._subs: dict[str, Any] = {}
        self._lock = threading.Lock()
        self.relayed = 0
        if port_file:
            tmp = Path(port_file).with_suffix(".tmp")
            tmp.write_text(f"{self.port}\n", encoding="ascii")
            tmp.replace(port_file)
        self.create_timer(SYNC_PERIOD_S, self._sync_subscriptions)
        self.get_logger().info(
            f"Foxglove live view on ws://{host}:{self.port} ({len(self.channels)} channels)"
        )

    def _qos(self, spec: live_view.ChannelSpec) -> QoSProfile:
        """The contract's reliability, volatile, the latest ``qos_depth`` messages."""
        contract = qos.TOPIC_QOS.get(spec.contract)
        reliable = contract is None or contract.reliability == "reliable"
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.qos_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.VOLATILE,
        )

    def _sync_subscriptions(self) -> None:
        """Subscribe to the topics a client watches, drop the others."""
        for topic, channel in self.channels.items():
            wanted = channel.has_sinks()
            if wanted and topic not in self._subs:
                spec = self._spec_of[topic]
                self._subs[topic] = self.create_subscription(
                    mcap_io.message_class(spec.msg_type),
                    topic,
                    self._relay(channel),
                    self._qos(spec),
                    raw=True,
                    event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
                )
            elif not wanted and topic in self._subs:
                self.destroy_subscription(self._subs.pop(topic))

    def _relay(self, channel: Any) -> Any:
        clock = self.get_clock()

        def cb(data: bytes) -> None:
            # Log time: this node's clock (sim time under use_sim_time), as the recorder's.
            channel.log(bytes(data), log_time=clock.now().nanoseconds)
            self.relayed += 1

        return cb

    def close(self) -> None:
        self.server.stop()


def main(args: Sequence[str] | None = None) -> None:
    sys.exit(run_node(LiveViewNode, args, NODE_NAME))


if __name__ == "__main__":
    main()
