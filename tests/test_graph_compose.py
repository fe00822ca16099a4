"""The composed graph (``--compose``): the six nodes besides the recorder in one process on one
EventsExecutor (rov_bringup.composition) behave as the one-process-per-node graph.

- lockstep /rov/wrench bit-identical to the in-process runner, sample for sample;
- the bag holds every contract topic, one message per sample on the per-sample topics;
- SIGINT to the launcher stops the composed process on SIGINT (no SIGTERM / SIGKILL).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest
from rov_bringup import composition, graph_run, ros_environment
from rov_bringup.bag_series import series_from_bag
from rov_msgs_py import mcap_io, topics

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DURATION_S = 4.0
SAMPLES = 60  # 4 s at 15 Hz


def _run(out: Path, **kw: object) -> graph_run.GraphRunResult:
    return graph_run.run_graph(
        PAPER, out, domain_id=ros_environment.pick_domain_id(), compose=True, **kw
    )


@pytest.fixture(scope="module")
def composed_run(tmp_path_factory: pytest.TempPathFactory) -> graph_run.GraphRunResult:
    return _run(tmp_path_factory.mktemp("composed") / "run", duration_s=DURATION_S)


def test_composed_run_ends_cleanly(composed_run: graph_run.GraphRunResult) -> None:
    assert composed_run.ok, composed_run.failures
    assert composed_run.composed
    assert composed_run.exit_codes == {"recorder": 0, composition.PROCESS_NAME: 0}
    # Every composed node's callbacks were timed (the per-node CPU of bench_graph.py).
    assert set(composed_run.cpu_callbacks) == {*composition.COMPOSABLE, "executor"}


def test_composed_bag_has_every_contract_topic(composed_run: graph_run.GraphRunResult) -> None:
    counts: dict[str, int] = {}
    for m in mcap_io.read_bag(composed_run.bag_dir, decode=True):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert set(counts) == set(topics.ALL_TOPICS)
    for topic in (topics.CLOCK, topics.SIM_GROUND_TRUTH, topics.ROV_ODOMETRY, topics.ROV_WRENCH):
        assert counts[topic] == SAMPLES, topic
    meta = mcap_io.read_metadata_yaml(composed_run.bag_dir)
    assert meta["message_count"] == sum(counts.values())


def test_composed_lockstep_matches_in_process_runner(
    composed_run: graph_run.GraphRunResult,
) -> None:
    from rov_bringup.closed_loop import run_closed_loop
    from rov_bringup.scenario import load_scenario

    series = series_from_bag(composed_run.bag_dir)
    ref = run_closed_loop(load_scenario(composed_run.scenario_file)).series
    assert ref["t_s"].size == series["t_s"].size == SAMPLES
    np.testing.assert_array_equal(series["t_s"], ref["t_s"])
    np.testing.assert_array_equal(series["tau_applied"], ref["tau_applied"])
    np.testing.assert_array_equal(series["active"], ref["active"])
    np.testing.assert_allclose(series["eta_true"], ref["eta_true"], rtol=0, atol=1e-12)


def test_sigint_stops_the_composed_run_cleanly(tmp_path: Path) -> None:
    def interrupt(_group: object, _monitor: object) -> None:
        os.kill(os.getpid(), signal.SIGINT)  # as Ctrl-C on the launcher

    result = _run(
        tmp_path / "run",
        duration_s=60.0,
        hooks=graph_run.RunHooks(at_sim_time=[(2.0, interrupt)]),
    )
    assert result.interrupted_by == "SIGINT"
    assert not any(f["what"] == "killed_at_stop" for f in result.node_failures), result.failures
    assert result.exit_codes == {"recorder": 0, composition.PROCESS_NAME: 0}
    assert mcap_io.read_metadata_yaml(result.bag_dir)["message_count"] > 0
