"""Actuation (rov_sim.thrusters, delay_line, plant, sensors): allocation, saturation, thruster
dynamics, delays, and the ideal model's bit-identity with the plant before actuation existed."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rov_bringup.scenario import Scenario, load_scenario, scenario_from_dict
from rov_sim.delay_line import DelayLine
from rov_sim.plant import Plant
from rov_sim.sensors import SensorModel, SensorParams
from rov_sim.thrusters import (
    DEFAULT_LAYOUT,
    DEFAULT_MAX_FORCE_N,
    ActuationParams,
    Actuator,
    ThrustAllocator,
    Thruster,
    configuration_matrix,
    thruster_response,
)

HERE = Path(__file__).resolve().parent
PAPER = HERE.parents[0] / "scenarios" / "paper.yaml"
ALL_OFF = {k: {"enabled": False} for k in ("waves", "current", "tether", "jet")}
H = 1.0 / 60.0
C45 = math.sqrt(0.5)


def scenario(**sections: dict[str, Any]) -> Scenario:
    raw = copy.deepcopy(dict(load_scenario(PAPER).raw))
    for name, values in sections.items():
        raw[name] = {**raw.get(name, {}), **values}
    return scenario_from_dict(raw)


# The plant's ideal, zero-delay path, recorded (same scenario and command sequence as the test
# below, `python tests/test_actuation.py --record` writes it) with the pinned numpy/MoorDyn/numba
# of requirements.txt. Re-recorded when the paper's tether became the default (full EA, 8
# segments, RK4) and the wave queries were batched, and again when the wave sum at the vehicle
# origin and the tether coupling were compiled (rov_sim.wave_kernel, vehicle_jit): rounding-level
# changes. This open-loop run with a snapping tether is chaotic: 1e-13 m on the initial north
# position grows to 1-6 cm by 20 s (measured), so a re-recording is compared by its rounding
# change, not by a tolerance on the trajectory.
BEFORE_ACTUATION = HERE / "data" / "plant_before_actuation_20s.npz"


def feasible_wrenches(alloc: ThrustAllocator, n: int, seed: int) -> np.ndarray:
    """Random wrenches scaled to 0.1 .. 0.999 of the largest feasible multiple."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        tau = rng.normal(size=6) * np.array([300, 300, 300, 80, 80, 80])
        ratio = np.max(np.abs(alloc.allocate_unconstrained(tau)) / alloc.limits_n)
        out.append(tau / ratio * rng.uniform(0.1, 0.999))
    return np.array(out)


# ------------------------------------------------------------------------------- layout
def test_default_layout_configuration_matrix_and_limits() -> None:
    alloc = ThrustAllocator(DEFAULT_LAYOUT)
    assert alloc.T.shape == (6, 8) and alloc.rank == 6
    assert alloc.unreachable_wrench_directions().shape == (6, 0)
    for i, th in enumerate(DEFAULT_LAYOUT):
        e, r = np.array(th.direction), np.array(th.position_m)
        np.testing.assert_allclose(alloc.T[:, i], np.concatenate((e, np.cross(r, e))), atol=0)
        assert np.linalg.norm(e) == pytest.approx(1.0, abs=1e-15)
        assert abs(r[0]) < 0.23 and abs(r[1]) < 0.29 and abs(r[2]) < 0.19  # inside the frame
    assert DEFAULT_MAX_FORCE_N == pytest.approx(176.7767, abs=1e-4)
    limits = [alloc.single_dof_limit(j) for j in range(6)]
    assert limits[0] == pytest.approx(500.0, abs=1e-12)  # pure surge limit
    assert limits[1] == pytest.approx(500.0, abs=1e-12)
    assert limits[2] == pytest.approx(4 * DEFAULT_MAX_FORCE_N, abs=1e-9)
    # every DOF reaches at least the controller's limits (500 N, 100 N m)
    assert min(limits[:3]) >= 500.0 - 1e-9 and min(limits[3:]) >= 100.0
    # 500 N of pure surge puts the four horizontal thrusters exactly at their limit
    f = alloc.allocate(np.array([500.0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(f[:4], DEFAULT_MAX_FORCE_N, rtol=1e-15)
    np.testing.assert_array_equal(f[4:], 0.0)
    for sat in ("surge_priority", "uniform"):
        a = ThrustAllocator(DEFAULT_LAYOUT, sat)
        w = a.wrench(a.allocate(np.array([-650.0, 0, 0, 0, 0, 0])))
        np.testing.assert_allclose(w, [-500.0, 0, 0, 0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("saturation", ["surge_priority", "uniform"])
def test_allocation_reproduces_feasible_wrenches_exactly(saturation: str) -> None:
    alloc = ThrustAllocator(DEFAULT_LAYOUT, saturation)
    for tau in feasible_wrenches(alloc, 500, seed=11):
        f = alloc.allocate(tau)
        assert np.all(np.abs(f) <= alloc.limits_n)
        np.testing.assert_allclose(alloc.wrench(f), tau, rtol=0, atol=1e-9)


def test_weighted_pseudo_inverse_is_fossens_formula() -> None:
    rng = np.random.default_rng(5)
    weights = rng.uniform(0.5, 3.0, size=8)
    layout = [
        Thruster(th.position_m, th.direction, th.max_force_n, float(w))
        for th, w in zip(DEFAULT_LAYOUT, weights, strict=True)
    ]
    alloc = ThrustAllocator(layout)
    t = configuration_matrix(layout)
    w_inv = np.diag(1.0 / weights)
    fossen = w_inv @ t.T @ np.linalg.inv(t @ w_inv @ t.T)
    np.testing.assert_allclose(alloc.A, fossen, atol=1e-12)
    for tau in feasible_wrenches(alloc, 100, seed=6):
        np.testing.assert_allclose(alloc.wrench(alloc.allocate(tau)), tau, atol=1e-9)


def test_surge_priority_saturation() -> None:
    alloc = ThrustAllocator(DEFAULT_LAYOUT, "surge_priority")
    rng = np.random.default_rng(21)
    for _ in range(500):
        tau = rng.normal(size=6) * np.array([400, 600, 900, 300, 300, 300])
        f = alloc.allocate(tau)
        assert np.all(np.abs(f) <= alloc.limits_n)
        w = alloc.wrench(f)
        # no component changes sign; none grows
        assert np.all(w * tau >= -1e-9) and np.all(np.abs(w) <= np.abs(tau) + 1e-9)
        if abs(tau[0]) <= 500.0:
            assert w[0] == pytest.approx(tau[0], abs=1e-9)  # surge delivered exactly
        else:
            assert w[0] == pytest.approx(math.copysign(500.0, tau[0]), abs=1e-9)
    # a saturated surge (horizontal thrusters) does not cut the heave (vertical thrusters)
    w = alloc.wrench(alloc.allocate(np.array([600.0, 0, 300, 0, 0, 50])))
    np.testing.assert_allclose(w, [500.0, 0, 300, 0, 0, 0], atol=1e-9)


def test_uniform_saturation_scales_the_whole_wrench() -> None:
    alloc = ThrustAllocator(DEFAULT_LAYOUT, "uniform")
    rng = np.random.default_rng(22)
    for _ in range(300):
        tau = rng.normal(size=6) * np.array([400, 600, 900, 300, 300, 300])
        f = alloc.allocate(tau)
        ratio = np.max(np.abs(alloc.allocate_unconstrained(tau)) / alloc.limits_n)
        assert np.all(np.abs(f) <= alloc.limits_n)
        if ratio > 1.0:
            assert np.max(np.abs(f) / alloc.limits_n) == pytest.approx(1.0, abs=1e-15)
            np.testing.assert_allclose(alloc.wrench(f), tau / ratio, atol=1e-9)


def test_rank_deficient_layout_drops_what_it_cannot_produce() -> None:
    horizontal = DEFAULT_LAYOUT[:4]  # surge, sway, yaw only
    alloc = ThrustAllocator(horizontal)
    assert alloc.rank == 3
    basis = alloc.unreachable_wrench_directions()
    assert basis.shape == (6, 3)
    np.testing.assert_allclose(np.abs(basis[[0, 1, 5]]), 0.0, atol=1e-12)  # heave, roll, pitch
    tau = np.array([100.0, -50.0, 80.0, 10.0, -5.0, 20.0])
    np.testing.assert_allclose(
        alloc.wrench(alloc.allocate(tau)), [100, -50, 0, 0, 0, 20], atol=1e-9
    )
    assert alloc.single_dof_limit(2) == 0.0


# ------------------------------------------------------------------------------- dynamics
def test_thruster_step_response_is_first_order() -> None:
    tc = 0.15
    act = Actuator(ActuationParams(model="thrusters", time_constant_s=tc), H)
    tau = np.array([100.0, 0, 0, 0, 0, 0])
    f_cmd = 100.0 / (4 * C45)
    for k in range(1, 121):
        w0, wm, w1 = act.advance(tau)
        t = k * H
        np.testing.assert_allclose(act.force_n[:4], f_cmd * (1 - math.exp(-t / tc)), atol=1e-12)
        assert wm[0] == pytest.approx(100.0 * (1 - math.exp(-(t - 0.5 * H) / tc)), abs=1e-12)
        assert w0[0] == pytest.approx(100.0 * (1 - math.exp(-(t - H) / tc)), abs=1e-12)
        assert w1[0] == pytest.approx(100.0 * (1 - math.exp(-t / tc)), abs=1e-12)
    # closed form on an arbitrary grid: two half steps are one step
    f0, fc = np.array([3.0, -40.0]), np.array([120.0, 10.0])
    half = thruster_response(thruster_response(f0, fc, 0.05, tc), fc, 0.05, tc)
    np.testing.assert_allclose(half, thruster_response(f0, fc, 0.1, tc), atol=1e-12)
    np.testing.assert_array_equal(thruster_response(f0, fc, 0.1, 0.0), fc)  # T_a = 0


def test_rate_limit_ramps_then_lags() -> None:
    tc, rate, fc = 0.15, 200.0, 150.0
    knee = rate * tc  # 30 N: below this error the lag is slower than the rate limit
    t1 = (fc - knee) / rate  # 0.6 s of ramp
    for t in (0.1, 0.3, 0.59, t1):
        assert thruster_response(np.zeros(1), np.full(1, fc), t, tc, rate)[0] == pytest.approx(
            rate * t, abs=1e-12
        )
    for t in (0.61, 0.8, 1.5):
        expect = fc - knee * math.exp(-(t - t1) / tc)
        assert thruster_response(np.zeros(1), np.full(1, fc), t, tc, rate)[0] == pytest.approx(
            expect, abs=1e-12
        )
    # against a fine explicit integration of f' = sat_R((fc - f) / T)
    f, dt = 0.0, 1e-6
    for _ in range(round(1.0 / dt)):
        f += dt * max(-rate, min(rate, (fc - f) / tc))
    assert f == pytest.approx(
        thruster_response(np.zeros(1), np.full(1, fc), 1.0, tc, rate)[0], abs=1e-3
    )
    # on the plant grid no step moves a thruster by more than R h
    act = Actuator(ActuationParams(model="thrusters", rate_limit_n_s=rate), H)
    prev = act.force_n.copy()
    for _ in range(60):
        act.advance(np.array([400.0, 0, -300, 0, 0, 0]))
        assert np.all(np.abs(act.force_n - prev) <= rate * H * (1 + 1e-12))
        prev = act.force_n.copy()
    # T_a = 0 with a rate limit: a pure ramp that stops at the command
    ramp = [thruster_response(np.zeros(1), np.full(1, 50.0), t, 0.0, 100.0)[0] for t in (0.2, 0.6)]
    assert ramp == [pytest.approx(20.0, abs=1e-12), 50.0]


def test_dead_band() -> None:
    params = ActuationParams(model="thrusters", dead_band_n=5.0, time_constant_s=0.0)
    act = Actuator(params, H)
    # 10 N of surge is 3.54 N per horizontal thruster: inside the dead band, no thrust
    for _ in range(10):
        w0, _, w1 = act.advance(np.array([10.0, 0, 0, 0, 0, 0]))
    np.testing.assert_array_equal(act.force_n, 0.0)
    np.testing.assert_array_equal(w1, 0.0)
    # 40 N is 14.1 N per thruster: outside, delivered unchanged
    w0, _, w1 = act.advance(np.array([40.0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(w0, [40.0, 0, 0, 0, 0, 0], atol=1e-12)  # T_a = 0: from t_n on
    np.testing.assert_allclose(w1, [40.0, 0, 0, 0, 0, 0], atol=1e-12)


# ------------------------------------------------------------------------------- delays
@pytest.mark.parametrize("d", [0, 1, 4, 7])
def test_delay_line_shifts_by_exactly_d(d: int) -> None:
    rng = np.random.default_rng(d)
    series = rng.normal(size=(50, 6))
    line = DelayLine(d, fill=np.zeros(6))
    out = np.array([line.push(x) for x in series])
    np.testing.assert_array_equal(out[:d], 0.0)
    np.testing.assert_array_equal(out[d:], series[: len(series) - d])
    x = np.ones(3)
    assert DelayLine(0).push(x) is x  # exact pass-through


def test_command_delay_shifts_the_trajectory_by_one_sample() -> None:
    sc = scenario(**ALL_OFF)
    dt = sc.timing.sample_period_s
    rng = np.random.default_rng(3)
    cmds = rng.normal(size=(90, 6)) * np.array([100, 100, 100, 10, 10, 10])
    delayed = Plant(sc, ActuationParams(command_delay_s=dt))  # 4 physics steps
    direct = Plant(sc)
    for k in range(90):
        a = delayed.step(cmds[k], dt)
        b = direct.step(cmds[k - 1] if k > 0 else np.zeros(6), dt)
        np.testing.assert_array_equal(a.eta, b.eta)
        np.testing.assert_array_equal(a.nu, b.nu)
        np.testing.assert_array_equal(a.tau_thrust, b.tau_thrust)
        np.testing.assert_array_equal(a.tau_commanded, cmds[k])


def test_measurement_delay_delivers_old_samples_with_their_stamps() -> None:
    params = SensorParams()
    plain = SensorModel(params, 9.82, seed=4)
    late = SensorModel(params, 9.82, seed=4, delay_s=3 / 15)
    assert late.delay_samples == 3 and plain.delay_samples == 0
    rng = np.random.default_rng(0)
    plain_out, late_out = [], []
    for k in range(20):
        eta, nu, nu_dot = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        plain_out.append(plain.sample(k / 15, eta, nu, nu_dot))
        late_out.append(late.sample(k / 15, eta, nu, nu_dot))
    assert late_out[:3] == [None, None, None]
    for k in range(3, 20):
        m, ref = late_out[k], plain_out[k - 3]
        assert m.t_s == ref.t_s == (k - 3) / 15  # stamped with the time it was taken
        np.testing.assert_array_equal(m.eta, ref.eta)
        np.testing.assert_array_equal(m.specific_force_body, ref.specific_force_body)
    with pytest.raises(ValueError, match=r"actuation\.measurement_delay_s = 0\.1: must be a"):
        SensorModel(params, 9.82, seed=4, delay_s=0.1)


# ------------------------------------------------------------------------------- plant
def _open_loop_paper_run() -> list[Any]:
    """PlantOutputs of the paper case (waves, current, tether, jet at 20 s) over 20 s under a
    fixed smooth command sequence, ideal zero-delay actuation."""
    sc = scenario()
    assert sc.actuation == ActuationParams()
    dt = sc.timing.sample_period_s
    outputs = []
    with Plant(sc) as plant:
        for k in range(round(20.0 / dt) + 2):
            t = k * dt
            cmd = np.array(
                [80 * math.sin(0.7 * t), 30 * math.cos(0.3 * t), -40.0, 2.0, -1.0, 5 * math.sin(t)]
            )
            outputs.append(plant.step(cmd, dt))
    return outputs


# The recording is bit-exact only on the CPU it was made on: the compiled kernels (numba, MoorDyn)
# round differently where the instruction set differs. On an AMD EPYC machine against the Intel
# Xeon of the recording: 8e-12 m and 3e-4 N of tether force after the first sample (MoorDyn's
# initial-condition solve), 62 N by 0.4 s (a tether snap amplifies it). So the bits are compared
# only on the recording's kind of CPU (detected: the first sample's position equal bit for bit);
# elsewhere the first sample is compared at the rounding level of its solvers.
def test_ideal_zero_delay_is_bit_identical_to_the_plant_before_actuation() -> None:
    ref = np.load(BEFORE_ACTUATION)
    outputs = _open_loop_paper_run()
    same_machine = bool(np.all(outputs[0].eta == ref["eta"][0]))
    for k, a in enumerate(outputs):
        assert a.t_s == ref["t_s"][k]
        if not same_machine:
            if k > 0:
                continue
            np.testing.assert_allclose(a.eta, ref["eta"][0], rtol=0, atol=1e-9)
            np.testing.assert_allclose(a.nu, ref["nu"][0], rtol=0, atol=1e-8)
            np.testing.assert_allclose(a.tether_force_ned, ref["tether_force_ned"][0], atol=1e-2)
            for key, value in a.disturbance.items():
                np.testing.assert_allclose(value, ref[f"dist_{key}"][0], atol=1e-2, err_msg=key)
            continue
        for name in ("eta", "nu", "nu_dot", "tau_thrust", "tether_force_ned"):
            np.testing.assert_array_equal(getattr(a, name), ref[name][k], err_msg=name)
        for key, value in a.disturbance.items():
            np.testing.assert_array_equal(value, ref[f"dist_{key}"][k], err_msg=key)
    assert outputs[-1].t_s >= 20.0
    assert outputs[-1].thruster_forces_n is None


def _record(path: Path) -> None:
    outputs = _open_loop_paper_run()
    rows: dict[str, Any] = {"t_s": np.array([o.t_s for o in outputs])}
    for name in ("eta", "nu", "nu_dot", "tau_thrust", "tether_force_ned"):
        rows[name] = np.array([getattr(o, name) for o in outputs])
    for key in outputs[0].disturbance:
        rows[f"dist_{key}"] = np.array([o.disturbance[key] for o in outputs])
    np.savez_compressed(path, **rows)


def test_thruster_plant_reports_achieved_and_commanded_wrench() -> None:
    sc = scenario(**ALL_OFF, actuation={"model": "thrusters"})
    assert sc.actuation.model == "thrusters"
    dt = sc.timing.sample_period_s
    cmd = np.array([100.0, 0, -50, 0, 0, 10])
    with Plant(sc) as p:
        out = p.step(cmd, dt)
        alloc = ThrustAllocator(DEFAULT_LAYOUT)
        np.testing.assert_array_equal(out.tau_commanded, cmd)
        np.testing.assert_allclose(out.tau_thrust, alloc.wrench(out.thruster_forces_n), atol=1e-12)
        expect = cmd * (1 - math.exp(-dt / 0.15))
        np.testing.assert_allclose(out.tau_thrust, expect, atol=1e-9)
        np.testing.assert_array_equal(p.tau_achieved, out.tau_thrust)
        out = p.step(cmd, 6.0)  # 40 time constants
        np.testing.assert_allclose(out.tau_thrust, cmd, atol=1e-9)
    # the lag slows the start: after one sample the vehicle has less surge speed than ideal
    with Plant(scenario(**ALL_OFF)) as ideal, Plant(sc) as lag:
        assert lag.step(cmd, dt).nu[0] < ideal.step(cmd, dt).nu[0]


def test_thrusters_with_zero_time_constant_match_ideal_within_limits() -> None:
    sc = scenario(**ALL_OFF)
    dt = sc.timing.sample_period_s
    rng = np.random.default_rng(9)
    inst = ActuationParams(model="thrusters", time_constant_s=0.0)
    with Plant(sc) as ideal, Plant(sc, inst) as thr:
        for _ in range(60):
            cmd = rng.normal(size=6) * np.array([60, 60, 100, 10, 10, 10])  # feasible
            a, b = ideal.step(cmd, dt), thr.step(cmd, dt)
        np.testing.assert_allclose(b.eta, a.eta, atol=1e-9)
        np.testing.assert_allclose(b.nu, a.nu, atol=1e-9)


# ------------------------------------------------------------------------------- parsing
def test_actuation_section_parses_and_validates() -> None:
    p = ActuationParams.from_dict(
        {
            "model": "thrusters",
            "time_constant_s": 0.2,
            "rate_limit_n_s": 0,
            "dead_band_n": 2.0,
            "saturation": "uniform",
            "layout": [{"position_m": [0.1, 0, 0], "direction": [2.0, 0, 0], "max_force_n": 50}],
            "command_delay_s": 2 / 60,
            "measurement_delay_s": 1 / 15,
        }
    )
    assert p.rate_limit_n_s is None and p.layout[0].direction == (1.0, 0.0, 0.0)
    assert p.command_delay_steps(H) == 2 and p.measurement_delay_samples(1 / 15) == 1
    assert ActuationParams.from_dict(None) == ActuationParams()
    timing = scenario().timing
    bad = [
        ({"modle": "ideal"}, r"actuation\.modle = 'ideal': unknown key"),
        ({"model": "perfect"}, r"actuation\.model = 'perfect': must be one of ideal, thrusters"),
        ({"time_constant_s": -0.1}, r"actuation\.time_constant_s = -0\.1: must be"),
        ({"rate_limit_n_s": -1}, r"actuation\.rate_limit_n_s = -1: must be"),
        ({"dead_band_n": "x"}, r"actuation\.dead_band_n = 'x': must be"),
        ({"saturation": "clip"}, r"actuation\.saturation = 'clip': must be one of"),
        ({"layout": []}, r"actuation\.layout = \[\]: must hold at least one thruster"),
        (
            {"layout": [{"position_m": [0, 0, 0], "direction": [1, 0, 0], "max_force_n": -1}]},
            r"actuation\.layout\[0\]\.max_force_n = -1: must be",
        ),
        (
            {"layout": [{"position_m": [0, 0, 0], "direction": [0, 0, 0]}]},
            r"actuation\.layout\[0\]\.direction = \[0\.0, 0\.0, 0\.0\]: must be a non-zero",
        ),
        ({"layout": [{"direction": [1, 0, 0]}]}, r"actuation\.layout\[0\]\.position_m = None"),
        (
            {"command_delay_s": 0.01},
            r"actuation\.command_delay_s = 0\.01: must be a non-negative multiple of "
            r"timing\.physics_step_s",
        ),
        (
            {"measurement_delay_s": 0.05},
            r"actuation\.measurement_delay_s = 0\.05: must be a non-negative multiple of "
            r"1/timing\.sample_rate_hz",
        ),
    ]
    for d, msg in bad:
        with pytest.raises(ValueError, match=msg):
            ActuationParams.from_dict(d, timing)
    with pytest.raises(ValueError, match=r"actuation\.command_delay_s = 0\.01"):
        scenario(actuation={"command_delay_s": 0.01})


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_actuation.py --record")
    _record(BEFORE_ACTUATION)
    print(f"wrote {BEFORE_ACTUATION}")
