"""rov_sim.tether: MoorDyn tether against closed forms, invariants and round trips."""

from __future__ import annotations

import math
import os

import cmoordyn
import numpy as np
import pytest
from rov_sim.tether import (
    Tether,
    TetherParams,
    moordyn_to_ned,
    ned_to_moordyn,
    still_water,
)
from scipy.optimize import fsolve

G = 9.82
RHO = 1000.0
START = np.array([-0.43, 0.0, 19.81])  # paper.yaml: eta(0) + attachment offset
# Coarse but stable settings: the tests are about the model, not the default fidelity.
COARSE = {"n_segments": 10, "ea_scale": 1.0e-3, "moordyn_step_s": 2.0e-3, "spinup_s": 20.0}


class Env:
    gravity_m_s2 = G
    rho_kg_m3 = RHO
    water_depth_m = 50.0


def uniform(vel_ned: np.ndarray):
    v = np.asarray(vel_ned, dtype=float)

    def kin(points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        return np.tile(v, (len(points_ned), 1)), np.zeros((len(points_ned), 3))

    return kin


def elastic_catenary_force(p: TetherParams, veh_ned: np.ndarray) -> np.ndarray:
    """Force on the vehicle of an elastic catenary hanging between vehicle and topside point
    (Irvine, Cable Structures, 1981, eq. 2.41-2.42), parametrized from the vehicle end: H
    constant, vertical tension V0 + w s, both ends at the given points. Returns NED."""
    w = p.submerged_mass_per_m_kg * G
    L = p.length_m
    ea = p.axial_stiffness_n()
    d = np.asarray(p.topside_ned_m) - veh_ned
    span, rise = math.hypot(d[0], d[1]), -d[2]

    def res(q: np.ndarray) -> list[float]:
        h, v0 = q
        x = h / w * (math.asinh((v0 + w * L) / h) - math.asinh(v0 / h)) + h * L / ea
        z = (math.hypot(h, v0 + w * L) - math.hypot(h, v0)) / w + (v0 * L + w * L * L / 2) / ea
        return [x - span, z - rise]

    h, v0 = fsolve(res, [5.0, 0.0], xtol=1e-12)
    return np.array([h * d[0] / span, h * d[1] / span, -v0])


def settle(th: Tether, pos: np.ndarray, seconds: float = 2.0) -> np.ndarray:
    f = th.force_on_vehicle_ned
    for k in range(round(seconds * 60)):
        f = th.step(pos, np.zeros(3), k / 60.0, 1.0 / 60.0)
    return f


# -- frames ------------------------------------------------------------------------------------
def test_ned_moordyn_round_trip_and_handedness() -> None:
    rng = np.random.default_rng(7)
    v = rng.normal(size=(50, 3))
    np.testing.assert_array_equal(moordyn_to_ned(ned_to_moordyn(v)), v)
    np.testing.assert_array_equal(ned_to_moordyn(np.array([1.0, 2.0, 3.0])), [1.0, -2.0, -3.0])
    # A rotation (det +1): cross products map like vectors, so moments/handedness are kept.
    a, b = v[0], v[1]
    np.testing.assert_allclose(
        np.cross(ned_to_moordyn(a), ned_to_moordyn(b)), ned_to_moordyn(np.cross(a, b)), atol=1e-15
    )


# -- parameters --------------------------------------------------------------------------------
def test_params_defaults_and_derived_line_properties() -> None:
    p = TetherParams()
    assert (p.length_m, p.diameter_m, p.submerged_mass_per_m_kg) == (35.0, 0.033, 0.043)
    area = math.pi * 0.033**2 / 4
    assert p.dry_mass_per_m_kg(RHO) == pytest.approx(0.043 + RHO * area, rel=1e-15)
    assert p.dry_mass_per_m_kg(RHO) == pytest.approx(0.898, abs=1e-3)
    assert p.youngs_modulus_pa * area == pytest.approx(5.474e7, rel=1e-3)
    assert p.axial_stiffness_n() == pytest.approx(6.4e10 * area * p.ea_scale, rel=1e-15)
    assert p.internal_damping_n_s() == pytest.approx(100.0 * 35.0 / p.n_segments, rel=1e-15)


def test_params_from_dict_validates() -> None:
    p = TetherParams.from_dict({"length_m": 30, "topside_ned_m": [-10, 1, 0], "n_segments": 8})
    assert p.length_m == 30.0 and p.topside_ned_m == (-10.0, 1.0, 0.0) and p.n_segments == 8
    # A number written as a string or a count written as a float is a typo, never coerced.
    with pytest.raises(ValueError, match=r"tether\.n_segments = 8\.0: must be an integer"):
        TetherParams.from_dict({"n_segments": 8.0})
    with pytest.raises(
        ValueError, match=r"tether\.youngs_modulus_pa = '6\.4e10': must be a finite"
    ):
        TetherParams.from_dict({"youngs_modulus_pa": "6.4e10"})
    assert TetherParams.from_dict(None) == TetherParams()
    with pytest.raises(ValueError, match=r"tether\.lenght_m .*unknown key"):
        TetherParams.from_dict({"lenght_m": 35.0})
    with pytest.raises(
        ValueError, match=r"tether\.diameter_m = -0\.1: must be a finite number > 0 and <= 1"
    ):
        TetherParams.from_dict({"diameter_m": -0.1})
    with pytest.raises(ValueError, match=r"tether\.n_segments"):
        TetherParams.from_dict({"n_segments": 0})
    with pytest.raises(ValueError, match=r"tether\.time_scheme"):
        TetherParams.from_dict({"time_scheme": "RK9"})
    with pytest.raises(ValueError, match=r"tether\.topside_ned_m"):
        TetherParams.from_dict({"topside_ned_m": [0.0, 0.0, -1.0]})
    with pytest.raises(ValueError, match=r"tether\.ea_scale"):
        TetherParams.from_dict({"ea_scale": 2.0})
    with pytest.raises(ValueError, match=r"tether\.enabled"):
        TetherParams.from_dict({"enabled": "yes"})


# -- statics -----------------------------------------------------------------------------------
@pytest.mark.parametrize("veh", [START, np.array([8.0, 3.0, 10.0])])
def test_static_force_matches_elastic_catenary(veh: np.ndarray) -> None:
    p = TetherParams(**{**COARSE, "n_segments": 20})
    with Tether(p, Env(), veh) as th:
        f = settle(th, veh)
        ref = elastic_catenary_force(p, veh)
        # Lumped-mass discretization error of a 20-segment line is well below 1 %.
        assert np.linalg.norm(f - ref) < 0.01 * np.linalg.norm(ref)
        # Vertical balance of the whole line: vehicle end + topside support carry the submerged
        # weight w L. The support's share is the first segment's tension plus the half segment
        # lumped at the fixed node.
        w = p.submerged_mass_per_m_kg * G
        t0_md = np.asarray(cmoordyn.line_get_node_ten(th._line, 0))
        top_down = -t0_md[2] + w * p.segment_length_m() / 2
        assert f[2] + top_down == pytest.approx(w * p.length_m, rel=0.01)


def test_default_fidelity_static_force_matches_catenary() -> None:
    p = TetherParams()
    with Tether(p, Env(), START) as th:
        f = settle(th, START, 1.0)
        ref = elastic_catenary_force(p, START)
    assert np.linalg.norm(f - ref) < 0.01 * np.linalg.norm(ref)


def test_pulling_away_raises_tension() -> None:
    p = TetherParams(**COARSE)
    tensions = []
    for north in (-0.43, 5.0, 10.0):
        veh = np.array([north, 0.0, 19.81])
        with Tether(p, Env(), veh) as th:
            settle(th, veh, 1.0)
            tensions.append(th.vehicle_end_tension_n())
    assert tensions[0] < tensions[1] < tensions[2]
    assert tensions[2] > 1.5 * tensions[0]


def test_current_drags_vehicle_end_downstream() -> None:
    p = TetherParams(**COARSE)
    with Tether(p, Env(), START, still_water) as th:
        f0 = settle(th, START, 1.0)
    with Tether(p, Env(), START, uniform([0.0, 0.2, 0.0])) as th:
        f1 = settle(th, START, 1.0)
    assert abs(f0[1]) < 1e-9  # no current: the line stays in the N-D plane
    # Current toward +E: drag bows the line east and it pulls the vehicle east.
    assert f1[1] > 1.0


# -- dynamics ----------------------------------------------------------------------------------
def climb(p: TetherParams, kin, seconds: float = 250.0) -> np.ndarray:
    vel = np.array([0.0, 0.0, -0.06])
    n = round(seconds * 60)
    out = np.empty((n, 3))
    with Tether(p, Env(), START, kin) as th:
        for i in range(n):
            out[i] = th.step(START + vel * i / 60, vel, i / 60, 1 / 60)
        np.testing.assert_allclose(th.node_positions_ned()[-1], START + vel * n / 60, atol=1e-9)
    return out


def test_climb_force_finite_and_continuous_in_current() -> None:
    f = climb(TetherParams(**COARSE), uniform([-0.1414, 0.1414, 0.0]))
    assert np.all(np.isfinite(f))
    steps = np.linalg.norm(np.diff(f, axis=0), axis=1)
    # The start-up velocity step of 0.06 m/s meets the axial dashpot (C_tet = 100 N s/m, i.e. at
    # most 6 N); after that, no jumps while the line stays loaded.
    assert steps.max() < 100.0 * 0.06
    assert steps[300:].max() < 0.01  # N per 1/60 s
    assert 1.0 < np.linalg.norm(f, axis=1).mean() < 50.0


def test_climb_in_waves_finite_and_bounded_and_deterministic() -> None:
    omega, k = 2 * math.pi / 6.75, 0.0894  # deep-water k = omega^2 / g

    def wave(points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        d = np.clip(points_ned[:, 2], 0.0, None)
        th = k * points_ned[:, 0] - omega * t_s
        e = 0.9 * np.exp(-k * d)
        vel = np.column_stack([omega * e * np.cos(th), 0 * d, -omega * e * np.sin(th)])
        acc = np.column_stack([omega**2 * e * np.sin(th), 0 * d, omega**2 * e * np.cos(th)])
        return vel, acc

    p = TetherParams(**COARSE)
    f1 = climb(p, wave, 60.0)
    f2 = climb(p, wave, 60.0)
    np.testing.assert_array_equal(f1, f2)
    assert np.all(np.isfinite(f1))
    assert np.linalg.norm(f1, axis=1).max() < 500.0


def test_water_kinematics_called_at_node_positions_in_ned() -> None:
    seen: list[np.ndarray] = []

    def spy(points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        seen.append(points_ned.copy())
        return still_water(points_ned, t_s)

    p = TetherParams(**{**COARSE, "spinup_s": 0.0})
    with Tether(p, Env(), START, spy) as th:
        th.step(START, np.zeros(3), 0.0, 1 / 60)
        pts = seen[-1]
        nodes = th.node_positions_ned()
    assert pts.shape[1] == 3 and len(pts) >= p.n_segments + 1
    assert np.min(np.linalg.norm(pts - np.array(p.topside_ned_m), axis=1)) < 1e-12
    assert np.min(np.linalg.norm(pts - START, axis=1)) < 1e-12
    assert np.all(pts[:, 2] >= -1e-12)  # NED: every node at or below the surface (D >= 0)
    assert nodes.shape == (p.n_segments + 1, 3)
    np.testing.assert_allclose(nodes[0], p.topside_ned_m, atol=1e-12)
    seg = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
    assert seg.sum() == pytest.approx(p.length_m, rel=1e-3)  # slack line: stretch tiny


@pytest.mark.parametrize(("period_s", "expected_calls"), [(0.0, 12), (1 / 15, 3), (0.1, 2)])
def test_node_kinematics_reevaluated_once_per_period(period_s: float, expected_calls: int) -> None:
    """12 steps of 1/60 s = 0.2 s: every step, every 4th step (t = 0, 1/15, 2/15), every 6th."""
    times: list[float] = []

    def spy(points_ned: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        times.append(t_s)
        return still_water(points_ned, t_s)

    p = TetherParams(**{**COARSE, "spinup_s": 0.0, "water_kinematics_period_s": period_s})
    with Tether(p, Env(), START, spy) as th:
        times.clear()  # initial-condition calls
        for k in range(12):
            th.step(START, np.zeros(3), k / 60, 1 / 60)
    assert len(times) == expected_calls
    assert times[0] == 0.0
    assert np.all(np.diff(times) >= period_s - 1e-9)


def test_lifecycle_cleans_up_and_is_silent(capfd: pytest.CaptureFixture[str]) -> None:
    th = Tether(TetherParams(**{**COARSE, "spinup_s": 0.0}), Env(), START)
    tmp = th._dir
    assert tmp is not None and os.path.isdir(tmp)
    th.step(START, np.zeros(3), 0.0, 1 / 60)
    th.close()
    th.close()  # idempotent
    assert not os.path.exists(tmp)
    with pytest.raises(RuntimeError):
        th.step(START, np.zeros(3), 0.0, 1 / 60)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_cfl_cap_uses_moordyn_axial_period() -> None:
    # MoorDyn-C logs "dtM = 0.002 s (CFL = 1.41937)" for the full-EA 20-segment line: its axial
    # period is 2e-3 / 1.41937 s (that file had Mass/m and EA rounded to 0.8983 and 5.47e7, hence
    # 4e-4 relative).
    full = TetherParams(ea_scale=1.0, n_segments=20)
    assert full.axial_period_s(RHO) == pytest.approx(2.0e-3 / 1.41937, rel=1e-3)
    assert full.integration_step_s(RHO) == pytest.approx(0.18 * 2.0e-3 / 1.41937, rel=1e-3)
    # Softening EA by 1e-3 lengthens the period by sqrt(1000).
    soft = TetherParams(ea_scale=1.0e-3, n_segments=20)
    assert soft.axial_period_s(RHO) == pytest.approx(math.sqrt(1e3) * full.axial_period_s(RHO))
    p = TetherParams(**{**COARSE, "spinup_s": 0.0})
    with Tether(p, Env(), START) as th:
        assert th.moordyn_step_s == pytest.approx(p.integration_step_s(RHO), rel=1e-12)


def test_paper_scenario_tether_section_is_the_default() -> None:
    from rov_msgs_py.scenario_file import read_scenario_dict

    path = os.path.join(os.path.dirname(__file__), "..", "scenarios", "paper.yaml")
    section = read_scenario_dict(path)["tether"]  # YAML 1.2: 6.4e10 is a number
    assert TetherParams.from_dict(section) == TetherParams()
