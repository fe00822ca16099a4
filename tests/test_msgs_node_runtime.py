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


class _AlwaysOk:
    def ok(self) -> bool:
        return True


class _ScriptedExecutor:
    """A stand-in executor whose ``spin_once`` runs the next step of ``script`` (callables that
    raise, or None for an idle step); the future completes when the script ends."""

    def __init__(self, script: list[Any], future: Any) -> None:
        self.context = _AlwaysOk()
        self.script = list(script)
        self.future = future
        self.steps = 0

    def spin_once(self, timeout_sec: float | None = None) -> None:
        self.steps += 1
        if not self.script:
            self.future.set_result(True)
            return
        step = self.script.pop(0)
        if step is not None:
            step()

    def wake(self) -> None:
        pass


def _executor_error() -> None:
    raise RuntimeError("Unable to convert call argument '0' to Python object")


def _project_callback_error() -> None:
    """A callback of the project's own code (a module named ``rov_*``) that raises."""
    scope: dict[str, Any] = {"__name__": "rov_control.fake_node"}
    exec("def on_message():\n    raise RuntimeError('a bug in our callback')\n", scope)
    scope["on_message"]()


def test_an_executor_error_is_logged_and_the_spin_goes_on(capsys: pytest.CaptureFixture) -> None:
    from rclpy.task import Future

    future = Future()
    executor = _ScriptedExecutor([None, _executor_error, None, _executor_error], future)
    node_runtime.spin_until_done(executor, future, name="probe")
    assert future.done()
    assert executor.steps == 5
    err = capsys.readouterr().err
    assert err.count("[probe] WARNING: the executor raised RuntimeError") == 2
    assert "2 of 5 allowed in 10 s" in err
    assert "Unable to convert call argument" in err


def test_an_error_of_our_own_callback_is_never_swallowed() -> None:
    from rclpy.task import Future

    future = Future()
    executor = _ScriptedExecutor([None, _project_callback_error], future)
    with pytest.raises(RuntimeError, match="a bug in our callback"):
        node_runtime.spin_until_done(executor, future, name="probe")
    assert executor.steps == 2


def test_an_executor_that_keeps_failing_ends_the_node(capsys: pytest.CaptureFixture) -> None:
    from rclpy.task import Future

    future = Future()
    executor = _ScriptedExecutor([_executor_error] * 10, future)
    with pytest.raises(RuntimeError, match="Unable to convert"):
        node_runtime.spin_until_done(executor, future, name="probe")
    # Five survived, the sixth within 10 s ends the spin.
    assert executor.steps == 6
    assert capsys.readouterr().err.count("WARNING: the executor raised") == 5


def test_freeze_startup_heap_takes_the_live_objects_out_of_full_collections() -> None:
    import gc

    before = gc.get_freeze_count()
    kept = [[i] for i in range(1000)]  # live container objects the collector tracks
    try:
        node_runtime.freeze_startup_heap()
        assert gc.get_freeze_count() >= before + len(kept)
        # Objects made afterwards are collected as before.
        cycle: list[Any] = []
        cycle.append(cycle)
        del cycle
        assert gc.collect() >= 1
    finally:
        gc.unfreeze()
