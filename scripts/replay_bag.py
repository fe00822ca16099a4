#!/usr/bin/env python3
"""Republish a recorded bag (raw CDR, recorded QoS) at its recorded timing, with /clock.

    replay_bag.py BAG [--rate R] [--topics T [T ...]] [--start-paused] [--wait-matched-s S]
                  [--domain-id D]
    replay_bag.py BAG --lockstep [--topics T ...] [--expect TOPIC:P:S ...] [--ack-out F.npz]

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

``--lockstep`` replays sample by sample instead of by the clock, the way the simulator drives
the graph (docs/decisions.md, time): the messages are grouped by their header stamp t_k; for each
sample
/clock = t_k and the sample's messages go out, then the replay waits for ``--ack-topic``
(/rov/wrench) stamped t_k before sample k+1 (re-sending the sample every ``--resend-s`` while
no answer came, giving up on it after ``--ack-timeout-s``). Before sample 0 it waits (at most
``--wait-matched-s``, default 30 s here) until every replayed topic has at least
``--min-subscribers`` matched subscriptions, the ack topic has a matched publisher, and every
``--expect topic:P:S`` entry has at least P publishers and S subscribers in the graph (the
control nodes' own topics, so that their matches exist too), then ``--settle-s``. The answers
can be written with ``--ack-out`` (npz: t_ns, wrench). Deterministic and as fast as the nodes.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import time
from pathlib import Path
from typing import Any

from rov_bringup import cli
from rov_msgs_py import mcap_io, qos, topics

CLOCK_TOPIC = topics.CLOCK


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="time scale, > 0 (2 = twice as fast)")
    p.add_argument("--topics", nargs="+", default=None, help="topics to replay (default: all)")
    p.add_argument("--start-paused", action="store_true", help="wait for Enter before starting")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument("--wait-matched-s", type=float, default=0.0, help="wait for subscribers")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: env)")
    p.add_argument("--lockstep", action="store_true", help="sample by sample, acknowledged")
    p.add_argument("--ack-topic", default=topics.ROV_WRENCH, help="lockstep acknowledgement")
    p.add_argument("--ack-timeout-s", type=float, default=30.0, help="lockstep: give up after")
    p.add_argument("--resend-s", type=float, default=0.25, help="lockstep: re-send period")
    p.add_argument("--settle-s", type=float, default=1.0, help="lockstep: wait after matching")
    p.add_argument("--min-subscribers", type=int, default=1, help="lockstep: per replayed topic")
    p.add_argument("--expect", nargs="*", default=[], help="lockstep: 'topic:P:S' graph counts")
    p.add_argument("--ack-out", type=Path, default=None, help="lockstep: write answers (npz)")
    args = p.parse_args(argv)
    if not args.rate > 0:
        p.error(f"--rate = {args.rate}: must be > 0")
    if args.wait_matched_s < 0:
        p.error(f"--wait-matched-s = {args.wait_matched_s}: must be >= 0")
    for name in ("ack_timeout_s", "resend_s"):
        if not getattr(args, name) > 0:
            p.error(f"--{name.replace('_', '-')} = {getattr(args, name)}: must be > 0")
    if args.settle_s < 0 or args.min_subscribers < 0:
        p.error("--settle-s and --min-subscribers must be >= 0")
    try:
        args.expect = [parse_expect(e) for e in args.expect]
    except ValueError as exc:
        p.error(str(exc))
    return args


def parse_expect(entry: str) -> tuple[str, int, int]:
    """'topic:P:S' -> (topic, P, S)."""
    parts = entry.split(":")
    if len(parts) != 3 or not parts[0].startswith("/"):
        raise ValueError(f"--expect {entry!r}: must be '/topic:P:S'")
    try:
        return parts[0], int(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"--expect {entry!r}: P and S must be integers") from None


def cdr_header_stamp_ns(data: bytes) -> int:
    """Header stamp of a CDR-serialised message whose first field is std_msgs/Header: after the
    4-byte encapsulation (byte 1: 1 = little endian) come int32 sec and uint32 nanosec."""
    order = "<" if data[1] == 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def _replayed_topics(
    info: mcap_io.BagInfo, topic_filter: list[str] | None, without_clock: bool
) -> list[str]:
    """The bag's topics to replay, in its order (``topic_filter``: only those; ``without_clock``:
    not its /clock, which the replay publishes itself); SystemExit for a topic not in the bag."""
    wanted = [t for t in info.topics if topic_filter is None or t in topic_filter]
    unknown = sorted(set(topic_filter or ()) - set(info.topics))
    if unknown:
        raise SystemExit(f"replay_bag: topics not in the bag: {', '.join(unknown)}")
    return [t for t in wanted if t != CLOCK_TOPIC] if without_clock else wanted


def _playback_publishers(node: Any, info: mcap_io.BagInfo, wanted: list[str]) -> dict[str, Any]:
    """A publisher per replayed topic, with the QoS it was recorded with (qos.playback_qos)."""
    pubs = {}
    for t in wanted:
        spec = qos.playback_qos(info.qos.get(t) or [], t)
        pubs[t] = node.create_publisher(
            mcap_io.message_class(info.topics[t]), t, qos.to_rclpy(spec)
        )
    return pubs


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
    wanted = _replayed_topics(info, topic_filter, without_clock=publish_clock)
    rclpy.init(domain_id=domain_id) if domain_id is not None else rclpy.init()
    node = rclpy.create_node("bag_replay")
    try:
        pubs = _playback_publishers(node, info, wanted)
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


def replay_lockstep(
    bag: Path,
    topic_filter: list[str] | None,
    domain_id: int | None = None,
    ack_topic: str = topics.ROV_WRENCH,
    ack_timeout_s: float = 30.0,
    resend_s: float = 0.25,
    wait_matched_s: float = 30.0,
    min_subscribers: int = 1,
    expect: list[tuple[str, int, int]] | None = None,
    settle_s: float = 1.0,
) -> dict[str, Any]:
    """Lockstep replay (module docstring); returns samples, answers {t_ns: (6,)}, missed."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import numpy as np
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from rov_msgs_py import conversions

    info = mcap_io.bag_info(bag)
    wanted = _replayed_topics(info, topic_filter, without_clock=True)
    samples: dict[int, list[tuple[str, bytes]]] = {}
    for m in mcap_io.read_bag(bag, wanted, decode=False):
        samples.setdefault(cdr_header_stamp_ns(m.data), []).append((m.topic, m.data))
    rclpy.init(domain_id=domain_id) if domain_id is not None else rclpy.init()
    node = rclpy.create_node("bag_replay", start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    answers: dict[int, np.ndarray] = {}

    def on_ack(msg: WrenchStamped) -> None:
        t_ns, tau = conversions.wrench_from_msg(msg)
        answers.setdefault(t_ns, tau)

    try:
        pubs = _playback_publishers(node, info, wanted)
        clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, qos.to_rclpy(qos.CLOCK))
        ack_sub = node.create_subscription(
            WrenchStamped, ack_topic, on_ack, qos.to_rclpy(qos.qos_for(ack_topic).with_depth(100))
        )

        def lacking() -> list[str]:
            out = [
                f"{t} matched subscribers {p.get_subscription_count()}/{min_subscribers}"
                for t, p in pubs.items()
                if p.get_subscription_count() < min_subscribers
            ]
            if ack_sub.get_publisher_count() < 1:
                out.append(f"{ack_topic} matched publishers 0/1")
            for t, n_pub, n_sub in expect or []:
                have_p, have_s = node.count_publishers(t), node.count_subscribers(t)
                if have_p < n_pub or have_s < n_sub:
                    out.append(f"{t} publishers {have_p}/{n_pub} subscribers {have_s}/{n_sub}")
            return out

        t_end = time.monotonic() + wait_matched_s
        while lacking() and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)
        missing = lacking()
        if missing:
            raise SystemExit(f"replay_bag: graph not matched: {'; '.join(missing)}")
        t_settle = time.monotonic() + settle_s
        while time.monotonic() < t_settle:
            executor.spin_once(timeout_sec=0.05)

        clock = Clock()
        missed = 0
        wall0 = time.monotonic()
        for t_ns in sorted(samples):
            clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 1_000_000_000)

            def send(t_ns: int = t_ns) -> None:
                clock_pub.publish(clock)
                for topic, data in samples[t_ns]:
                    pubs[topic].publish(data)  # raw CDR bytes, as recorded

            send()
            now = time.monotonic()
            give_up, resend_at = now + ack_timeout_s, now + resend_s
            while t_ns not in answers:
                now = time.monotonic()
                if now >= give_up:
                    missed += 1
                    break
                if now >= resend_at:
                    send()  # nodes that have the sample reject the duplicate
                    resend_at = now + resend_s
                executor.spin_once(timeout_sec=min(resend_s, 0.05))
        wall = time.monotonic() - wall0
        for _ in range(10):  # late answers of the last sample
            executor.spin_once(timeout_sec=0.02)
        return {"samples": len(samples), "answers": answers, "missed": missed, "wall_s": wall}
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.shutdown()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.lockstep:
        try:
            result = replay_lockstep(
                args.bag,
                args.topics,
                args.domain_id,
                args.ack_topic,
                args.ack_timeout_s,
                args.resend_s,
                args.wait_matched_s or 30.0,
                args.min_subscribers,
                args.expect,
                args.settle_s,
            )
        except KeyboardInterrupt:
            return 130
        if args.ack_out is not None:
            import numpy as np

            stamps = sorted(result["answers"])
            np.savez(
                args.ack_out,
                t_ns=np.array(stamps, dtype=np.int64),
                wrench=np.array([result["answers"][t] for t in stamps]).reshape(-1, 6),
            )
        print(
            f"replay_bag: lockstep, {result['samples']} samples, "
            f"{len(result['answers'])} answers, {result['missed']} missed, "
            f"{result['wall_s']:.2f} s wall",
            file=sys.stderr,
        )
        return 0 if result["missed"] == 0 else 1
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
    sys.exit(cli.run(main))
