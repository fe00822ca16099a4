"""The live view (rov_bringup.live_view_node) against a Foxglove WebSocket protocol client on
loopback, during a lockstep run of the graph: every graph topic advertised with the bag's schema,
messages that decode with it and equal the recorded ones, a bag identical to a run without the
live view; and the running /sim/status, /sim/clearance, /sim/scene and the log file names.

The client is the protocol's own minimum (docs: the Foxglove WebSocket protocol, JSON ``advertise``
/ ``subscribe`` text frames and binary ``message data`` frames: opcode 1, uint32 subscription id,
uint64 timestamp, payload), written with the ``websockets`` package.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")
websockets_sync = pytest.importorskip("websockets.sync.client")
from mcap_ros2._dynamic import generate_dynamic  # noqa: E402
from rov_bringup import bag_series, graph_run, live_view, metrics  # noqa: E402
from rov_msgs_py import mcap_io, msgdef, topics, wiring  # noqa: E402
from rov_msgs_py.structure import StructureParams  # noqa: E402
from websockets.exceptions import ConnectionClosed  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DURATION_S = 3.0
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


class FoxgloveClient(threading.Thread):
    """Connects once the live view wrote its port, subscribes to every advertised channel and
    keeps the message frames, until stopped."""

    def __init__(self, port_file: Path, timeout_s: float = 120.0) -> None:
        super().__init__(daemon=True)
        self.port_file = port_file
        self.timeout_s = timeout_s
        self.channels: dict[int, dict[str, Any]] = {}
        self.messages: list[tuple[int, int, bytes]] = []  # (channel id, timestamp, payload)
        self.server_info: dict[str, Any] | None = None
        self.subprotocol: str | None = None
        self.error: BaseException | None = None
        self._halt = threading.Event()

    def run(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reported by the test
            self.error = exc

    def _run(self) -> None:
        t_end = time.monotonic() + self.timeout_s
        while not self.port_file.is_file():
            if self._halt.is_set() or time.monotonic() > t_end:
                return
            time.sleep(0.05)
        port = int(self.port_file.read_text().strip())
        subs: dict[int, int] = {}
        with websockets_sync.connect(
            f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=20
        ) as ws:
            self.subprotocol = ws.subprotocol
            while not self._halt.is_set():
                try:
                    frame = ws.recv(timeout=0.1)
                except TimeoutError:
                    continue
                except ConnectionClosed:  # the live view stopped with the graph
                    return
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "serverInfo":
                        self.server_info = msg
                    elif msg.get("op") == "advertise":
                        new = []
                        for ch in msg["channels"]:
                            self.channels[ch["id"]] = ch
                            sub_id = len(subs) + 1
                            subs[sub_id] = ch["id"]
                            new.append({"id": sub_id, "channelId": ch["id"]})
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    continue
                if frame[0] == MESSAGE_DATA:
                    sub_id, stamp = struct.unpack_from("<IQ", frame, 1)
                    self.messages.append((subs[sub_id], stamp, bytes(frame[13:])))

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=10)


def _decode(channel: dict[str, Any], payload: bytes) -> Any:
    return generate_dynamic(channel["schemaName"], channel["schema"])[channel["schemaName"]](
        payload
    )


def _stamp_ns(msg: Any) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _failures(result: graph_run.GraphRunResult) -> list[dict[str, Any]]:
    """The run's node failures but the known stop flake: on a loaded machine a node that did
    not end within 2 s of the first SIGINT is killed by the launcher's repeated SIGINT
    (processes.SIGINT_REPEAT_S) while it tears down (status -2), on main too; see the report of
    issue 21. The recorder's and the simulator's exit are judged in full."""

    def stop_flake(f: dict[str, Any]) -> bool:
        return (
            f["node"] not in ("recorder", "simulator")
            and f["what"] in ("exit_code", "killed_at_stop")
            and ("code -2 at the stop" in f["detail"] or "did not stop on SIGINT" in f["detail"])
        )

    return [f for f in result.node_failures if not stop_flake(f)]


def _bag_messages(bag: Path) -> dict[str, set[str]]:
    """topic -> the set of the messages of a bag (their repr: every field, the header stamps
    included), the wall-clock fields left out (/sim/status: wall times; CbfState.solve_time_us).
    Not the log times: the recorder stamps a message with its own sim clock, which follows
    /clock through another subscription, a race in any run. A set: a lockstep resend of a
    sample (same stamp, same content) is one message."""
    out: dict[str, set[str]] = {}
    for m in mcap_io.read_bag(bag):
        if m.topic == topics.SIM_STATUS:
            continue
        msg = m.msg
        if m.topic == topics.ROV_CBF_STATE:
            msg.solve_time_us = 0.0
        out.setdefault(m.topic, set()).add(repr(msg))
    return out


def test_live_view_serves_the_graph_and_leaves_the_bag_unchanged(
    tmp_path: Path, ros_domain_id: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    log_dir = tmp_path / "ros_log"
    monkeypatch.setenv("ROS_LOG_DIR", str(log_dir))  # the nodes' rcl log files, see below
    overrides = {"simulator": {"status_period_s": 0.1}}
    live_out = tmp_path / "live"
    client = FoxgloveClient(live_out / "live_view_port")
    client.start()
    try:
        live = graph_run.run_graph(
            PAPER,
            live_out,
            duration_s=DURATION_S,
            domain_id=ros_domain_id.domain_id,
            overrides=overrides,
            live=graph_run.LiveView(port=0),
        )
    finally:
        client.stop()
    assert client.error is None, client.error
    assert _failures(live) == [] and live.exit_codes["recorder"] == 0, live.failures
    assert live.exit_codes["simulator"] == 0
    plain = graph_run.run_graph(
        PAPER,
        tmp_path / "plain",
        duration_s=DURATION_S,
        domain_id=ros_domain_id.domain_id,
        overrides=overrides,
    )
    assert _failures(plain) == [] and plain.exit_codes["recorder"] == 0, plain.failures

    # --- every graph topic advertised, with the bag's schema ---
    assert client.subprotocol in SUBPROTOCOLS and client.server_info is not None
    by_topic = {ch["topic"]: ch for ch in client.channels.values()}
    assert set(by_topic) == set(live_view.default_topics())
    for topic, ch in by_topic.items():
        msg_type = topics.TOPIC_TYPES.get(topic) or live_view.GLOBAL_TOPICS[topic]
        assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg", topic
        assert ch["schemaName"] == msg_type
        assert ch["schema"] == msgdef.full_definition(msg_type)

    # --- messages that decode with their schema and equal the recorded ones ---
    received: dict[str, list[Any]] = {}
    for channel_id, _stamp, payload in client.messages:
        ch = client.channels[channel_id]
        received.setdefault(ch["topic"], []).append(_decode(ch, payload))
    for topic in (
        topics.ROV_ODOMETRY,
        topics.ROV_WRENCH,
        topics.ROV_CBF_STATE,
        topics.SIM_CLEARANCE,
        topics.SIM_SCENE,
        topics.SIM_STATUS,
        live_view.ROSOUT,
    ):
        assert received.get(topic), f"no {topic} over the live view"
    recorded = {
        topic: {_stamp_ns(m.msg): m.msg for m in mcap_io.read_bag(live.bag_dir, [topic])}
        for topic in (topics.SIM_CLEARANCE, topics.ROV_CBF_STATE)
    }
    for msg in received[topics.SIM_CLEARANCE]:
        bag_msg = recorded[topics.SIM_CLEARANCE][_stamp_ns(msg)]
        assert (msg.x1_m, msg.clearance_m, msg.delta_1_m) == (
            bag_msg.x1_m,
            bag_msg.clearance_m,
            bag_msg.delta_1_m,
        )
    for msg in received[topics.ROV_CBF_STATE]:
        bag_msg = recorded[topics.ROV_CBF_STATE][_stamp_ns(msg)]
        assert (msg.u_nom, msg.u_safe, msg.gamma) == (bag_msg.u_nom, bag_msg.u_safe, bag_msg.gamma)
    scene = received[topics.SIM_SCENE][-1]
    assert {(m.ns, m.id) for m in scene.markers} >= {("structure", 0), ("hull", 0), ("band", 0)}
    assert all(m.header.frame_id == "map" for m in scene.markers)

    # --- the bag is the same with and without the live view ---
    with_live, without = _bag_messages(live.bag_dir), _bag_messages(plain.bag_dir)
    assert set(with_live) == set(without) == set(topics.ALL_TOPICS) - {topics.SIM_STATUS}
    for topic in with_live:
        assert with_live[topic] == without[topic], topic

    # --- the running /sim/status and its final report ---
    statuses = [json.loads(m.msg.data) for m in mcap_io.read_bag(live.bag_dir, [topics.SIM_STATUS])]
    assert statuses[-1]["final"] is True and statuses[-1]["state"] == "finished"
    assert all(s["final"] is False for s in statuses[:-1])
    running = [s for s in statuses if s["state"] == "running"]
    assert running, [s["state"] for s in statuses]
    done = [s["samples_done"] for s in statuses]
    assert done == sorted(done) and done[-1] == round(DURATION_S * 15)
    series = bag_series.series_from_bag(live.bag_dir)
    m = metrics.compute_metrics(series, -0.15, -0.08, structure=StructureParams())
    final = statuses[-1]
    assert final["in_band_fraction"] == m["time_in_band_after_entry"]
    assert final["min_clearance_m"] == pytest.approx(m["min_clearance_m"], abs=1e-12)
    assert final["t_enter_s"] == pytest.approx(m["t_enter_s"], abs=1e-9)
    assert final["missed_deadlines"] == 0 and final["faults_flagged"] == {}
    assert live.sim_status is not None and live.sim_status["final"] is True
    clearance = list(mcap_io.read_bag(live.bag_dir, [topics.SIM_CLEARANCE]))
    assert {_stamp_ns(c.msg) for c in clearance} == {int(t) for t in series["t_ns"]}
    last = max(clearance, key=lambda c: _stamp_ns(c.msg)).msg
    assert last.in_band_fraction == final["in_band_fraction"]
    assert last.face_x1_m == pytest.approx(last.x1_m + last.clearance_m, abs=1e-15)
    scenes = list(mcap_io.read_bag(live.bag_dir, [topics.SIM_SCENE]))
    # 2 Hz of simulated time from sample 0: t = 0, 0.5, ..., 2.5 s (the grid's first sample
    # at or after each half second).
    assert len({_stamp_ns(s.msg.markers[0]) for s in scenes}) == 6

    # --- log files in the ROS log directory named after the nodes ---
    names = {p.name.rsplit("_", 2)[0] for p in log_dir.glob("*.log")}
    assert set(wiring.GRAPH_NODES) | {graph_run.LIVE_VIEW_NODE} <= names, sorted(names)


def _run_scenario(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_scenario.py"), str(PAPER), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_live_view_user_errors_are_one_line(tmp_path: Path) -> None:
    import socket

    for args, needle in (
        (["--live-view", "70000"], "0..65535"),
        (["--live-view-topics", "/rov/odometry"], "only with --live-view"),
        (["--live-view", "--live-view-topics", "/nope"], "not a graph topic"),
    ):
        out = _run_scenario(*args, "--out", str(tmp_path / "o"), "--quiet")
        assert out.returncode == 2, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1 and needle in out.stderr, out.stderr
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        out = _run_scenario("--live-view", str(port), "--out", str(tmp_path / "p"), "--quiet")
    assert out.returncode == 2 and "cannot listen on" in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "p").exists()  # nothing started


def test_prepare_only_prints_the_launch_command(tmp_path: Path) -> None:
    out = _run_scenario("--prepare-only", "--out", str(tmp_path / "run"), "--mode", "realtime")
    assert out.returncode == 0, out.stderr
    params = tmp_path / "run" / "params"
    assert {p.stem for p in params.glob("*.yaml")} == {*wiring.GRAPH_NODES, "live_view"}
    assert out.stdout.strip() == (
        f"ros2 launch rov_bringup sim_graph.launch.xml params_dir:={params.resolve()}"
        f" output_dir:={(tmp_path / 'run').resolve()}"
    )
    assert not (tmp_path / "run" / "bag").exists()
    ns = _run_scenario("--prepare-only", "--out", str(tmp_path / "ns"), "--namespace", "/rov2")
    assert ns.stdout.startswith("ros2 launch rov_bringup vehicle_ns.launch.xml namespace:=/rov2")
