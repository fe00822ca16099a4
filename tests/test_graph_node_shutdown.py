"""A node process started through ``rov_msgs_py.node_runtime.run_node`` whose teardown hangs
after SIGINT ends by its shutdown watchdog, with the stack of where it hung in its log, well
inside the launcher's 10 s SIGINT grace period (rov_msgs_py.shutdown_watchdog)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from rov_msgs_py.shutdown_watchdog import DEFAULT_TIMEOUT_S, EXIT_SHUTDOWN_WATCHDOG

CHILD = """
import sys, threading
from rclpy.node import Node
from rov_msgs_py import node_runtime

class HangsInClose(Node):
    def __init__(self):
        super().__init__("hangs_in_close", **node_runtime.node_options())
        print("READY", flush=True)

    def close(self):
        threading.Event().wait()  # a teardown that never returns

sys.exit(node_runtime.run_node(HangsInClose, name="hangs_in_close"))
"""


def test_sigint_with_a_hung_teardown_ends_by_the_watchdog(ros_domain_id) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD],
        env=ros_domain_id.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "READY"
        time.sleep(0.5)  # in the executor's wait
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        wall = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == EXIT_SHUTDOWN_WATCHDOG, err[-2000:]
    assert "shutdown not finished" in err
    assert "in close" in err  # faulthandler's dump names the hung frame
    assert DEFAULT_TIMEOUT_S <= wall < 10.0, wall
