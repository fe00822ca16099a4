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
``timeout_s`` + 2 s, dumps the stacks and exits with status 1 without needing it.

The shutdown counts as begun when the rclpy context is no longer ok (SIGINT / SIGTERM through
rclpy's signal handlers, which fire even while the executor blocks in its wait) or when the
runner says so with :meth:`ShutdownWatchdog.begin` (a node that ended its spin by itself).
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
DEFAULT_TIMEOUT_S = 5.0
_POLL_S = 0.2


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

    def begin(self) -> None:
        """The shutdown began (the spin ended): start the countdown now."""
        self._begun.set()

    def finished(self) -> None:
        """The teardown is complete: disarm."""
        self._finished.set()
        self._begun.set()

    def join(self, timeout_s: float | None = None) -> None:
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while not self._begun.wait(_POLL_S):
            try:
                if not self._context_ok():
                    break
            except Exception:  # a destroyed context: its shutdown has begun
                break
        backstop = self._exit_fn is os._exit
        if backstop:
            try:
                faulthandler.dump_traceback_later(self.timeout_s + 2.0, exit=True)
            except (OSError, ValueError, RuntimeError):
                backstop = False
        if self._finished.wait(self.timeout_s):
            if backstop:
                faulthandler.cancel_dump_traceback_later()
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
