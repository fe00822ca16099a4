"""Damaged bags: CRC-checked reading, one-line errors, recover_bag without ROS, ensure_bag_closed.

A seeded bag is written with the project's writer in small chunks (several messages each), then
damaged: 32 bytes overwritten inside a chunk, the file cut in half, a writer SIGKILLed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore
from rov_msgs_py import cbf_state, mcap_io, qos, stamps, topic_series, topics
from rov_msgs_py import conversions as cv

K = 60  # samples; 3 messages each
CHUNK_SIZE = 4096
SRC_ROOT = Path(__file__).resolve().parents[1] / "ros_ws" / "src"


def _write(bag_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    eta = rng.normal(size=(K, 6)) * [1, 1, 1, 0.1, 0.1, 0.5]
    nu = rng.normal(size=(K, 6))
    with mcap_io.BagWriter(bag_dir, chunk_size=CHUNK_SIZE, flush_period_s=1e6) as w:
        for k in range(K):
            t = stamps.sample_time_ns(k, 15.0)
            w.write_message(
                topics.ROV_ODOMETRY, cv.odometry_to_msg(t, eta[k], nu[k]), t, qos=qos.SENSOR
            )
            w.write_message(topics.ROV_WRENCH, cv.wrench_to_msg(t, nu[k] * 10), t, qos=qos.COMMAND)
            values = {label: float(k) for label in cbf_state.CBF_STATE_LABELS}
            w.write_message(topics.ROV_CBF_STATE, cbf_state.to_msg(values), t, qos=qos.DIAGNOSTIC)
    return eta, nu


def _chunks(mcap: Path) -> list[tuple[int, int, int]]:
    """(start offset, length, message count) of every chunk, from the intact file's index."""
    out = []
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            n = sum(isinstance(r, Message) for r in breakup_chunk(chunk, validate_crc=True))
            out.append((ci.chunk_start_offset, ci.chunk_length, n))
    return out


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, tuple[np.ndarray, np.ndarray]]:
    bag_dir = tmp_path_factory.mktemp("damage") / "good"
    return bag_dir, _write(bag_dir)


def _copy(good_dir: Path, dst: Path) -> Path:
    shutil.copytree(good_dir, dst)
    return dst


def _no_ros_env() -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("ROS_", "RMW_", "AMENT_", "COLCON_", "RCUTILS_", "FASTRTPS_"))
    }
    env["PYTHONPATH"] = os.pathsep.join(
        str(SRC_ROOT / p) for p in ("rov_sim", "rov_control", "rov_msgs_py")
    )
    return env


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rov_msgs_py.recover_bag", *args],
        env=env or _no_ros_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_good_bag_has_crcs_and_several_messages_per_chunk(good) -> None:
    bag_dir, _ = good
    mcap = bag_dir / "good_0.mcap"
    chunks = _chunks(mcap)
    assert len(chunks) >= 8 and all(n >= 3 for *_, n in chunks[2:])  # 0, 1 hold the schemas
    assert sum(n for *_, n in chunks) == 3 * K
    with open(mcap, "rb") as f:
        opened = mcap_io._open_checked(f, mcap, data_crc=True)
    assert opened.footer.summary_crc != 0
    assert mcap_io.verify_bag(bag_dir) == 3 * K


def test_overwritten_chunk_bytes_raise_and_can_be_skipped(good, tmp_path: Path) -> None:
    bag_dir = _copy(good[0], tmp_path / "hit")
    mcap = bag_dir / "good_0.mcap"
    chunks = _chunks(mcap)
    start, length, n_hit = chunks[3]
    offset = start + length // 2
    data = bytearray(mcap.read_bytes())
    noise = np.random.default_rng(11).integers(0, 256, 32, dtype=np.uint8).tobytes()
    assert noise != bytes(data[offset : offset + 32])
    data[offset : offset + 32] = noise
    mcap.write_bytes(bytes(data))

    it = mcap_io.read_bag(bag_dir)
    with pytest.raises(mcap_io.BagCorruptError) as err:
        next(it)  # fails before the first message: no value of the file is used
    msg = str(err.value)
    assert "\n" not in msg and str(mcap) in msg and "CRC mismatch" in msg
    assert "python -m rov_msgs_py.recover_bag" in msg
    with pytest.raises(mcap_io.BagCorruptError, match="CRC"):
        topic_series.load_series(bag_dir)
    stats = mcap_io.ReadStats()
    msgs = list(mcap_io.read_bag(bag_dir, on_corrupt="skip", stats=stats))
    assert (stats.chunks_skipped, stats.messages_skipped) == (1, n_hit)
    assert stats.chunks_read == len(chunks) - 1
    assert len(stats.problems) == 1
    assert stats.problems[0].startswith(f"chunk at byte {start} is corrupt (CRCValidationError")
    assert len(msgs) == stats.messages_read == 3 * K - n_hit
    eta, nu = good[1]
    index = {stamps.sample_time_ns(k, 15.0): k for k in range(K)}
    for m in msgs:  # every value that comes through is the written one
        k = index[m.log_time_ns]
        if m.topic == topics.ROV_ODOMETRY:
            s = cv.odometry_from_msg(m.msg)
            assert np.array_equal(s.nu, nu[k]) and np.array_equal(s.eta[:3], eta[k, :3])
        elif m.topic == topics.ROV_WRENCH:
            assert np.array_equal(cv.wrench_from_msg(m.msg)[1], nu[k] * 10)
    assert mcap_io.bag_info(bag_dir).message_count == 3 * K  # summary is intact

    out = tmp_path / "fixed"
    report = mcap_io.recover_bag(bag_dir, out)
    assert (report.recovered, report.dropped, report.expected, report.bad_chunks) == (
        3 * K - n_hit,
        n_hit,
        3 * K,
        1,
    )
    assert mcap_io.verify_bag(out) == 3 * K - n_hit
    assert mcap.read_bytes() == bytes(data)  # --out leaves the source alone


def test_truncated_bag_error_and_recovery_without_ros(good, tmp_path: Path) -> None:
    bag_dir = _copy(good[0], tmp_path / "cut")
    mcap = bag_dir / "good_0.mcap"
    mcap = mcap.rename(bag_dir / "cut_0.mcap")
    meta = (bag_dir / "metadata.yaml").read_text().replace("good_0.mcap", "cut_0.mcap")
    (bag_dir / "metadata.yaml").write_text(meta)
    original = list(mcap_io.read_bag(bag_dir, decode=False))
    chunks = _chunks(mcap)
    size = mcap.stat().st_size
    cut = size // 2
    with open(mcap, "r+b") as f:
        f.truncate(cut)
    n_complete = sum(n for s, length, n in chunks if s + length <= cut)
    assert 0 < n_complete < 3 * K

    for call in (lambda: list(mcap_io.read_bag(bag_dir)), lambda: mcap_io.bag_info(bag_dir)):
        with pytest.raises(mcap_io.BagTruncatedError) as err:
            call()
        msg = str(err.value)
        assert "\n" not in msg and "truncated" in msg
        assert f"python -m rov_msgs_py.recover_bag {bag_dir}" in msg

    proc = _cli(str(bag_dir))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and proc.stdout.count("\n") == 1
    assert f"recovered {n_complete} messages" in proc.stdout
    assert f"dropped {3 * K - n_complete}, expected {3 * K}" in proc.stdout
    assert sorted(p.name for p in bag_dir.iterdir()) == [
        "cut_0.mcap",
        "cut_0.mcap.damaged",
        "metadata.yaml",
    ]
    assert not list(tmp_path.glob(".*recovering*"))

    got = list(mcap_io.read_bag(bag_dir, decode=False))
    assert len(got) == n_complete
    assert [(m.topic, m.log_time_ns, m.data) for m in got] == [
        (m.topic, m.log_time_ns, m.data) for m in original[:n_complete]
    ]
    info = mcap_io.bag_info(bag_dir)
    assert info.qos[topics.ROV_ODOMETRY] == [qos.SENSOR]
    assert info.topics[topics.ROV_WRENCH] == topics.WRENCH_TYPE
    md = mcap_io.read_metadata_yaml(bag_dir)
    assert md["message_count"] == n_complete
    assert md["custom_data"]["recovered_from"] == "cut_0.mcap"
    with open(bag_dir / "cut_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    with open(good[0] / "good_0.mcap", "rb") as f:
        good_summary = make_reader(f).get_summary()
    assert {c.topic: c.metadata for c in summary.channels.values()} == {
        c.topic: c.metadata for c in good_summary.channels.values()
    }
    assert {s.name: s.data for s in summary.schemas.values()} == {
        s.name: s.data for s in good_summary.schemas.values()
    }

    # rosbags: the rosbag2 reader and AnyReader with the Jazzy typestore
    with Rosbag2Reader(bag_dir) as r:
        assert r.message_count == n_complete
        conns = {c.topic: c for c in r.connections}
        assert conns[topics.ROV_ODOMETRY].ext.offered_qos_profiles[0].depth == qos.SENSOR.depth
    store = get_typestore(Stores.ROS2_JAZZY)
    n_odom = 0
    with AnyReader([bag_dir], default_typestore=store) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == topics.ROV_ODOMETRY:
                n_odom += 1
                assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert n_odom == sum(m.topic == topics.ROV_ODOMETRY for m in got)
    # mcap_ros2 decoding from the copied ros2msg schemas
    n = 0
    with open(bag_dir / "cut_0.mcap", "rb") as f:
        for _, channel, _, msg in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            n += 1
            if channel.topic == topics.ROV_ODOMETRY:
                assert msg.header.frame_id == "map_ned"
    assert n == n_complete


def test_failed_recovery_leaves_nothing_and_retry_works(
    good, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag_dir = tmp_path / "run"
    bag_dir.mkdir()
    part = bag_dir / "run_0.mcap.part"
    part.write_bytes((good[0] / "good_0.mcap").read_bytes()[:20000])
    (tmp_path / "run.recovering").mkdir()  # what the old recover_bag left behind
    before = part.read_bytes()
    calls = {"n": 0}
    real = mcap_io.BagWriter.write_raw

    def failing(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] > 5:
            raise OSError(28, "No space left on device")
        return real(self, *a, **kw)

    monkeypatch.setattr(mcap_io.BagWriter, "write_raw", failing)
    with pytest.raises(OSError, match="No space"):
        mcap_io.recover_bag(bag_dir)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "run.recovering"]
    assert [p.name for p in bag_dir.iterdir()] == ["run_0.mcap.part"]
    assert part.read_bytes() == before
    monkeypatch.setattr(mcap_io.BagWriter, "write_raw", real)
    report = mcap_io.recover_bag(bag_dir)
    assert report.recovered > 5 and report.expected is None and report.tail_bytes > 0
    assert sorted(p.name for p in bag_dir.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    assert mcap_io.verify_bag(bag_dir) == report.recovered


KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    from rov_msgs_py import conversions as cv, mcap_io, qos, topics
    w = mcap_io.BagWriter(sys.argv[1], flush_period_s=1e6)
    for k in range(47):
        w.write_message(topics.ROV_WRENCH, cv.wrench_to_msg(k, np.full(6, k)), k, qos=qos.COMMAND)
        if (k + 1) % 10 == 0:
            w.flush()
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_ensure_bag_closed_recovers_a_killed_writer(good, tmp_path: Path) -> None:
    bag_dir = tmp_path / "killed"
    env = dict(os.environ)
    env["PYTHONPATH"] = _no_ros_env()["PYTHONPATH"]
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(bag_dir)], env=env, timeout=120)
    assert proc.returncode == -9
    assert [p.name for p in bag_dir.iterdir()] == ["killed_0.mcap.part"]
    report = mcap_io.ensure_bag_closed(bag_dir)
    assert report is not None
    assert (report.recovered, report.dropped, report.bad_chunks, report.tail_bytes) == (40, 0, 0, 0)
    assert sorted(p.name for p in bag_dir.iterdir()) == ["killed_0.mcap", "metadata.yaml"]
    got = [cv.wrench_from_msg(m.msg) for m in mcap_io.read_bag(bag_dir)]
    assert [t for t, _ in got] == list(range(40))
    assert np.array_equal(got[-1][1], np.full(6, 39.0))
    assert mcap_io.read_metadata_yaml(bag_dir)["message_count"] == 40
    assert mcap_io.ensure_bag_closed(bag_dir) is None

    # Killed between the rename and metadata.yaml: rebuilt from the MCAP's rosbag2 record.
    closed = _copy(good[0], tmp_path / "good")
    want = (closed / "metadata.yaml").read_text()
    (closed / "metadata.yaml").unlink()
    report = mcap_io.ensure_bag_closed(closed)
    assert report is not None and report.recovered == 3 * K
    assert (closed / "metadata.yaml").read_text() == want
    with pytest.raises(FileNotFoundError):
        mcap_io.ensure_bag_closed(tmp_path / "nothing")


def test_cli_user_errors_are_one_line_exit_2(good, tmp_path: Path) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("these are not the bytes you are looking for\n")
    cases = [
        (str(tmp_path / "missing"), "no such bag directory or file"),
        (str(text), "not an MCAP file"),
        (str(good[0]), "nothing to recover"),
    ]
    for arg, needle in cases:
        proc = _cli(arg)
        assert proc.returncode == 2, (arg, proc.stderr)
        assert proc.stdout == "" and proc.stderr.count("\n") == 1, proc.stderr
        assert needle in proc.stderr and "Traceback" not in proc.stderr
    proc = _cli()
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    proc = _cli(str(good[0]), "--check")
    assert proc.returncode == 0 and f"ok, {3 * K} messages" in proc.stdout
