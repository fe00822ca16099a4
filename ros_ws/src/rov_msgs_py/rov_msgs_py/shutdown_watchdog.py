"""A bound on how long a node process may take from its shutdown to its exit (no rclpy import).

Why: on this machine a node stopped with SIGINT very rarely (about once in a thousand stops, in
the graph tests and the fault campaign) did not exit at all, not even on the launcher's SIGTERM
10 s later, and the launcher had to SIGKILL it. The control and plant nodes hold no data that a
hard exit could lose (the recorder, which does, runs its own shutdown and is not watched here),
so once the shutdown has begun the node's exit is bounded: if the process is still alive
``timeout_s`` later, the watchdog writes the Python stacks of all threads to stderr (the node's
log: where it hung) and ends the process with :data:`EXIT_SHUTDOWN_WATCHDOG`. The launcher
reports that exit as a warning naming the node and its log, not as a failure of the run.

The watchdog itself is Python and needs the GIL; should the hang hold the GIL (a C call that
never returns without releasing it), faulthandler's C-level timer, armed at the same moment for
``timeout_s`` + 2 s, dumps the stacks and exits with status 1 without needing it. A hang that
starves every Python thread before the shutdown is even seen (the case met at the launcher's
stop: no Python thread and not rclpy's signal handling ran) is bounded by :class:`Heartbeat`.

The shutdown counts as begun when ``context_ok`` turns false (the runner passes the rclpy
context's state and its own stop-signal event, ``node_runtime.StopSignals``, which CPython's
handler sets on the main thread once the executor step in progress returns, within 0.5 s) or
when the runner says so with :meth:`ShutdownWatchdog.begin` (at the end of the spin, whatever
ended it).
"""

from __future__ import annotations

import faulthandler
import os
import sys
import threading
from collections.abc import Callable

# Exit status of a node ended by its shutdown watchdog (distinct from 0 = clean, 1 = crash,
# 2 = configuration error).
EXIT_SHUTDOWN_WATCHDOG = 3
# faulthandler's own exit status after its timed dump (``_exit(1)``) and the first line it
# writes: how the launcher tells a watchdog exit from a crash (a Python crash also exits 1, but
# with a traceback, not this header).
EXIT_FAULTHANDLER = 1
FAULTHANDLER_MARK = "Timeout ("
DEFAULT_TIMEOUT_S = 5.0
# The main loop's heartbeat (:class:`Heartbeat`): no progress for this long ends the process.
HEARTBEAT_TIMEOUT_S = 20.0
_POLL_S = 0.2


class Heartbeat:
    """A GIL-free bound on a main loop that stops making progress.

    Why: in the hangs seen at the launcher's stop, neither this module's Python thread nor
    rclpy's signal handling ran at all, not even on SIGTERM: the main thread was stuck in a way
    that starved every other Python thread (holding the GIL, or a lock they all need). Only
    faulthandler's timer thread, which is C and needs neither, still runs then. The main loop
    calls :meth:`beat` after every executor step (at least every 0.5 s, even when idle, since the
    nodes spin with a timeout); each beat re-arms ``faulthandler.dump_traceback_later`` (at most
    once a second, each re-arm starts a new C thread). A loop silent for ``timeout_s`` gets the
    stacks of all threads dumped to stderr (the node's log) and ``_exit(1)``. 20 s is far above
    any callback of the graph (the longest, a first numba call, is cached at set-up) and below
    the launcher's 25 s before SIGKILL.
    """

    def __init__(self, timeout_s: float = HEARTBEAT_TIMEOUT_S, min_interval_s: float = 1.0) -> None:
        if not timeout_s > min_interval_s > 0.0:
            raise ValueError(
                f"timeout_s = {timeout_s}, min_interval_s = {min_interval_s}: "
                "need timeout_s > min_interval_s > 0"
            )
        self.timeout_s = float(timeout_s)
        self.min_interval_s = float(min_interval_s)
        self._last = -float("inf")
        self.armed = 0

    def beat(self) -> None:
        import time

        now = time.monotonic()
        if now - self._last < self.min_interval_s:
            return
        self._last = now
        try:
            faulthandler.dump_traceback_later(self.timeout_s, exit=True)
            self.armed += 1
        except (OSError, ValueError, RuntimeError):  # no usable stderr: no watchdog
            pass

    def stop(self) -> None:
        """The loop ended (the shutdown watchdog takes over): cancel the timer."""
        faulthandler.cancel_dump_traceback_later()


class ShutdownWatchdog:
    """Daemon thread that ends the process ``timeout_s`` after its shutdown began.

    ``context_ok`` is polled every 0.2 s (``rclpy.Context.ok`` is thread-safe); ``exit_fn`` is
    ``os._exit`` outside tests. :meth:`finished` disarms it once the teardown completed.
    """

    def __init__(
        self,
        name: str,
        context_ok: Callable[[], bool],
        timeout_s: float = DEFAULT_TIMEOUT_S,
        exit_fn: Callable[[int], None] = os._exit,
    ) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.name = name
        self.timeout_s = float(timeout_s)
        self._context_ok = context_ok
        self._exit_fn = exit_fn
        self._begun = threading.Event()
        self._finished = threading.Event()
        self.fired = False
        self._thread = threading.Thread(target=self._run, name="shutdown_watchdog", daemon=True)
        self._thread.start()

    def _arm_backstop(self) -> None:
        """faulthandler's C timer at ``timeout_s`` + 2 s (replaces the loop's heartbeat timer):
        it fires even if the teardown then holds the GIL."""
        if self._exit_fn is os._exit:
            try:
                faulthandler.dump_traceback_later(self.timeout_s + 2.0, exit=True)
            except (OSError, ValueError, RuntimeError):
                pass

    def begin(self) -> None:
        """The shutdown began (the spin ended; called on the main thread): start the countdown
        now, the GIL-free backstop included."""
        if not self._begun.is_set():
            self._arm_backstop()
        self._begun.set()

    def finished(self) -> None:
        """The teardown is complete: disarm."""
        self._finished.set()
        self._begun.set()
        if self._exit_fn is os._exit:
            faulthandler.cancel_dump_traceback_later()

    def join(self, timeout_s: float | None = None) -> None:
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while not self._begun.wait(_POLL_S):
            try:
                if not self._context_ok():
                    break
            except Exception:  # a destroyed context: its shutdown has begun
                break
        if not self._begun.is_set():  # seen here first (a stop signal during the spin)
            self._arm_backstop()
            if self._finished.is_set():
                faulthandler.cancel_dump_traceback_later()
        if self._finished.wait(self.timeout_s):
            return
        self.fired = True
        print(
            f"[{self.name}] ERROR: shutdown not finished {self.timeout_s:.1f} s after it began; "
            "stacks of all threads follow, then the process exits with status "
            f"{EXIT_SHUTDOWN_WATCHDOG}",
            file=sys.stderr,
            flush=True,
        )
        try:
            faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        except (OSError, ValueError, RuntimeError):  # stderr closed: exit regardless
            pass
        sys.stderr.flush()
        self._exit_fn(EXIT_SHUTDOWN_WATCHDOG)
