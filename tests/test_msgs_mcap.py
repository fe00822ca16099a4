"""MCAP bags written by rov_msgs_py.mcap_io, read back by it, by rosbags and by mcap_ros2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rov_msgs_py import cbf_state, mcap_io, msgdef, qos, stamps, topic_series, topics
from rov_msgs_py import conversions as cv

K = 40
RECORDED = (topics.CLOCK, topics.ROV_ODOMETRY, topics.ROV_WRENCH, topics.ROV_CBF_STATE)


def _write_bag(bag_dir: Path) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    eta = rng.normal(size=(K, 6)) * [1, 1, 1, 0.1, 0.1, 0.5]
    nu = rng.normal(size=(K, 6))
    tau = rng.normal(size=(K, 6)) * 100
    with mcap_io.BagWriter(bag_dir, flush_period_s=1e-9) as w:
        w.add_topic(topics.ROV_WRENCH, topics.WRENCH_TYPE, qos.COMMAND)
        for k in range(K):
            t = stamps.sample_time_ns(k, 15.0)
            w.write_message(topics.CLOCK, cv.clock_to_msg(t), t, qos=qos.CLOCK)
            w.write_message(
                topics.ROV_ODOMETRY, cv.odometry_to_msg(t, eta[k], nu[k]), t, qos=qos.SENSOR
            )
            w.write_raw(topics.ROV_WRENCH, serialize_message(cv.wrench_to_msg(t, tau[k])), t, t + 1)
            values = {label: float(k) for label in cbf_state.CBF_STATE_LABELS}
            values["stamp_s"] = stamps.ns_to_seconds(t)
            w.write_message(
                topics.ROV_CBF_STATE,
                cbf_state.to_msg(values, formulation="paper"),
                t,
                qos=qos.DIAGNOSTIC,
            )
    return {"eta": eta, "nu": nu, "tau": tau}


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, np.ndarray]]:
    bag_dir = tmp_path_factory.mktemp("bags") / "run1"
    return bag_dir, _write_bag(bag_dir)


def test_layout_and_metadata(bag: tuple[Path, dict]) -> None:
    bag_dir, _ = bag
    assert sorted(p.name for p in bag_dir.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    meta = mcap_io.read_metadata_yaml(bag_dir)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == 4 * K and meta["relative_file_paths"] == ["run1_0.mcap"]
    assert meta["duration"]["nanoseconds"] == stamps.sample_time_ns(K - 1, 15.0)
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    assert counts == {
        t: K for t in (topics.CLOCK, topics.ROV_ODOMETRY, topics.ROV_WRENCH, topics.ROV_CBF_STATE)
    }
    with open(bag_dir / "run1_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    odom_schema = next(s for s in summary.schemas.values() if s.name == "nav_msgs/msg/Odometry")
    text = odom_schema.data.decode()
    assert text == msgdef.full_definition("nav_msgs/msg/Odometry")
    assert text.count("=" * 80 + "\nMSG: ") == 9
    assert "\nMSG: builtin_interfaces/Time\n" in text
    state = next(s for s in summary.schemas.values() if s.name == "rov_interfaces/msg/CbfState")
    assert state.data.decode() == msgdef.full_definition("rov_interfaces/msg/CbfState")
    assert state.data.decode().count("=" * 80 + "\nMSG: ") == 2
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert qos.parse_offered_qos_profiles(ch.metadata["offered_qos_profiles"]) == [
            qos.qos_for(ch.topic)
        ]
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
    assert [m.name for m in summary.metadata_indexes] == ["rosbag2"]


def test_own_reader_and_series(bag: tuple[Path, dict]) -> None:
    bag_dir, ref = bag
    msgs = list(mcap_io.read_bag(bag_dir, [topics.ROV_WRENCH]))
    assert len(msgs) == K
    assert [m.log_time_ns for m in msgs] == [stamps.sample_time_ns(k, 15.0) for k in range(K)]
    assert all(m.publish_time_ns == m.log_time_ns + 1 for m in msgs)
    assert np.array_equal(np.array([cv.wrench_from_msg(m.msg)[1] for m in msgs]), ref["tau"])
    info = mcap_io.bag_info(bag_dir)
    assert info.message_count == 4 * K and set(info.counts.values()) == {K}
    series = topic_series.load_series(bag_dir)
    assert np.array_equal(series[topics.ROV_ODOMETRY]["nu"], ref["nu"])
    assert np.array_equal(series[topics.ROV_ODOMETRY]["eta"][:, :3], ref["eta"][:, :3])
    assert np.allclose(series[topics.ROV_ODOMETRY]["eta"][:, 3:], ref["eta"][:, 3:], atol=1e-14)
    assert np.array_equal(series[topics.ROV_WRENCH]["tau"], ref["tau"])
    assert np.array_equal(series[topics.ROV_CBF_STATE]["gamma"], np.arange(K, dtype=float))
    assert np.array_equal(
        series[topics.ROV_CBF_STATE]["t_ns"], [stamps.sample_time_ns(k, 15.0) for k in range(K)]
    )
    assert list(series[topics.ROV_CBF_STATE]["formulation"]) == ["paper"] * K
    assert np.array_equal(
        series[topics.CLOCK]["t_ns"], [stamps.sample_time_ns(k, 15.0) for k in range(K)]
    )


def test_rosbags_reads_identical(bag: tuple[Path, dict]) -> None:
    bag_dir, ref = bag
    store = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag_dir], default_typestore=store) as reader:
        assert reader.message_count == 4 * K
        conns = {c.topic: c for c in reader.connections}
        assert conns[topics.ROV_ODOMETRY].msgcount == K
        assert conns[topics.ROV_ODOMETRY].ext.offered_qos_profiles[0].depth == 10
        assert conns[topics.ROV_CBF_STATE].msgtype == "rov_interfaces/msg/CbfState"
        nu, tau, gamma = [], [], []
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == topics.ROV_CBF_STATE:
                # rosbags knows the custom type only from the definition embedded in the bag.
                gamma.append(msg.gamma)
                assert msg.active is (len(gamma) > 1) and msg.formulation == "paper"
                assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            if conn.topic == topics.ROV_ODOMETRY:
                lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
                nu.append([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])
            elif conn.topic == topics.ROV_WRENCH:
                f, m = msg.wrench.force, msg.wrench.torque
                tau.append([f.x, f.y, f.z, m.x, m.y, m.z])
                assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert np.array_equal(np.array(nu), ref["nu"]) and np.array_equal(np.array(tau), ref["tau"])
    assert gamma == list(map(float, range(K)))


def test_mcap_ros2_decoder_reads_identical(bag: tuple[Path, dict]) -> None:
    bag_dir, _ = bag
    counts: dict[str, int] = {}
    gamma = []
    with open(bag_dir / "run1_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == topics.ROV_CBF_STATE:
                # Decoded from the schema text embedded in the bag (no rov_interfaces needed).
                assert type(msg).__name__ == "CbfState" and msg.formulation == "paper"
                assert msg.header.frame_id == "base_link_fsd"
                gamma.append(msg.gamma)
            if channel.topic == topics.ROV_ODOMETRY:
                assert msg.header.frame_id == "map_ned"
    assert counts == {
        t: K for t in (topics.CLOCK, topics.ROV_ODOMETRY, topics.ROV_WRENCH, topics.ROV_CBF_STATE)
    }
    assert gamma == list(map(float, range(K)))


def test_unclosed_bag_is_detectable_and_recoverable(tmp_path: Path) -> None:
    bag_dir = tmp_path / "crashed"
    w = mcap_io.BagWriter(bag_dir, flush_period_s=1e-9)
    for k in range(10):
        w.write_message(topics.ROV_WRENCH, cv.wrench_to_msg(k, np.full(6, k)), k, qos=qos.COMMAND)
    w._stream.flush()  # simulate a hard kill: data flushed, no footer, no rename
    with pytest.raises(FileNotFoundError, match="recover_bag"):
        list(mcap_io.read_bag(bag_dir))
    report = mcap_io.recover_bag(bag_dir)
    assert (report.recovered, report.dropped, report.bad_chunks) == (10, 0, 0)
    got = [cv.wrench_from_msg(m.msg) for m in mcap_io.read_bag(bag_dir)]
    assert [t for t, _ in got] == list(range(10))
    assert np.array_equal(got[-1][1], np.full(6, 9.0))
    assert mcap_io.read_metadata_yaml(bag_dir)["message_count"] == 10


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="compression"):
        mcap_io.BagWriter(tmp_path / "a", compression="gzip")
    with mcap_io.BagWriter(tmp_path / "b") as w:
        with pytest.raises(KeyError, match="/rov/wrench"):
            w.write_raw("/rov/wrench", b"", 0)
        w.add_topic("/x", "std_msgs/msg/Float64MultiArray")
        with pytest.raises(ValueError, match="already registered"):
            w.add_topic("/x", "nav_msgs/msg/Odometry")
    with pytest.raises(FileExistsError):
        mcap_io.BagWriter(tmp_path / "b")
