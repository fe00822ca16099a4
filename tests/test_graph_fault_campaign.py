"""The fault campaign (scripts/fault_campaign.py) end to end on a short subset: one odometry
outlier at x = +5 m from a second publisher in one short realtime run, and an unknown node
parameter and an empty scenario file offline.

Asserted: the campaign's last line (every fault passed, x1 never past delta_1 after a fault)
and the report's rows: each fault with its seed and phase, the outlier's flag (the filter's
input gate). The first slot is at t = 5 s, before the vehicle has entered the band behind the
sampled filter's start-up caution (about 11 s): a fault there passes only if it leaves the
approach alone. The IMU dropout there (the observer's estimate stale for 2 s) delays the entry
past the 10 s the criterion allows (10.2-10.7 s measured; docs/reliability.md), so it is left to
the campaign, as the odometry dropout is (the filter's retreat and the way back make its
verdict depend on the machine's load). Outcome numbers only, no wall-clock thresholds.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FAULTS = ("outlier", "unknown_node_parameter", "bad_scenario_empty")


def test_campaign_subset_outlier_passes(tmp_path: Path) -> None:
    report = tmp_path / "reliability.md"
    cmd = [sys.executable, str(REPO / "scripts" / "fault_campaign.py"), "--quick", "--only"]
    cmd += [*FAULTS, "--out", str(tmp_path / "runs"), "--report", str(report)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    last = done.stdout.strip().splitlines()[-1]
    m = re.fullmatch(
        r"faults=(\d+) passed=(\d+) worst_x_m=(\S+) worst_in_band_after_fault=(\S+)", last
    )
    assert m, last
    assert int(m[1]) == len(FAULTS) and int(m[2]) == len(FAULTS), done.stderr[-3000:]
    assert float(m[3]) <= -0.08 and 0.0 <= float(m[4]) <= 1.0
    rows = {
        line.split("|")[1].strip(): line.split("|")
        for line in report.read_text().splitlines()
        if line.startswith("| ") and line.split("|")[1].strip() in FAULTS
    }
    assert set(rows) == set(FAULTS)
    # The first slot (seed 2024), before the jet; the filter's gate rejected the sample.
    assert rows["outlier"][2].strip() == "2024"
    assert "before jet" in rows["outlier"][3] and "after jet" not in rows["outlier"][3]
    assert "cbf:gate_rejected" in rows["outlier"][8]
    for name in FAULTS:
        assert rows[name][-2].strip() == "PASS", rows[name]
    # A committed report carries no machine path: the run directory is <out>, the repo ".".
    text = report.read_text()
    assert str(tmp_path) not in text and str(REPO) not in text
    assert "scenario file <out>/bad_scenario_empty.yaml" in text
