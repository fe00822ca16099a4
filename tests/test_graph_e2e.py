"""The node graph end to end: one OS process per node, lockstep, recorded to MCAP.

Runs are short (the paper's case for 20 s) and shared between tests through module fixtures;
each run has its own ROS_DOMAIN_ID (180-189), loopback-only discovery, and every process is
stopped in the launcher's ``finally``.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rov_bringup import graph_run, params_files, processes, ros_environment
from rov_bringup.bag_series import series_from_bag
from rov_msgs_py import mcap_io, topic_series, topics, wiring

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DURATION_S = 20.0
RATE_HZ = 15.0
DELTA_1_M, DELTA_2_M = -0.08, -0.15
_domains = itertools.cycle(range(180, 190))


def _domain() -> int:
    for _ in range(20):
        d = next(_domains)
        if not ros_environment.domain_in_use(d):
            return d
    return ros_environment.pick_domain_id(180, 189)


def _run(out: Path, duration_s: float = DURATION_S, **kw: object) -> graph_run.GraphRunResult:
    result = graph_run.run_graph(PAPER, out, duration_s=duration_s, domain_id=_domain(), **kw)
    assert result.bag_dir.joinpath("metadata.yaml").is_file(), result.failures
    return result


@pytest.fixture(scope="module")
def run_a(tmp_path_factory: pytest.TempPathFactory) -> graph_run.GraphRunResult:
    return _run(tmp_path_factory.mktemp("graph") / "a")


@pytest.fixture(scope="module")
def series_a(run_a: graph_run.GraphRunResult) -> dict[str, np.ndarray]:
    return series_from_bag(run_a.bag_dir)


def _wrench_by_stamp(bag: Path) -> dict[int, np.ndarray]:
    s = topic_series.load_series(bag, [topics.ROV_WRENCH])[topics.ROV_WRENCH]
    return {int(t): tau for t, tau in zip(s["t_ns"], s["tau"], strict=True)}


# ---------------------------------------------------------------- graph
def test_every_node_alive_to_the_end(run_a: graph_run.GraphRunResult) -> None:
    assert run_a.ok, run_a.failures
    assert run_a.exit_codes["simulator"] == 0
    assert run_a.sim_status is not None and run_a.sim_status["missed_deadlines"] == 0


def test_odometry_at_15_hz(series_a: dict[str, np.ndarray]) -> None:
    n = math.floor(DURATION_S * RATE_HZ + 1e-9)
    t_ns = series_a["t_ns"]
    assert t_ns.size == n
    expected = np.array([round(k * 1e9 / RATE_HZ) for k in range(n)])
    np.testing.assert_array_equal(t_ns, expected)
    spacing = np.diff(t_ns)
    assert spacing.min() >= 66_666_666 and spacing.max() <= 66_666_667


def test_each_stage_stamped_with_its_input(run_a: graph_run.GraphRunResult) -> None:
    per = topic_series.load_series(run_a.bag_dir)
    odom = per[topics.ROV_ODOMETRY]["t_ns"]
    for topic in (
        topics.ROV_IMU,
        topics.ROV_REFERENCE,
        topics.ROV_DISTURBANCE_ESTIMATE,
        topics.ROV_WRENCH_NOMINAL,
        topics.ROV_WRENCH,
        topics.SIM_GROUND_TRUTH,
    ):
        np.testing.assert_array_equal(per[topic]["t_ns"], odom, err_msg=topic)
    state_ns = np.round(per[topics.ROV_CBF_STATE]["stamp_s"] * 1e9).astype(np.int64)
    np.testing.assert_array_equal(state_ns, odom)
    # The filter's u_safe is what went out on /rov/wrench for the same stamp.
    np.testing.assert_array_equal(
        per[topics.ROV_CBF_STATE]["u_safe"], per[topics.ROV_WRENCH]["tau"][:, 0]
    )


def test_bag_read_by_three_readers(run_a: graph_run.GraphRunResult) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    ours: dict[str, int] = {}
    for m in mcap_io.read_bag(run_a.bag_dir, decode=True):
        ours[m.topic] = ours.get(m.topic, 0) + 1
    theirs: dict[str, int] = {}
    with AnyReader([run_a.bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, _t, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            theirs[conn.topic] = theirs.get(conn.topic, 0) + 1
    mc: dict[str, int] = {}
    with open(mcap_io.find_mcap(run_a.bag_dir), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, _decoded in reader.iter_decoded_messages():
            mc[channel.topic] = mc.get(channel.topic, 0) + 1
    assert ours == theirs == mc
    assert ours[topics.ROV_WRENCH] == 300 and ours[topics.CLOCK] == 300
    meta = mcap_io.read_metadata_yaml(run_a.bag_dir)
    assert meta["message_count"] == sum(ours.values())


# ---------------------------------------------------------------- equivalence
def test_lockstep_graph_matches_in_process_runner(
    run_a: graph_run.GraphRunResult, series_a
) -> None:
    from rov_bringup.closed_loop import run_closed_loop
    from rov_bringup.scenario import load_scenario

    ref = run_closed_loop(load_scenario(run_a.scenario_file)).series
    assert ref["t_s"].size == series_a["t_s"].size
    np.testing.assert_array_equal(series_a["t_s"], ref["t_s"])
    # docs/decisions.md, time / the issue: surge position within 1e-6 m at every sample. The whole
    # pose agrees
    # to round-off (the recorded truth passes through the Odometry quaternion), and since the
    # in-process runner feeds every stage what the node reads from its message, the applied
    # wrench is bit-identical.
    np.testing.assert_allclose(series_a["eta_true"][:, 0], ref["eta_true"][:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(series_a["eta_true"], ref["eta_true"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(series_a["tau_applied"], ref["tau_applied"])
    np.testing.assert_array_equal(series_a["active"], ref["active"])
    np.testing.assert_array_equal(series_a["bounds_crossed"], ref["bounds_crossed"])


# ---------------------------------------------------------------- determinism
def test_two_lockstep_runs_record_identical_wrench(
    run_a: graph_run.GraphRunResult, tmp_path: Path
) -> None:
    run_b = _run(tmp_path / "b")
    assert run_b.ok, run_b.failures
    a, b = _wrench_by_stamp(run_a.bag_dir), _wrench_by_stamp(run_b.bag_dir)
    assert list(a) == list(b)
    for t in a:
        np.testing.assert_array_equal(a[t], b[t], err_msg=f"stamp {t}")


# ---------------------------------------------------------------- replay
# The control graph as the lockstep replay must see it before sample 0 ('topic:P:S', the replay's
# own endpoints included): reference, observer, controller, filter and their internal links.
REPLAY_EXPECT = (
    f"{topics.ROV_ODOMETRY}:1:4",
    f"{topics.ROV_IMU}:1:1",
    f"{topics.ROV_REFERENCE}:1:1",
    f"{topics.ROV_DISTURBANCE_ESTIMATE}:1:1",
    f"{topics.ROV_WRENCH_NOMINAL}:1:1",
    f"{topics.ROV_WRENCH}:1:2",
    f"{topics.CLOCK}:1:4",
)


def test_replay_reproduces_recorded_wrench(run_a: graph_run.GraphRunResult, tmp_path: Path) -> None:
    """Fresh control nodes fed the recorded sensor stream sample by sample (replay_bag.py
    --lockstep, acknowledged by /rov/wrench) give back the recorded wrench at every stamp."""
    domain = _domain()
    env = ros_environment.ros_env(domain)
    raw, scenario_file = params_files.prepare_scenario(run_a.scenario_file, tmp_path)
    params = params_files.node_parameters(raw, scenario_file, "lockstep", tmp_path / "bag")
    group = processes.ProcessGroup(tmp_path / "logs", env)
    acks = tmp_path / "acks.npz"
    try:
        for name in wiring.CONTROL_NODES:
            group.start(
                name,
                wiring.NODE_MODULES[name],
                params_files.write_params_file(tmp_path / "params" / f"{name}.yaml", params[name]),
            )
        cmd = [sys.executable, str(REPO / "scripts" / "replay_bag.py"), str(run_a.bag_dir)]
        cmd += ["--topics", topics.ROV_ODOMETRY, topics.ROV_IMU, "--lockstep"]
        cmd += ["--min-subscribers", "1", "--expect", *REPLAY_EXPECT]
        cmd += ["--wait-matched-s", "60", "--ack-out", str(acks), "--domain-id", str(domain)]
        # After the counts match, let the remaining endpoint pairs of DDS discovery finish (each
        # node serves parameter services too): a match still in flight at sample 0 loses it.
        cmd += ["--settle-s", "3"]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, done.stderr
        assert group.alive() == list(wiring.CONTROL_NODES)
    finally:
        group.stop()
    recorded = _wrench_by_stamp(run_a.bag_dir)
    data = np.load(acks)
    replayed = {int(t): w for t, w in zip(data["t_ns"], data["wrench"], strict=True)}
    assert list(replayed) == list(recorded) and len(recorded) == 300
    err = max(float(np.max(np.abs(replayed[t] - recorded[t]))) for t in recorded)
    assert err <= 1e-9
