"""Adaptive CBF filter (eq. 18-25): OSQP vs closed form, conflict policy, gamma (21), invariance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rov_control.cbf_filter import (
    QP_SOLVED,
    CbfDiagnostics,
    CbfParams,
    CbfSafetyFilter,
    SurgeQp,
    barrier_values,
    closed_form_safe_input,
    feasible_interval,
    gamma_rate,
    input_bounds,
)
from rov_control.nominal_controller import NominalParams, nominal_surge_force
from rov_control.surge_model import SurgeModelParams, drag_force, dynamics

DT = 1.0 / 15.0


def test_barriers_and_bounds_closed_form() -> None:
    p = CbfParams()
    x1, x2 = -0.1, 0.05
    b1f, b2f, b1b, b2b = barrier_values(p, x1, x2)
    assert b1f == pytest.approx(-0.02)
    assert b2f == pytest.approx(0.05 - 2.0)
    assert b1b == pytest.approx(-0.05)
    assert b2b == pytest.approx(-0.05 - 5.0)
    u_min, u_max = input_bounds(p, x1, x2, gamma=1.0)
    m, drag = 257.36, (31.17 + 189.5 * 0.05) * 0.05
    assert u_max == pytest.approx(m * (-b2f / 0.4 - 1.0 - x2 / 0.01) + drag, rel=1e-12)
    assert u_min == pytest.approx(m * (b2b / 0.4 - x2 / 0.01) + drag, rel=1e-12)


def test_bounds_render_barrier_derivative_exact() -> None:
    """Design model: u_max gives B2f_dot = -B2f/T2 - gamma, u_min gives B2b_dot = -B2b/T4."""
    p = CbfParams()
    model = SurgeModelParams()
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = np.array([rng.uniform(-0.3, 0.1), rng.uniform(-1.0, 1.0)])
        gamma = rng.uniform(-2.0, 5.0)
        u_min, u_max = input_bounds(p, x[0], x[1], gamma)
        _, b2f, _, b2b = barrier_values(p, x[0], x[1])
        for u, grad, rhs in (
            (u_max, np.array([1.0 / p.t1_s, 1.0]), -b2f / p.t2_s - gamma),
            (u_min, np.array([-1.0 / p.t3_s, -1.0]), -b2b / p.t4_s),
        ):
            assert grad @ dynamics(model, x, u) == pytest.approx(rhs, rel=1e-9, abs=1e-9)


def test_osqp_equals_closed_form_on_random_states() -> None:
    rng = np.random.default_rng(2024)
    for limit in (500.0, None):
        flt = CbfSafetyFilter(CbfParams(thrust_limit_n=limit), DT)
        worst = 0.0
        for k in range(2500):
            x1, x2 = rng.uniform(-0.4, 0.2), rng.uniform(-1.5, 1.5)
            u_nom = rng.uniform(-2000.0, 2000.0)
            u, d = flt.step(k * DT, x1, x2, u_nom)
            ref = closed_form_safe_input(u_nom, d.u_min, d.u_max, limit)
            lo, hi, _, _ = feasible_interval(d.u_min, d.u_max, limit)
            assert ref == pytest.approx(float(np.clip(u_nom, lo, hi)), abs=0.0)
            worst = max(worst, abs(u - ref))
            assert d.qp_status == 1
        assert worst < 1e-6


def test_crossed_bounds_forward_constraint_wins() -> None:
    lo, hi, crossed, infeasible = feasible_interval(100.0, -50.0, 500.0)
    assert (lo, hi, crossed, infeasible) == (-500.0, -50.0, True, False)
    assert closed_form_safe_input(0.0, 100.0, -50.0, 500.0) == -50.0
    # With T1 = T3 and T2 = T4, u_min - u_max = m (gamma - (delta_1 - delta_2) / (T1 T2)): the
    # bounds cross for gamma > 17.5 whatever the state.
    p = CbfParams(thrust_limit_n=None, gamma0=20.0)
    flt = CbfSafetyFilter(p, DT)
    x1, x2 = -0.1, 0.03
    u_min, u_max = input_bounds(p, x1, x2, p.gamma0)
    assert u_min - u_max == pytest.approx(257.36 * (20.0 - 0.07 / (0.01 * 0.4)), rel=1e-9)
    u, d = flt.step(0.0, x1, x2, 0.0)
    assert d.bounds_crossed and not d.saturated
    assert u == pytest.approx(u_max, abs=1e-6)


def test_thrust_limit_wins_and_flags() -> None:
    # CBF demands more than 500 N backwards: the limit binds, the CBF cannot be met.
    assert feasible_interval(-2000.0, -900.0, 500.0) == (-500.0, -500.0, False, True)
    flt = CbfSafetyFilter(CbfParams(), DT)
    u, d = flt.step(0.0, -0.07, 0.5, 0.0)  # past delta_1, moving towards the structure
    assert d.u_max < -500.0
    assert u == pytest.approx(-500.0, abs=1e-6)
    assert d.saturated and d.cbf_infeasible and d.active
    # u_nom above the limit inside the safe set: saturated but the CBF is satisfiable.
    flt = CbfSafetyFilter(CbfParams(), DT)
    u, d = flt.step(0.0, -0.1, 0.0, 900.0)
    assert u == pytest.approx(500.0, abs=1e-6)
    assert d.saturated and not d.cbf_infeasible


def test_gamma_follows_eq21_by_hand() -> None:
    p = CbfParams(thrust_limit_n=None)
    flt = CbfSafetyFilter(p, DT)
    times = [0.0, 0.05, 0.12, 0.2, 0.26]
    states = [(-0.12, 0.0), (-0.07, 0.1), (-0.09, -0.5), (-0.1, 0.0), (-0.05, 0.0)]
    gamma = p.gamma0
    rate_prev = None
    t_prev = None
    for t, (x1, x2) in zip(times, states, strict=True):
        if rate_prev is not None:
            gamma += (t - t_prev) * rate_prev
        _, d = flt.step(t, x1, x2, 0.0)
        assert d.gamma == pytest.approx(gamma, abs=1e-12)
        b1f = x1 - p.delta_1_m
        b2f = x2 + b1f / p.t1_s
        rate_prev = p.k1 * min(0.0, b2f) + p.k2 * max(0.0, b2f) + p.k3 * max(0.0, b1f)
        assert d.gamma_rate == pytest.approx(rate_prev, abs=1e-12)
        t_prev = t
    # Inside K (first state): gamma decreases; outside (second state): it grows.
    assert gamma_rate(p, *barrier_values(p, -0.12, 0.0)[:2]) == pytest.approx(0.01 * -4.0)
    assert gamma_rate(p, *barrier_values(p, -0.07, 0.1)[:2]) == pytest.approx(25 * 1.1 + 100 * 0.01)


def test_gamma_bounds_clamp() -> None:
    flt = CbfSafetyFilter(CbfParams(gamma_max=1.5, gamma_min=0.5), DT)
    for k in range(50):
        _, d = flt.step(k * DT, -0.0, 0.0, 0.0)  # far outside: gamma grows
    assert d.gamma == 1.5
    flt = CbfSafetyFilter(CbfParams(gamma_min=0.5), DT)
    for k in range(2000):
        _, d = flt.step(k * DT, -0.15, 0.0, 0.0)  # deep inside: gamma decays
    assert d.gamma == 0.5


def test_nan_inputs_give_documented_safe_command() -> None:
    flt = CbfSafetyFilter(CbfParams(), DT)
    _, d0 = flt.step(0.0, -0.1, 0.0, 10.0)
    u, d = flt.step(DT, math.nan, 0.0, 10.0)
    assert u == 0.0 and d.invalid_input and d.gamma == d0.gamma
    u, d = flt.step(2 * DT, -0.1, math.inf, 10.0)
    assert u == 0.0 and d.invalid_input
    u, d = flt.step(3 * DT, -0.1, 0.0, math.nan)  # bad u_nom: filtered zero command
    assert d.invalid_input and math.isfinite(u) and d.u_nom == 0.0
    assert not np.isnan(d.to_array()[[0, 5, 8]]).any()


def test_diagnostics_layout() -> None:
    labels = CbfDiagnostics.labels()
    assert labels[0] == "stamp_s"
    for name in ("B1f", "B2f", "B1b", "B2b", "gamma", "u_nom", "u_safe", "u_min", "u_max"):
        assert name in labels
    _, d = CbfSafetyFilter(CbfParams(), DT).step(0.0, -0.1, 0.0, 1.0)
    assert d.to_array().shape == (len(labels),)


def _closed_loop(x0: tuple[float, float], rate_hz: float, duration_s: float, limit: float | None):
    """Design model (5) without disturbance, nominal (15) + filter, ZOH at rate_hz, RK4 <= 2 ms."""
    model = SurgeModelParams()
    nominal = NominalParams()
    flt = CbfSafetyFilter(CbfParams(thrust_limit_n=limit), 1.0 / rate_hz)
    dt = 1.0 / rate_hz
    sub = max(1, math.ceil(dt / 0.002))
    h = dt / sub
    x = np.array(x0, dtype=float)
    xs = [x.copy()]
    d = None
    for k in range(round(duration_s * rate_hz)):
        u_nom = nominal_surge_force(nominal, x[0], x[1], -0.1, 0.0, 0.0, 0.0)
        u, d = flt.step(k * dt, x[0], x[1], u_nom)
        for _ in range(sub):
            k1 = dynamics(model, x, u)
            k2 = dynamics(model, x + 0.5 * h * k1, u)
            k3 = dynamics(model, x + 0.5 * h * k2, u)
            k4 = dynamics(model, x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            xs.append(x.copy())
    return np.array(xs), d


def _states_in_k(n: int, seed: int) -> list[tuple[float, float]]:
    """Seeded states in K = {B1f, B2f, B1b, B2b <= 0} with |x2| <= 0.2 m/s."""
    p = CbfParams()
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x1, x2 = rng.uniform(p.delta_2_m, p.delta_1_m), rng.uniform(-0.2, 0.2)
        if max(barrier_values(p, x1, x2)) <= 0.0:
            out.append((x1, x2))
    return out


def test_invariance_fast_rate_no_limit() -> None:
    """1 kHz ZOH: the sampled loop is close to the continuous one; K_1 is never left."""
    worst = -np.inf
    for x0 in _states_in_k(8, seed=11):
        xs, _ = _closed_loop(x0, 1000.0, 2.0, None)
        worst = max(worst, np.max(xs[:, 0] - (-0.08)), np.max(-0.15 - xs[:, 0]))
    assert worst <= 0.0  # measured: -2.0e-3 m (closest approach to the band edge)


def test_invariance_control_rate_with_thrust_limit() -> None:
    """15 Hz ZOH with the 500 N limit from states in K: K_1 is left by < 1 mm (sampled data).

    T1 = 0.01 s is far below the 1/15 s sample period, so the constraint acts between samples only
    through the held command; the excursion is bounded, not zero. Measured: 0.49 mm.
    """
    worst = -np.inf
    for x0 in _states_in_k(40, seed=12):
        xs, _ = _closed_loop(x0, 15.0, 5.0, 500.0)
        worst = max(worst, np.max(xs[:, 0] + 0.08), np.max(-0.15 - xs[:, 0]))
    assert worst < 1e-3


@pytest.mark.parametrize(("rate_hz", "limit"), [(1000.0, None), (15.0, 500.0)])
@pytest.mark.parametrize("x1_0", [-0.2, -0.05])
def test_enters_and_stays_from_outside(rate_hz: float, limit: float | None, x1_0: float) -> None:
    xs, d = _closed_loop((x1_0, 0.0), rate_hz, 6.0, limit)
    inside = (xs[:, 0] >= -0.15) & (xs[:, 0] <= -0.08)
    first = int(np.argmax(inside))
    assert inside[first] and inside[first:].all()
    # The reference -0.1 m unless gamma, grown while outside, holds the forward constraint active:
    # then the rest point is B2f = -gamma T2 at x2 = 0, i.e. x1 = delta_1 - gamma T1 T2.
    x1_rest = min(-0.1, -0.08 - d.gamma * 0.01 * 0.4)
    assert xs[-1, 0] == pytest.approx(x1_rest, abs=3e-3)  # measured <= 2.2 mm after 6 s


@pytest.mark.parametrize(
    ("key", "value"),
    [("t1_s", -1.0), ("t2_s", 0.0), ("k1", -0.1), ("delta_2_m", -0.05), ("gamma0", math.nan)],
)
def test_validation(key: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"control.cbf.{key}"):
        CbfParams.from_dict({key: value})


def test_validation_unknown_key_and_limit() -> None:
    with pytest.raises(ValueError, match="unknown key"):
        CbfParams.from_dict({"t5_s": 1.0})
    with pytest.raises(ValueError, match="thrust_limits"):
        CbfParams(thrust_limit_n=-1.0)


def test_qp_through_the_solver_object_equals_the_public_osqp_api() -> None:
    """SurgeQp calls the persistent OSQP solver's update_data_vec and solve itself; the same
    warm-started sequence of QPs through OSQP.update / OSQP.solve gives the same answers."""
    direct, public = SurgeQp(), SurgeQp()
    assert direct._solver is not None
    public._solver = None  # the public-API path
    rng = np.random.default_rng(2)
    for _ in range(3000):
        u_nom = float(rng.normal(0.0, 300.0))
        lo, hi = sorted(rng.normal(0.0, 250.0, 2).tolist())
        if rng.uniform() < 0.1:
            lo, hi = -math.inf, math.inf
        a, b = direct.solve(u_nom, lo, hi), public.solve(u_nom, lo, hi)
        assert a[:2] == b[:2]  # (u_safe, status); the third is the measured solve time


def test_drag_force_on_a_float_equals_the_array_form() -> None:
    p = SurgeModelParams()
    x = np.random.default_rng(3).normal(0.0, 1.0, 5000)
    arrays = drag_force(p, x)
    floats = np.array([drag_force(p, v) for v in x.tolist()])
    np.testing.assert_array_equal(floats, arrays)
    assert type(drag_force(p, 0.3)) is float


def test_diagnostics_built_from_values_equal_the_constructor() -> None:
    values = (0.5, 1.0, -2.0, 3.0, -4.0, 0.25, 0.1, 10.0, 9.0, -5.0, 5.0, True, False, True,
              False, False, QP_SOLVED, 3.5)  # fmt: skip
    a, b = CbfDiagnostics.of_values(values), CbfDiagnostics(*values)
    assert a == b and a.values() == values
    np.testing.assert_array_equal(a.to_array(), np.array([float(v) for v in values]))
    with pytest.raises(TypeError):
        CbfDiagnostics.of_values(values[:-1])
