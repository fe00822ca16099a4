"""Disturbance observer (eq. 7, exact ZOH) and the IMU surge acceleration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rov_control.observer import (
    STATUS_INVALID_INPUT,
    STATUS_NON_INCREASING_TIME,
    STATUS_OK,
    STATUS_WARMING_UP,
    DisturbanceObserver,
    ObserverParams,
    ThrustModel,
    surge_acceleration_from_imu,
)
from rov_control.surge_model import SurgeModelParams, drag_force, dynamics
from rov_msgs_py.kinematics import rotation_body_to_ned

DT = 1.0 / 15.0


def test_imu_acceleration_inverts_the_accelerometer_model() -> None:
    rng = np.random.default_rng(5)
    g = 9.82
    for _ in range(100):
        phi, theta, psi = rng.uniform(-0.5, 0.5, 3)
        v, omega, v_dot = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        # Accelerometer reading (docs/CONTRACTS.md sensors): nu_dot + omega x v - R^T g_ned.
        f = v_dot + np.cross(omega, v) - rotation_body_to_ned(phi, theta, psi).T @ [0, 0, g]
        u_dot = surge_acceleration_from_imu(f, omega, v, phi, theta, g)
        assert u_dot == pytest.approx(v_dot[0], abs=1e-12)


def test_zoh_update_matches_closed_form() -> None:
    obs = DisturbanceObserver(ObserverParams(a_per_s=8.0, b_per_s=6.0), DT)
    m = 257.36
    u, u_dot, u_in = 0.3, -0.2, 40.0
    y = m * u_dot + (31.17 + 189.5 * 0.3) * 0.3 - u_in
    ts = [0.0, 0.05, 0.2, 0.21]
    expected = 0.0
    for k, t in enumerate(ts):
        dt = DT if k == 0 else t - ts[k - 1]
        expected = math.exp(-8.0 * dt) * expected + 6.0 / 8.0 * (1 - math.exp(-8.0 * dt)) * y
        assert obs.update(t, u, u_dot, u_in) == pytest.approx(expected, rel=1e-12)
        assert obs.status == STATUS_OK
    # Constant y: tau_hat -> (b/a) y exactly.
    for k in range(200):
        tau = obs.update(0.21 + (k + 1) * DT, u, u_dot, u_in)
    assert tau == pytest.approx(6.0 / 8.0 * y, rel=1e-12)


def _simulate_step(source: str, step_n: float = 150.0, t_step: float = 1.0, rate: float = 15.0):
    """Design model with a controller-free constant command and a disturbance step at t_step."""
    model = SurgeModelParams()
    # The synthetic IMU below reads the acceleration at the sample instant.
    params = ObserverParams(acceleration_source=source, model=model, accelerometer="instantaneous")
    obs = DisturbanceObserver(params, 1 / rate)
    x = np.array([0.0, 0.0])
    u_cmd, sub = 20.0, 40
    dt = 1.0 / rate
    h = dt / sub
    out = []
    for k in range(round(4.0 * rate)):
        t = k * dt
        tau_dis = step_n if t >= t_step else 0.0
        x_dot = dynamics(model, x, u_cmd, tau_dis)  # exact acceleration at the sample
        tau_hat = obs.update(t, x[1], x_dot[1], u_cmd)
        out.append((t, tau_hat, tau_dis))
        for j in range(sub):
            tj = t + j * h
            d_j = step_n if tj >= t_step else 0.0
            k1 = dynamics(model, x, u_cmd, d_j)
            k2 = dynamics(model, x + 0.5 * h * k1, u_cmd, d_j)
            k3 = dynamics(model, x + 0.5 * h * k2, u_cmd, d_j)
            k4 = dynamics(model, x + h * k3, u_cmd, d_j)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(out)


def _settling(out: np.ndarray, t_step: float, step_n: float) -> float:
    err = np.abs(out[:, 1] - out[:, 2])
    after = out[:, 0] >= t_step
    outside = np.nonzero(after & (err > 0.05 * step_n))[0]
    return out[outside[-1] + 1, 0] - t_step if outside.size else 0.0


def test_step_150n_settles_within_half_a_second_imu() -> None:
    out = _simulate_step("imu")
    settling = _settling(out, 1.0, 150.0)
    # First-order lag with a = 10 1/s: 5 % after ln(20)/10 = 0.30 s, quantised to 15 Hz samples.
    assert settling <= 0.5
    assert settling == pytest.approx(0.333, abs=0.07)
    assert out[-1, 1] == pytest.approx(150.0, abs=1e-6)


def test_step_settles_with_differentiated_velocity() -> None:
    out = _simulate_step("differentiated_velocity")
    assert _settling(out, 1.0, 150.0) <= 0.5
    # The backward difference of a smooth velocity converges to the same steady state.
    assert out[-1, 1] == pytest.approx(150.0, abs=0.5)


def test_nominal_input_option_and_warm_up() -> None:
    obs = DisturbanceObserver(ObserverParams(input="nominal"), DT)
    with pytest.raises(ValueError, match="tau_nominal_prev_n"):
        obs.update(0.0, 0.0, 0.0, 10.0)
    tau = obs.update(0.0, 0.0, 0.0, 10.0, tau_nominal_prev_n=30.0)
    assert tau == pytest.approx((1 - math.exp(-10 * DT)) * -30.0)
    obs = DisturbanceObserver(ObserverParams(acceleration_source="differentiated_velocity"), DT)
    assert obs.update(0.0, 0.1, None, 0.0) == 0.0 and obs.status == STATUS_WARMING_UP
    tau = obs.update(0.1, 0.2, None, 0.0)
    y = 257.36 * 1.0 + float(drag_force(SurgeModelParams(), 0.2))
    assert tau == pytest.approx((1 - math.exp(-1.0)) * y, rel=1e-12)


def test_bad_inputs_hold_the_estimate() -> None:
    obs = DisturbanceObserver(ObserverParams(), DT)
    tau0 = obs.update(0.0, 0.1, 0.0, 5.0)
    assert obs.update(DT, math.nan, 0.0, 5.0) == tau0 and obs.status == STATUS_INVALID_INPUT
    assert obs.update(DT, 0.1, math.inf, 5.0) == tau0 and obs.status == STATUS_INVALID_INPUT
    assert obs.update(0.0, 0.1, 0.0, 5.0) == tau0 and obs.status == STATUS_NON_INCREASING_TIME


def _lagged_delayed_thrust(
    commands: np.ndarray, ta: float, delay_s: float, t_query: np.ndarray
) -> np.ndarray:
    """Independent reference: fine-grid exact solution of T_a F' = u(t - D) - F, command j
    held over [j T, (j + 1) T) before the delay (F = u(t - D) for T_a = 0)."""
    sub = 240  # fine grid: D and the samples fall on it for the delays tested
    h = DT / sub
    n_fine = round(float(t_query[-1]) / h) + 1
    f = np.zeros(n_fine)
    u_at = np.zeros(n_fine)
    for i in range(n_fine):
        t = (i - 0.5) * h - delay_s  # mid-point of (t_{i-1}, t_i]
        j = math.floor(t / DT)
        u_at[i] = commands[j] if 0 <= j < len(commands) else 0.0
    for i in range(1, n_fine):
        u = u_at[i]  # the command acting over (t_{i-1}, t_i]
        f[i] = u if ta == 0.0 else math.exp(-h / ta) * f[i - 1] + (1 - math.exp(-h / ta)) * u
    return f[np.rint(t_query / h).astype(int)]


@pytest.mark.parametrize(
    ("ta", "delay_samples"), [(0.0, 0.0), (0.15, 0.0), (0.15, 1.0), (0.3, 1.25), (0.0, 2.0)]
)
def test_thrust_model_matches_the_lagged_delayed_command(ta: float, delay_samples: float) -> None:
    rng = np.random.default_rng(11)
    commands = rng.uniform(-500, 500, 60)
    model = ThrustModel(ta, delay_samples * DT, DT)
    # advance() at sample k gets the command stamped t_{k-1} (0 before the first) -> F(t_k).
    got = np.array([model.advance(commands[k - 1] if k > 0 else 0.0) for k in range(60)])
    ref = _lagged_delayed_thrust(commands, ta, delay_samples * DT, np.arange(60) * DT)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    if ta == 0.0 and delay_samples == 0.0:  # the applied input, exactly
        np.testing.assert_array_equal(got[1:], commands[:59])


def test_modelled_thrust_input_removes_the_lag_error() -> None:
    """Lag 0.15 s + 1 sample latency, noise-free design model, constant 80 N disturbance: with
    input modelled_thrust the estimate converges to it; with the applied command it absorbs
    F - u (tens of newtons at this command amplitude)."""
    ta, delay = 0.15, DT
    rng = np.random.default_rng(3)
    commands = rng.uniform(-300, 300, 150)
    t = np.arange(150) * DT
    thrust = _lagged_delayed_thrust(commands, ta, delay, t)
    model = SurgeModelParams()
    errors = {}
    for inp in ("modelled_thrust", "applied"):
        obs = DisturbanceObserver(
            ObserverParams(input=inp, actuator_time_constant_s=ta, actuation_delay_s=delay,
                           accelerometer="instantaneous"), DT,
        )  # fmt: skip
        err = []
        for k in range(150):
            u = 0.05  # velocity held: the acceleration is what the force balance says
            u_dot = (thrust[k] + 80.0 - float(drag_force(model, u))) / model.mass_kg
            tau = obs.update(t[k], u, u_dot, commands[k - 1] if k > 0 else 0.0)
            err.append(tau - 80.0)
        errors[inp] = np.abs(np.array(err[60:])).max()  # after 4 s = 40 / a
    assert errors["modelled_thrust"] < 1e-9
    assert errors["applied"] > 50.0


@pytest.mark.parametrize(
    ("d", "key"),
    [
        ({"a_per_s": 0.0}, "a_per_s"),
        ({"b_per_s": -1.0}, "b_per_s"),
        ({"input": "commanded"}, "input"),
        ({"acceleration_source": "gps"}, "acceleration_source"),
        ({"a_per_s": math.nan}, "a_per_s"),
        ({"actuator_time_constant_s": -0.1}, "actuator_time_constant_s"),
        ({"actuation_delay_s": -0.1}, "actuation_delay_s"),
        ({"gain": 1.0}, "unknown key"),
    ],
)
def test_validation(d: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key):
        ObserverParams.from_dict(d)


def test_interval_mean_accelerometer_is_balanced_by_the_mean_thrust() -> None:
    """An IMU that reports the mean over its sample interval: eq. (7) balances it with the mean
    modelled thrust over the interval (exact integral of the lag) and the trapezoid of the drag,
    so a constant disturbance is again estimated exactly; taking the thrust at the instant
    instead leaves an error of the lag's change over half a sample."""
    ta, delay = 0.15, DT
    rng = np.random.default_rng(4)
    commands = rng.uniform(-300, 300, 150)
    sub = 240
    t_fine = np.arange(150 * sub + 1) * (DT / sub)
    thrust_fine = _lagged_delayed_thrust(commands, ta, delay, t_fine)
    model = SurgeModelParams()
    u = 0.05
    errors = {}
    for mode in ("interval_mean", "instantaneous"):
        obs = DisturbanceObserver(
            ObserverParams(input="modelled_thrust", actuator_time_constant_s=ta,
                           actuation_delay_s=delay, accelerometer=mode), DT,
        )  # fmt: skip
        err = []
        for k in range(1, 150):
            seg = thrust_fine[(k - 1) * sub : k * sub + 1]
            f_mean = float(np.trapezoid(seg, dx=DT / sub) / DT)
            u_dot = (f_mean + 80.0 - float(drag_force(model, u))) / model.mass_kg
            tau = obs.update(k * DT, u, u_dot, commands[k - 1])
            err.append(tau - 80.0)
        errors[mode] = np.abs(np.array(err[60:])).max()
    assert errors["interval_mean"] < 1e-3  # the trapezoid of the fine-grid reference
    assert errors["instantaneous"] > 5.0
