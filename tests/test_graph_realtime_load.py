"""The realtime paper case with a CPU hog beside it (issue 8, item 7): one busy-loop Python
process competes for the machine's cores for the whole run. The vehicle must still never be on
the structure side of delta_1 once it has entered the band, and ``/sim/status`` and summary.json
must report the missed deadlines per node with their cause (docs/running.md, missed deadlines).

Memory is measured, not asserted here: ``scripts/bench_memory.py`` prints every node's RSS growth
rate over a realtime run; the exact check of the fixed rclpy wake-up leak is the pending-callback
count in tests/test_msgs_node_runtime.py."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from rov_bringup import graph_run, ros_environment
from rov_bringup.bag_series import series_from_bag, write_outputs

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DELTA_1_M, DELTA_2_M = -0.08, -0.15


def test_realtime_paper_case_keeps_the_band_beside_a_cpu_hog(tmp_path: Path) -> None:
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        result = graph_run.run_graph(
            PAPER,
            tmp_path / "rt",
            mode="realtime",
            duration_s=20.0,
            domain_id=ros_environment.pick_domain_id(190, 199),
        )
    finally:
        hog.kill()
        hog.wait()
    assert result.ok, result.failures

    status = result.sim_status
    assert status is not None and status["time_mode"] == "realtime"
    deadlines = status["deadlines"]
    assert deadlines["simulator"]["cause"].startswith("tick late by > 1 physics step")
    assert deadlines["simulator"]["missed"] == status["missed_deadlines"]
    assert deadlines["cbf_safety_filter"]["received"] > 200
    assert "on arrival" in deadlines["cbf_safety_filter"]["cause"]

    summary = write_outputs(result.bag_dir, result.scenario_file, tmp_path, figures=False)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["deadlines"] == summary["deadlines"]
    report = summary["deadlines"]
    for node in ("simulator", "sensors", "cbf_safety_filter"):
        assert isinstance(report[node]["missed"], int), (node, report[node])
        assert report[node]["cause"], (node, report[node])
    assert report["cbf_safety_filter"]["commands"] > 200
    assert "nominal_late" in report["cbf_safety_filter"]

    series = series_from_bag(result.bag_dir)
    x1 = series["eta_true"][:, 0]
    inside = (x1 >= DELTA_2_M) & (x1 <= DELTA_1_M)
    assert inside.any()
    k_enter = int(np.argmax(inside))
    assert np.all(x1[k_enter:] <= DELTA_1_M), float(np.max(x1[k_enter:]))
