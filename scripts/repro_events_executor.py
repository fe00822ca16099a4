#!/usr/bin/env python3
"""Minimal reproduction: rclpy 7.1's EventsExecutor, spin() vs a spin_once loop (docs/executors.md).

    repro_events_executor.py [--seconds 3]

A publisher process (SingleThreadedExecutor, 15 Hz std_msgs/Int64) and, one after the other,
three subscriber processes on the EventsExecutor:

- ``spin``: ``executor.spin()``; the subscriber is stopped by SIGINT after the publisher ends
  and by SIGKILL 2 s later if SIGINT did not stop it;
- ``spin_once``: ``while ok: executor.spin_once(timeout_sec=0.5)``;
- ``info``: the spin_once loop with a (msg, MessageInfo) callback.

Each line reports messages sent / received and how the subscriber ended.
Run it after ``. scripts/ros_env.sh --`` (a private ROS_DOMAIN_ID, loopback discovery).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

ROLE_ENV = "REPRO_ROLE"


def _publisher(seconds: float) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Int64

    rclpy.init()
    node = rclpy.create_node("repro_pub")
    pub = node.create_publisher(Int64, "/repro", 10)
    sent = [0]

    def tick() -> None:
        sent[0] += 1
        pub.publish(Int64(data=sent[0]))

    node.create_timer(1.0 / 15.0, tick)
    ex = SingleThreadedExecutor()
    t_match = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0 and time.monotonic() < t_match:
        time.sleep(0.05)  # publish only once the subscriber is matched: none is lost to discovery
    ex.add_node(node)
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(0.5)  # the last messages on their way
    print(f"sent={sent[0]}", flush=True)
    return 0


def _subscriber(mode: str) -> int:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import Int64

    rclpy.init()
    node = rclpy.create_node("repro_sub")
    got = [0]

    def cb(_msg: Int64) -> None:
        got[0] += 1
        print(f"got={got[0]}", flush=True)  # printed per message: spin() may never return

    def cb_info(_msg: Int64, _info: object) -> None:
        cb(_msg)

    node.create_subscription(Int64, "/repro", cb_info if mode == "info" else cb, 10)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        if mode == "spin":
            ex.spin()
        else:
            while rclpy.ok():
                ex.spin_once(timeout_sec=0.5)
    except KeyboardInterrupt:
        print("ended=KeyboardInterrupt", flush=True)
    except Exception as exc:  # the point of the reproduction: report, do not hide
        print(f"ended={type(exc).__name__}: {exc}", flush=True)
    return 0


def main() -> int:
    role = os.environ.get(ROLE_ENV)
    seconds = float(sys.argv[sys.argv.index("--seconds") + 1]) if "--seconds" in sys.argv else 3.0
    if not seconds > 0:
        print(f"repro_events_executor: --seconds = {seconds}: must be > 0", file=sys.stderr)
        return 2
    if role == "pub":
        return _publisher(seconds)
    if role:
        return _subscriber(role)
    for mode in ("spin", "spin_once", "info"):
        env = {**os.environ, ROLE_ENV: mode}
        sub = subprocess.Popen(
            [sys.executable, __file__], env=env, stdout=subprocess.PIPE, text=True
        )
        time.sleep(1.0)  # the subscriber's discovery
        pub = subprocess.run(
            [sys.executable, __file__, "--seconds", str(seconds)],
            env={**os.environ, ROLE_ENV: "pub"},
            capture_output=True,
            text=True,
            check=False,
        )
        sub.send_signal(signal.SIGINT)
        how = "SIGINT"
        try:
            out, _ = sub.communicate(timeout=2.0)
        except subprocess.TimeoutExpired:
            how = "SIGKILL (SIGINT ignored)"
            sub.kill()
            out, _ = sub.communicate()
        received = sum(1 for line in out.splitlines() if line.startswith("got="))
        ended = next((ln for ln in out.splitlines() if ln.startswith("ended=")), "")
        sent = pub.stdout.strip().removeprefix("sent=")
        print(f"{mode:<10} sent={sent} received={received} stopped_by={how} {ended}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
