"""rov_msgs_py.shutdown_watchdog: a node's exit is bounded once its shutdown began.

Unit tier: the watchdog's arming rules with a recorded exit function, then one real process
whose main thread hangs after the shutdown began (the failure seen very rarely at the launcher's
stop): it must end with EXIT_SHUTDOWN_WATCHDOG and leave the stack of where it hung on stderr.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from rov_msgs_py.shutdown_watchdog import EXIT_SHUTDOWN_WATCHDOG, Heartbeat, ShutdownWatchdog


class _Exit:
    def __init__(self) -> None:
        self.codes: list[int] = []
        self.t: float | None = None

    def __call__(self, code: int) -> None:
        self.codes.append(code)
        self.t = time.monotonic()


def test_begin_fires_after_the_timeout() -> None:
    exit_fn = _Exit()
    dog = ShutdownWatchdog("probe", lambda: True, timeout_s=0.3, exit_fn=exit_fn)
    t0 = time.monotonic()
    dog.begin()
    dog.join(5.0)
    assert exit_fn.codes == [EXIT_SHUTDOWN_WATCHDOG]
    assert dog.fired
    assert exit_fn.t is not None and 0.3 <= exit_fn.t - t0 < 2.0


def test_context_shutdown_arms_it() -> None:
    ok = [True]
    exit_fn = _Exit()
    dog = ShutdownWatchdog("probe", lambda: ok[0], timeout_s=0.3, exit_fn=exit_fn)
    time.sleep(0.5)
    assert exit_fn.codes == []  # context still ok: not armed
    t0 = time.monotonic()
    ok[0] = False
    dog.join(5.0)
    assert exit_fn.codes == [EXIT_SHUTDOWN_WATCHDOG]
    # poll period (0.2 s) + timeout
    assert exit_fn.t is not None and 0.3 <= exit_fn.t - t0 < 2.0


def test_a_finished_teardown_disarms_it() -> None:
    exit_fn = _Exit()
    dog = ShutdownWatchdog("probe", lambda: False, timeout_s=0.3, exit_fn=exit_fn)
    dog.finished()
    dog.join(5.0)
    time.sleep(0.4)
    assert exit_fn.codes == [] and not dog.fired


def test_a_raising_context_counts_as_shut_down() -> None:
    def gone() -> bool:
        raise RuntimeError("context destroyed")

    exit_fn = _Exit()
    dog = ShutdownWatchdog("probe", gone, timeout_s=0.2, exit_fn=exit_fn)
    dog.join(5.0)
    assert exit_fn.codes == [EXIT_SHUTDOWN_WATCHDOG]


def test_timeout_must_be_positive() -> None:
    with pytest.raises(ValueError, match="timeout_s"):
        ShutdownWatchdog("probe", lambda: True, timeout_s=0.0)


HUNG_CHILD = """
import threading, time
from rov_msgs_py.shutdown_watchdog import ShutdownWatchdog
dog = ShutdownWatchdog("hung_probe", lambda: True, timeout_s=0.5)
dog.begin()
def teardown_that_never_returns():
    threading.Event().wait()
teardown_that_never_returns()
"""


def test_a_hung_process_exits_with_its_stacks() -> None:
    t0 = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", HUNG_CHILD], capture_output=True, text=True, timeout=30
    )
    wall = time.monotonic() - t0
    assert done.returncode == EXIT_SHUTDOWN_WATCHDOG, done.stderr
    assert "hung_probe" in done.stderr and "shutdown not finished 0.5 s" in done.stderr
    # faulthandler's dump names the frame the main thread hung in.
    assert "teardown_that_never_returns" in done.stderr
    assert wall < 20.0


GIL_HELD_CHILD = """
import ctypes, threading
from rov_msgs_py.shutdown_watchdog import Heartbeat, ShutdownWatchdog
# The Python watchdog thread is running, but will never get the GIL again.
ShutdownWatchdog("starved_probe", lambda: False, timeout_s=0.3)
Heartbeat(timeout_s=1.5, min_interval_s=0.1).beat()
def main_loop_stuck_holding_the_gil():
    ctypes.PyDLL(None).sleep(60)  # a PyDLL call keeps the GIL for its whole duration
main_loop_stuck_holding_the_gil()
"""


def test_heartbeat_ends_a_process_whose_main_thread_holds_the_gil() -> None:
    """The hang seen at the launcher's stop starved every Python thread: only faulthandler's C
    timer (the heartbeat) still runs. It must dump the stuck frame and exit 1 well before the
    60 s the stuck call would take."""
    t0 = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", GIL_HELD_CHILD], capture_output=True, text=True, timeout=50
    )
    wall = time.monotonic() - t0
    assert done.returncode == 1, done.stderr
    assert done.stderr.startswith("Timeout (0:00:01.500000)!"), done.stderr[:300]
    assert "main_loop_stuck_holding_the_gil" in done.stderr
    # The Python shutdown watchdog could not run: the heartbeat alone ended it.
    assert "shutdown not finished" not in done.stderr
    assert 1.5 <= wall < 30.0, wall


def test_heartbeat_beats_at_most_once_per_interval() -> None:
    import faulthandler

    beat = Heartbeat(timeout_s=30.0, min_interval_s=0.5)
    try:
        for _ in range(100):
            beat.beat()
        assert beat.armed == 1
        time.sleep(0.6)
        beat.beat()
        assert beat.armed == 2
    finally:
        faulthandler.cancel_dump_traceback_later()
    with pytest.raises(ValueError, match="timeout_s"):
        Heartbeat(timeout_s=0.5, min_interval_s=1.0)
