"""The fault campaign (scripts/fault_campaign.py) end to end on a short subset: the sensors
node's IMU and odometry dropouts (the run-time ``dropout.*`` parameters) in one realtime run, and
an unknown node parameter offline.

Asserted: the campaign's last line (every fault passed, x1 never past delta_1 after a fault)
and the report's rows: each fault with its seed and phase, its flag (the filter's
``odometry_stale``, the launcher's or the filter's verdict on the IMU silence), back in the band.
Outcome numbers only, no wall-clock thresholds.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FAULTS = ("imu_dropout", "odometry_dropout", "unknown_node_parameter")


def test_campaign_subset_sensor_dropouts_pass(tmp_path: Path) -> None:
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
    # Both dropouts in one run (seed 2024), the first slot before the jet, the second after.
    assert rows["imu_dropout"][2].strip() == "2024"
    assert "before jet" in rows["imu_dropout"][3] and "after jet" not in rows["imu_dropout"][3]
    assert "cbf:odometry_stale" in rows["odometry_dropout"][8]
    for name in FAULTS:
        assert rows[name][-2].strip() == "PASS", rows[name]
