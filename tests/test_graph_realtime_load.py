"""The realtime paper case with a CPU hog beside it (issue 8, item 7): one busy-loop Python
process competes for the machine's cores for the whole run. The vehicle must still never be on
the structure side of delta_1 once it has entered the band, the simulator's RSS must not grow
steadily, and ``/sim/status`` and summary.json must report the missed deadlines per node with
their cause (docs/running.md, missed deadlines)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import graph_run, ros_environment
from rov_bringup.bag_series import series_from_bag, write_outputs

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DELTA_1_M, DELTA_2_M = -0.08, -0.15


def _rss_kb(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def test_realtime_paper_case_keeps_the_band_beside_a_cpu_hog(tmp_path: Path) -> None:
    rss: list[tuple[float, int]] = []

    def sample_rss(group: Any, monitor: Any) -> None:
        sim = group.nodes.get("simulator")
        if sim is None or not sim.alive:
            return
        now = time.monotonic()
        if not rss or now - rss[-1][0] >= 1.0:
            kb = _rss_kb(sim.pid)
            if kb is not None:
                rss.append((now, kb))

    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        result = graph_run.run_graph(
            PAPER,
            tmp_path / "rt",
            mode="realtime",
            duration_s=20.0,
            domain_id=ros_environment.pick_domain_id(190, 199),
            hooks=graph_run.RunHooks(while_running=sample_rss),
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

    # A coarse guard on the simulator's RSS after start-up: the rclpy wake-up leak that was fixed
    # grew it at ~20 KB/s; measured since the fix 0-10 KB/s over 15 s windows (allocator noise
    # included; one CI run: 156 KB in 15 s). The exact check of the fix is the pending-callback
    # count in tests/test_msgs_node_runtime.py.
    steady = [(t, kb) for t, kb in rss if t - rss[0][0] >= 5.0]
    assert len(steady) >= 8, rss
    window_s = steady[-1][0] - steady[0][0]
    assert (steady[-1][1] - steady[0][1]) / window_s < 15.0, rss
