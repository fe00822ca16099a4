"""The Dask sweep (rov_bringup.sweep, issue 11): a 2 x 2 grid on a local cluster gives the same
table as the same runs executed serially, and a resumed sweep re-runs nothing finished."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rov_bringup.study import (
    apply_cell,
    config_key,
    controller_variant,
    keeps_band,
    robust_gamma,
    run_config,
)
from rov_bringup.sweep import aggregate, max_safe_hs, plan_runs, read_result, run_serial, run_sweep
from rov_msgs_py.scenario_file import read_scenario_dict

REPO = Path(__file__).resolve().parents[1]
AXES = {"hs_m": [1.0, 2.5], "tp_s": [6.75, 8.0]}
DURATION_S = 10.0


@pytest.fixture(scope="module")
def base() -> dict:
    return read_scenario_dict(REPO / "scenarios" / "paper.yaml")


def test_controller_variants_are_configurations(base: dict) -> None:
    hocbf = controller_variant(base, "hocbf")["control"]["cbf"]
    assert (hocbf["gamma0"], hocbf["k1"], hocbf["k2"], hocbf["k3"]) == (0.0, 0.0, 0.0, 0.0)
    robust = controller_variant(base, "robust_cbf")["control"]["cbf"]
    assert robust["gamma0"] == pytest.approx(robust_gamma()) and robust["k2"] == 0.0
    assert controller_variant(base, "sliding_mode")["control"]["mode"] == "sliding_mode"
    assert controller_variant(base, "sampled_cbf")["control"]["cbf"]["formulation"] == "sampled"
    assert controller_variant(base, "dist_aware_cbf")["control"]["cbf"]["use_disturbance_estimate"]
    cell = apply_cell(base, {"hs_m": 3.0, "lag_s": 0.15, "current_from_deg": 90.0})
    assert cell["waves"]["hs_m"] == 3.0 and cell["actuation"]["model"] == "thrusters"
    assert cell["control"]["sampled_cbf"]["actuator_time_constant_s"] == 0.15
    assert base["waves"]["hs_m"] == 1.8  # the base mapping is never modified
    a = run_config(base, "paper_cbf", {"hs_m": 1.0}, 1)
    assert config_key(a) == config_key(run_config(base, "paper_cbf", {"hs_m": 1.0}, 1))
    assert config_key(a) != config_key(run_config(base, "paper_cbf", {"hs_m": 1.0}, 2))
    assert keeps_band({"time_in_band_after_entry": 1.0, "max_violation_m": 0.0})
    assert not keeps_band({"time_in_band_after_entry": None, "max_violation_m": None})


def test_dask_sweep_matches_serial_and_resumes(base: dict, tmp_path: Path) -> None:
    specs = plan_runs(base, AXES, ["paper_cbf"], [2024], DURATION_S)
    assert len(specs) == 4 and len({s.key for s in specs}) == 4
    serial_dir, dask_dir = tmp_path / "serial", tmp_path / "dask"
    serial = run_serial(specs, serial_dir)
    assert (serial.ran, serial.failed) == (4, 0)

    from rov_bringup.sweep import local_cluster

    with local_cluster(2) as cluster:
        from dask.distributed import Client

        with Client(cluster) as client:
            first = run_sweep(specs[:3], dask_dir, client=client, show_progress=False)
            assert (first.ran, first.skipped, first.failed) == (3, 0, 0)
            stamps = {s.key: (dask_dir / "runs" / f"{s.key}.json").stat().st_mtime_ns
                      for s in specs[:3]}  # fmt: skip
            resumed = run_sweep(specs, dask_dir, client=client, show_progress=False)
    assert (resumed.ran, resumed.skipped) == (1, 3)
    for key, mtime in stamps.items():  # finished runs were not run (or written) again
        assert (dask_dir / "runs" / f"{key}.json").stat().st_mtime_ns == mtime

    table_serial = aggregate(specs, serial_dir)
    table_dask = aggregate(specs, dask_dir)
    assert json.dumps(table_dask, sort_keys=True) == json.dumps(table_serial, sort_keys=True)
    for spec in specs:  # every metric identical, not only the aggregated ones
        a, b = read_result(serial_dir, spec.key), read_result(dask_dir, spec.key)
        assert a["status"] == b["status"] == "ok"
        a["metrics"].pop("wall_time_s"), b["metrics"].pop("wall_time_s")
        a["metrics"].pop("realtime_factor"), b["metrics"].pop("realtime_factor")
        assert a["metrics"] == b["metrics"]
    assert max_safe_hs(table_serial, "paper_cbf") in (None, 1.0, 2.5)


def test_failed_run_is_recorded_and_the_sweep_goes_on(base: dict, tmp_path: Path) -> None:
    good = plan_runs(base, {"hs_m": [1.0]}, ["nominal"], [7], 2.0)
    bad = plan_runs(base, {"waves.no_such_key": [1]}, ["nominal"], [7], 2.0)
    stats = run_serial(bad + good, tmp_path)
    assert (stats.ran, stats.failed) == (2, 1)
    rec = read_result(tmp_path, bad[0].key)
    assert rec["status"] == "error" and "no_such_key" in rec["error"]
    assert read_result(tmp_path, good[0].key)["status"] == "ok"


def test_surge_sliding_mode_law() -> None:
    """control.mode sliding_mode: u = m (x1d_ddot + lambda e_dot) + d(x2) x2 + K sat(s/phi) -
    tau_hat on the surge design model (rov_control.sliding_mode)."""
    from rov_control.controller_params import ControlParams
    from rov_control.sliding_mode import surge_sliding_mode_force

    c = ControlParams.from_dict({"mode": "sliding_mode"})
    assert not c.filter_enabled
    smc, model = c.sliding_mode, c.surge_model
    # On the reference at rest: only the feed-forward acts.
    assert surge_sliding_mode_force(smc, model, -0.1, 0.0, -0.1, 0.0, 0.0, 40.0) == -40.0
    # Far outside the boundary layer the robust term saturates at K.
    far = surge_sliding_mode_force(smc, model, -0.5, 0.0, -0.1, 0.0, 0.0)
    assert far == pytest.approx(smc.surge_gain_n)
    # Inside the layer: K s / phi + m lambda e_dot (+ drag), here with e = 0.01 m, e_dot = 0.
    near = surge_sliding_mode_force(smc, model, -0.11, 0.0, -0.1, 0.0, 0.0)
    s = smc.surge_lambda_per_s * 0.01
    assert near == pytest.approx(smc.surge_gain_n * s / smc.surge_boundary_layer_m_s)
