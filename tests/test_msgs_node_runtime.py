"""rov_msgs_py.node_runtime: a node that ends by itself (``done_future``) spins in bounded memory.

Issue 8, item 7: the realtime simulator's RSS grew ~19 KB/s. The cause was rclpy 7.1's
``Executor.spin_until_future_complete``, which adds one ``lambda: executor.wake()`` to the
future's done callbacks on every wake-up (kept until the future completes). ``run_node`` spins
with :func:`rov_msgs_py.node_runtime.spin_until_done` instead; these tests fail on the old loop.
"""

from __future__ import annotations

import tracemalloc
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

from rov_msgs_py import node_runtime  # noqa: E402

WAKE_UPS = 3000
WARM_UP = 500


class _TickNode:
    """A node with a fast timer that completes its done_future after WAKE_UPS callbacks and
    records, per callback, the future's pending done callbacks and the traced heap size."""

    def __init__(self, **kwargs: Any) -> None:
        from rclpy.node import Node
        from rclpy.task import Future

        self.node = Node("runtime_probe", **node_runtime.node_options(**kwargs))
        self.done_future = Future()
        self.exit_code = 0
        self.ticks = 0
        self.pending: list[int] = []
        self.traced: list[int] = []
        self.node.create_timer(0.0005, self._on_timer)

    def _on_timer(self) -> None:
        self.ticks += 1
        self.pending.append(len(self.done_future._callbacks))
        if self.ticks == WARM_UP or self.ticks == WAKE_UPS:
            self.traced.append(tracemalloc.get_traced_memory()[0])
        if self.ticks >= WAKE_UPS and not self.done_future.done():
            self.done_future.set_result(True)

    # run_node's node interface
    def destroy_node(self) -> None:
        self.node.destroy_node()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.node, name)


def test_spin_until_done_keeps_one_wake_callback_and_bounded_heap() -> None:
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        probe = _TickNode(context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe.node)
        tracemalloc.start()
        try:
            node_runtime.spin_until_done(executor, probe.done_future)
        finally:
            tracemalloc.stop()
        executor.shutdown()
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert probe.done_future.done()
    assert probe.ticks == WAKE_UPS
    # One wake-up callback for the whole spin (rclpy's loop: one more per wake-up, ~3000 here).
    assert max(probe.pending) <= 1, max(probe.pending)
    # Net traced growth between wake-up WARM_UP and WAKE_UPS: well under one closure per
    # wake-up (a lambda + its cell is ~200 B; the old loop grew by that per wake-up).
    growth_per_wake = (probe.traced[1] - probe.traced[0]) / (WAKE_UPS - WARM_UP)
    assert growth_per_wake < 20.0, growth_per_wake


def test_run_node_ends_on_done_future_with_its_exit_code() -> None:
    made: list[_TickNode] = []

    def factory() -> _TickNode:
        probe = _TickNode()
        probe.exit_code = 3
        made.append(probe)
        return probe

    assert node_runtime.run_node(factory, args=[], name="runtime_probe") == 3
    assert made[0].ticks == WAKE_UPS
    assert max(made[0].pending) <= 1
