"""The physical oracle (rov_bringup.oracle): the recovered disturbance reproduces the recorded
motion, and the LP's verdict on cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from rov_bringup.oracle import AxisModel, recorded_force, solve_axis
from rov_control.surge_prediction import segment_map

pytestmark = pytest.mark.unit

T = 1.0 / 15.0
M, C = 257.36, 31.17


def _simulate(model: AxisModel, w: np.ndarray, cmd: np.ndarray, x0: np.ndarray) -> np.ndarray:
    phi, g_u, g_w = segment_map(model.mass_kg, model.drag_n_s_m, model.lag_s, T)
    x = np.zeros((w.size, 3))
    x[0] = x0
    for k in range(w.size - 1):
        x[k + 1] = phi @ x[k] + g_u * cmd[k] + g_w * w[k]
    return x


@pytest.mark.parametrize("lag", [0.0, 0.15, 0.3])
def test_recorded_force_reproduces_the_motion(lag: float) -> None:
    rng = np.random.default_rng(2)
    n = 300
    model = AxisModel(M, C, 500.0, lag)
    w = 80 * np.sin(0.9 * np.arange(n) * T) + rng.normal(0, 20, n)
    cmd = rng.uniform(-400, 400, n)
    x = _simulate(model, w, cmd, np.array([-0.1, 0.0, 0.0]))
    w_hat = recorded_force(model, np.arange(n) * T, x[:, 0], x[:, 1], cmd, x[:, 2])
    np.testing.assert_allclose(w_hat[:-1], w[:-1], atol=1e-6)
    w_rebuilt = recorded_force(model, np.arange(n) * T, x[:, 0], x[:, 1], cmd)  # lag rebuilt
    np.testing.assert_allclose(w_rebuilt[:-1], w[:-1], atol=1e-6)


def _judge(limit: float, push: float, lag: float = 0.15) -> float:
    """A constant push from rest, the thrust already balancing what the limit allows of it."""
    t = np.arange(round(60 / T)) * T
    model = AxisModel(M, C, limit, lag)
    f0 = -float(np.clip(push, -limit, limit))
    res = solve_axis(model, t, (-0.115, 0.0, f0), np.full(t.size, push), -0.15, -0.08,
                     judge_from_s=1.0, window_s=30.0, overlap_s=10.0)  # fmt: skip
    assert res.status == "optimal"
    return res.excursion_m


def test_a_push_within_the_thrust_limit_is_held() -> None:
    """The jet's 150 N against 500 N: the band is held exactly (a constant is cancelled)."""
    assert _judge(500.0, -150.0) <= 1e-6
    assert _judge(500.0, 450.0) <= 1e-6


def test_a_push_beyond_the_thrust_limit_is_not() -> None:
    """150 N against 100 N for a minute: the excess drives the vehicle out (drag-limited speed
    (150 - 100) / 31.17 = 1.6 m/s), far beyond the band."""
    assert _judge(100.0, -150.0) > 1.0
    assert _judge(100.0, 150.0) > 1.0


def test_a_wave_force_held_only_with_enough_thrust() -> None:
    """300 N at 0.9 rad/s: held with 500 N; with 150 N the half-cycles' excess of ~150 N over
    ~1.7 s moves the vehicle further than the 70 mm band."""
    t = np.arange(round(40 / T)) * T
    w = 300.0 * np.sin(0.9 * t)
    for limit, held in ((500.0, True), (150.0, False)):
        res = solve_axis(AxisModel(M, C, limit, 0.15), t, (-0.115, 0.0, 0.0), w, -0.15, -0.08,
                         judge_from_s=1.0, window_s=30.0, overlap_s=10.0)  # fmt: skip
        assert res.feasible is held, (limit, res)
