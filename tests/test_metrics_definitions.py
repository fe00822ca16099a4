"""docs/metrics.md metrics on hand-built series with closed-form answers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from rov_bringup.metrics import compute_metrics, write_summary

D2, D1 = -0.15, -0.08
MID, HALF = 0.5 * (D1 + D2), 0.5 * (D1 - D2)


def _series(t: np.ndarray, x1: np.ndarray, x1_ref: np.ndarray | None = None, **extra) -> dict:
    k = t.size
    eta = np.zeros((k, 6))
    eta[:, 0] = x1
    s = {"t_s": t, "eta_true": eta}
    if x1_ref is not None:
        ref = np.zeros((k, 6))
        ref[:, 0] = x1_ref
        s["eta_ref"] = ref
    s.update(extra)
    return s


def _wrench(col0: np.ndarray) -> np.ndarray:
    w = np.zeros((col0.size, 6))
    w[:, 0] = col0
    return w


def test_sine_through_band_fractions_violation_and_error() -> None:
    # x1 = mid + A sin(w t) with A = 2 * half-width: inside while |sin| <= 1/2, i.e. a time
    # fraction (2/pi) asin(1/2) = 1/3; violation A - half; RMS error A/sqrt(2); max error A.
    amp = 2.0 * HALF
    t = np.arange(0.0, 10.0, 1e-4)
    x1 = MID + amp * np.sin(2.0 * math.pi * 1.0 * t)
    m = compute_metrics(_series(t, x1, np.full(t.size, MID)), D2, D1)
    assert m["t_enter_s"] == 0.0
    assert m["entered_band"] is True
    assert m["time_in_band_after_entry"] == pytest.approx(1.0 / 3.0, abs=1e-3)
    assert m["max_violation_m"] == pytest.approx(amp - HALF, rel=1e-6)
    assert m["rms_error_m"] == pytest.approx(amp / math.sqrt(2.0), rel=1e-6)
    assert m["max_error_m"] == pytest.approx(amp, rel=1e-6)


def test_entry_from_outside_exponential_approach() -> None:
    # x1 = -0.1 - 0.1 e^{-t}: enters at x1 = -0.15, t = ln 2, and stays inside afterwards.
    dt = 1e-3
    t = np.arange(0.0, 5.0, dt)
    x1 = -0.1 - 0.1 * np.exp(-t)
    m = compute_metrics(_series(t, x1, np.full(t.size, -0.1)), D2, D1)
    assert math.log(2.0) <= m["t_enter_s"] < math.log(2.0) + dt
    assert m["time_in_band_after_entry"] == 1.0
    assert m["max_violation_m"] == 0.0
    t0, t1 = m["t_enter_s"], t[-1]
    mean_sq = 0.01 * (math.exp(-2 * t0) - math.exp(-2 * t1)) / (2.0 * (t1 - t0))
    assert m["rms_error_m"] == pytest.approx(math.sqrt(mean_sq), rel=2e-3)
    assert m["max_error_m"] == pytest.approx(0.1 * math.exp(-t0), rel=1e-9)


def test_excursion_after_entry() -> None:
    # Inside, then one excursion to -0.17 (0.02 m beyond delta_2) on 10 of 100 samples.
    t = np.arange(100) * 0.1
    x1 = np.full(100, -0.1)
    x1[40:50] = -0.17
    m = compute_metrics(_series(t, x1, np.full(100, -0.1)), D2, D1)
    assert m["time_in_band_after_entry"] == pytest.approx(0.9)
    assert m["max_violation_m"] == pytest.approx(0.02)
    assert m["rms_error_m"] == pytest.approx(math.sqrt(0.1 * 0.07**2))
    assert m["max_error_m"] == pytest.approx(0.07)


def test_never_enters_band_is_none() -> None:
    t = np.arange(50) / 15.0
    m = compute_metrics(_series(t, np.full(50, -0.2), np.full(50, -0.1)), D2, D1)
    assert m["entered_band"] is False
    for key in ("t_enter_s", "time_in_band_after_entry", "max_violation_m", "rms_error_m"):
        assert m[key] is None
    json.dumps(m, allow_nan=False)


def test_ramp_chatter_and_zoh_effort() -> None:
    c, dt, k = 3.0, 0.01, 1001
    t = np.arange(k) * dt
    u = c * t
    m = compute_metrics(_series(t, np.full(k, -0.1), tau_applied=_wrench(u)), D2, D1)
    # Total variation of a monotone ramp is c T, so chatter = c.
    assert m["chatter_N_per_s"] == pytest.approx(c, rel=1e-12)
    # Zero-order hold: sum_{j=0}^{K-2} (c j dt)^2 dt = c^2 dt^3 (K-2)(K-1)(2K-3)/6.
    exact = c**2 * dt**3 * (k - 2) * (k - 1) * (2 * k - 3) / 6.0
    assert m["effort_N2s"] == pytest.approx(exact, rel=1e-12)
    # ... and it converges to the continuous c^2 T^3 / 3 at first order in dt.
    big_t = t[-1]
    assert abs(m["effort_N2s"] / (c**2 * big_t**3 / 3.0) - 1.0) < 2.0 * dt / big_t


def test_sine_chatter_is_four_amplitude_frequency() -> None:
    amp, f, dt = 40.0, 0.5, 0.05  # peaks at t = 0.5 + k, on the sample grid
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    u = amp * np.sin(2 * math.pi * f * t)
    m = compute_metrics(_series(t, np.full(t.size, -0.1), u_safe=u), D2, D1)
    assert m["chatter_N_per_s"] == pytest.approx(4.0 * amp * f, rel=1e-9)
    # Effort of a sine over whole periods: A^2 T / 2 (the ZOH sum is exact here by symmetry).
    assert m["effort_N2s"] == pytest.approx(amp**2 * 10.0 / 2.0, rel=1e-9)


def test_filter_active_fraction_threshold() -> None:
    k = 200
    t = np.arange(k) / 15.0
    u_nom = np.linspace(-50, 50, k)
    u_safe = u_nom.copy()
    u_safe[10:60] += 5.0  # 50 active steps
    u_safe[100:120] += 1e-7  # below the 1e-6 N threshold: round-off, not activity
    m = compute_metrics(_series(t, np.full(k, -0.1), u_nom=u_nom, u_safe=u_safe), D2, D1)
    assert m["filter_active_fraction"] == pytest.approx(50 / 200)
    # The same from the wrench arrays when the diagnostic keys are absent.
    m2 = compute_metrics(
        _series(t, np.full(k, -0.1), tau_nominal=_wrench(u_nom), tau_applied=_wrench(u_safe)),
        D2,
        D1,
    )
    assert m2["filter_active_fraction"] == pytest.approx(0.25)


def test_gamma_statistics() -> None:
    t = np.arange(100) * 0.1
    gamma = 1.0 + np.sin(t) - 0.01 * t
    m = compute_metrics(_series(t, np.full(100, -0.1), gamma=gamma), D2, D1)
    assert m["gamma_min"] == pytest.approx(gamma.min())
    assert m["gamma_max"] == pytest.approx(gamma.max())
    assert m["gamma_final"] == pytest.approx(gamma[-1])
    m0 = compute_metrics(_series(t, np.full(100, -0.1)), D2, D1)
    assert m0["gamma_min"] is None and m0["filter_active_fraction"] is None


def _observer_series(a: float, step: float, t0: float, dt: float, t_end: float) -> dict:
    t = np.arange(0.0, t_end, dt)
    on = t >= t0 - 1e-12
    tau_true = np.where(on, step, 0.0)
    tau_hat = np.where(on, step * (1.0 - np.exp(-a * (t - t0))), 0.0)
    return _series(t, np.full(t.size, -0.1), tau_hat_surge_n=tau_hat, dist_total=_wrench(tau_true))


def test_observer_settling_of_exponential_is_ln20_over_a() -> None:
    a, step, dt, t0 = 10.0, -150.0, 1.0 / 15.0, 20 / 15.0
    s = _observer_series(a, step, t0, dt, 10.0)
    m = compute_metrics(s, D2, D1, observer_step_time_s=t0, observer_step_n=step)
    ts = m["observer"]["settling_s"]
    assert math.log(20.0) / a <= ts < math.log(20.0) / a + dt
    assert m["observer_settling_s"] == ts
    # Estimated step from the data gives the same answer for a clean step.
    m2 = compute_metrics(s, D2, D1, observer_step_time_s=t0)
    assert m2["observer"]["step_N"] == pytest.approx(step)
    assert m2["observer"]["settling_s"] == ts
    # RMSE: error is step e^{-a j dt} for j = 0..M-1 after the step; a geometric series.
    k = s["t_s"].size
    n_after = int(np.count_nonzero(s["t_s"] >= t0 - 1e-12))
    r = math.exp(-2 * a * dt)
    rmse = abs(step) * math.sqrt((1 - r**n_after) / (1 - r) / k)
    assert m["observer"]["rmse_N"] == pytest.approx(rmse, rel=1e-9)


def test_observer_settling_window_and_never_settled() -> None:
    a, step, dt, t0 = 5.0, 100.0, 0.01, 1.0
    s = _observer_series(a, step, t0, dt, 10.0)
    s["tau_hat_surge_n"][700] += 50.0  # a late glitch at t = 7 s
    m = compute_metrics(s, D2, D1, observer_step_time_s=t0, observer_step_n=step)
    assert m["observer"]["settling_s"] == pytest.approx(7.01 - t0, abs=1e-9)
    m = compute_metrics(
        s, D2, D1, observer_step_time_s=t0, observer_step_n=step, settling_window_s=3.0
    )
    assert math.log(20.0) / a <= m["observer"]["settling_s"] < math.log(20.0) / a + dt
    s["tau_hat_surge_n"][-1] += 50.0  # outside at the very end: never settled
    m = compute_metrics(s, D2, D1, observer_step_time_s=t0, observer_step_n=step)
    assert m["observer"]["settling_s"] is None


def test_nan_samples_are_counted_not_averaged() -> None:
    t = np.arange(100) * 0.1
    x1 = np.full(100, -0.1)
    x1[:10] = -0.2  # outside, first 10 samples
    x1[50:52] = np.nan
    x1[80:90] = -0.17  # 10 samples outside after entry
    m = compute_metrics(_series(t, x1, np.full(100, -0.1)), D2, D1)
    assert m["nan_counts"]["x1"] == 2
    assert m["nan_samples_total"] == 2
    assert m["t_enter_s"] == pytest.approx(1.0)
    # 90 samples after entry, 2 NaN: 78 of the 88 finite ones are inside.
    assert m["time_in_band_after_entry"] == pytest.approx(78 / 88)
    assert math.isfinite(m["rms_error_m"])
    json.dumps(m, allow_nan=False)


def test_health_and_input_validation() -> None:
    t = np.arange(151) / 15.0
    m = compute_metrics(_series(t, np.full(151, -0.1)), D2, D1, wall_time_s=5.0, missed_deadlines=3)
    assert m["realtime_factor"] == pytest.approx(10.0 / 5.0)
    assert m["missed_deadlines"] == 3 and isinstance(m["missed_deadlines"], int)
    with pytest.raises(ValueError, match="empty"):
        compute_metrics({"t_s": np.array([]), "eta_true": np.zeros((0, 6))}, D2, D1)
    with pytest.raises(ValueError, match="delta_2_m < delta_1_m"):
        compute_metrics(_series(t, np.full(151, -0.1)), D1, D2)
    with pytest.raises(ValueError, match="increasing"):
        compute_metrics(_series(t[::-1].copy(), np.full(151, -0.1)), D2, D1)
    with pytest.raises(ValueError, match="samples"):
        compute_metrics(_series(t, np.full(151, -0.1), gamma=np.ones(3)), D2, D1)


def test_write_summary_round_trip(tmp_path) -> None:
    t = np.arange(30) / 15.0
    m = compute_metrics(_series(t, np.full(30, -0.1), np.full(30, -0.1), gamma=np.ones(30)), D2, D1)
    m["some_nan"] = float("nan")
    path = tmp_path / "summary.json"
    written = write_summary(path, m, {"scenario": "paper", "seed": np.int64(2024)})
    loaded = json.loads(path.read_text())
    assert loaded == written
    assert loaded["seed"] == 2024 and loaded["scenario"] == "paper"
    assert loaded["some_nan"] is None
    assert loaded["rms_error_m"] == 0.0 and loaded["gamma_final"] == 1.0
    with pytest.raises(ValueError, match="collides"):
        write_summary(path, m, {"rms_error_m": 1.0})
