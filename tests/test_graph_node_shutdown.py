"""A node process started through ``rov_msgs_py.node_runtime.run_node`` whose teardown hangs
after SIGINT ends by its shutdown watchdog, with the stack of where it hung in its log, well
inside the launcher's 10 s SIGINT grace period (rov_msgs_py.shutdown_watchdog)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from rov_bringup.graph_run import _ended_by_own_watchdog
from rov_msgs_py.shutdown_watchdog import (
    DEFAULT_TIMEOUT_S,
    EXIT_FAULTHANDLER,
    EXIT_SHUTDOWN_WATCHDOG,
)

CHILD = """
import ctypes, sys, threading
from rclpy.node import Node
from rov_msgs_py import node_runtime

class HangsInClose(Node):
    def __init__(self):
        super().__init__("hangs_in_close", **node_runtime.node_options())
        print("READY", flush=True)

    def close(self):
        if "--hold-gil" in sys.argv:
            ctypes.PyDLL(None).sleep(120)  # never returns, and keeps the GIL
        threading.Event().wait()  # a teardown that never returns

sys.exit(node_runtime.run_node(HangsInClose, name="hangs_in_close"))
"""


def _run_and_signal(
    env: dict[str, str], *extra: str, child: str = CHILD, sig: int = signal.SIGINT
) -> tuple[int, str, str, float]:
    """Start ``child``, wait for its READY line, send ``sig`` while it spins; (status, stdout,
    stderr, seconds from the signal to the exit)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", child, *extra],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "READY"
        time.sleep(0.5)  # in the executor's wait
        t0 = time.monotonic()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
        wall = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return int(proc.returncode), out, err, wall


def _run_and_interrupt(env: dict[str, str], *extra: str) -> tuple[int, str, float]:
    code, _out, err, wall = _run_and_signal(env, *extra)
    return code, err, wall


def test_sigint_with_a_hung_teardown_ends_by_the_watchdog(ros_domain_id) -> None:
    code, err, wall = _run_and_interrupt(ros_domain_id.env)
    assert code == EXIT_SHUTDOWN_WATCHDOG, err[-2000:]
    assert "shutdown not finished" in err
    assert "in close" in err  # faulthandler's dump names the hung frame
    assert DEFAULT_TIMEOUT_S <= wall < 10.0, wall


def test_a_teardown_holding_the_gil_ends_by_faulthandler(ros_domain_id) -> None:
    """The Python watchdog thread is starved; faulthandler's C timer, armed on the main thread
    when the shutdown began (timeout + 2 s), dumps the stacks and exits 1."""
    code, err, wall = _run_and_interrupt(ros_domain_id.env, "--hold-gil")
    assert code == EXIT_FAULTHANDLER, err[-2000:]
    assert "Timeout (0:00:07)!" in err
    assert "in close" in err
    assert DEFAULT_TIMEOUT_S + 2.0 <= wall < 20.0, wall


def test_launcher_tells_a_watchdog_exit_from_a_crash(tmp_path: Path) -> None:
    log = tmp_path / "node.log"

    def proc(code: int, text: str) -> SimpleNamespace:
        log.write_text(text)
        return SimpleNamespace(stopped_by_launcher=True, returncode=code, log_path=log)

    assert _ended_by_own_watchdog("observer", proc(3, ""))
    assert _ended_by_own_watchdog("observer", proc(1, "Timeout (0:00:20)!\nThread 0x1 ..."))
    assert not _ended_by_own_watchdog("observer", proc(1, "Traceback (most recent call last):"))
    assert not _ended_by_own_watchdog("observer", proc(0, ""))
    assert not _ended_by_own_watchdog("recorder", proc(3, ""))


def test_a_non_zero_exit_at_the_stop_is_a_failure_unless_excused() -> None:
    """graph_run.failed_at_stop: of the nodes running when the stop began (and not excused:
    escalated, died early, or ended by their own watchdog), those that exit non-zero are
    failures; a recorder that did not end cleanly is one even if a fault hook killed it."""
    from rov_bringup.graph_run import failed_at_stop

    nodes = {
        name: SimpleNamespace(returncode=code)
        for name, code in [
            ("sensors", 0),
            ("observer", 1),  # a traceback in its teardown
            ("nominal_controller", -9),  # SIGKILLed by a fault hook before the stop
            ("cbf_safety_filter", None),  # still running (cannot happen after stop; ignored)
            ("recorder", 2),
        ]
    }
    running = {"sensors", "observer", "cbf_safety_filter", "recorder"}
    assert failed_at_stop(nodes, running, set()) == ["observer", "recorder"]
    assert failed_at_stop(nodes, running, {"observer"}) == ["recorder"]
    assert failed_at_stop(nodes, set(), set()) == ["recorder"]  # killed by a fault hook
    assert failed_at_stop(nodes, set(), {"recorder"}) == []
    assert failed_at_stop({"sensors": SimpleNamespace(returncode=-9)}, set(), set()) == []


IDLE_CHILD = """
import signal, sys
from rclpy.node import Node
from rclpy.signals import get_current_signal_handlers_options
from rov_msgs_py import node_runtime

class Idle(Node):
    def __init__(self):
        super().__init__("idle_node", **node_runtime.node_options())
        self.create_timer(0.01, lambda: None)  # a busy executor: the loop steps all the time
        handler = getattr(signal.getsignal(signal.SIGTERM), "__qualname__", None)
        print("HANDLERS", handler, get_current_signal_handlers_options().name, file=sys.stderr)
        print("READY", flush=True)

    def close(self):
        print("CLOSED", flush=True)

sys.exit(node_runtime.run_node(Idle, name="idle_node"))
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_ends_a_stepping_node_cleanly(ros_domain_id, sig: int) -> None:
    """node_runtime.StopSignals: SIGINT or SIGTERM ends the spin of a node whose loop keeps
    stepping (a 100 Hz timer) within the 0.5 s step bound, with a clean teardown and status 0;
    rclpy's own handlers are not involved."""
    code, out, err, wall = _run_and_signal(ros_domain_id.env, child=IDLE_CHILD, sig=sig)
    assert code == 0, err[-2000:]
    assert "HANDLERS StopSignals._on_signal NO" in err  # ours installed, rclpy's not
    assert "CLOSED" in out
    assert "Traceback" not in err
    assert wall < DEFAULT_TIMEOUT_S, wall  # ended by the signal, not by the watchdog


def test_stop_signals_restore_the_previous_handlers() -> None:
    from rov_msgs_py.node_runtime import StopSignals

    before = {s: signal.getsignal(s) for s in StopSignals.SIGNALS}
    stop = StopSignals().install()
    assert all(signal.getsignal(s) == stop._on_signal for s in StopSignals.SIGNALS)
    signal.raise_signal(signal.SIGTERM)  # handled: sets the event, the test process goes on
    assert stop.is_set() and stop.received == signal.SIGTERM
    stop.restore()
    assert {s: signal.getsignal(s) for s in StopSignals.SIGNALS} == before


DEAF_ONCE = """
import signal, sys, time
heard = []

def on_sigint(signum, frame):
    heard.append(signum)
    if len(heard) >= int(sys.argv[1]):
        sys.exit(0)

signal.signal(signal.SIGINT, on_sigint)
print("READY", flush=True)
while True:
    time.sleep(0.05)
"""


def test_the_stop_repeats_sigint_and_reports_a_node_that_needed_it(tmp_path: Path) -> None:
    """processes.ProcessGroup.stop: SIGINT is re-sent every SIGINT_REPEAT_S to a node still
    running; one that ends on a later SIGINT counts as a clean stop, named by
    ``repeated_sigint`` (the launcher's warning), and is not escalated."""
    import os

    from rov_bringup.processes import SIGINT_REPEAT_S, ProcessGroup

    (tmp_path / "deaf_once.py").write_text(DEAF_ONCE)
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}:{os.environ.get('PYTHONPATH', '')}"}
    group = ProcessGroup(tmp_path / "logs", env)
    group.start("deaf", "deaf_once", extra_args=["2"])  # acts on its second SIGINT
    group.start("plain", "deaf_once", extra_args=["1"])  # acts on the first
    t_end = time.monotonic() + 20.0
    while time.monotonic() < t_end:
        logs = [(tmp_path / "logs" / f"{n}.log").read_text() for n in ("deaf", "plain")]
        if all("READY" in text for text in logs):
            break
        time.sleep(0.05)
    t0 = time.monotonic()
    group.stop(["deaf", "plain"], sigint_timeout_s=10.0)
    wall = time.monotonic() - t0
    assert group.nodes["deaf"].returncode == 0 and group.nodes["plain"].returncode == 0
    assert group.repeated_sigint() == {"deaf": 2}
    assert group.escalated() == {}
    assert SIGINT_REPEAT_S <= wall < SIGINT_REPEAT_S + 2.0, wall


HEAVY_CHILD = """
import sys
from rclpy.node import Node
from rov_msgs_py import node_runtime

# A heap the size of a long run's (and more): the interpreter's finalization would spend its
# last full garbage collection on it, seconds on a loaded machine.
HEAP = [(i, str(i), [i]) for i in range(1_500_000)]

class Idle(Node):
    def __init__(self):
        super().__init__("idle_node", **node_runtime.node_options())
        print("READY", flush=True)

    def close(self):
        print("CLOSED", flush=True)

node_runtime.node_main(Idle, None, "idle_node")
"""


def test_repeated_stop_signals_during_the_exit_change_nothing(ros_domain_id) -> None:
    """issue 18, the stop: a node process (node_runtime.node_main) keeps its stop handler to the
    end and exits without the interpreter's finalization, so SIGINTs that keep coming after the
    first (the launcher repeats it every 2 s; here every 20 ms, to hit the exit) never end it by
    SIGINT's default action (exit -2); it ends with status 0 and a clean teardown."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HEAVY_CHILD],
        env=ros_domain_id.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "READY"
        time.sleep(0.5)
        sent = 0
        while proc.poll() is None and sent < 1500:
            proc.send_signal(signal.SIGINT)
            sent += 1
            time.sleep(0.02)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, (proc.returncode, err[-2000:])
    assert sent > 1 and "CLOSED" in out and "Traceback" not in err
