"""Studies on a real Dask cluster (issue 20): ``dask scheduler`` and two ``dask worker`` processes
from the command line, on loopback (rov_bringup.dask_cli.LoopbackCluster), with the quick sweep
and a small quick stress suite submitted through ``--scheduler`` by their scripts, as on a
cluster of several machines (docs/studies.md).

Checked: every run's result file (``runs/<key>.json``, written by the client) equals the one the
same script writes with ``--serial`` bit for bit, but for the measured wall-clock times; both
workers ran tasks; a second invocation against the same output directory runs nothing (the
resumed study skips every finished run); and after the cluster is stopped none of the processes
it started is alive.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from rov_bringup.dask_cli import LoopbackCluster

REPO = Path(__file__).resolve().parents[1]
SWEEP = [str(REPO / "scripts" / "sweep.py"), "--quick", "--no-progress"]
STRESS = [str(REPO / "scripts" / "stress_suite.py"), "--quick", "--cases", "mission",
          "--controllers", "sampled_cbf,nominal"]  # fmt: skip
# Measured on the machine, not results of the run.
WALL_CLOCK = {"wall_s"}
WALL_CLOCK_METRICS = {"wall_time_s", "realtime_factor"}


def _run(args: list[str], out: Path, *extra: str) -> str:
    """A study script as its own process (the client); its last line."""
    done = subprocess.run(
        [sys.executable, *args, "--out", str(out), *extra],
        cwd=REPO,
        env=dict(os.environ),
        capture_output=True,
        text=True,
        timeout=1800,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout.strip().splitlines()[-1]


def _results(out: Path) -> dict[str, dict[str, Any]]:
    """Every run's result file, without the wall-clock fields."""
    records = {}
    for path in sorted((out / "runs").glob("*.json")):
        rec = json.loads(path.read_text())
        for key in WALL_CLOCK:
            rec.pop(key, None)
        for key in WALL_CLOCK_METRICS:
            rec.get("metrics", {}).pop(key, None)
        records[path.stem] = rec
    return records


def _field(line: str, name: str) -> str:
    return dict(part.split("=", 1) for part in line.split())[name]


def test_quick_studies_on_a_command_line_cluster_equal_the_serial_runs(tmp_path: Path) -> None:
    from dask.distributed import Client

    with LoopbackCluster(2, tmp_path / "cluster") as cluster:
        assert cluster.address.startswith("tcp://127.0.0.1:")
        sweep_line = _run(SWEEP, tmp_path / "sweep_cluster", "--scheduler", cluster.address)
        stress_line = _run(STRESS, tmp_path / "stress_cluster", "--scheduler", cluster.address)
        resumed_line = _run(SWEEP, tmp_path / "sweep_cluster", "--scheduler", cluster.address)
        with Client(cluster.address) as client:
            workers = client.scheduler_info(n_workers=-1)["workers"]
            transitions = client.run(lambda dask_worker: dask_worker.state.transition_counter)
    assert len(cluster.processes) == 3
    # scheduler and workers were ended, by pid, and reaped
    assert all(proc.poll() is not None for proc in cluster.processes), cluster.pids
    assert len(workers) == 2
    assert all(addr.startswith("tcp://127.0.0.1:") for addr in workers)
    assert all(count > 0 for count in transitions.values()), transitions  # both worked

    assert _field(sweep_line, "runs") == "18"
    assert _field(resumed_line, "runs") == "0"  # every run finished: nothing ran again
    assert stress_line.startswith("runs=1 ")  # the sampled filter's run of the mission

    serial_sweep = _results_of_serial(SWEEP, tmp_path / "sweep_serial")
    cluster_sweep = _results(tmp_path / "sweep_cluster")
    assert len(serial_sweep) == 18
    assert cluster_sweep == serial_sweep
    serial_stress = _results_of_serial(STRESS, tmp_path / "stress_serial")
    cluster_stress = _results(tmp_path / "stress_cluster")
    assert len(serial_stress) == 2
    assert cluster_stress == serial_stress
    assert all(rec["status"] == "ok" for rec in [*cluster_sweep.values(), *cluster_stress.values()])
    assert any("oracle" in rec for rec in cluster_stress.values())


def _results_of_serial(args: list[str], out: Path) -> dict[str, dict[str, Any]]:
    _run(args, out, "--serial")
    return _results(out)
