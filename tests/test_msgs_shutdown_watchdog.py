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
from rov_msgs_py.shutdown_watchdog import EXIT_SHUTDOWN_WATCHDOG, ShutdownWatchdog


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
