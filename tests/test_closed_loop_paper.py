"""The in-process closed loop on the shipped scenarios: the paper's case and the Fig. 2 cases.

These tests check that runs complete and that the reported metrics are the ones computed from the
data (recomputed here independently), plus the observer's convergence on the Fig. 2 cases. They do
not assert the paper's claim (the vehicle never leaves the safe set): that is a result, reported in
docs/MODEL.md with its numbers.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from rov_bringup.closed_loop import (
    run_closed_loop,
    sample_count,
    sample_time_ns,
    write_run,
)
from rov_bringup.scenario import load_scenario
from rov_control.cbf_filter import CbfDiagnostics
from rov_control.cbf_sampled import SampledDiagnostics

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory):
    scenario = load_scenario(SCENARIOS / "paper.yaml")
    result = run_closed_loop(scenario)
    out = tmp_path_factory.mktemp("paper")
    write_run(result, scenario, out, figures=True)
    return scenario, result, out


def test_sample_instants_are_integer_ns_without_drift() -> None:
    assert sample_time_ns(0, 15.0) == 0
    assert sample_time_ns(1, 15.0) == 66_666_667
    assert sample_time_ns(3750, 15.0) == 250_000_000_000
    assert sample_count(250.0, 15.0) == 3750


def test_paper_case_completes_and_reports_metrics_from_the_data(paper_run) -> None:
    scenario, result, out = paper_run
    s, m = result.series, result.summary
    assert s["t_s"].shape == (3750,)
    assert s["t_s"][-1] == pytest.approx(250.0 - 1 / 15, abs=1e-9)
    # The sampled-data filter's own diagnostics are NaN from the paper's filter (by design).
    own = set(SampledDiagnostics.labels()) - set(CbfDiagnostics.labels())
    for key, value in s.items():
        if key not in own:
            assert np.all(np.isfinite(value)), f"{key} has non-finite samples"
    assert all(np.all(np.isnan(s[key])) for key in own)

    # The heave climb happened: 20 m -> 5 m at 0.06 m/s (250 s covers exactly 15 m).
    assert s["eta_true"][0, 2] == pytest.approx(20.0)
    assert s["eta_true"][-1, 2] == pytest.approx(5.0, abs=0.2)

    x1 = s["eta_true"][:, 0]
    d2, d1 = -0.15, -0.08
    inside = (x1 >= d2) & (x1 <= d1)
    k_enter = int(np.argmax(inside))
    assert inside.any()
    assert m["t_enter_s"] == pytest.approx(s["t_s"][k_enter])
    assert m["time_in_band_after_entry"] == pytest.approx(inside[k_enter:].mean())
    violation = np.maximum(np.maximum(d2 - x1[k_enter:], x1[k_enter:] - d1), 0.0).max()
    assert m["max_violation_m"] == pytest.approx(violation, abs=1e-12)
    assert m["gamma_min"] == pytest.approx(s["gamma"].min())
    assert m["gamma_max"] == pytest.approx(s["gamma"].max())
    assert m["gamma_final"] == pytest.approx(s["gamma"][-1])
    active = np.abs(s["u_safe"] - s["u_nom"]) > 1e-6
    assert m["filter_active_fraction"] == pytest.approx(active.mean())
    err = s["tau_hat_surge_n"] - s["dist_total"][:, 0]
    assert m["observer_rmse_N"] == pytest.approx(math.sqrt(np.mean(err**2)))
    assert m["realtime_factor"] > 0

    # The gamma trace obeys eq. (21) between samples (rate held, forward Euler with dt).
    dt = np.diff(s["t_s"])
    assert np.allclose(np.diff(s["gamma"]), dt * s["gamma_rate"][:-1], atol=1e-9)

    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "paper"
    assert summary["time_in_band_after_entry"] == pytest.approx(m["time_in_band_after_entry"])
    for name in ("fig3_surge.png", "fig4_input.png", "fig2_observer.png"):
        assert (out / name).stat().st_size > 20_000
    reloaded = np.load(out / "timeseries.npz")
    assert np.array_equal(reloaded["eta_true"], s["eta_true"])
    assert load_scenario(out / "scenario.yaml") == scenario


def test_same_seed_same_run_different_seed_different_run() -> None:
    scenario = dataclasses.replace(load_scenario(SCENARIOS / "paper.yaml"), duration_s=4.0)
    a = run_closed_loop(scenario).series
    b = run_closed_loop(scenario).series
    c = run_closed_loop(dataclasses.replace(scenario, seed=scenario.seed + 1)).series
    assert np.array_equal(a["tau_applied"], b["tau_applied"])
    assert np.array_equal(a["eta_true"], b["eta_true"])
    assert not np.array_equal(a["tau_applied"], c["tau_applied"])


def test_fig2a_observer_settles_within_half_a_second_of_the_jet_step() -> None:
    result = run_closed_loop(load_scenario(SCENARIOS / "fig2a_observer_step.yaml"))
    obs = result.summary["observer"]
    assert obs["step_N"] == 150.0
    assert obs["settling_s"] is not None
    assert 0.0 < obs["settling_s"] <= 0.5
    # Steady state after settling: the mean error is small against the 150 N step.
    s = result.series
    late = s["t_s"] > 6.0
    bias = np.mean(s["tau_hat_surge_n"][late] - s["dist_total"][late, 0])
    assert abs(bias) < 0.05 * 150.0


def test_fig2b_initial_estimate_transient_settles_within_0_3_s() -> None:
    """The observer is linear, so its error is the response to the zero initial estimate plus a
    tracking error that any initial estimate shares. In the open-loop case the estimate is not fed
    back, so a second run started at the true value sees the same measurements: the difference of
    the two estimates is exactly the initial-estimate transient, judged against 5 % of its start."""
    scenario = load_scenario(SCENARIOS / "fig2b_observer_waves.yaml")
    from_zero = run_closed_loop(scenario).series
    tau0 = float(from_zero["dist_total"][0, 0])
    assert abs(tau0) > 20.0  # a real step to converge from (about 51 N in the paper)
    raw = dict(scenario.raw)
    raw["control"] = {**raw["control"], "observer": {"initial_estimate_n": tau0}}
    from rov_bringup.scenario import scenario_from_dict

    from_truth = run_closed_loop(scenario_from_dict(raw)).series
    assert np.array_equal(from_zero["eta_true"], from_truth["eta_true"])  # open loop indeed
    transient = from_zero["tau_hat_surge_n"] - from_truth["tau_hat_surge_n"]
    t = from_zero["t_s"]
    outside = np.abs(transient) > 0.05 * abs(tau0)
    settling = t[np.flatnonzero(outside)[-1] + 1]
    assert settling <= 0.3
    # The tracking error the transient leaves behind, reported by the summary as rmse.
    err = from_zero["tau_hat_surge_n"][t > 1.0] - from_zero["dist_total"][t > 1.0, 0]
    rms_true = math.sqrt(np.mean(from_zero["dist_total"][t > 1.0, 0] ** 2))
    assert math.sqrt(np.mean(err**2)) < 0.25 * rms_true
