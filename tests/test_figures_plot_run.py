"""scripts/plot_run.py: loads a run directory, writes figures, prints valid JSON metrics."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from test_figures_render import synthetic_series

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "plot_run.py"


def _plot_run():
    spec = importlib.util.spec_from_file_location("plot_run", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_plot_run_npz_directory(tmp_path, capsys) -> None:
    s = synthetic_series(duration_s=12.0)
    np.savez(tmp_path / "timeseries.npz", **s)
    (tmp_path / "scenario.yaml").write_text("control:\n  cbf:\n    delta_1_m: -0.05\n")
    (tmp_path / "summary.json").write_text(json.dumps({"wall_time_s": 4.0, "missed_deadlines": 2}))
    mod = _plot_run()
    assert mod.main([str(tmp_path), "--observer-step-time", "20.0"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["delta_1_m"] == -0.05  # from scenario.yaml
    assert metrics["delta_2_m"] == -0.15  # paper default
    assert metrics["missed_deadlines"] == 2
    assert metrics["realtime_factor"] == pytest.approx(s["t_s"][-1] / 4.0)
    for name in ("fig3_surge.png", "fig4_input.png", "fig2_observer.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_plot_run_custom_loader_and_summary(tmp_path, capsys) -> None:
    mod = _plot_run()
    s = synthetic_series(duration_s=6.0)
    mod.register_loader("test", lambda p: p.suffix == ".fake", lambda p: s)
    try:
        fake = tmp_path / "run.fake"
        fake.write_text("x")
        assert mod.main([str(fake), "--no-figures", "--write-summary", "--delta-2", "-0.2"]) == 0
    finally:
        mod.LOADERS.pop(0)
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert printed == saved
    assert saved["delta_2_m"] == -0.2 and saved["n_samples"] == s["t_s"].size
    with pytest.raises(FileNotFoundError):
        mod.load_series(tmp_path / "nothing_here")
