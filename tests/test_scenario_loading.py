"""Scenario loading and validation (rov_bringup.scenario, rov_sim.plant_config, sections)."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rov_bringup.scenario import load_scenario, scenario_from_dict
from rov_sim.current import CurrentParams, current_velocity_ned
from rov_sim.jet import JetParams, jet_wrench_body
from rov_sim.plant_config import TimingParams
from rov_sim.random_streams import stream_seed

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"


def _raw() -> dict[str, Any]:
    return copy.deepcopy(dict(load_scenario(PAPER).raw))


def test_paper_scenario_has_the_paper_values() -> None:
    sc = load_scenario(PAPER)
    assert sc.name == "paper" and sc.duration_s == 250.0 and sc.seed == 2024
    assert sc.timing.steps_per_sample == 4
    assert sc.environment.gravity_m_s2 == 9.82 and sc.environment.water_depth_m == 50.0
    assert sc.vehicle.mass_kg == 133.94 and sc.vehicle.added_mass_kg == (123.42, 123.42, 311.8)
    assert sc.initial.eta == (-0.2, 0.0, 20.0, 0.0, 0.0, 0.0)
    assert sc.jet.force_n == 150.0 and sc.jet.on_time_s == 20.0
    assert sc.current.speed_m_s == 0.2
    # written 6.4e10 in the file: YAML 1.1 would make that a string
    tether = sc.tether
    e = tether["youngs_modulus_pa"] if isinstance(tether, dict) else tether.youngs_modulus_pa
    assert e == 6.4e10


def test_current_flows_to_the_south_east() -> None:
    v = current_velocity_ned(CurrentParams())
    np.testing.assert_allclose(v, 0.2 * np.array([-math.sqrt(0.5), math.sqrt(0.5), 0]), atol=1e-5)
    assert np.linalg.norm(v) == pytest.approx(0.2, rel=1e-15)
    np.testing.assert_array_equal(current_velocity_ned(CurrentParams(enabled=False)), 0.0)


def test_jet_wrench_is_a_step_against_body_x() -> None:
    p = JetParams()
    np.testing.assert_array_equal(jet_wrench_body(p, 19.99), np.zeros(6))
    np.testing.assert_array_equal(jet_wrench_body(p, 20.0), [-150.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(jet_wrench_body(p, 1200 * (1.0 / 60.0)), [-150.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(jet_wrench_body(JetParams(enabled=False), 30.0), np.zeros(6))
    ramp = JetParams(ramp_s=2.0)
    assert jet_wrench_body(ramp, 21.0)[0] == pytest.approx(-75.0, rel=1e-9)


@pytest.mark.parametrize(
    ("section", "key", "value", "pattern"),
    [
        ("timing", "physics_step_s", 0.03, r"timing\.physics_step_s = 0\.03: must be"),
        ("timing", "sample_rate_hz", 0.0, r"timing\.sample_rate_hz = 0\.0: must be a finite.* > 0"),
        ("environment", "rho_kg_m3", -1.0, r"environment\.rho_kg_m3 = -1\.0: must be .* > 0"),
        ("vehicle", "mass_kg", 0, r"vehicle\.mass_kg = 0: must be"),
        ("current", "enabled", "yes", r"current\.enabled = 'yes': must be true or false"),
        ("current", "speed_m_s", -0.1, r"current\.speed_m_s = -0\.1: must be"),
        ("jet", "force_n", float("nan"), r"jet\.force_n = nan: must be"),
        ("jet", "on_time", 1.0, r"jet\.on_time = 1\.0: unknown key; must be one of the known keys"),
        ("initial", "nu", [0, 0], r"initial\.nu = \[0, 0\]: must be a list of 6"),
    ],
)
def test_validation_errors_name_the_parameter(
    section: str, key: str, value: Any, pattern: str
) -> None:
    raw = _raw()
    raw[section] = {**raw[section], key: value}
    with pytest.raises(ValueError, match=pattern):
        scenario_from_dict(raw)


def test_top_level_validation() -> None:
    raw = _raw()
    raw["durations_s"] = 1.0
    with pytest.raises(ValueError, match=r"scenario\.durations_s"):
        scenario_from_dict(raw)
    raw = _raw()
    raw["seed"] = 1.5
    with pytest.raises(ValueError, match=r"scenario\.seed = 1\.5: must be an integer"):
        scenario_from_dict(raw)


def test_timing_tiles_the_sample_period() -> None:
    t = TimingParams.from_dict({"sample_rate_hz": 15.0, "physics_step_s": 1.0 / 150.0})
    assert t.steps_per_sample == 10
    with pytest.raises(ValueError, match=r"timing\.physics_step_s"):
        TimingParams.from_dict({"sample_rate_hz": 15.0, "physics_step_s": 0.02})


def test_minimal_file_takes_the_paper_defaults(tmp_path: Path) -> None:
    path = tmp_path / "min.yaml"
    path.write_text("name: minimal\n", encoding="utf-8")
    sc = load_scenario(path)
    ref = load_scenario(PAPER)
    assert sc.vehicle == ref.vehicle and sc.initial == ref.initial and sc.jet == ref.jet
    assert sc.timing == TimingParams() and sc.current == ref.current


def test_stream_seeds_are_deterministic_and_distinct() -> None:
    seeds = {stream_seed(2024, s) for s in ("waves", "sensors", "tether", "misc")}
    assert len(seeds) == 4
    assert stream_seed(2024, "waves") == stream_seed(2024, "waves")
    assert stream_seed(2024, "waves") != stream_seed(2025, "waves")
    with pytest.raises(ValueError, match="stream"):
        stream_seed(1, "nope")


def test_the_simulator_clips_to_the_scenario_thrust_limits(tmp_path: Path) -> None:
    """The graph's last hop takes its clip from control.thrust_limits (700 N is not cut to 500)."""
    from rov_bringup.params_files import node_parameters
    from rov_bringup.scenario import scenario_from_dict
    from rov_msgs_py.scenario_file import read_scenario_dict

    raw = read_scenario_dict(Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml")
    raw = copy.deepcopy(raw)
    raw["control"]["thrust_limits"] = [700.0, 600.0, 500.0, 100.0, 90.0, 80.0]
    sc = scenario_from_dict(raw)
    per = node_parameters(sc, tmp_path / "s.yaml", "lockstep", tmp_path / "bag")
    assert per["simulator"]["wrench_limits"] == [700.0, 600.0, 500.0, 100.0, 90.0, 80.0]
