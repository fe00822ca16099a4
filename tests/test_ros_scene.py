"""The scene markers (rov_msgs_py.scene), the run's health (rov_sim.run_health), the
simulator's foreign-writer line (rov_sim.wrench_source) and the launcher's progress line: pure
functions, numbers checked against the contract's own geometry and metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rov_bringup import graph_run, metrics
from rov_control.cbf_filter import CbfParams
from rov_msgs_py import enu_ned, frames, scene
from rov_msgs_py.structure import HULL_DIMENSIONS_M, StructureParams, clearance_m
from rov_sim import simulator_node
from rov_sim.run_health import RunHealth
from rov_sim.wrench_source import foreign_writer_line

BAND = (-0.15, -0.08)


def _by_key(markers: list[scene.MarkerSpec]) -> dict[tuple[str, int], scene.MarkerSpec]:
    return {(m.ns, m.id): m for m in markers}


def test_scene_markers_put_the_contract_geometry_in_enu() -> None:
    s = StructureParams()
    eta = np.array([-0.1, 0.05, 18.0, 0.02, -0.03, 0.1])
    tether = np.array([[-0.1, 0.05, 18.0], [-2.0, 1.0, 10.0], [-5.0, 0.0, 0.0]])
    m = _by_key(
        scene.scene_markers(eta, band_m=BAND, structure=s, water_depth_m=50.0, tether_ned=tether)
    )
    assert set(m) == {
        ("structure", 0),
        ("hull", 0),
        ("band", 0),
        ("band", 1),
        ("tether", 0),
        ("tether", 1),
        ("label", 0),
    }
    assert scene.SCENE_FRAME == frames.MAP_ENU == "map"
    pile = m[("structure", 0)]
    # Axis at N = face + R = 3.23 m, E = 0; from the sea bed (50 m) to 5 m above the surface.
    assert pile.type == scene.CYLINDER
    assert pile.position == pytest.approx((0.0, 0.23 + 3.0, -(50.0 - 5.0) / 2))
    assert pile.scale == pytest.approx((6.0, 6.0, 55.0))
    hull = m[("hull", 0)]
    assert hull.type == scene.CUBE and hull.scale == pytest.approx(HULL_DIMENSIONS_M)
    assert hull.position == pytest.approx((0.05, -0.1, -18.0))  # ENU = (E, N, -D)
    # The hull's orientation is the ENU/FLU quaternion of the NED/FSD attitude (enu_ned).
    _p, q = enu_ned.eta_ned_to_pose_enu(eta)
    assert hull.orientation == pytest.approx(tuple(q))
    back = enu_ned.pose_enu_to_eta_ned(np.array(hull.position), np.array(hull.orientation))
    assert back == pytest.approx(eta, abs=1e-12)
    # Band plates: North (ENU y) at delta_1 (forward) and delta_2 (backward), thin in North.
    assert m[("band", 0)].position[1] == pytest.approx(-0.08)
    assert m[("band", 1)].position[1] == pytest.approx(-0.15)
    assert m[("band", 0)].scale[1] < 0.01 and m[("band", 0)].scale[2] == pytest.approx(50.0)
    strip = m[("tether", 0)]
    assert strip.type == scene.LINE_STRIP and len(strip.points) == 3
    assert strip.points[1] == pytest.approx((1.0, -2.0, -10.0))
    assert m[("tether", 1)].points == strip.points
    label = m[("label", 0)]
    assert label.type == scene.TEXT_VIEW_FACING and "x1 -0.100 m" in label.text
    assert label.position[2] > hull.position[2]  # above the hull


def test_scene_markers_without_tether_and_bad_input() -> None:
    markers = scene.scene_markers(np.zeros(6), band_m=BAND, clearance_m=0.0812)
    assert not any(mk.ns == "tether" for mk in markers)
    assert "clearance 0.081 m" in markers[-1].text
    with pytest.raises(ValueError, match="band_m"):
        scene.scene_markers(np.zeros(6), band_m=(-0.08, -0.15))
    with pytest.raises(ValueError, match="water_depth_m"):
        scene.scene_markers(np.zeros(6), band_m=BAND, water_depth_m=0.0)


def test_run_health_agrees_with_the_metrics_of_summary_json() -> None:
    """The running statistics equal docs/metrics.md's definitions over the same samples."""
    rng = np.random.default_rng(21)
    n = 300
    t = np.arange(n) / 15.0
    x1 = -0.2 + 0.12 * (1 - np.exp(-t)) + 0.03 * np.sin(3 * t) + 0.002 * rng.standard_normal(n)
    eta = np.zeros((n, 6))
    eta[:, 0] = x1
    eta[:, 2] = 20.0 - 0.06 * t
    eta[:, 4] = 0.05 * np.sin(t)  # pitch moves a corner toward the pile
    eta[:, 5] = 0.1 * np.cos(2 * t)
    health = RunHealth(BAND)
    clearances = [health.add(ti, e) for ti, e in zip(t, eta, strict=True)]
    series = {
        "t_s": t,
        "eta_true": eta,
        "eta_meas": eta,
        "eta_ref": np.full((n, 6), np.nan),
        "tau_applied": np.zeros((n, 6)),
        "tau_nominal": np.zeros((n, 6)),
        "tau_hat": np.zeros(n),
        "tau_dis_true": np.zeros((n, 6)),
    }
    m = metrics.compute_metrics(series, *BAND, structure=StructureParams())
    r = health.report()
    assert r["samples_done"] == n and r["entered_band"] is True
    assert r["t_enter_s"] == pytest.approx(m["t_enter_s"])
    assert r["in_band_fraction"] == pytest.approx(m["time_in_band_after_entry"], abs=1e-15)
    assert r["violation_toward_m"] == pytest.approx(m["violation_toward_m"], abs=1e-15)
    assert r["violation_away_m"] == pytest.approx(m["violation_away_m"], abs=1e-15)
    expected = clearance_m(eta)
    assert clearances == pytest.approx(list(expected), abs=1e-15)
    assert r["min_clearance_m"] == pytest.approx(float(np.min(expected)), abs=1e-15)
    assert r["min_clearance_m"] == pytest.approx(m["min_clearance_m"], abs=1e-12)
    assert r["contact_samples"] == m["contact_samples"] == 0


def test_run_health_before_entry_contact_and_invalid() -> None:
    h = RunHealth(BAND)
    h.add(0.0, [-0.3, 0, 20, 0, 0, 0])
    r = h.report()
    assert r["entered_band"] is False and r["in_band_fraction"] is None
    assert r["violation_away_m"] is None and r["violation_toward_m"] == 0.0
    assert h.add(0.1, [0.05, 0, 20, 0, 0, 0]) < 0.0  # bow 5 cm into the face
    assert h.add(0.2, [math.nan, 0, 20, 0, 0, 0]) != h.add(0.2, [math.nan] * 6)  # NaN
    r = h.report()
    assert r["contact_samples"] == 1 and r["invalid_samples"] == 2 and r["samples_done"] == 4
    assert r["violation_toward_m"] == pytest.approx(0.13)
    with pytest.raises(ValueError, match="band_m"):
        RunHealth((-0.08, -0.15))


def test_simulator_band_default_is_the_filters() -> None:
    cbf = CbfParams()
    assert simulator_node.DEFAULT_BAND_M == (cbf.delta_2_m, cbf.delta_1_m)
    assert simulator_node._check_band([-0.2, -0.1]) == [-0.2, -0.1]
    for bad in ([-0.1, -0.2], [1.0], ["a", 1], [math.inf, 0.0]):
        with pytest.raises(ValueError, match="delta_2"):
            simulator_node._check_band(bad)


def test_foreign_writer_line_says_what_happens_on_the_resolved_topic() -> None:
    rt = foreign_writer_line("/rov2/rov/wrench", ["/rov2/intruder"], "cbf_safety_filter", True)
    assert rt.startswith("/rov2/rov/wrench: foreign publisher(s) /rov2/intruder")
    assert "every message is refused" in rt and "retreats away from the structure" in rt
    ls = foreign_writer_line("/rov/wrench", ["/x", "/y"], "cbf_safety_filter", False)
    assert "/x, /y" in ls and "awaited sample" in ls
    assert "'cbf_safety_filter''s commands keep acting" in ls


def test_progress_line_shows_the_running_status() -> None:
    live = {
        "in_band_fraction": 0.9876,
        "min_clearance_m": 0.0812,
        "missed_deadlines": 2,
        "faults_flagged": {"missed_deadlines": 2, "wrench_refused": 7},
    }
    line = graph_run.format_progress(10.0, 250.0, 1.0, live=live)
    assert "in band  98.8 %" in line and "min clearance 0.081 m" in line
    assert "missed 2" in line and "wrench_refused 7" in line
    assert "in band" not in graph_run.format_progress(10.0, 250.0, 1.0)
    before = graph_run.format_progress(0.0, 250.0, 1.0, live={"in_band_fraction": None})
    assert "in band -" in before and "min clearance -" in before
