"""Running a node process: rclpy init, the executor, exit codes, optional profiling."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from .node_parameters import EXIT_CONFIG_ERROR, check_no_unknown_parameters
from .shutdown_watchdog import Heartbeat, ShutdownWatchdog

# Environment switch for rclpy's parameter services: on by default (``ros2 param list/get/
# describe/set/dump`` work, runtime parameters can be set); ``ROV_PARAMETER_SERVICES=0`` turns
# them off for a benchmark (six services per node are six more entities in every wait).
PARAMETER_SERVICES_ENV = "ROV_PARAMETER_SERVICES"
PROFILE_ENV = "ROV_PROFILE_DIR"
# Environment switch for the executor of a node process (``run_node``): "events" or "single".
EXECUTOR_ENV = "ROV_EXECUTOR"
EXECUTORS = ("events", "single")
DEFAULT_EXECUTOR = "events"
# rclpy 7.1's EventsExecutor.spin() (no timeout) neither delivers a message nor returns on SIGINT
# (docs/executors.md): every EventsExecutor here is driven by spin_once with this bound, which
# only limits how late a stop is noticed; it costs no wake-up while callbacks arrive.
EVENTS_SPIN_ONCE_S = 0.5


def node_options(**kwargs: Any) -> dict[str, Any]:
    """Keyword arguments for ``rclpy.node.Node.__init__`` of a graph node: ``kwargs`` (e.g. a
    test's ``context`` / ``parameter_overrides``) plus the lean defaults."""
    import os

    options: dict[str, Any] = {
        "start_parameter_services": os.environ.get(PARAMETER_SERVICES_ENV, "1") != "0"
    }
    options.update(kwargs)
    return options


def _start_profiler() -> Any:
    """cProfile of the spin loop when ``$ROV_PROFILE_DIR`` names a directory (benchmarks).

    Timed on the spinning thread's CPU clock, not the wall clock: on a loaded machine a wall
    clock profile charges every preemption to whichever function happened to run (a 1 us
    message constructor showed 0.5 ms a call), while the CPU clock gives this process's own cost.
    """
    import os

    if not os.environ.get(PROFILE_ENV):
        return None
    import cProfile
    import time

    profiler = cProfile.Profile(time.thread_time)
    profiler.enable()
    return profiler


def _stop_profiler(profiler: Any, name: str) -> None:
    if profiler is None:
        return
    import os

    profiler.disable()
    out = os.path.join(os.environ[PROFILE_ENV], f"{name}.prof")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    profiler.dump_stats(out)


def freeze_startup_heap() -> None:
    """Move every object alive now (the imported modules, the built node) out of the cyclic
    garbage collector's reach (``gc.freeze``), once, after a node process is set up.

    Why: a node process holds 100 000 - 160 000 objects after its imports (numpy, scipy, numba,
    rclpy), and the collector's full collection walks all of them: about 90 ms on this machine
    under load. The per-sample work leaves few survivors, so a full collection came about once
    in a 30 s lockstep run, inside whichever callback allocated at that moment (in the composed
    process 0.13 s of CPU, about 0.3 ms a sample of a 450-sample run, and in realtime a 0.1 s
    stall of the control chain). Frozen objects are never examined again; objects created
    later are collected as before. Nothing numerical depends on when the collector runs.
    """
    import gc

    gc.freeze()


def make_executor(kind: str | None = None) -> Any:
    """The executor of a node process: ``kind`` or ``$ROV_EXECUTOR`` (default "events").

    "events" is ``rclpy.experimental.EventsExecutor`` (no wait set: the middleware pushes each
    event into a queue), "single" the ``SingleThreadedExecutor`` (rebuilds its wait set on every
    wake-up, in Python). See docs/executors.md for the measurements behind the default.
    """
    import os

    kind = kind or os.environ.get(EXECUTOR_ENV) or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV} = {kind!r}: must be one of {EXECUTORS}")
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def needs_message_info(node: Any) -> bool:
    """True if a subscription of ``node`` takes (msg, MessageInfo): rclpy 7.1.5's EventsExecutor
    raises ``SystemError: null argument to internal routine`` on such a callback
    (docs/executors.md), so that node keeps the SingleThreadedExecutor."""
    from rclpy.subscription import Subscription

    return any(
        s._callback_type == Subscription.CallbackType.WithMessageInfo for s in node.subscriptions
    )


def is_events_executor(executor: Any) -> bool:
    return type(executor).__name__ == "EventsExecutor"


class StopSignals:
    """SIGINT and SIGTERM handled by the node runtime itself, not by rclpy's signal handlers.

    Why: in a few node stops in some thousands (fresh-clone CI runs, both times a node on the
    EventsExecutor) a node went on running after the launcher's SIGINT and its SIGTERM 10 s
    later, until the SIGKILL 25 s after: its log held nothing past its last run-time line, not
    even the heartbeat's dump, so its main loop was still stepping (the heartbeat only fires when
    it stops) while rclpy's handling (its C++ handler, which is to shut the context down and
    chain to Python's KeyboardInterrupt) never ended the spin. Where the signal was lost
    inside rclpy is not established. Here rclpy is initialised with ``SignalHandlerOptions.NO``
    and a plain Python handler sets an event that the spin loop checks after every step (each
    step waits at most 0.5 s), so a stop depends only on CPython's own signal delivery to a
    running main loop. A main loop that no longer runs is the heartbeat's case.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.event = threading.Event()
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def install(self) -> StopSignals:
        """Install the handlers (main thread only; elsewhere signals cannot be handled)."""
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum: int, frame: object) -> None:
        self.received = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()

    def restore(self) -> None:
        """Put back the handlers found at :meth:`install` (a test's process goes on)."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def spin_until_done(
    executor: Any,
    future: Any,
    heartbeat: Callable[[], None] | None = None,
    name: str = "node",
    stop: Callable[[], bool] | None = None,
) -> None:
    """Spin ``executor`` until ``future`` is done (or the context shuts down), in bounded memory.

    rclpy 7.1's (Jazzy) ``Executor.spin_until_future_complete`` calls
    ``spin_once_until_future_complete``, which adds one more ``lambda: executor.wake()`` to the
    future's done callbacks on EVERY wake-up; the list is released only when the future
    completes. A node that wakes ~100 times a second (the realtime simulator: a 60 Hz timer plus
    the wrench subscription) grows by ~20 KB/s for its whole life (issue 8, item 7). Here the
    wake-up callback is registered once, and the loop checks the future after each callback.

    Every executor step waits at most 0.5 s and is followed by ``heartbeat()`` (a
    :class:`rov_msgs_py.shutdown_watchdog.Heartbeat`): a loop that stops making progress, even
    with every other thread starved, ends the process instead of hanging it. ``stop()`` true
    (:class:`StopSignals`) ends the spin after the step in progress. An error of the
    executor itself (not of a callback) is logged and survived, within
    :class:`ExecutorErrorBudget`.
    """
    import rclpy

    events = is_events_executor(executor)
    # The EventsExecutor has no ``context`` attribute: it runs on the default one.
    context = rclpy.get_default_context() if events else executor.context
    # A bounded wait on both executors, so that the loop (and its heartbeat) comes round at
    # least every 0.5 s when idle; ``spin_once`` returns after one callback while work flows.
    timeout = EVENTS_SPIN_ONCE_S
    beat = heartbeat if heartbeat is not None else (lambda: None)
    errors = ExecutorErrorBudget(name)
    stopped = stop if stop is not None else (lambda: False)
    if future is None:  # spin until a stop signal (or the context's shutdown)
        while context.ok() and not stopped():
            _spin_step(executor, timeout, errors)
            beat()
        return
    future.add_done_callback(lambda _f: executor.wake())
    while context.ok() and not stopped() and not future.done() and not future.cancelled():
        _spin_step(executor, timeout, errors)
        beat()


class ExecutorErrorBudget:
    """How many errors of the executor's own (not of a callback) a node lives through.

    Why: rclpy 7.1's EventsExecutor (C++) very rarely raises ``RuntimeError: Unable to convert
    call argument '0' to Python object`` out of ``spin_once`` (seen twice in some thousand node
    runs, both around a stop signal, once right after the process had been SIGSTOPped and
    continued; the cause is inside rclpy). Before, that ended the node with status 1 and a
    traceback. Such an error raised by the executor itself, not by one of our callbacks, is now
    logged with its traceback and the spin goes on. A stop signal is not lost with it: stop
    signals are :class:`StopSignals`' event, outside the executor (this build's EventsExecutor
    installs no signal handler of its own). A node that keeps failing (more than ``max_errors``
    within ``window_s``) still ends with the error, so a broken executor is never hidden.
    Exceptions raised by our own callbacks are never swallowed.
    """

    def __init__(self, name: str, max_errors: int = 5, window_s: float = 10.0) -> None:
        self.name = name
        self.max_errors = int(max_errors)
        self.window_s = float(window_s)
        self.times: list[float] = []

    def tolerate(self, exc: BaseException) -> bool:
        """True if ``exc`` (caught from ``spin_once``) is logged and the spin may go on."""
        import time
        import traceback

        if not isinstance(exc, RuntimeError) or raised_by_project_code(exc):
            return False
        now = time.monotonic()
        self.times = [t for t in self.times if now - t < self.window_s] + [now]
        if len(self.times) > self.max_errors:
            return False
        detail = "".join(traceback.format_exception(exc)).rstrip()
        print(
            f"[{self.name}] WARNING: the executor raised {type(exc).__name__}: {exc}; "
            f"logged and spinning on ({len(self.times)} of {self.max_errors} allowed in "
            f"{self.window_s:.0f} s)\n{detail}",
            file=sys.stderr,
            flush=True,
        )
        return True


def raised_by_project_code(exc: BaseException) -> bool:
    """True if a frame of the traceback below the spin call is one of the project's modules
    (``rov_*``, this module aside): the error came out of one of our callbacks."""
    tb = exc.__traceback__
    tb = tb.tb_next if tb is not None else None  # the first frame is the spin call's own
    while tb is not None:
        module = str(tb.tb_frame.f_globals.get("__name__", ""))
        if module.startswith("rov_") and module != __name__:
            return True
        tb = tb.tb_next
    return False


def _spin_step(executor: Any, timeout_s: float, errors: ExecutorErrorBudget) -> None:
    try:
        executor.spin_once(timeout_sec=timeout_s)
    except RuntimeError as exc:
        if not errors.tolerate(exc):
            raise


def run_node(
    node_factory: Callable[[], Any],
    args: Sequence[str] | None = None,
    name: str = "node",
    *,
    restore_signals: bool = True,
) -> int:
    """Init rclpy, build the node, spin until it is done or interrupted; return the exit code.

    The executor is :func:`make_executor`'s (``$ROV_EXECUTOR``). A :class:`ConfigError` (or
    ValueError) raised while the node is built, a params file or ``-p`` value that is not YAML
    (:func:`params_file_problem`) and a parameter override nothing declared give one line on
    stderr naming the parameter and exit code 2. A node ends the spin by completing its
    ``done_future`` (an ``rclpy.task.Future``) and chooses its code with ``exit_code`` (default
    0); without one it spins until shutdown (SIGINT / SIGTERM).

    ``restore_signals``: put the previous SIGINT / SIGTERM handlers back at the end (a caller
    whose process goes on, a test). A node process passes False through :func:`node_main`: its
    stop handler stays until the process is gone, so a repeated stop signal during the teardown
    changes nothing (see :func:`exit_process`).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    argv = list(args) if args is not None else list(sys.argv)
    problem = params_file_problem(argv)
    if problem is None:
        try:
            # Stop signals are the runtime's own (StopSignals), not rclpy's.
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # rclpy's RCLError: a -p value or params file rcl refuses
            if type(exc).__name__ != "RCLError":
                raise
            problem = "command-line arguments refused by rcl: " + _one_line(str(exc))
    if problem is not None:
        print(f"[{name}] ERROR: invalid parameter: {problem}", file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    stop = StopSignals().install()
    context = rclpy.get_default_context()
    # Bounds the exit once the shutdown began (a stop signal, or the spin ended by itself).
    watchdog = ShutdownWatchdog(name, lambda: context.ok() and not stop.is_set())
    node = None
    code = 0
    try:
        try:
            node = node_factory()
            # A params-file key or -p name nothing declared: a typo, refused (one line, 2).
            check_no_unknown_parameters(node)
            executor = make_executor("single" if needs_message_info(node) else None)
        except ValueError as exc:
            # One line on stderr (the ROS logger would print a second one there).
            print(f"[{name}] ERROR: invalid parameter: {exc}", file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        executor.add_node(node)
        freeze_startup_heap()
        profiler = _start_profiler()
        try:
            # Block until work arrives (no periodic wake-ups of our own but the events
            # executor's stop check); a node that ends by itself completes its ``done_future``.
            spin_until_done(
                executor, getattr(node, "done_future", None), Heartbeat().beat, name, stop.is_set
            )
        finally:
            _stop_profiler(profiler, name)
        code = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        watchdog.begin()
        close_nodes([node] if node is not None else [])
        watchdog.finished()
        if restore_signals:
            stop.restore()
    return code


def exit_process(code: int) -> NoReturn:
    """End this process now with ``code``: run the atexit handlers (rclpy's logging shutdown
    among them), flush stdout and stderr, then ``os._exit``, without the interpreter's
    finalization.

    Why (issue 18, the stop): the finalization's last full garbage collection over every
    module's objects (numpy, scipy, numba, rclpy: 60 000 - 100 000 objects per node) took about
    0.3 s per node on an idle core, and more than 2 s with six node processes finalizing at once
    on two loaded cores (a backtrace taken 1 s after the teardown showed the main thread in
    ``gc_collect_main`` under ``finalize_modules``). The launcher re-sends SIGINT every 2 s to a
    process still alive (rov_bringup.processes.SIGINT_REPEAT_S), and with the stop handler
    already restored to Python's default the repeat raised KeyboardInterrupt inside the
    finalization: the node "exited with code -2" after a clean teardown. The teardown itself
    (nodes destroyed, rclpy shut down) is complete before this is called; nothing of a node
    needs the finalization (the recorder, which writes the bag, ends on its own path)."""
    import atexit
    import os

    try:
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)


def node_main(node_factory: Callable[[], Any], args: Sequence[str] | None, name: str) -> NoReturn:
    """The entry point of a node process: :func:`run_node` with the stop handler kept to the
    end, then :func:`exit_process` with its code."""
    exit_process(run_node(node_factory, args, name, restore_signals=False))


def _one_line(text: str) -> str:
    return " ".join(text.split())


def params_file_problem(argv: Sequence[str]) -> str | None:
    """One line naming the first ``-p name:=value`` whose value is not YAML, or ``--params-file``
    of ``argv`` that cannot be read or is not a params file (YAML syntax, not a mapping of node
    names to ``ros__parameters`` mappings), or None. rcl would refuse them with a multi-line
    RCLError and a traceback; PyYAML reads them first so the error names the file, line and
    column."""
    import yaml

    ros_args = argv[argv.index("--ros-args") + 1 :] if "--ros-args" in argv else []
    for i, a in enumerate(ros_args[:-1]):
        if a not in ("-p", "--param"):
            continue
        rule = ros_args[i + 1]
        name, sep, text = rule.partition(":=")
        if not sep:
            return f"-p {rule}: must be name:=value"
        try:
            yaml.safe_load(text)
        except yaml.YAMLError as exc:
            what = getattr(exc, "problem", None) or str(exc)
            return f"-p {name}:={text}: {_one_line(str(what))} (the value is read as YAML)"
    files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--params-file"]
    for path in files:
        try:
            with open(path, encoding="utf-8") as fh:
                doc = yaml.safe_load(fh)
        except OSError as exc:
            return f"params file {path}: {exc.strerror or exc}"
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" line {mark.line + 1} column {mark.column + 1}:" if mark else ""
            what = getattr(exc, "problem", None) or str(exc)
            return f"params file {path}:{where} {_one_line(str(what))} (YAML syntax)"
        if not isinstance(doc, dict) or not doc:
            return f"params file {path}: must be a mapping of node names to ros__parameters"
        for node_name, body in doc.items():
            if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
                return (
                    f"params file {path}: entry {node_name!r} must hold a mapping 'ros__parameters'"
                )
    return None


def close_nodes(nodes: Sequence[Any]) -> None:
    """The teardown of a node process: each node's own ``close()`` if it has one, then
    ``destroy_node()``, in the order given; then rclpy's shutdown if it is still up."""
    import rclpy

    for node in nodes:
        close = getattr(node, "close", None)
        if callable(close):
            close()
        node.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()
