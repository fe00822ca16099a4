"""rclpy node `recorder`: raw subscriptions to the graph topics, written to a rosbag2 MCAP bag.

Thin node: it holds parameters and subscriptions and hands the CDR bytes rclpy delivers
(raw=True) to `mcap_io.BagWriter`. Each topic's `offered_qos_profiles` are the QoS profiles its
publishers offer, read from the graph (`get_publishers_info_by_topic`) when its first message
arrives (as `ros2 bag record` does: discovery reports history `unknown`, depth 0), not the
recorder's own subscription QoS. Log time = the node clock when the message is taken (sim time
under use_sim_time, as rosbag2 does); publish time = the publisher's source timestamp.

SIGINT and SIGTERM set a flag; the spin loop then closes the bag (summary, footer, rename,
metadata.yaml) before the process exits, so a terminated recorder always leaves a readable bag.

Parameters (validated at start; a bad value is a ValueError naming it):
  output_dir (string, required)  directory that receives the bag directory
  bag_name (string, '' = rov_<UTC time>)  name of the bag directory
  topics (string[], default all docs/decisions.md, topics topics)  contract names, or
  'name:pkg/msg/Type'
  namespace (string, '')  namespace the contract topics live under ('' = the node's own)
  qos_depth (int, 100, >= 1)  subscription queue depth
  compression (string, 'none' | 'zstd' | 'lz4')  MCAP chunk compression
  flush_period_s (double, 1.0, > 0)  longest time data stays in the writer's buffer
  nice_increment (int, 10, 0..19)  added to every thread's scheduling niceness at start-up

Why the recorder lowers its own priority: it is off the control path, but it is woken by every
message of every topic (16 a sample), and on a machine with few cores its wake-ups compete with
the control chain's. At niceness +10 the kernel's fair scheduler gives a woken control node the
core first; the recorder still gets all the CPU left over (it needs about a tenth of a core at
the paper's rate). What arrives while it waits stays in the publishers' reliable histories (the
contract depth, 10 for the sensor and command topics) and then in its own queues
(``qos_depth``); starved longer than that it would lose messages (the graph tests check every
bag is complete). Every thread is changed, the middleware's receive threads included
(:func:`lower_priority`). 0 keeps the launcher's priority; raising a priority needs privileges
and is not done here.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from . import mcap_io, msgdef, qos, topics
from .diagnostics import NodeHealth
from .node_health import NodeDiagnostics
from .node_parameters import FIXED_REASON
from .node_runtime import close_nodes, exit_process, freeze_startup_heap, node_options
from .runtime_params import RuntimeParameters
from .subscription_pump import SubscriptionPump

# Longest time between two turns of the executor (diagnostics timer, parameter services) while
# the subscription pump is busy with messages.
HOUSEKEEPING_S = 0.05


@dataclass(frozen=True)
class RecorderParams:
    """Validated recorder parameters."""

    output_dir: str
    bag_name: str
    topics: tuple[tuple[str, str, str], ...]  # (full topic name, type, contract name or '')
    qos_depth: int = 100
    compression: str = "none"
    flush_period_s: float = 1.0
    nice_increment: int = 10

    @classmethod
    def from_values(
        cls,
        output_dir: str,
        bag_name: str,
        topic_list: list[str],
        namespace: str,
        qos_depth: int,
        compression: str,
        flush_period_s: float,
        nice_increment: int = 10,
    ) -> RecorderParams:
        if not output_dir:
            raise ValueError("recorder.output_dir = '': must be a non-empty directory path")
        if bag_name and ("/" in bag_name or bag_name in (".", "..")):
            raise ValueError(f"recorder.bag_name = {bag_name!r}: must be a plain directory name")
        if qos_depth < 1:
            raise ValueError(f"recorder.qos_depth = {qos_depth}: must be >= 1")
        if compression not in ("none", "zstd", "lz4"):
            raise ValueError(
                f"recorder.compression = {compression!r}: must be one of none, zstd, lz4"
            )
        if not flush_period_s > 0:
            raise ValueError(f"recorder.flush_period_s = {flush_period_s}: must be > 0")
        if not 0 <= nice_increment <= 19:
            raise ValueError(f"recorder.nice_increment = {nice_increment}: must be in 0..19")
        try:
            ns = topics.validate_namespace(namespace)
        except ValueError as e:
            raise ValueError(f"recorder.{e}") from None
        resolved: list[tuple[str, str, str]] = []
        for entry in topic_list or list(topics.ALL_TOPICS):
            if ":" in entry:
                name, msg_type = entry.split(":", 1)
            else:
                name = entry
                try:
                    msg_type = topics.topic_type(name)
                except KeyError:
                    raise ValueError(
                        f"recorder.topics entry {entry!r}: not a docs/decisions.md, topics topic; "
                        "give it as 'name:pkg/msg/Type'"
                    ) from None
            if not name.startswith("/"):
                raise ValueError(f"recorder.topics entry {entry!r}: topic must be absolute")
            contract = name if name in topics.TOPIC_TYPES else ""
            full = topics.namespaced(name, ns) if contract else name
            resolved.append((full, msg_type, contract))
        if len({t[0] for t in resolved}) != len(resolved):
            raise ValueError("recorder.topics: contains duplicates")
        if not bag_name:
            bag_name = time.strftime("rov_%Y%m%d_%H%M%S", time.gmtime())
        return cls(
            output_dir,
            bag_name,
            tuple(resolved),
            qos_depth,
            compression,
            flush_period_s,
            nice_increment,
        )


def _subscription_qos(contract_topic: str, depth: int) -> qos.QosSpec:
    """Contract reliability, volatile durability (a volatile request matches volatile and
    transient_local offers), and a queue at least as deep as the contract's."""
    spec = qos.TOPIC_QOS.get(contract_topic, qos.QosSpec())
    return qos.QosSpec(reliability=spec.reliability, depth=max(depth, spec.depth))


class RecorderNode(Node):
    """Subscribes raw to the configured topics and writes every message to the bag."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **node_options(**kwargs))

        def desc(text: str, kind: int) -> ParameterDescriptor:
            # Read-only: the bag is opened and the subscriptions made at start-up.
            return ParameterDescriptor(
                description=f"{text}; {FIXED_REASON}", type=kind, read_only=True
            )

        s, sa = ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_STRING_ARRAY
        self.declare_parameter("output_dir", "", desc("directory receiving the bag", s))
        self.declare_parameter("bag_name", "", desc("bag directory name ('' = time)", s))
        self.declare_parameter(
            "topics", list(topics.ALL_TOPICS), desc("topics ('name' or 'name:pkg/msg/T')", sa)
        )
        self.declare_parameter("namespace", "", desc("namespace of the contract topics", s))
        self.declare_parameter(
            "qos_depth", 100, desc("subscription depth, >= 1", ParameterType.PARAMETER_INTEGER)
        )
        self.declare_parameter("compression", "none", desc("none | zstd | lz4", s))
        self.declare_parameter(
            "flush_period_s", 1.0, desc("max buffering time, > 0", ParameterType.PARAMETER_DOUBLE)
        )
        self.declare_parameter(
            "nice_increment",
            10,
            desc(
                "niceness added at start-up, 0..19 (yield the CPU to the control chain)",
                ParameterType.PARAMETER_INTEGER,
            ),
        )
        p = self.get_parameters(
            [
                "output_dir",
                "bag_name",
                "topics",
                "namespace",
                "qos_depth",
                "compression",
                "flush_period_s",
                "nice_increment",
            ]
        )
        v = [x.value for x in p]
        if not v[3] and self.get_namespace() != "/":
            # Started inside a namespace (ros2 launch's push-ros-namespace, `-r __ns:=`) without
            # the parameter: record that namespace's contract topics.
            v[3] = self.get_namespace()
        self.params = RecorderParams.from_values(
            v[0], v[1], list(v[2]), v[3], int(v[4]), v[5], float(v[6]), int(v[7])
        )
        bag_dir = Path(self.params.output_dir) / self.params.bag_name
        self.writer = mcap_io.BagWriter(
            bag_dir,
            compression=self.params.compression,
            flush_period_s=self.params.flush_period_s,
        )
        self._lock = threading.Lock()
        self._subs = []
        # A topic's channel is registered with its first message, when its publishers are known
        # (their offered QoS goes into the bag, as `ros2 bag record` does); topics that never
        # delivered one are registered at close with the publishers seen then.
        self._unregistered: dict[str, str] = {}
        for topic, msg_type, contract in self.params.topics:
            spec = _subscription_qos(contract, self.params.qos_depth)
            self._unregistered[topic] = msg_type
            msgdef.full_definition(msg_type)  # a missing .msg fails here, at start
            self._subs.append(
                self.create_subscription(
                    mcap_io.message_class(msg_type),
                    topic,
                    self._callback(topic),
                    qos.to_rclpy(spec),
                    raw=True,
                    # No default QoS event handlers: each is one more waitable per wake-up.
                    event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
                )
            )
        self.health = NodeHealth({})
        self.diagnostics = NodeDiagnostics(self, "bag recorder", self.health, self._refresh_health)
        self.runtime = RuntimeParameters(self)  # no runtime parameters; refuses use_sim_time
        self.get_logger().info(f"recording {len(self._subs)} topics to {bag_dir}")

    def _refresh_health(self, now_s: float) -> None:
        self.health.values.update(
            {
                "bag": str(self.writer.bag_dir),
                "topics": len(self._subs),
                "messages written": self.writer.message_count,
            }
        )

    def offered_qos(self, topic: str) -> list[qos.QosSpec]:
        """The QoS profiles the live publishers of ``topic`` offer (from the ROS graph)."""
        return [qos.from_rclpy(p.qos_profile) for p in self.get_publishers_info_by_topic(topic)]

    def _register(self, topic: str) -> None:
        msg_type = self._unregistered.pop(topic)
        self.writer.add_topic(topic, msg_type, self.offered_qos(topic))

    def _callback(self, topic: str):
        def cb(data: bytes, info: dict[str, Any]) -> None:
            log_ns = self.get_clock().now().nanoseconds
            pub_ns = int(info["source_timestamp"]) if info else log_ns
            with self._lock:
                if not self.writer._closed:
                    if topic in self._unregistered:
                        self._register(topic)
                    self.writer.write_raw(topic, data, max(log_ns, 0), pub_ns)

        return cb

    def close(self) -> None:
        """Close the bag (idempotent)."""
        with self._lock:
            if not self.writer._closed:
                for topic in list(self._unregistered):
                    self._register(topic)
            n = self.writer.message_count
            self.writer.close()
        self.get_logger().info(f"closed bag {self.writer.bag_dir} with {n} messages")


def lower_priority(increment: int) -> None:
    """Add ``increment`` to the niceness of every thread of this process.

    On Linux niceness belongs to a thread, and ``os.nice`` changes only the caller's: the
    middleware's threads (Fast DDS's shared-memory and UDP receive threads, which are woken by
    every message first) were created by ``rclpy.init`` and would keep the launcher's priority.
    Threads created later inherit their creator's niceness.
    """
    if increment <= 0:
        return
    tasks = Path("/proc/self/task")
    if not tasks.is_dir():  # not Linux: the process-wide call is all there is
        os.nice(increment)
        return
    target = min(os.getpriority(os.PRIO_PROCESS, 0) + increment, 19)
    # A thread may start while the list is walked, from a thread not yet changed: walk again
    # until a walk changes nothing. Only ever lowered: a thread already nicer keeps its value.
    for _ in range(10):
        changed = 0
        for task in tasks.iterdir():
            try:
                tid = int(task.name)
                if os.getpriority(os.PRIO_PROCESS, tid) < target:
                    os.setpriority(os.PRIO_PROCESS, tid, target)
                    changed += 1
            except ProcessLookupError:  # the thread ended between the listing and the call
                pass
        if not changed:
            return


def main(args: list[str] | None = None) -> NoReturn:
    """Console entry point: record until SIGINT/SIGTERM, close the bag cleanly, then end the
    process without the interpreter's finalization (``node_runtime.exit_process``: its last
    garbage collection took seconds on a loaded machine, and the launcher's repeated SIGINT then
    met the default handler the finalization restores: exit -2 after a clean close). The bag is
    closed (summary, footer, metadata.yaml) before that."""
    exit_process(record(args))


def record(args: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM, then close the bag cleanly; the exit status (2: a bad
    parameter)."""
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = RecorderNode()
        # The process's priority, not the node's: set here so a test that builds the node in its
        # own process keeps its priority.
        lower_priority(node.params.nice_increment)
        # One executor for the node's lifetime: rclpy.spin_once(node) adds and removes the node on
        # the global executor at every call, rebuilding its wait set per message (that was most
        # of the recorder's CPU). The 50 ms timeout only bounds the reaction to a stop signal.
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # Messages come through the subscription pump (one reused wait set of the subscriptions
        # only: the executor's per-wake-up rebuild over every entity was most of the recorder's
        # CPU); the executor runs the timers and parameter services in between, at least every
        # HOUSEKEEPING_S, and every time the pump waited in vain.
        pump = SubscriptionPump(node)
        # The start-up heap out of the collector's full collections (node_runtime).
        freeze_startup_heap()
        housekeeping_at = time.monotonic()
        while not stop.is_set() and rclpy.ok():
            n = pump.pump(timeout_s=0.05)
            now = time.monotonic()
            if n == 0 or now >= housekeeping_at:
                executor.spin_once(timeout_sec=0.0)
                housekeeping_at = now + HOUSEKEEPING_S
        # Drain what already arrived before closing.
        for _ in range(20):
            if pump.pump(timeout_s=0.0) == 0:
                break
        for _ in range(20):
            executor.spin_once(timeout_sec=0.0)
        return 0
    except ValueError as e:
        print(f"recorder: {e}", file=sys.stderr)
        return 2
    finally:
        close_nodes([] if node is None else [node])


if __name__ == "__main__":
    main()
