"""Every script's user error is ONE line on stderr and exit status 2, never a traceback.

No ROS process starts: each bad input is refused before anything is launched.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = REPO / "scripts"


def _bad_inputs(tmp: Path, write: bool = True) -> dict[str, list[str]]:
    if not write:
        tmp = Path(tempfile.mkdtemp(prefix="user_errors_"))
    empty = tmp / "empty.yaml"
    empty.write_text("")
    text = (REPO / "scenarios" / "paper.yaml").read_text()
    string = tmp / "string.yaml"
    string.write_text(text.replace("duration_s: 250.0", 'duration_s: "long"'))
    control = tmp / "control.yaml"
    control.write_text(text[: text.index("\ncontrol:")] + "\ncontrol: {}\n")
    ref = tmp / "ref.yaml"
    ref.write_text(text.replace("  surge_m: -0.1", "  surge_m: 0.3"))
    missing = str(tmp / "missing.yaml")
    return {
        "run_scenario.py empty": [str(empty), "--out", str(tmp / "o1"), "--quiet"],
        "run_scenario.py string": [str(string), "--out", str(tmp / "o2"), "--quiet"],
        "run_scenario.py control": [str(control), "--out", str(tmp / "o3"), "--quiet"],
        "run_scenario.py reference": [str(ref), "--out", str(tmp / "o4"), "--quiet"],
        "run_inprocess.py": [missing],
        "plot_run.py": [str(tmp / "no_such_run")],
        "replay_bag.py": [str(tmp), "--rate", "0"],
        "compare_filters.py": [str(string)],
        "bench_control.py": ["--steps", "many"],
        "bench_graph.py": ["--lockstep-s", "long"],
        "bench_graph.py zero": ["--realtime-s", "0"],
        "repro_events_executor.py": ["--seconds", "0"],
        "bench_plant.py": ["--scenario", missing],
        "bench_studies.py": ["--workers", "0"],
        "bench_memory.py": ["--duration-s", "5"],
        "fault_campaign.py": ["--only", "no_such_fault", "--report", str(tmp / "r.md")],
        # A node (ROS parameters): refused while it declares them, before it publishes anything.
        "example_vehicle_driver.py": ["--ros-args", "-p", "imu_rate_hz:=2000.0"],
    }


CASES = list(_bad_inputs(Path(), write=False))


@pytest.mark.parametrize("case", CASES)
def test_user_error_is_one_line_exit_2(case: str, tmp_path: Path) -> None:
    args = _bad_inputs(tmp_path)[case]
    script = case.split()[0]
    done = subprocess.run(
        [sys.executable, str(SCRIPTS / script), *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(lines) == 1, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    # The line names the file or the key.
    keys = ("yaml", "duration", "surge_m", "control", "--", "run", "imu_rate_hz")
    assert any(s in lines[0] for s in keys), lines[0]
    assert not (tmp_path / "o1" / "logs").exists()  # nothing was started
