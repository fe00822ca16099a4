"""The graph in realtime mode (docs/decisions.md, time): the simulator integrates against the wall
clock (one
publication per physics step) and the nodes run on the system clock. Functional checks only, no
speed assertions: every node alive, the 15 Hz sample grid, every sample answered by the chain
with its own stamp, no NaN on a command topic, the bag's Series joined on the sample grid, and the
vehicle never on the structure side of delta_1 once it has entered the band.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rov_bringup import graph_run, ros_environment
from rov_bringup.bag_series import series_from_bag
from rov_msgs_py import topic_series, topics

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DELTA_1_M, DELTA_2_M = -0.08, -0.15


def test_realtime_graph_runs_at_the_sensor_rate_and_answers_every_sample(tmp_path: Path) -> None:
    domain = ros_environment.pick_domain_id(190, 199)
    result = graph_run.run_graph(
        PAPER, tmp_path / "rt", mode="realtime", duration_s=8.0, domain_id=domain
    )
    assert result.ok, result.failures
    per_topic = topic_series.load_series(
        result.bag_dir, [topics.ROV_ODOMETRY, topics.ROV_WRENCH, topics.SIM_GROUND_TRUTH]
    )
    odom_t = per_topic[topics.ROV_ODOMETRY]["t_ns"]
    truth_t = per_topic[topics.SIM_GROUND_TRUTH]["t_ns"]
    wrench = per_topic[topics.ROV_WRENCH]
    # The sensors sample the truth stream on its own 15 Hz grid (docs/running.md, realtime
    # timing): every stamp is a truth stamp, and consecutive samples are four 60 Hz truths apart.
    assert odom_t.size >= 100
    assert np.isin(odom_t, truth_t).all()
    assert np.all(np.abs(np.diff(odom_t) - 4e9 / 60.0) <= 1.0)
    # Every measurement got its command, stamped with the sample it answers (the last few may be
    # in flight when the run stops), and no command is NaN.
    assert np.isin(odom_t, wrench["t_ns"])[:-3].all()
    assert np.all(np.isfinite(wrench["tau"]))

    series = series_from_bag(result.bag_dir)
    # Rows on the simulator's time (not before its sample 0), strictly increasing.
    assert 0.0 <= series["t_s"][0] and np.all(np.diff(series["t_s"]) > 0.0)
    # The truth (published every physics step on the simulator's clock) is the latest one
    # published before each sample, and the filter state joined by its stamp: both complete.
    assert np.all(np.isfinite(series["eta_true"]))
    assert np.all(np.isfinite(series["gamma"][:-3]))
    x1 = series["eta_true"][:, 0]
    inside = (x1 >= DELTA_2_M) & (x1 <= DELTA_1_M)
    assert inside.any()
    k_enter = int(np.argmax(inside))
    assert np.all(x1[k_enter:] <= DELTA_1_M)
