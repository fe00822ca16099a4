"""rov_msgs_py.subscription_pump: every message delivered once, in order, with its info."""

from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rov_msgs_py.subscription_pump import SubscriptionPump  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402

N = 60


def test_pump_delivers_raw_with_info_and_plain_messages_in_order() -> None:
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("pump_probe", context=context)
        raw_seen: list[tuple[float, int]] = []
        plain_seen: list[str] = []
        node.create_subscription(
            Float64,
            "pump_raw",
            lambda data, info: raw_seen.append(
                (deserialize_message(data, Float64).data, int(info["source_timestamp"]))
            ),
            100,
            raw=True,
        )
        node.create_subscription(String, "pump_plain", lambda m: plain_seen.append(m.data), 100)
        pub_raw = node.create_publisher(Float64, "pump_raw", 100)
        pub_plain = node.create_publisher(String, "pump_plain", 100)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pump = SubscriptionPump(node)
        deadline = time.monotonic() + 10.0
        while (pub_raw.get_subscription_count() < 1 or pub_plain.get_subscription_count() < 1) and (
            time.monotonic() < deadline
        ):
            executor.spin_once(timeout_sec=0.05)
        # A burst: all of it is queued before the pump runs, so one wake-up takes many.
        for k in range(N):
            pub_raw.publish(Float64(data=float(k)))
            pub_plain.publish(String(data=f"m{k}"))
        wakes = 0
        while (len(raw_seen) < N or len(plain_seen) < N) and time.monotonic() < deadline:
            if pump.pump(timeout_s=0.1) > 0:
                wakes += 1
        assert pump.pump(timeout_s=0.05) == 0  # nothing left, nothing delivered twice
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert [v for v, _ in raw_seen] == [float(k) for k in range(N)]
    assert plain_seen == [f"m{k}" for k in range(N)]
    stamps = [s for _, s in raw_seen]
    assert all(s > 0 for s in stamps) and stamps == sorted(stamps)  # the writer's publish times
    assert pump.taken == 2 * N
    assert wakes < N  # bursts are taken whole, not one message per wait
