"""Odometry plausibility gate (rov_control.input_gate): what passes, what is rejected and why."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference_input_gate import ReferenceOdometryGate
from rov_control.input_gate import GateResult, InputGateParams, OdometryGate, report_rejection

pytestmark = pytest.mark.unit

T = 1.0 / 15.0


def _stream(
    n: int, accel: float = 0.0, seed: int = 0
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """A vehicle surging at 0.1 m/s with a sinusoidal heave acceleration of amplitude ``accel``
    (m/s^2, 0.9 rad/s), noisy as the sensors (3 mm, 3 mm/s, 2 mrad)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = k * T
        w = accel / 0.9 * math.sin(0.9 * t)
        depth = 5.0 - accel / 0.81 * math.cos(0.9 * t)
        eta = np.array([-0.1 + 0.1 * t, 0.0, depth, 0.0, 0.05 * math.sin(t), 0.0])
        nu = np.array([0.1, 0.0, w, 0.0, 0.05 * math.cos(t), 0.0])
        eta = eta + rng.normal(0, [0.003, 0.003, 0.005, 0.002, 0.002, 0.005])
        nu = nu + rng.normal(0, [0.003] * 3 + [0.001] * 3)
        out.append((t, eta, nu))
    return out


def test_a_noisy_vehicle_in_heavy_seas_passes() -> None:
    """11 m/s^2 of heave acceleration (5 kN on 446 kg, the heaviest wave loads met): no false
    rejection in 3000 samples."""
    gate = OdometryGate(InputGateParams(), T)
    results = [gate.check(*s) for s in _stream(3000, accel=11.0)]
    assert all(r.accepted and r.reason == "ok" for r in results)
    assert gate.rejected_total == 0


def test_one_outlier_is_rejected_and_the_next_sample_accepted() -> None:
    gate = OdometryGate(InputGateParams(), T)
    stream = _stream(40)
    for s in stream[:20]:
        assert gate.check(*s).accepted
    t, eta, nu = stream[20]
    bad = eta.copy()
    bad[0] = 5.0  # a second publisher's sample 5 m through the structure
    r = gate.check(t, bad, nu)
    assert not r.accepted and r.reason == "position_jump"
    assert r.size == pytest.approx(5.0 - eta[0], abs=0.02)
    # The next sample is judged against the last accepted one, two intervals later.
    assert gate.check(*stream[21]).accepted
    assert gate.rejected_total == 1


@pytest.mark.parametrize(
    ("index", "value", "reason"),
    [(6, 2.0, "velocity_jump"), (4, 0.8, "attitude_jump")],
)
def test_velocity_and_attitude_jumps(index: int, value: float, reason: str) -> None:
    gate = OdometryGate(InputGateParams(), T)
    stream = _stream(12)
    for s in stream[:10]:
        gate.check(*s)
    t, eta, nu = stream[10]
    eta, nu = eta.copy(), nu.copy()
    if index >= 6:
        nu[index - 6] += value
    else:
        eta[index] += value
    r = gate.check(t, eta, nu)
    assert not r.accepted and r.reason == reason


def test_stamps_that_do_not_advance() -> None:
    gate = OdometryGate(InputGateParams(), T)
    stream = _stream(5)
    for s in stream[:3]:
        gate.check(*s)
    assert gate.check(*stream[2]).reason == "duplicate"
    t, eta, nu = stream[1]
    r = gate.check(t, eta, nu)
    assert not r.accepted and r.reason == "not_increasing" and r.size == pytest.approx(T)


def test_a_real_jump_is_reacquired_after_the_limit() -> None:
    """A position fix that moves the vehicle by 5 m for good: rejected 15 times, then taken (the
    gate widens with the gap: 1.7 m after 16 samples, still short of 5 m)."""
    p = InputGateParams(max_consecutive_rejections=15)
    gate = OdometryGate(p, T)
    stream = _stream(60)
    for s in stream[:10]:
        gate.check(*s)
    verdicts = []
    for t, eta, nu in stream[10:40]:
        moved = eta.copy()
        moved[0] += 5.0
        verdicts.append(gate.check(t, moved, nu))
    assert [v.accepted for v in verdicts[:15]] == [False] * 15
    assert verdicts[15].accepted and verdicts[15].reason == "reacquired"
    assert all(v.accepted and v.reason == "ok" for v in verdicts[16:])


def test_disabled_gate_accepts_everything() -> None:
    gate = OdometryGate(InputGateParams(enabled=False), T)
    stream = _stream(3)
    gate.check(*stream[0])
    t, eta, nu = stream[1]
    bad = eta.copy()
    bad[0] = 50.0
    assert gate.check(t, bad, nu).accepted


def test_the_stages_do_not_believe_an_outlier() -> None:
    """One odometry sample 5 m through the structure, as a second publisher sent it: the
    observer holds its estimate, the nominal controller gives the last accepted sample's command,
    the filter retreats 200 N along body -x for that sample, gamma and the filter's error level
    do not move; the next sample is filtered as before."""
    from rov_control.control_chain import FilterStage, NominalStage, ObserverStage
    from rov_control.controller_params import ControlParams

    params = ControlParams.from_dict(
        {"cbf": {"formulation": "sampled"}, "sampled_cbf": {"actuator_time_constant_s": 0.15}}
    )
    obs, nom, flt = ObserverStage(params, T), NominalStage(params, T), FilterStage(params, T)
    ref = (np.array([-0.1, 0, 5, 0, 0, 0]), np.zeros(6), np.zeros(6))
    f_imu, w_imu = np.array([0.0, 0.0, -9.82]), np.zeros(3)
    u_prev = 0.0
    outs = []
    for k, (t, eta, nu) in enumerate(_stream(40, seed=3)):
        eta = eta.copy()
        eta[:3] = [-0.11, 0.0, 5.0]  # holding station
        nu = np.zeros(6)
        if k == 30:
            eta[0] = 5.0
        if k == 30:
            gamma_before = flt.filter.gamma
            level_before = flt.filter._err_ms.copy()
        tau_hat = obs.update(t, eta, nu, f_imu, w_imu, u_prev, u_prev)
        tau_nom = nom.compute(eta, nu, *ref, tau_hat, t)
        out = flt.step(t, eta, nu, tau_nom, tau_hat)
        if k == 30:
            gamma_after = flt.filter.gamma
            level_after = flt.filter._err_ms.copy()
        u_prev = float(out.tau_applied[0])
        outs.append((tau_hat, tau_nom.copy(), out))
    bad = outs[30]
    assert not bad[2].gate.accepted and bad[2].gate.reason == "position_jump"
    assert bad[2].fallback == "retreat" and bad[2].tau_applied[0] == -200.0
    assert bad[0] == pytest.approx(outs[29][0], abs=1e-9 + 0.2 * abs(outs[29][0]))
    np.testing.assert_array_equal(bad[1], outs[29][1])  # the last accepted sample's command
    assert gamma_after == gamma_before
    np.testing.assert_array_equal(level_after, level_before)
    assert outs[31][2].gate.accepted and outs[31][2].fallback is None


def test_float_form_equals_the_array_form() -> None:
    """check() on floats against check_reference() (tests/reference_input_gate.py), the array
    form, over a long noisy sequence with outliers of every kind: the same verdict, size and
    accepted reference at every step."""
    rng = np.random.default_rng(12)
    fast = OdometryGate(InputGateParams(), T)
    ref = ReferenceOdometryGate(InputGateParams(), T)
    eta, nu = np.array([-0.1, 0.0, 10.0, 0.0, 0.0, 0.0]), np.zeros(6)
    t = 0.0
    reasons = set()
    for k in range(6000):
        t += T if rng.uniform() > 0.02 else (0.0 if rng.uniform() < 0.5 else -T)
        nu = nu + rng.normal(0.0, 0.05, 6)
        eta = eta + np.concatenate([nu[:3] * T, nu[3:] * T]) + rng.normal(0.0, 0.003, 6)
        eta[3:] = (eta[3:] + np.pi) % (2 * np.pi) - np.pi
        e, v = eta.copy(), nu.copy()
        kind = k % 97
        if kind == 10:
            e[rng.integers(3)] += rng.choice([-5.0, 5.0])
        elif kind == 20:
            v[rng.integers(3)] += 3.0
        elif kind == 30:
            e[3 + rng.integers(3)] += 1.5
        elif kind == 40:
            e[rng.integers(6)] = np.nan
        elif kind == 50:
            e[4] = np.pi / 2  # the attitude gate's singular pitch
        a, b = fast.check(t, e, v), ref.check_reference(t, e, v)
        assert a == b, (k, a, b)
        reasons.add(a.reason)
        la, lb = fast.last_accepted, ref.last_accepted
        assert (la is None) == (lb is None)
        if la is not None:
            assert la[0] == lb[0]
            np.testing.assert_array_equal(la[1], lb[1])
            np.testing.assert_array_equal(la[2], lb[2])
        assert (fast.rejections_in_a_row, fast.rejected_total) == (
            ref.rejections_in_a_row,
            ref.rejected_total,
        )
    assert {"ok", "position_jump", "velocity_jump", "attitude_jump", "non_finite"} <= reasons


def test_a_rejection_is_logged_once_with_its_size_and_counted() -> None:
    lines: list[tuple[str, float]] = []
    rejects: list[tuple[str, str]] = []

    class Logger:
        def warning(self, text: str, throttle_duration_sec: float) -> None:
            lines.append((text, throttle_duration_sec))

    class Health:
        def reject(self, topic: str, why: str) -> None:
            rejects.append((topic, why))

    report_rejection(Logger(), Health(), 7, GateResult(True, "ok", 0.0), "held")
    assert lines == [] and rejects == []
    report_rejection(Logger(), Health(), 7, GateResult(False, "position_jump", 5.1), "held")
    assert lines == [("odometry sample 7 ns rejected: position_jump (5.1); held", 1.0)]
    assert rejects == [("odometry", "implausible position_jump")]
