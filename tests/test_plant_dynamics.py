"""Plant (rov_sim.plant): closed-form responses, invariants, decomposition and determinism."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rov_bringup.scenario import Scenario, load_scenario, scenario_from_dict
from rov_msgs_py.kinematics import rotation_body_to_ned
from rov_sim.plant import DISTURBANCE_KEYS, Plant

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"
M_SURGE = 133.94 + 123.42
NEUTRAL = {"volume_m3": 133.94 / 1000.0}  # W = B (rho = 1000)
ALL_OFF = {k: {"enabled": False} for k in ("waves", "current", "tether", "jet")}


def scenario(**sections: dict[str, Any]) -> Scenario:
    """The paper case with sections overridden key by key."""
    raw = copy.deepcopy(dict(load_scenario(PAPER).raw))
    for name, values in sections.items():
        raw.setdefault(name, {})
        raw[name] = {**raw[name], **values}
    return scenario_from_dict(raw)


def calm(**sections: dict[str, Any]) -> Scenario:
    return scenario(**{**ALL_OFF, **sections})


def test_initial_surge_acceleration_from_rest() -> None:
    p = Plant(calm())
    out = p.step(np.array([100.0, 0, 0, 0, 0, 0]), 0.0)
    assert out.nu_dot[0] == pytest.approx(100.0 / M_SURGE, rel=1e-12)
    for key in DISTURBANCE_KEYS:
        if key != "total":
            np.testing.assert_array_equal(out.disturbance[key], 0.0)


def test_terminal_surge_speed_under_100_n() -> None:
    # (189.5 |u| + 31.17) u = 100 (Tab. IV)
    u_inf = (-31.17 + math.sqrt(31.17**2 + 4 * 189.5 * 100.0)) / (2 * 189.5)
    assert u_inf == pytest.approx(0.649, abs=1e-3)
    p = Plant(calm(vehicle=NEUTRAL))
    out = p.step(np.array([100.0, 0, 0, 0, 0, 0]), 30.0)
    assert out.nu[0] == pytest.approx(u_inf, abs=1e-6)
    np.testing.assert_allclose(out.nu[1:], 0.0, atol=1e-12)
    assert abs(out.nu_dot[0]) < 1e-6


def test_kinetic_energy_never_increases_without_input() -> None:
    rng = np.random.default_rng(7)
    nu0 = rng.normal(scale=0.4, size=6).tolist()
    sc = calm(vehicle={**NEUTRAL, "cob_above_com_m": 0.0}, initial={"nu": nu0})
    p = Plant(sc)
    m = p.model.M
    energy = [0.5 * p.nu @ m @ p.nu]
    for _ in range(600):
        out = p.step(np.zeros(6), p.physics_step_s)
        energy.append(0.5 * out.nu @ m @ out.nu)
    e = np.array(energy)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 0.5 * e[0]


def test_small_angle_roll_period() -> None:
    # damping off, W = B: (I_x + I_ax) phi'' + W BG phi = 0
    zero = [0.0] * 6
    veh = {**NEUTRAL, "damping_linear": zero, "damping_quadratic": zero, "damping_cubic": zero}
    sc = calm(vehicle=veh, initial={"eta": [0, 0, 20, 0.01, 0, 0]})
    p = Plant(sc)
    w_bg = 133.94 * 9.82 * 0.012
    period = 2 * math.pi * math.sqrt((19.97 + 133.94) / w_bg)
    t, phi = [0.0], [0.01]
    while t[-1] < 3.2 * period:
        out = p.step(np.zeros(6), p.physics_step_s)
        t.append(out.t_s)
        phi.append(out.eta[3])
    t_arr, phi_arr = np.array(t), np.array(phi)
    idx = np.nonzero((phi_arr[:-1] > 0) & (phi_arr[1:] <= 0))[0]  # downward zero crossings
    crossings = t_arr[idx] + phi_arr[idx] / (phi_arr[idx] - phi_arr[idx + 1]) * np.diff(t_arr)[idx]
    measured = np.mean(np.diff(crossings))
    assert measured == pytest.approx(period, rel=1e-2)
    assert measured == pytest.approx(period, rel=1e-4)  # RK4 at 60 Hz is far better than 1 %


def test_uncontrolled_vehicle_drifts_with_the_current() -> None:
    sc = calm(vehicle=NEUTRAL, current={"enabled": True})
    p = Plant(sc)
    out = p.step(np.zeros(6), 120.0)
    v_ned = rotation_body_to_ned(*out.eta[3:]) @ out.nu[:3]
    to = -0.7854 + math.pi
    np.testing.assert_allclose(v_ned, [0.2 * math.cos(to), 0.2 * math.sin(to), 0.0], atol=1e-3)
    np.testing.assert_allclose(out.disturbance["current"], out.disturbance["total"], atol=1e-12)


def test_jet_step_appears_at_its_time() -> None:
    sc = calm(jet={"enabled": True, "force_n": 150.0, "on_time_s": 2.0})
    p = Plant(sc)
    dt = sc.timing.sample_period_s
    outs = [p.step(np.zeros(6), dt) for _ in range(45)]  # to 3 s
    for out in outs:
        expected = -150.0 if out.t_s >= 2.0 - 1e-9 else 0.0
        np.testing.assert_array_equal(out.disturbance["jet"], [expected, 0, 0, 0, 0, 0])
        assert out.disturbance["total"][0] == pytest.approx(expected, abs=1e-9)
    k_on = next(i for i, o in enumerate(outs) if o.disturbance["jet"][0] != 0.0)
    assert outs[k_on].t_s == pytest.approx(2.0, abs=1e-9)
    assert outs[k_on - 1].nu[0] == 0.0 and outs[k_on + 1].nu[0] < 0.0  # pushed away (-x)


def test_disturbances_sum_to_total_in_the_full_case() -> None:
    with Plant(scenario(jet={"on_time_s": 0.5})) as p:
        dt = p.scenario.timing.sample_period_s
        for _ in range(30):
            out = p.step(np.array([10.0, -5.0, 3.0, 0.0, 0.0, 1.0]), dt)
            d = out.disturbance
            parts = d["waves"] + d["current"] + d["tether"] + d["jet"]
            np.testing.assert_allclose(parts, d["total"], atol=1e-9)
            # total is the residual of the calm-water model, term by term (matrix form)
            m, nu = p.model, out.nu
            literal = (
                m.M @ out.nu_dot
                + m.coriolis_rigid_body(nu) @ nu
                + m.coriolis_added_mass(nu) @ nu
                + m.damping_force(nu)
                + m.restoring_force(out.eta)
                - out.tau_thrust
            )
            np.testing.assert_allclose(d["total"], literal, atol=1e-9)
            # nu_dot is the matrix-form dynamics with the plant's water kinematics
            # (the single-point query the plant uses at the origin; the batched node query
            # agrees with it to float32 rounding, tests/test_waves_model.py)
            v_w, a_w = p._waves.point_kinematics(out.eta[:3], (out.t_s,))
            v_w = v_w + p._current_ned
            f = m.generalized_hydrodynamic_force(out.eta, nu, v_w[0], a_w[0])
            rhs = out.tau_thrust + f + d["tether"] + d["jet"]
            np.testing.assert_allclose(m.M @ out.nu_dot, rhs, atol=1e-9)
            assert np.linalg.norm(d["waves"][:3]) > 0.0
            assert np.linalg.norm(d["tether"][:3]) > 0.0
        # tether moment is r_att x F (body), the force the NED tether force seen in the body
        r = np.array(p.scenario.vehicle.tether_attachment_body_m)
        np.testing.assert_allclose(d["tether"][3:], np.cross(r, d["tether"][:3]), atol=1e-12)
        assert np.linalg.norm(d["tether"][:3]) == pytest.approx(
            np.linalg.norm(out.tether_force_ned), rel=1e-12
        )


def _trajectory(seed: int, tether: bool) -> np.ndarray:
    sc = scenario(tether={"enabled": tether})
    raw = dict(sc.raw)
    raw["seed"] = seed
    with Plant(scenario_from_dict(raw)) as p:
        rows = []
        for _ in range(30):
            out = p.step(np.array([5.0, 0, 0, 0, 0, 0]), 1.0 / 15.0)
            rows.append(np.concatenate((out.eta, out.nu, out.disturbance["total"])))
    return np.array(rows)


def test_same_seed_is_bit_identical_and_seeds_differ() -> None:
    a = _trajectory(11, tether=True)
    b = _trajectory(11, tether=True)
    np.testing.assert_array_equal(a, b)
    c = _trajectory(12, tether=True)
    assert np.max(np.abs(a - c)) > 1e-6


def test_step_rejects_bad_input() -> None:
    p = Plant(calm())
    with pytest.raises(ValueError, match="duration_s"):
        p.step(np.zeros(6), 0.01)
    with pytest.raises(ValueError, match="tau_thrust_body"):
        p.step(np.zeros(5), p.physics_step_s)
    with pytest.raises(ValueError, match="tau_thrust_body"):
        p.step(np.array([np.nan, 0, 0, 0, 0, 0]), p.physics_step_s)
    out = p.step(np.zeros(6), 1.0 / 15.0)
    assert out.t_s == pytest.approx(1.0 / 15.0, abs=1e-15)


def test_hermite_midpoint_matches_the_wave_field() -> None:
    from rov_sim.plant import _hermite_midpoint
    from rov_sim.waves import WaveField, WaveParams

    wf = WaveField(WaveParams(), 50.0, 9.82, 3, trig_precision="float64")
    point, h = np.array([0.0, 0.0, 6.0]), 1.0 / 60.0
    worst = 0.0
    for t in np.linspace(0.0, 30.0, 40):
        v0, a0 = wf.kinematics(point, t)
        v1, a1 = wf.kinematics(point, t + h)
        vm, am = wf.kinematics(point, t + h / 2)
        v_i, a_i = _hermite_midpoint(tuple(v0[0]), tuple(a0[0]), tuple(v1[0]), tuple(a1[0]), h)
        worst = max(worst, np.max(np.abs(np.array(v_i) - vm[0])), np.max(np.abs(a_i - am[0])))
    # m/s and m/s^2, against amplitudes of order 0.5 (float64 trig: the float32 default adds
    # ~1e-5 m/s^2 to the interpolated acceleration, its 3e-7 rounding divided by h)
    assert worst < 1e-7


def test_compiled_rk4_is_bit_identical_to_the_python_rk4() -> None:
    # rov_sim.vehicle_jit repeats the state derivative and the RK4 step operation for operation;
    # with and without it the full paper case (waves, current, tether, jet) must agree to the bit.
    from rov_sim import vehicle_jit

    sc = scenario()
    dt = sc.timing.sample_period_s
    out = []
    for use_jit in (True, False):
        with Plant(sc, use_jit=use_jit) as plant:
            assert (plant._jit_params is not None) == (use_jit and vehicle_jit.AVAILABLE)
            rows = []
            for k in range(45):
                cmd = np.array([60 * math.sin(0.5 * k * dt), 20.0, -30.0, 1.0, -2.0, 3.0])
                o = plant.step(cmd, dt)
                rows.append(np.concatenate((o.eta, o.nu, o.nu_dot, o.tether_force_ned)))
            out.append(np.array(rows))
    np.testing.assert_array_equal(out[0], out[1])


def _plant_rows(plant: Plant, steps: int, dt: float, seed: int) -> np.ndarray:
    """Every PlantOutput field of ``steps`` samples under seeded commands, one row a sample."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        cmd = rng.normal(size=6) * np.array([150.0, 80.0, 150.0, 10.0, 10.0, 10.0])
        o = plant.step(cmd, dt)
        parts = [o.eta, o.nu, o.nu_dot, o.tau_thrust, o.tether_force_ned, o.tau_commanded]
        parts += [o.disturbance[key] for key in DISTURBANCE_KEYS]
        if o.thruster_forces_n is not None:
            parts.append(o.thruster_forces_n)
        rows.append(np.concatenate([[o.t_s], *parts]))
    return np.array(rows)


@pytest.mark.parametrize(
    "sections",
    [
        {},  # the paper's plant: waves, current, tether, jet (on at 20 s: a jet ramp below)
        {"actuation": {"model": "thrusters", "time_constant_s": 0.15, "command_delay_s": 1 / 60}},
        {"jet": {"on_time_s": 0.5, "ramp_s": 0.7}, "tether": {"water_kinematics_period_s": 0.04}},
        {"tether": {"enabled": False}},
    ],
    ids=["paper", "thrusters", "jet_ramp_odd_water_period", "no_tether"],
)
def test_compiled_physics_steps_are_bit_identical_to_the_per_step_path(
    sections: dict[str, Any],
) -> None:
    """rov_sim.plant_jit.advance (the steps between two tether water updates in one compiled
    call, MoorDyn_Step called through its address) against _physics_step, step by step."""
    from rov_sim import plant_jit

    sc = scenario(**sections)
    out = []
    for fused in (True, False):
        with Plant(sc, use_fused=fused) as plant:
            assert (plant._fused is not None) == (fused and plant_jit.AVAILABLE)
            # one sample, a few single physics steps (the chunking around the water updates)
            rows = [_plant_rows(plant, 15, sc.timing.sample_period_s, seed=4)]
            rows.append(_plant_rows(plant, 7, sc.timing.physics_step_s, seed=5))
            rows.append(_plant_rows(plant, 10, 3 * sc.timing.sample_period_s, seed=6))
            out.append(np.concatenate([r for block in rows for r in block]))
    np.testing.assert_array_equal(out[0], out[1])


@pytest.mark.parametrize("tether", [False, True])
def test_compiled_physics_steps_fail_like_the_per_step_path(tether: bool) -> None:
    """A state that overflows: without the tether the RK4 step's non-finite state, with it
    MoorDyn's own error (the attachment moving at 1e308 m/s) come out as on the per-step path."""
    raised = []
    for fused in (True, False):
        with Plant(scenario(tether={"enabled": tether}), use_fused=fused) as plant:
            plant.step(np.zeros(6), 1.0 / 15.0)
            plant._x[6] = 1e308
            with pytest.raises((FloatingPointError, RuntimeError)) as err:
                plant.step(np.zeros(6), 1.0 / 15.0)
            raised.append((type(err.value), str(err.value), plant.t_s))
    assert raised[0] == raised[1]
    if not tether:
        assert raised[0][0] is FloatingPointError and "became non-finite" in raised[0][1]
