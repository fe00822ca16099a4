"""Every shipped scenario runs through the graph launcher, and the lockstep graph reproduces the
in-process runner bit for bit with realistic actuation (thrusters, lag, measurement latency)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rov_bringup import graph_run
from rov_bringup.closed_loop import run_closed_loop
from rov_bringup.scenario import load_scenario
from rov_msgs_py import topic_series, topics

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "scenarios").glob("*.yaml"))
DURATION_S = 1.0


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_run_scenario_runs_every_shipped_scenario(
    scenario: Path, tmp_path: Path, ros_domain_id
) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_scenario.py"), str(scenario), "--out",
         str(out), "--duration-s", str(DURATION_S), "--no-figures", "--quiet", "--domain-id",
         str(ros_domain_id.domain_id)],
        env=ros_domain_id.env, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["graph_ok"] is True
    delay = load_scenario(scenario).actuation.measurement_delay_samples(1.0 / 15.0)
    counts = summary["bag_message_counts"]
    # One command per sample that a measurement reached (latency n: the first n get none).
    assert counts[topics.ROV_WRENCH] == round(DURATION_S * 15) - delay
    assert counts[topics.ROV_ODOMETRY] == round(DURATION_S * 15) - delay


def test_lockstep_graph_matches_in_process_runner_with_actuation(
    tmp_path: Path, ros_domain_id
) -> None:
    result = graph_run.run_graph(
        REPO / "scenarios" / "paper_actuated.yaml",
        tmp_path / "run",
        duration_s=4.0,
        domain_id=ros_domain_id.domain_id,
    )
    assert result.ok, result.failures
    ref = run_closed_loop(load_scenario(result.scenario_file)).series
    s = topic_series.load_series(result.bag_dir, [topics.ROV_WRENCH])[topics.ROV_WRENCH]
    n = 1  # one sample of measurement latency: rows 0 of the in-process run get no command
    assert np.all(np.isnan(ref["eta_meas"][:n]))
    # The wrench answering sample k carries the stamp of the measurement, t_{k-n}.
    np.testing.assert_array_equal(s["t_ns"] * 1e-9, ref["t_s"][: len(ref["t_s"]) - n])
    np.testing.assert_array_equal(np.asarray(s["tau"]), ref["tau_applied"][n:])
