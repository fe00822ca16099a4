"""The graph's nodes composed into one process on one executor (``--compose``).

    python -m rov_bringup.composition --node sensors=PARAMS.yaml ... --node simulator=PARAMS.yaml
        [--executor events|single (default $ROV_EXECUTOR or events)] [--cpu-report FILE.json]

The same node classes as the one-process-per-node graph, each a separate rclpy node with its own
name, its own params file (``cli_args``, so a ``/**`` file reaches only its node) and its own
topics; only the process and the executor are shared. Messages still go through the middleware
(rclpy has no intra-process path), so the topics, their QoS and what the recorder sees are those
of the per-process graph.

Why compose: the per-sample cost of a trivial node is the executor's Python per wake-up and the
process hops, not the math (docs/nodes.md, "Where the time goes"). One EventsExecutor for all
nodes removes five processes' idle wake-ups and the SingleThreadedExecutor's wait-set rebuilds.

The recorder is NOT composed: it must outlive the other nodes (it is stopped last, so it keeps
what they publish until their end), it owns the bag and its own SIGINT/SIGTERM handling, and its
disk writes should not stall the control loop on the shared thread. It stays its own process.

The process ends by itself when the simulator completes its ``done_future`` (the end of the
scenario) with the simulator's exit code, and on SIGINT / SIGTERM with 0. Per-node CPU: every
callback of a node is timed on the thread's CPU clock; ``--cpu-report`` writes node -> seconds
(the remainder of the process's CPU is the executor and the middleware, ``executor``).
The sim-time nodes share one ``/clock`` subscription (:func:`share_sim_clock`).
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from rov_msgs_py import node_runtime, topics
from rov_msgs_py.node_parameters import EXIT_CONFIG_ERROR
from rov_msgs_py.shutdown_watchdog import Heartbeat, ShutdownWatchdog

from rov_bringup import cli

# node name -> (module, class) of the composable nodes, in the graph's start order (the simulator
# last: it waits for the graph before sample 0 either way).
COMPOSABLE: dict[str, tuple[str, str]] = {
    "sensors": ("rov_sim.sensors_node", "SensorsNode"),
    "reference_source": ("rov_control.reference_source_node", "ReferenceSourceNode"),
    "disturbance_observer": ("rov_control.disturbance_observer_node", "DisturbanceObserverNode"),
    "nominal_controller": ("rov_control.nominal_controller_node", "NominalControllerNode"),
    "cbf_safety_filter": ("rov_control.cbf_safety_filter_node", "CbfSafetyFilterNode"),
    "simulator": ("rov_sim.simulator_node", "SimulatorNode"),
}
MODULE = "rov_bringup.composition"
# The launcher's name for the composed process (its log, its CPU and its exit code).
PROCESS_NAME = "composed"


class CallbackClock:
    """CPU seconds spent in each node's callbacks (``time.thread_time``: the one spinning thread),
    by wrapping every subscription and timer callback of the node once, before it is spun."""

    def __init__(self, drop_message_info: bool = False) -> None:
        self.cpu_s: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        # rclpy 7.1.5's EventsExecutor cannot call a (msg, MessageInfo) callback (SystemError,
        # docs/executors.md): on it such a callback is called with info = None.
        self.drop_message_info = drop_message_info
        self.info_dropped: list[str] = []

    def _wrap(self, name: str, fn: Callable[..., Any], two_args: bool) -> Callable[..., Any]:
        clock = time.thread_time
        cpu, calls = self.cpu_s, self.calls

        # Two shapes because rclpy picks a subscription's callback type from its signature.
        if two_args and self.drop_message_info:

            def without_info(msg: Any) -> Any:
                t0 = clock()
                try:
                    return fn(msg, None)
                finally:
                    cpu[name] += clock() - t0
                    calls[name] += 1

            return without_info
        if two_args:

            def wrapped2(msg: Any, info: Any) -> Any:
                t0 = clock()
                try:
                    return fn(msg, info)
                finally:
                    cpu[name] += clock() - t0
                    calls[name] += 1

            return wrapped2

        def wrapped(*args: Any) -> Any:
            t0 = clock()
            try:
                return fn(*args)
            finally:
                cpu[name] += clock() - t0
                calls[name] += 1

        return wrapped

    def instrument(self, name: str, node: Any) -> None:
        from rclpy.subscription import Subscription

        self.cpu_s.setdefault(name, 0.0)
        self.calls.setdefault(name, 0)
        for sub in node.subscriptions:
            two = sub._callback_type == Subscription.CallbackType.WithMessageInfo
            if two and self.drop_message_info:
                self.info_dropped.append(f"{name}: {sub.topic_name}")
            sub.callback = self._wrap(name, sub.callback, two)
        for timer in node.timers:
            timer.callback = self._wrap(name, timer.callback, False)


def share_sim_clock(nodes: Sequence[Any]) -> int:
    """One ``/clock`` subscription for all sim-time nodes of the process instead of one each.

    Every rclpy node on ``use_sim_time`` has its own TimeSource subscribed to ``/clock``: five
    deliveries and five Python callbacks per sample here, all setting the same time. The first
    sim-time node's TimeSource drives the others' clocks (``attach_clock``) and theirs drop
    their subscription (``detach_node``; rclpy 7.1's ``Node._time_source``). Their clocks stay
    ROS clocks on sim time, so their sim-time timers and stamps behave as before; ``/clock``
    itself is published and recorded unchanged. Returns the number of subscriptions removed.
    """
    sim = [n for n in nodes if n.get_parameter("use_sim_time").value]
    if len(sim) < 2:
        return 0
    shared = sim[0]._time_source
    for node in sim[1:]:
        node._time_source.detach_node()
        shared.attach_clock(node.get_clock())
    return len(sim) - 1


def _parse_nodes(specs: Sequence[str]) -> list[tuple[str, Path]]:
    out: list[tuple[str, Path]] = []
    for spec in specs:
        name, sep, path = spec.partition("=")
        if not sep or name not in COMPOSABLE:
            raise ValueError(
                f"--node {spec!r}: must be NAME=PARAMS_FILE with NAME one of {list(COMPOSABLE)}"
            )
        if name in {n for n, _ in out}:
            raise ValueError(f"--node {name}: given twice")
        out.append((name, Path(path)))
    if not out:
        raise ValueError("--node: at least one node is required")
    return out


def run_composed(
    nodes: Sequence[tuple[str, Path]],
    executor_kind: str = "events",
    cpu_report: Path | None = None,
    namespace: str = "",
    restore_signals: bool = True,
) -> int:
    """Build the nodes on one context and one executor, spin until the simulator is done (or a
    stop signal); return the exit code (the simulator's, 2 on a configuration error).
    ``restore_signals`` as for ``node_runtime.run_node``: the process's own entry point keeps
    its stop handling to the end and exits through ``node_runtime.exit_process``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # Stop signals handled as in a node process of its own (node_runtime.StopSignals).
    # The process's log file in ~/.ros/log is named after it (graph_run.log_file_args).
    rclpy.init(
        args=[sys.argv[0], "--ros-args", "--log-file-name", PROCESS_NAME],
        signal_handler_options=SignalHandlerOptions.NO,
    )
    stop = node_runtime.StopSignals().install()
    context = rclpy.get_default_context()
    # The exit is bounded once the shutdown began, as for a node process of its own.
    watchdog = ShutdownWatchdog(PROCESS_NAME, lambda: context.ok() and not stop.is_set())
    # Every node under the graph's namespace, /clock remapped with it (docs/interface.md).
    ns_args = topics.ros_namespace_args(namespace)
    built: list[tuple[str, Any]] = []
    clock = CallbackClock(drop_message_info=executor_kind == "events")
    code = 0
    profiler = None
    try:
        for name, params_file in nodes:
            module, cls = COMPOSABLE[name]
            factory = getattr(importlib.import_module(module), cls)
            try:
                node = factory(cli_args=["--ros-args", "--params-file", str(params_file), *ns_args])
            except ValueError as exc:
                msg = f"{name}: invalid parameter: {exc}"
                rclpy.logging.get_logger(name).error(msg)
                print(f"[{PROCESS_NAME}] ERROR: {msg}", file=sys.stderr, flush=True)
                return EXIT_CONFIG_ERROR
            built.append((name, node))
        # Before the callbacks are wrapped: the shared /clock callback counts to the first
        # sim-time node (sensors).
        share_sim_clock([node for _name, node in built])
        for name, node in built:
            clock.instrument(name, node)
        if clock.info_dropped:
            # The simulator's /rov/wrench writer check then cannot follow the filter's sequence
            # numbers: with a foreign writer matched it refuses every wrench (thrusters at zero),
            # the safe side; without one nothing changes (docs/executors.md).
            print(
                f"[{PROCESS_NAME}] message info unavailable on the events executor for "
                + ", ".join(clock.info_dropped),
                file=sys.stderr,
                flush=True,
            )
        executor = node_runtime.make_executor(executor_kind)
        for _name, node in built:
            executor.add_node(node)
        simulator = dict(built).get("simulator")
        done = getattr(simulator, "done_future", None)
        node_runtime.freeze_startup_heap()
        profiler = node_runtime._start_profiler()
        node_runtime.spin_until_done(executor, done, Heartbeat().beat, "composition", stop.is_set)
        code = int(getattr(simulator, "exit_code", 0)) if simulator is not None else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        watchdog.begin()
        node_runtime._stop_profiler(profiler, PROCESS_NAME)
        # Stop signals from here on would interrupt the clean-up half-way (the bag is the
        # recorder's, in its own process; these nodes only close their own resources).
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        node_runtime.close_nodes([node for _name, node in reversed(built)])
        if cpu_report is not None:
            _write_cpu_report(cpu_report, clock)
        watchdog.finished()
        if restore_signals:
            stop.restore()
    return code


def _write_cpu_report(path: Path, clock: CallbackClock) -> None:
    usage = os.times()
    total = usage.user + usage.system
    report = {
        "process_cpu_s": total,
        "callback_cpu_s": dict(clock.cpu_s),
        "callbacks": dict(clock.calls),
        "executor_cpu_s": max(total - sum(clock.cpu_s.values()), 0.0),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(report, indent=2))
    tmp.replace(path)


def main(argv: Sequence[str] | None = None) -> int:
    p = cli.ArgumentParser(prog="composition", description=__doc__)
    p.add_argument("--node", action="append", default=[], help="NAME=PARAMS_FILE (repeatable)")
    p.add_argument(
        "--executor",
        choices=node_runtime.EXECUTORS,
        default=None,
        help=f"default ${node_runtime.EXECUTOR_ENV} or {node_runtime.DEFAULT_EXECUTOR!r}",
    )
    p.add_argument("--cpu-report", type=Path, default=None)
    p.add_argument("--namespace", default="", help="ROS namespace of the graph (default '/')")
    args = p.parse_args(list(argv) if argv is not None else None)
    nodes = _parse_nodes(args.node)
    for name, path in nodes:
        if not path.is_file():
            raise ValueError(f"--node {name}: params file {path} does not exist")
    kind = (
        args.executor or os.environ.get(node_runtime.EXECUTOR_ENV) or node_runtime.DEFAULT_EXECUTOR
    )
    if kind not in node_runtime.EXECUTORS:
        raise ValueError(
            f"{node_runtime.EXECUTOR_ENV} = {kind!r}: must be one of {node_runtime.EXECUTORS}"
        )
    topics.validate_namespace(args.namespace)
    return run_composed(nodes, kind, args.cpu_report, args.namespace, restore_signals=False)


if __name__ == "__main__":
    # Without the interpreter's finalization, as a node process (node_runtime.exit_process).
    node_runtime.exit_process(cli.run(main, prog="composition"))
