"""Two complete graphs under /rov1 and /rov2 in ONE ROS domain, side by side (issue 10, item 7;
docs/interface.md, namespaces).

Both run in lockstep at the same time with different seeds (different sensor noise and waves);
/rov2 runs composed (six nodes in one process, ``--compose``), /rov1 one process per node.
Each bag must hold exactly its own namespace's topics (its own /clock included), and each
graph's /rov/wrench must be bit-identical to the in-process runner of its own scenario: one
message crossing from the other graph (a clock tick, an odometry sample, a wrench) would break
the equality.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
from rov_bringup import graph_run, ros_environment
from rov_bringup.bag_series import series_from_bag
from rov_bringup.closed_loop import run_closed_loop
from rov_bringup.scenario import load_scenario
from rov_msgs_py import mcap_io, topics

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DURATION_S = 4.0


def test_two_namespaced_graphs_share_a_domain_without_crosstalk(tmp_path: Path) -> None:
    domain = ros_environment.pick_domain_id(170, 179)
    results: dict[str, graph_run.GraphRunResult] = {}
    errors: list[BaseException] = []

    def run(ns: str, seed: int, compose: bool) -> None:
        try:
            results[ns] = graph_run.run_graph(
                PAPER,
                tmp_path / ns.strip("/"),
                seed=seed,
                duration_s=DURATION_S,
                domain_id=domain,
                namespace=ns,
                compose=compose,
            )
        except BaseException as exc:  # reported below, in the test's thread
            errors.append(exc)

    threads = [
        threading.Thread(target=run, args=a) for a in (("/rov1", 11, False), ("/rov2", 22, True))
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(600)
    assert not errors, errors
    assert set(results) == {"/rov1", "/rov2"}

    wrench = {}
    for ns, result in results.items():
        assert result.ok, (ns, result.failures)
        info = mcap_io.bag_info(result.bag_dir)
        assert set(info.topics) == {topics.namespaced(t, ns) for t in topics.ALL_TOPICS}, ns
        # 15 Hz for 4 s: 60 samples (t = 0 .. 3.93 s), none from the other graph.
        assert info.counts[topics.namespaced(topics.ROV_ODOMETRY, ns)] == 60, info.counts

        series = series_from_bag(result.bag_dir)
        ref = run_closed_loop(load_scenario(result.scenario_file)).series
        np.testing.assert_array_equal(series["t_s"], ref["t_s"])
        np.testing.assert_array_equal(series["tau_applied"], ref["tau_applied"], err_msg=ns)
        wrench[ns] = series["tau_applied"]
    # Different seeds: the two vehicles' commands differ, so equality above is not vacuous.
    assert not np.array_equal(wrench["/rov1"], wrench["/rov2"])
