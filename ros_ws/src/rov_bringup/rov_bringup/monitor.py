"""The launcher's own rclpy node: graph discovery checks, /clock progress, /sim/status."""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from rov_msgs_py import topics

from rov_bringup.ros_environment import venv_prefix
from rov_bringup.stamp_faults import StampChecker, StampFault


@dataclass
class MonitorState:
    clock_ns: int = -1
    # The simulator's final /sim/status (``final: true``, or no ``final`` key: bags and
    # simulators from before the running status); ``live`` the latest running one.
    status: dict[str, Any] | None = None
    clock_count: int = 0
    last_clock_wall: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    live: dict[str, Any] | None = None


class GraphMonitor:
    """An rclpy node inside the launcher: graph discovery checks, /clock progress, /sim/status.

    Runs its own context (domain of the graph) and a spinning thread, so the launcher's main loop
    stays a plain polling loop.
    """

    def __init__(self, domain_id: int, name: str = "graph_launcher", namespace: str = "") -> None:
        # Topics are named by their contract names here and watched under the graph's namespace.
        self._ns = topics.validate_namespace(namespace)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.setdefault("AMENT_PREFIX_PATH", venv_prefix())
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain_id))
        # No parameter services: six services are twelve more entities the monitor's executor
        # walks on every wake-up, and it must keep up with every watched topic (the liveness
        # watchdog judges by the arrival times it records).
        self.node = rclpy.create_node(
            name,
            context=self.context,
            namespace=self._ns or None,
            start_parameter_services=False,
        )
        self.state = MonitorState()
        self._lock = threading.Lock()
        self.node.create_subscription(
            Clock,
            self._full(topics.CLOCK),
            self._on_clock,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        self.node.create_subscription(String, self._full(topics.SIM_STATUS), self._on_status, 10)
        self._arrivals: dict[str, list[float]] = {}
        self.stamps = StampChecker()
        self._stamp_faults: list[StampFault] = []
        self._writer_counts: dict[str, tuple[int, float]] = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _full(self, topic: str) -> str:
        return topics.namespaced(topic, self._ns)

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutdown races end the thread quietly
                if self._stop.is_set() or not self.context.ok():
                    return
                raise

    def _on_clock(self, msg: Any) -> None:
        with self._lock:
            self.state.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
            self.state.clock_count += 1
            self.state.last_clock_wall = time.monotonic()

    def _on_status(self, msg: Any) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            return
        if not isinstance(status, dict):
            return
        with self._lock:
            if status.get("final", True):
                self.state.status = status
            else:
                self.state.live = status

    def watch(self, topic_names: Iterable[str], stamp_topics: Iterable[str] = ()) -> None:
        """Count arrivals (and the wall time of the last) on each topic, raw (no decoding),
        with the contract QoS: the launcher's liveness watchdog (docs/running.md). The header
        stamps of ``stamp_topics`` are checked against each message's DDS source timestamp and
        the previous stamp (rov_bringup.stamp_faults; realtime only: in lockstep stamps are sim
        time and the simulator's resends repeat them)."""
        from rov_msgs_py import mcap_io, qos
        from rov_msgs_py.cdr_views import header_stamp_ns

        checked = set(stamp_topics)
        for topic in topic_names:
            if topic in self._arrivals:
                continue
            self._arrivals[topic] = [0, 0.0, 0.0]

            def arrived(topic: str) -> float:
                entry = self._arrivals[topic]
                entry[0] += 1
                entry[1] = time.monotonic()
                if entry[0] == 1:
                    entry[2] = entry[1]
                return entry[1]

            def on_msg(_raw: Any, topic: str = topic) -> None:
                with self._lock:
                    arrived(topic)

            def on_stamped(raw: Any, info: Any, topic: str = topic) -> None:
                stamp = header_stamp_ns(raw) if isinstance(raw, bytes) else None
                source = info.get("source_timestamp") if isinstance(info, dict) else None
                writers = self._writers(topic)
                with self._lock:
                    now = arrived(topic)
                    if stamp is not None:
                        fault = self.stamps.check(topic, stamp, source, now, writers)
                        if fault is not None:
                            self._stamp_faults.append(fault)

            self.node.create_subscription(
                mcap_io.message_class(topics.topic_type(topic)),
                self._full(topic),
                on_stamped if topic in checked else on_msg,
                qos.to_rclpy(qos.qos_for(topic)),
                raw=True,
            )

    def _writers(self, topic: str) -> int:
        """Publishers of ``topic`` in the graph (re-read at most every 0.5 s: a graph query per
        message is not needed to tell one writer from several)."""
        now = time.monotonic()
        cached = self._writer_counts.get(topic)
        if cached is None or now - cached[1] > 0.5:
            cached = (self.node.count_publishers(self._full(topic)), now)
            self._writer_counts[topic] = cached
        return cached[0]

    def take_stamp_faults(self) -> list[StampFault]:
        """Stamp-fault episodes begun since the last call (rov_bringup.stamp_faults)."""
        with self._lock:
            out, self._stamp_faults = self._stamp_faults, []
        return out

    def faulty_stamp_topics(self) -> set[str]:
        """Checked topics with a stamp fault in the last second: their consumers are starved,
        not silent by their own fault."""
        with self._lock:
            return self.stamps.faulty(time.monotonic())

    def arrivals(self) -> dict[str, tuple[int, float]]:
        """topic -> (messages received, monotonic time of the last one; 0.0 before any)."""
        with self._lock:
            return {t: (int(c), float(w)) for t, (c, w, _f) in self._arrivals.items()}

    def first_arrival(self, topic: str) -> float | None:
        """Monotonic time of the first message on a watched topic (None before any)."""
        with self._lock:
            entry = self._arrivals.get(topic)
            return None if entry is None or entry[0] == 0 else float(entry[2])

    def realtime_elapsed_s(self) -> float:
        """Realtime runs: wall seconds since the simulator's sample 0 (its first
        /sim/ground_truth), -1 before it; the time base of fault hooks and of the data."""
        first = self.first_arrival(topics.SIM_GROUND_TRUTH)
        return -1.0 if first is None else time.monotonic() - first

    def counts(self, topic: str) -> tuple[int, int]:
        """(publishers, subscribers) of ``topic`` known to this participant."""
        full = self._full(topic)
        return self.node.count_publishers(full), self.node.count_subscribers(full)

    def node_names(self) -> set[str]:
        return set(self.node.get_node_names())

    def wait_for(
        self,
        publishers: Mapping[str, int],
        subscribers: Mapping[str, int],
        timeout_s: float,
        alive: Any = None,
    ) -> tuple[bool, str]:
        """Wait until each topic has at least the given publisher / subscriber counts.

        ``alive`` (callable -> list of dead node names) aborts early when a node died. Returns
        (ok, description of what is still missing).
        """
        t_end = time.monotonic() + timeout_s
        missing = ""
        while time.monotonic() < t_end:
            if alive is not None:
                dead = alive()
                if dead:
                    return False, f"node(s) exited during start-up: {', '.join(dead)}"
            lacking = []
            for topic, n in publishers.items():
                have = self.node.count_publishers(self._full(topic))
                if have < n:
                    lacking.append(f"{topic} publishers {have}/{n}")
            for topic, n in subscribers.items():
                have = self.node.count_subscribers(self._full(topic))
                if have < n:
                    lacking.append(f"{topic} subscribers {have}/{n}")
            if not lacking:
                return True, ""
            missing = "; ".join(lacking)
            time.sleep(0.05)
        return False, missing

    def finished(self) -> bool:
        """The simulator has published its end-of-run status. A status without ``final`` is the
        end-of-run one (the simulator published no other before); a periodic status must say
        ``final: false``, or the liveness watchdog would stop at the first one."""
        with self._lock:
            status = self.state.status
        return bool(status) and bool(status.get("final", True))

    def snapshot(self) -> MonitorState:
        with self._lock:
            return MonitorState(
                self.state.clock_ns,
                dict(self.state.status) if self.state.status else None,
                self.state.clock_count,
                self.state.last_clock_wall,
                live=dict(self.state.live) if self.state.live else None,
            )

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self._rclpy.shutdown(context=self.context)
