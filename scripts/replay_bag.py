#!/usr/bin/env python3
"""Republish a recorded bag (raw CDR, recorded QoS) at its recorded timing, with /clock.

    replay_bag.py BAG [--rate R] [--topics T [T ...]] [--start-paused] [--wait-matched-s S]
                  [--domain-id D]

Messages go out in log-time order, spaced by their recorded log times divided by R; the bytes are
the recorded CDR (no decode/encode round trip, so the replayed values are bit-identical). /clock
is published from the recorded log times (the sim time of the recording, which in lockstep is the
sample stamps) just before each message whose log time advanced, so nodes with use_sim_time run
on the recorded time; a recorded /clock topic is therefore not replayed a second time.

Typical use: re-run the control nodes against a recorded run's sensors,

    replay_bag.py runs/paper/bag --topics /rov/odometry /rov/imu --wait-matched-s 30

with fresh observer, reference, controller and filter nodes (use_sim_time true) on the same
ROS_DOMAIN_ID. ``--start-paused`` waits for Enter on stdin before the first message;
``--wait-matched-s`` waits (at most S s) until every replayed topic has a subscriber.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from rov_msgs_py import mcap_io, qos, topics

CLOCK_TOPIC = topics.CLOCK


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="time scale, > 0 (2 = twice as fast)")
    p.add_argument("--topics", nargs="+", default=None, help="topics to replay (default: all)")
    p.add_argument("--start-paused", action="store_true", help="wait for Enter before starting")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument("--wait-matched-s", type=float, default=0.0, help="wait for subscribers")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: env)")
    args = p.parse_args(argv)
    if not args.rate > 0:
        p.error(f"--rate = {args.rate}: must be > 0")
    if args.wait_matched_s < 0:
        p.error(f"--wait-matched-s = {args.wait_matched_s}: must be >= 0")
    return args


def replay(
    bag: Path,
    rate: float = 1.0,
    topic_filter: list[str] | None = None,
    start_paused: bool = False,
    publish_clock: bool = True,
    wait_matched_s: float = 0.0,
    domain_id: int | None = None,
) -> int:
    """Replay the bag; returns the number of messages published."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rosgraph_msgs.msg import Clock

    info = mcap_io.bag_info(bag)
    wanted = [t for t in info.topics if topic_filter is None or t in topic_filter]
    unknown = sorted(set(topic_filter or ()) - set(info.topics))
    if unknown:
        raise SystemExit(f"replay_bag: topics not in the bag: {', '.join(unknown)}")
    if publish_clock:
        wanted = [t for t in wanted if t != CLOCK_TOPIC]
    rclpy.init(domain_id=domain_id) if domain_id is not None else rclpy.init()
    node = rclpy.create_node("bag_replay")
    try:
        pubs = {}
        for t in wanted:
            profiles = info.qos.get(t) or []
            spec = profiles[0] if profiles else qos.QosSpec()
            pubs[t] = node.create_publisher(
                mcap_io.message_class(info.topics[t]), t, qos.to_rclpy(spec)
            )
        clock_pub = (
            node.create_publisher(Clock, CLOCK_TOPIC, qos.to_rclpy(qos.CLOCK))
            if publish_clock
            else None
        )
        if wait_matched_s > 0:
            t_end = time.monotonic() + wait_matched_s
            while time.monotonic() < t_end and not all(
                p.get_subscription_count() > 0 for p in pubs.values()
            ):
                time.sleep(0.05)
            time.sleep(0.5)  # the subscribers' side of the match
        if start_paused:
            input("replay_bag: paused, press Enter to start ")
        n = 0
        first_log: int | None = None
        last_clock = -1
        wall0 = time.monotonic()
        for m in mcap_io.read_bag(bag, wanted, decode=False):
            if first_log is None:
                first_log = m.log_time_ns
            due = wall0 + (m.log_time_ns - first_log) * 1e-9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None and m.log_time_ns > last_clock:
                last_clock = m.log_time_ns
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(m.log_time_ns, 1_000_000_000)
                clock_pub.publish(msg)
            pubs[m.topic].publish(m.data)  # raw CDR bytes, as recorded
            n += 1
        time.sleep(0.5)  # let reliable writers deliver the tail before the participant goes
        return n
    finally:
        node.destroy_node()
        rclpy.shutdown()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        n = replay(
            args.bag,
            args.rate,
            args.topics,
            args.start_paused,
            not args.no_clock,
            args.wait_matched_s,
            args.domain_id,
        )
    except KeyboardInterrupt:
        return 130
    print(f"replay_bag: published {n} messages from {args.bag}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
