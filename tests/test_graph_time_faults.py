"""Time faults of the sensor driver in a realtime graph (issue 18, item 4).

The sensors node's clock fault (``clock_fault.*``, rov_sim.sensor_clock) is set at run time from
the launcher, as a campaign case would: the stamps of /rov/odometry and /rov/imu jump 5 s back,
come back (a jump forward), then freeze (duplicates). Asserted: the launcher blames the sensors
(``what`` = clock) for each episode and no node downstream of them for falling silent; the
series summary.json is computed from stay on ground-truth time (the rows carry the truth the
plant had, not the truth at the shifted stamps).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import graph_run, monitor, processes, ros_environment
from rov_bringup.bag_series import series_from_bag
from rov_msgs_py import topic_series, topics

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DURATION_S = 16.0


def _set_sensors(**values: Any) -> Any:
    """A fault hook: set ``clock_fault.<name>`` on the sensors node (its parameter services,
    as ``ros2 param set`` would)."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    def hook(group: processes.ProcessGroup, mon: monitor.GraphMonitor) -> None:
        client = AsyncParameterClient(mon.node, "sensors")
        client.set_parameters([Parameter(f"clock_fault.{k}", value=v) for k, v in values.items()])

    return hook


def test_sensor_clock_faults_are_blamed_on_the_sensors_and_metrics_stay_on_truth_time(
    tmp_path: Path,
) -> None:
    result = graph_run.run_graph(
        PAPER,
        tmp_path / "run",
        mode="realtime",
        duration_s=DURATION_S,
        domain_id=ros_environment.pick_domain_id(),
        hooks=graph_run.RunHooks(
            at_sim_time=[
                (6.0, _set_sensors(offset_s=-5.0)),
                (9.0, _set_sensors(offset_s=0.0)),
                (11.5, _set_sensors(freeze=True)),
                (13.0, _set_sensors(freeze=False)),
            ]
        ),
    )
    by_node = [(f["node"], f["what"], f["detail"]) for f in result.node_failures]
    clock = [d for n, w, d in by_node if n == "sensors" and w == "clock"]
    assert any("stamps jumped back" in d or "behind the publisher's clock" in d for d in clock)
    assert any("repeated (duplicate)" in d for d in clock), by_node
    # Nothing else is blamed: the nodes that rejected the stamps were starved, not silent.
    assert all(n == "sensors" and w == "clock" for n, w, _d in by_node), by_node
    log = (result.out_dir / "logs" / "reference_source.log").read_text()
    assert "too_old" in log and "behind the clock, limit stamp_window_s = 1 s" in log
    # Ground-truth time: the recorded stamps jumped back, the rows' time and truth did not.
    series = series_from_bag(result.bag_dir)
    t = series["t_s"]
    assert np.all(np.diff(t) >= 0.0) and t[-1] > DURATION_S - 1.0
    assert np.any(np.diff(series["t_ns"]) < -4_000_000_000)  # the shifted stamps are recorded
    truth = topic_series.load_series(result.bag_dir)[topics.SIM_GROUND_TRUTH]
    x_truth = truth["eta"][:, 0]
    t_truth = (truth["t_ns"] - truth["t_ns"].min()) * 1e-9
    # Each row's truth is the plant at the row's time (the latest truth published before the
    # odometry was: the step due at that time or one or two before, if the simulator's tick
    # ran late), never the plant at the shifted stamp.
    for row in np.linspace(0, t.size - 1, 40).astype(int):
        k = np.searchsorted(t_truth, t[row], side="right") - 1
        assert series["eta_true"][row, 0] in x_truth[max(k - 2, 0) : k + 1], row
    entered = t > 3.0
    assert abs(series["eta_true"][entered, 0].max() - x_truth[t_truth > 3.0].max()) < 0.005
