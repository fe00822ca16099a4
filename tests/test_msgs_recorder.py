"""Recorder node in a subprocess on a private domain: record, SIGINT/SIGTERM, read the bag."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rov_msgs_py import cbf_state, mcap_io, qos, topics
from rov_msgs_py import conversions as cv

INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE as rclpy reports a discovered endpoint's QoS

N = 12
# What the test's /rov/wrench publisher offers: not the recorder's own subscription QoS
# (reliable, volatile, depth 100), so the bag shows whose QoS it stored.
OFFERED = qos.QosSpec(depth=7, durability="transient_local", deadline_ns=2_000_000_000)


def _start_recorder(out: Path, env: dict[str, str]) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "rov_msgs_py.recorder_node",
        "--ros-args",
        "-p",
        f"output_dir:={out}",
        "-p",
        "bag_name:=rec",
        "-p",
        "flush_period_s:=0.1",
    ]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _thread_niceness(pid: int) -> dict[str, tuple[str, int]]:
    """thread id -> (name, niceness) of every thread of a process (Linux /proc)."""
    out: dict[str, tuple[str, int]] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = task.joinpath("stat").read_text()
            out[task.name] = (
                task.joinpath("comm").read_text().strip(),
                int(stat.rsplit(")", 1)[1].split()[16]),
            )
        except (FileNotFoundError, ProcessLookupError):  # a thread that just ended
            pass
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_records_and_closes_on_signal(tmp_path: Path, ros_domain_id, sig) -> None:
    proc = _start_recorder(tmp_path, ros_domain_id.env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id.domain_id)
    try:
        node = Node("recorder_test_pub", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        from geometry_msgs.msg import WrenchStamped

        pub_w = node.create_publisher(WrenchStamped, topics.ROV_WRENCH, qos.to_rclpy(OFFERED))
        pub_c = node.create_publisher(
            cbf_state.message_class(), topics.ROV_CBF_STATE, qos.to_rclpy(qos.DIAGNOSTIC)
        )
        deadline = time.monotonic() + 30.0
        while (pub_w.get_subscription_count() == 0 or pub_c.get_subscription_count() == 0) and (
            time.monotonic() < deadline
        ):
            ex.spin_once(timeout_sec=0.05)
            assert proc.poll() is None, proc.stdout.read().decode()
        assert pub_w.get_subscription_count() == 1 and pub_c.get_subscription_count() == 1
        # nice_increment (default 10): the recorder yields the CPU to the control chain, with
        # every thread (the middleware's receive threads are woken first by each message). Its
        # subscriptions match before it lowers its priority: wait for that.
        want = min(os.getpriority(os.PRIO_PROCESS, 0) + 10, 19)
        niceness: dict[str, tuple[str, int]] = {}
        while time.monotonic() < deadline:
            niceness = _thread_niceness(proc.pid)
            if len(niceness) > 3 and all(n == want for _c, n in niceness.values()):
                break
            time.sleep(0.05)
        assert len(niceness) > 3 and all(n == want for _c, n in niceness.values()), niceness
        # Discovery is asymmetric: the writer can see the reader before the reader has matched the
        # writer, and a volatile reader drops what arrives in between. Give it a moment.
        time.sleep(1.0)
        for k in range(N):
            pub_w.publish(cv.wrench_to_msg(k * 66_666_667, np.full(6, float(k))))
            vals = {label: float(k) for label in cbf_state.CBF_STATE_LABELS}
            pub_c.publish(cbf_state.to_msg(vals))
        assert pub_w.wait_for_all_acked(Duration(seconds=10.0))
        assert pub_c.wait_for_all_acked(Duration(seconds=10.0))
        time.sleep(0.3)  # acked by the reader's DDS layer; let the node take them from its queue
    finally:
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=30)
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, out.decode()
    bag = tmp_path / "rec"
    assert (bag / "rec_0.mcap").is_file() and not list(bag.glob("*.part"))
    msgs = list(mcap_io.read_bag(bag, [topics.ROV_WRENCH]))
    assert [cv.wrench_from_msg(m.msg)[0] for m in msgs] == [k * 66_666_667 for k in range(N)]
    assert np.array_equal(cv.wrench_from_msg(msgs[-1].msg)[1], np.full(6, N - 1.0))
    gam = [
        cbf_state.from_msg(m.msg)["gamma"] for m in mcap_io.read_bag(bag, [topics.ROV_CBF_STATE])
    ]
    assert gam == [float(k) for k in range(N)]
    meta = mcap_io.read_metadata_yaml(bag)
    assert meta["message_count"] == 2 * N
    assert len(meta["topics_with_message_count"]) == len(topics.ALL_TOPICS)
    # Offered QoS as the publishers declared it, read from the graph (discovery does not carry
    # history and depth: rosbag2 stores them as unknown / 0 too); no publisher -> no profile.
    offered = mcap_io.bag_info(bag).qos
    assert offered[topics.ROV_WRENCH] == [
        qos.QosSpec(
            history="unknown",
            depth=0,
            reliability="reliable",
            durability="transient_local",
            deadline_ns=2_000_000_000,
            lifespan_ns=INFINITE_NS,
            liveliness="automatic",
            liveliness_lease_duration_ns=INFINITE_NS,
        )
    ]
    assert offered[topics.ROV_CBF_STATE][0].durability == "volatile"
    assert offered[topics.ROV_CBF_STATE][0].deadline_ns == INFINITE_NS
    assert offered[topics.ROV_ODOMETRY] == []
    by_name = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert by_name[topics.ROV_WRENCH]["topic_metadata"]["offered_qos_profiles"] == [
        offered[topics.ROV_WRENCH][0].to_rosbag2_dict()
    ]


def test_recorder_rejects_bad_parameters(tmp_path: Path, ros_domain_id) -> None:
    cmd = [
        sys.executable,
        "-m",
        "rov_msgs_py.recorder_node",
        "--ros-args",
        "-p",
        f"output_dir:={tmp_path}",
        "-p",
        "qos_depth:=0",
    ]
    for bad, message in (
        ("qos_depth:=0", b"recorder.qos_depth = 0: must be >= 1"),
        ("nice_increment:=20", b"recorder.nice_increment = 20: must be in 0..19"),
        ("nice_increment:=-1", b"recorder.nice_increment = -1: must be in 0..19"),
    ):
        res = subprocess.run(
            [*cmd[:-1], bad], env=ros_domain_id.env, capture_output=True, timeout=60
        )
        assert res.returncode == 2, bad
        assert message in res.stderr, res.stderr
