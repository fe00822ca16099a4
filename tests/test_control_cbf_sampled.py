"""Sampled-data adaptive CBF (rov_control.cbf_sampled): oracle, invariance under ZOH + lag +
delay on a surge-only simulation, agreement with the paper's filter, bad-input policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rov_control.cbf_filter import CbfParams, CbfSafetyFilter, closed_form_safe_input
from rov_control.cbf_sampled import (
    SampledCbfParams,
    SampledCbfSafetyFilter,
    safe_set_levels,
    sampled_safe_input,
    zoh_matrices,
)
from rov_control.surge_model import SurgeModelParams, drag_force

T = 1.0 / 15.0
MODEL = SurgeModelParams()  # 257.36 kg, drag (189.5 |u| + 31.17) u
BAND = (-0.15, -0.08)


def _params(ta: float, dm: int, dc: int, **kw: float) -> SampledCbfParams:
    return SampledCbfParams(
        actuator_time_constant_s=ta, measurement_delay_s=dm * T, command_delay_s=dc * T, **kw
    )


def test_validation_messages() -> None:
    with pytest.raises(
        ValueError,
        match=r"^control\.sampled_cbf\.lambda_1 = 0\.0: must be a finite number > 0 and <= 1$",
    ):
        SampledCbfParams(lambda_1=0.0)
    with pytest.raises(
        ValueError,
        match=r"^control\.sampled_cbf\.measurement_delay_s = -1: must be a finite number >= 0$",
    ):
        SampledCbfParams(measurement_delay_s=-1)
    with pytest.raises(ValueError, match=r"^control\.sampled_cbf\.delta_2_m = "):
        SampledCbfParams(delta_2_m=-0.05)
    with pytest.raises(ValueError, match=r"^control\.thrust_limits\[0\] = 0: must be > 0$"):
        SampledCbfParams(thrust_limit_n=0)
    with pytest.raises(ValueError, match="unknown key"):
        SampledCbfParams.from_dict({"lambda_4": 0.5})


def test_zoh_is_exact_for_the_linear_lag_model() -> None:
    """Phi, G_u, G_e against RK4 (1e4 sub-steps) of x1'=x2, m x2'=-c x2+F+w+e, Ta F'=u-F."""
    c, ta, m = 120.0, 0.15, MODEL.mass_kg
    phi, g_u, g_e = zoh_matrices(MODEL, ta, c, T)
    z0, u, e = np.array([0.01, -0.2, 40.0, 30.0]), 300.0, -25.0

    def f(z: np.ndarray) -> np.ndarray:
        return np.array([z[1], (-c * z[1] + z[2] + z[3] + e) / m, (u - z[2]) / ta, 0.0])

    z, h = z0.copy(), T / 10000
    for _ in range(10000):
        k1 = f(z)
        k2 = f(z + h / 2 * k1)
        k3 = f(z + h / 2 * k2)
        k4 = f(z + h * k3)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(phi @ z0 + g_u * u + g_e * e, z, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("ta", "dm", "dc"), [(0.0, 0, 0), (0.15, 1, 0), (0.3, 2, 1)])
def test_osqp_equals_closed_form(ta: float, dm: int, dc: int) -> None:
    rng = np.random.default_rng(77)
    p = _params(ta, dm, dc, gamma0=0.5)
    flt = SampledCbfSafetyFilter(p, T)
    worst = 0.0
    for k in range(1000):
        x1, x2 = rng.uniform(-0.3, 0.1), rng.uniform(-1.0, 1.0)
        u_nom, tau_hat = rng.uniform(-1500.0, 1500.0), rng.uniform(-200.0, 200.0)
        u, d = flt.step(k * T, x1, x2, u_nom, tau_hat)
        pred = flt.last_prediction
        assert pred is not None and d.qp_status == 1
        ref = sampled_safe_input(p, T, pred.z_hat, d.gamma, u_nom, pred.pred_kernel)
        assert ref == closed_form_safe_input(u_nom, d.u_min, d.u_max, p.thrust_limit_n)
        worst = max(worst, abs(u - ref))
    assert worst < 1e-6


def _simulate(
    flt: SampledCbfSafetyFilter | CbfSafetyFilter,
    ta: float,
    dm: int,
    dc: int,
    x0: tuple[float, float],
    seed: int,
    duration_s: float = 20.0,
) -> np.ndarray:
    """Surge plant, exact ZOH at 15 Hz (RK4, 20 sub-steps), lag T_a, delays dm/dc samples.

    Disturbance: A sin(w t + phi), A <= 120 N, w <= 0.8 rad/s, plus a +-150 N step at a random
    time; tau_hat is a first-order observer (0.2 s) of it. Nominal: +-500 N square wave, 6 s
    period (pushes into each band edge in turn). Returns x1 at every sub-step.
    """
    rng = np.random.default_rng(seed)
    amp, w, ph = rng.uniform(50, 120), rng.uniform(0.2, 0.8), rng.uniform(0, 2 * np.pi)
    t_step, step = rng.uniform(3, 15), rng.choice([-1.0, 1.0]) * 150.0

    def tau(t: float) -> float:
        return amp * math.sin(w * t + ph) + (step if t >= t_step else 0.0)

    sub = 20
    h = T / sub
    x = np.array([x0[0], x0[1], 0.0])
    tau_hat = tau(0.0)
    meas = [x[:2].copy()] * (dm + 1)
    cmds = [0.0] * (dc + 1)
    xs = []
    for k in range(round(duration_s / T)):
        t = k * T
        xm = meas[-1 - dm]
        u_nom = 500.0 if math.sin(2 * math.pi * t / 6.0) >= 0 else -500.0
        u, _ = flt.step(t, float(xm[0]), float(xm[1]), u_nom, tau_hat)
        cmds.append(u)
        ua = cmds[-1 - dc]
        for i in range(sub):
            ti = t + i * h

            def f(s: np.ndarray, tt: float, ua: float = ua) -> np.ndarray:
                force = s[2] if ta > 0 else ua
                df = (ua - s[2]) / ta if ta > 0 else 0.0
                acc = (-float(drag_force(MODEL, s[1])) + force + tau(tt)) / MODEL.mass_kg
                return np.array([s[1], acc, df])

            k1 = f(x, ti)
            k2 = f(x + h / 2 * k1, ti + h / 2)
            k3 = f(x + h / 2 * k2, ti + h / 2)
            k4 = f(x + h * k3, ti + h)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            tau_hat += h / 0.2 * (tau(ti) - tau_hat)
            xs.append(x[0])
        meas.append(x[:2].copy())
    return np.array(xs)


def _initial_states(p: SampledCbfParams, n: int, seed: int) -> list[tuple[float, float]]:
    """Seeded states inside the band that are in the filter's K (all chain levels >= 0)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[float, float]] = []
    while len(out) < n:
        x1, x2 = rng.uniform(*BAND), rng.uniform(-0.05, 0.05)
        fwd, bwd = safe_set_levels(p, T, x1, x2)
        if min(fwd.min(), bwd.min()) >= 0.0:
            out.append((x1, x2))
    return out


# (lag [s], measurement delay, command delay [samples]) with the default gains. Measured min/max
# x1 [m] over 2 seeds are in docs/model_cbf_sampled.md; all stay strictly inside the band.
INVARIANT_CASES = [
    (0.0, 0, 0),
    (0.0, 0, 1),
    (0.0, 1, 0),
    (0.0, 1, 1),
    (0.0, 2, 0),
    (0.15, 0, 0),
    (0.15, 0, 1),
    (0.15, 1, 0),
    (0.3, 0, 1),
    (0.3, 1, 0),
]


@pytest.mark.parametrize(("ta", "dm", "dc"), INVARIANT_CASES)
def test_band_is_forward_invariant(ta: float, dm: int, dc: int) -> None:
    p = _params(ta, dm, dc)
    for seed, x0 in enumerate(_initial_states(p, 2, seed=int(100 * ta) + 10 * dm + dc)):
        xs = _simulate(SampledCbfSafetyFilter(p, T), ta, dm, dc, x0, seed)
        assert BAND[0] <= xs.min() and xs.max() <= BAND[1], (xs.min(), xs.max())


def test_paper_filter_leaves_the_band_in_the_same_simulation() -> None:
    """The same loop with the paper's filter (Tab. V gains) and 0.15 s lag, 1 sample latency."""
    x0 = (-0.115, 0.0)
    xs_paper = _simulate(CbfSafetyFilter(CbfParams(), T), 0.15, 1, 0, x0, seed=0)
    xs_new = _simulate(SampledCbfSafetyFilter(_params(0.15, 1, 0), T), 0.15, 1, 0, x0, seed=0)
    in_band = lambda xs: float(np.mean((xs >= BAND[0]) & (xs <= BAND[1])))  # noqa: E731
    assert in_band(xs_new) == 1.0
    assert in_band(xs_paper) < 0.5  # measured 0.02: the +-500 N cycle drives it out
    assert xs_paper.max() > BAND[1] + 0.02


def test_agrees_with_paper_filter_without_lag_or_delay() -> None:
    """T1 = T2 = T3 = T4 = 1 s >= T, lambda = T / T_i, no margins, gamma off: trajectories agree.

    Design model, no disturbance, u_nom = +300 N then -300 N. The discrete and the continuous
    constraints differ at O(T / T_i): measured max |x1 difference| 0.21 mm over 16 s.
    """
    cont = CbfParams(t1_s=1.0, t2_s=1.0, t3_s=1.0, t4_s=1.0, gamma0=0.0, k1=0, k2=0, k3=0)
    disc = _params(0.0, 0, 0, lambda_1=T, lambda_2=T, disturbance_error_bound_n=0.0,
                   disturbance_rate_bound_n_s=0.0, gamma0=0.0, k1=0, k2=0, k3=0)  # fmt: skip
    trajectories = []
    for flt in (CbfSafetyFilter(cont, T), SampledCbfSafetyFilter(disc, T)):
        x, xs = np.array([-0.115, 0.0]), []
        for k in range(240):
            u, _ = flt.step(k * T, x[0], x[1], 300.0 if k < 120 else -300.0)
            for _ in range(20):
                h = T / 20
                acc = lambda v, u=u: (-float(drag_force(MODEL, v)) + u) / MODEL.mass_kg  # noqa: E731
                k1 = np.array([x[1], acc(x[1])])
                k2 = np.array([x[1] + h / 2 * k1[1], acc(x[1] + h / 2 * k1[1])])
                k3 = np.array([x[1] + h / 2 * k2[1], acc(x[1] + h / 2 * k2[1])])
                k4 = np.array([x[1] + h * k3[1], acc(x[1] + h * k3[1])])
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xs.append(x[0])
        trajectories.append(np.array(xs))
    diff = np.max(np.abs(trajectories[0] - trajectories[1]))
    assert diff < 1e-3
    assert trajectories[1].max() < BAND[1] and trajectories[1].min() > BAND[0]


def test_bad_input_policy() -> None:
    p = _params(0.15, 1, 0)
    flt = SampledCbfSafetyFilter(p, T)
    _, d0 = flt.step(0.0, -0.115, 0.0, 10.0)
    u, d = flt.step(T, math.nan, 0.0, 10.0)
    assert u == 0.0 and d.invalid_input and d.gamma == d0.gamma and math.isnan(d.B1f)
    u, d = flt.step(2 * T, -0.115, math.inf, 10.0)
    assert u == 0.0 and d.invalid_input
    u, d = flt.step(3 * T, -0.115, 0.0, math.nan)
    assert d.invalid_input and d.u_nom == 0.0 and math.isfinite(u)
    assert closed_form_safe_input(0.0, d.u_min, d.u_max, 500.0) == pytest.approx(u, abs=1e-6)
    # Crossed bounds (an error bound so large that K is empty): the forward bound wins.
    flt = SampledCbfSafetyFilter(_params(0.0, 0, 0, disturbance_error_bound_n=2000.0), T)
    u, d = flt.step(0.0, -0.115, 0.0, 400.0)
    assert d.bounds_crossed and d.u_min > d.u_max
    assert u == pytest.approx(max(d.u_max, -500.0), abs=1e-6)
    # Thrust limit wins: past delta_1 and moving towards the structure.
    flt = SampledCbfSafetyFilter(_params(0.0, 0, 0), T)
    u, d = flt.step(0.0, -0.07, 0.5, 0.0)
    assert d.u_max < -500.0 and u == pytest.approx(-500.0, abs=1e-6)
    assert d.saturated and d.cbf_infeasible and d.active


def test_gamma_rate_is_eq21_of_the_reported_barriers() -> None:
    p = _params(0.15, 1, 0, gamma0=1.0)
    flt = SampledCbfSafetyFilter(p, T)
    rng = np.random.default_rng(5)
    gamma, rate_prev = p.gamma0, 0.0
    for k in range(50):
        _, d = flt.step(k * T, rng.uniform(-0.2, -0.05), rng.uniform(-0.3, 0.3), 0.0)
        gamma += T * rate_prev if k else 0.0
        assert d.gamma == pytest.approx(gamma, abs=1e-12)
        rate_prev = p.k1 * min(0, d.B2f) + p.k2 * max(0, d.B2f) + p.k3 * max(0, d.B1f)
        assert d.gamma_rate == pytest.approx(rate_prev, abs=1e-12)
