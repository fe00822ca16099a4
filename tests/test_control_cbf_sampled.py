"""Sampled-data adaptive CBF (rov_control.cbf_sampled, rov_control.surge_prediction): the exact
prediction maps, the North state from the full kinematics, the conflict policy, anti-windup and
recovery, and safe-set invariance on a surge simulation with thruster lag, latency and heave-pitch
coupling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rov_control.cbf_filter import CbfParams, CbfSafetyFilter
from rov_control.cbf_sampled import (
    HISTORY_SAMPLES,
    SampledCbfParams,
    SampledCbfSafetyFilter,
    build_tables,
    north_state,
)
from rov_control.surge_model import SurgeModelParams, drag_force
from rov_control.surge_prediction import (
    N_STATE_PARAMS,
    ActuationVariant,
    LinearSurgeModel,
    position_map,
    tube_shape,
    velocity_error_shape,
)
from rov_msgs_py.kinematics import J

pytestmark = pytest.mark.unit

T = 1.0 / 15.0
MODEL = SurgeModelParams()  # 257.36 kg, drag (189.5 |u| + 31.17) u
LIN = LinearSurgeModel(MODEL.mass_kg, MODEL.drag_linear_n_s_m)
BAND = (-0.15, -0.08)


def _params(ta: float = 0.0, dm: int = 0, dc: int = 0, **kw: object) -> SampledCbfParams:
    return SampledCbfParams(
        actuator_time_constant_s=ta, measurement_delay_s=dm * T, command_delay_s=dc * T, **kw
    )


def test_validation_messages() -> None:
    with pytest.raises(
        ValueError,
        match=r"^control\.sampled_cbf\.decay_rate = 0\.0: must be a finite number > 0 and <= 1$",
    ):
        SampledCbfParams(decay_rate=0.0)
    with pytest.raises(
        ValueError,
        match=r"^control\.sampled_cbf\.measurement_delay_s = -1: must be a finite number >= 0",
    ):
        SampledCbfParams(measurement_delay_s=-1)
    with pytest.raises(ValueError, match=r"^control\.sampled_cbf\.delta_2_m = "):
        SampledCbfParams(delta_2_m=-0.05)
    with pytest.raises(ValueError, match=r"^control\.thrust_limits\[0\] = 0: must be > 0$"):
        SampledCbfParams(thrust_limit_n=0)
    with pytest.raises(ValueError, match=r"disturbance_error_max_n = 10\.0: must be >= "):
        SampledCbfParams(disturbance_error_max_n=10.0)
    with pytest.raises(ValueError, match="unknown key"):
        SampledCbfParams.from_dict({"lambda_4": 0.5})


# ------------------------------------------------------------------ the prediction maps
def _fine_grid_x1(
    lag: float,
    delay: float,
    x1: float,
    x2: float,
    w: float,
    hist: list[float],
    future: list[float],
    s_eval: float,
    per_sample: int = 400,
) -> float:
    """Independent reference: RK4 on a fine grid of m x2' = F - c x2 + w, T_a F' = u - F, the
    lag state built from 0 at s = -H T through the history, (x1, x2) set at s = -D."""
    m, c = LIN.mass_kg, LIN.drag_n_s_m

    def u_at(s: float) -> float:
        i = math.floor(s / T + 1e-9)
        if i < 0:
            return hist[-i - 1] if -i <= len(hist) else 0.0
        return future[min(i, len(future) - 1)]

    s0 = -len(hist) * T
    f_lag = 0.0
    h = T / per_sample  # command changes and evaluation times fall on the grid
    n = round((-delay - s0) / h)
    s = s0
    for _ in range(n):  # lag state only, up to the measurement
        if lag > 0:
            u = u_at(s + 0.5 * h)
            f_lag = u + (f_lag - u) * math.exp(-h / lag)
        s += h
    state = np.array([x1, x2, f_lag if lag > 0 else u_at(-delay + 1e-12)])
    n = round((s_eval + delay) / h)
    s = -delay
    for _ in range(n):
        u = u_at(s + 0.5 * h)

        def f(z: np.ndarray, u: float = u) -> np.ndarray:
            force = z[2] if lag > 0 else u
            return np.array([z[1], (force - c * z[1] + w) / m, (u - z[2]) / lag if lag else 0.0])

        k1 = f(state)
        k2 = f(state + h / 2 * k1)
        k3 = f(state + h / 2 * k2)
        k4 = f(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s += h
    return float(state[0])


@pytest.mark.parametrize(
    ("lag", "delay"), [(0.0, 0.0), (0.0, T), (0.15, T), (0.3, 2 * T), (0.15, 1.25 * T)]
)
def test_position_map_matches_a_fine_grid_solution(lag: float, delay: float) -> None:
    rng = np.random.default_rng(7)
    hist_n = 12
    hist = list(rng.uniform(-400, 400, hist_n))  # u_{k-1}, u_{k-2}, ...
    future = [float(v) for v in rng.uniform(-400, 400, 3)]
    x1, x2, w = -0.11, 0.04, 73.0
    n_p = N_STATE_PARAMS + hist_n + 3
    idx = [N_STATE_PARAMS + hist_n + i for i in range(3)]
    s_eval = [-delay, 0.5 * T, T, 2.5 * T, 6 * T]
    q = position_map(LIN, ActuationVariant(lag, delay), T, hist_n, idx, s_eval, n_p)
    pvec = np.array([x1, x2, w, *hist, *future])
    for j, s in enumerate(s_eval):
        ref = _fine_grid_x1(lag, delay, x1, x2, w, hist, future, s)
        assert q[j] @ pvec == pytest.approx(ref, abs=1e-9), (lag, delay, s)


def test_tube_shapes_are_the_integrals_of_the_impulse_response() -> None:
    """H0(tau) = int_0^tau (1 - exp(-c s / m)) / c ds; small tau: tau^2 / (2 m)."""
    m, c = LIN.mass_kg, LIN.drag_n_s_m
    tau = np.array([0.05, 0.3, 1.0, 2.0])
    s = np.linspace(0.0, 1.0, 200001)
    for t_end, h0, g in zip(tau, tube_shape(LIN, tau), velocity_error_shape(LIN, tau), strict=True):
        ss = s * t_end
        assert h0 == pytest.approx(np.trapezoid((1 - np.exp(-c * ss / m)) / c, ss), rel=1e-8)
        assert g == pytest.approx(np.trapezoid(np.exp(-c * ss / m), ss), rel=1e-8)
    assert tube_shape(LIN, np.array([1e-3]))[0] == pytest.approx(1e-6 / (2 * m), rel=1e-3)


def test_north_state_is_the_first_row_of_j_nu() -> None:
    """x2 = (J(eta) nu)_1 (paper eq. 1); at phi = psi = 0: u cos(theta) + w sin(theta)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        eta = np.array([-0.1, 0.2, 5.0, *rng.uniform(-0.5, 0.5, 3)])
        nu = rng.uniform(-1, 1, 6)
        x1, x2, b = north_state(eta, nu)
        assert x1 == eta[0]
        assert x2 == pytest.approx(float((J(eta) @ nu)[0]), abs=1e-14)
        assert b == pytest.approx(math.cos(eta[4]) * math.cos(eta[5]), abs=1e-15)
    eta = np.array([-0.1, 0.0, 5.0, 0.0, 0.3, 0.0])
    nu = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    assert north_state(eta, nu)[1] == pytest.approx(0.5 * math.sin(0.3), abs=1e-15)


def test_lag_and_latency_variants_cover_the_stated_model_error() -> None:
    """The truth within model / (1 +- eps) and the delay +- n samples is in the set."""
    tb = build_tables(_params(0.15, 1, 0, lag_uncertainty=0.5, latency_uncertainty_samples=1), T)
    lags = sorted({v.lag_s for v in tb.variants})
    delays = sorted({round(v.delay_s / T, 9) for v in tb.variants})
    assert lags == pytest.approx([0.1, 0.15, 0.3])
    assert delays == pytest.approx([0.0, 1.0, 2.0])
    assert tb.variants[0] == ActuationVariant(0.15, T)  # the assumed one first


def test_without_a_lag_the_delay_variants_are_not_used() -> None:
    """No lag: one variant, the assumed actuation (a late variant would make the filter ring)."""
    tb = build_tables(_params(0.0, 1, 0, lag_uncertainty=0.5, latency_uncertainty_samples=1), T)
    assert tb.variants == (ActuationVariant(0.0, T),)


# ------------------------------------------------------------------ conflict policy
def _step(
    flt: SampledCbfSafetyFilter,
    x1: float,
    v: float,
    u_nom: float,
    t: float = 0.0,
    tau_hat: float = 0.0,
) -> tuple[float, object]:
    eta = np.array([x1, 0.0, 5.0, 0.0, 0.0, 0.0])
    nu = np.array([v, 0.0, 0.0, 0.0, 0.0, 0.0])
    return flt.step(t, eta, nu, u_nom, tau_hat)


def test_inside_the_band_at_rest_the_nominal_passes() -> None:
    flt = SampledCbfSafetyFilter(_params(), T)
    u, d = _step(flt, -0.115, 0.0, 37.0)
    assert u == pytest.approx(37.0, abs=1e-6)
    assert not d.active and not d.bounds_crossed and d.u_min < 37.0 < d.u_max
    assert d.operability_margin_m > 0.02 and not d.operability_alarm


def test_initial_caution_tightens_only_the_forward_bound_and_decays_exponentially() -> None:
    """The forward tube's level is floor + initial_caution_n exp(-t / initial_caution_time_s)
    from the first trusted sample on (gamma 0 at rest in the band); the backward bound is the
    one without the caution, and the forward one tighter while the caution lasts."""
    plain = SampledCbfSafetyFilter(_params(initial_caution_n=0.0), T)
    cautious = SampledCbfSafetyFilter(
        _params(initial_caution_n=250.0, initial_caution_time_s=10.0), T
    )
    floor = _params().disturbance_error_bound_n
    for k in range(151):
        t = 100.0 + k * T  # the caution's clock starts at the first sample, not at t = 0
        _, d0 = _step(plain, -0.115, 0.0, 37.0, t=t)
        _, d1 = _step(cautious, -0.115, 0.0, 37.0, t=t)
        assert d0.error_bound_n == floor
        assert d1.error_bound_n == pytest.approx(floor + 250.0 * math.exp(-k * T / 10.0), rel=1e-12)
        assert d1.u_min == d0.u_min
        assert d1.u_max < d0.u_max


def _level_during_an_unannounced_retreat(before: str) -> list[float]:
    """The measured tube level while the measured position runs away from every prediction
    (3 cm per sample with no measured velocity: a motion the filter's history cannot explain),
    after ``before``: nothing, one fallback command (record_command), or a 0.2 s gap in the
    filter's own steps."""
    flt = SampledCbfSafetyFilter(_params(initial_caution_n=0.0), T)
    for k in range(60):
        _step(flt, -0.115, 0.0, 0.0, t=k * T)
    t0 = 60 * T
    if before == "fallback":
        flt.record_command(-200.0)
        t0 += T
    elif before == "gap":
        t0 += 3 * T
    levels = []
    for k in range(HISTORY_SAMPLES):
        _, d = _step(flt, -0.115 - 0.03 * k, 0.0, 0.0, t=t0 + k * T)
        levels.append(d.error_bound_n)
    return levels


def test_after_a_fallback_or_a_gap_the_error_level_is_not_learnt_from_the_fault() -> None:
    """For one history length after a command the filter did not choose, or a gap in its own
    steps, its predictions rest on commands that may not be what acted: the measured error level
    is held (module docstring 4). The same motion without either raises it."""
    floor = _params().disturbance_error_bound_n
    assert max(_level_during_an_unannounced_retreat("fallback")) == floor
    assert max(_level_during_an_unannounced_retreat("gap")) == floor
    assert max(_level_during_an_unannounced_retreat("none")) > 2.0 * floor


def test_rushing_at_the_structure_the_filter_retreats_at_the_limit() -> None:
    flt = SampledCbfSafetyFilter(_params(), T)
    u, d = _step(flt, -0.09, 0.3, 400.0)
    assert u == pytest.approx(-500.0, abs=1e-6)
    assert d.u_max < -500.0 and d.cbf_infeasible and d.saturated


def test_crossed_bounds_keep_the_forward_bound_and_come_nearest_the_backward_one() -> None:
    """Margins wider than half the band: no x1 satisfies both conditions. The forward bound is
    kept; the command is the admissible one nearest U_b (never u_nom); the alarm is up."""
    p = _params(position_margin_m=0.04)
    flt = SampledCbfSafetyFilter(p, T)
    u, d = _step(flt, -0.115, 0.0, -300.0)
    assert d.bounds_crossed and d.u_min > d.u_max
    assert u == pytest.approx(min(max(d.u_max, -500.0), 500.0), abs=1e-6)
    assert u != pytest.approx(-300.0)
    assert d.operability_margin_m < 0.0 and d.operability_alarm


def test_both_bounds_above_the_limit_give_the_limit_not_the_nominal() -> None:
    """The case the review found: both bounds ask for more than +500 N; the old policy passed the
    nominal (139 N) through the violated backward bound."""
    flt = SampledCbfSafetyFilter(_params(), T)
    u, d = _step(flt, -0.20, -0.4, 139.0)
    assert d.u_min > 500.0 and d.u_max > 500.0
    assert u == pytest.approx(500.0, abs=1e-6)


def test_invalid_state_retreats_and_holds_gamma() -> None:
    flt = SampledCbfSafetyFilter(_params(), T)
    flt.gamma = 0.3
    u, d = _step(flt, math.nan, 0.0, 100.0)
    assert u == -200.0 and d.invalid_input and d.gamma == 0.3


# ------------------------------------------------------------------ adaptation
def test_gamma_is_bounded_and_one_outlier_moves_it_by_a_bounded_amount() -> None:
    p = _params()
    flt = SampledCbfSafetyFilter(p, T)
    for k in range(30):
        _step(flt, -0.115, 0.0, 0.0, t=k * T)
    g0 = flt.gamma
    _step(flt, 5.0, 0.0, 0.0, t=30 * T)  # one sample 5 m through the structure
    for k in range(31, 33):
        _step(flt, -0.115, 0.0, 0.0, t=k * T)
    assert flt.gamma - g0 <= p.gamma_rate_max_m_s3 * T + 1e-12
    for k in range(33, 1000):
        _step(flt, -0.02, 0.1, 0.0, t=k * T)  # a long violation: gamma saturates, no higher
    assert flt.gamma <= p.gamma_max_m_s2


def test_gamma_does_not_wind_up_while_the_retreat_is_at_the_limit() -> None:
    flt = SampledCbfSafetyFilter(_params(), T)
    for k in range(60):
        u, _ = _step(flt, -0.05, 0.2, 500.0, t=k * T)
        assert u == pytest.approx(-500.0, abs=1e-6)
    assert flt.gamma == 0.0


# ------------------------------------------------------------------ closed loop on a surge plant
def _simulate(
    flt: SampledCbfSafetyFilter | CbfSafetyFilter,
    ta: float,
    dm: int,
    x0: tuple[float, float],
    seed: int,
    duration_s: float = 20.0,
    coupling_m_s: float = 0.0,
    nominal_n: float = 500.0,
) -> np.ndarray:
    """Surge plant at 15 Hz (RK4, 20 sub-steps), thruster lag T_a, measurement latency dm.

    Body surge: m u' = -d(u) u + F + tau(t); North: N' = cos(theta) u + sin(theta) w with a
    pitch theta(t) = 0.3 sin(0.9 t) and a heave velocity w(t) = coupling sin(0.9 t) (the
    heave-pitch coupling of a vehicle lifted by waves: its North velocity is not the surge
    velocity). Disturbance: A sin(w t + phi), A <= 120 N, plus a +-150 N step; tau_hat a
    first-order observer (0.2 s). Nominal: a +-nominal_n square wave of 6 s period (it pushes into
    each band edge in turn). Returns N at every sub-step.
    """
    rng = np.random.default_rng(seed)
    amp, om, ph = rng.uniform(50, 120), rng.uniform(0.2, 0.8), rng.uniform(0, 2 * np.pi)
    t_step, step = rng.uniform(3, 15), rng.choice([-1.0, 1.0]) * 150.0

    def tau(t: float) -> float:
        return amp * math.sin(om * t + ph) + (step if t >= t_step else 0.0)

    def attitude(t: float) -> tuple[float, float, float]:
        th = 0.3 * math.sin(0.9 * t) if coupling_m_s else 0.0
        return th, coupling_m_s * math.sin(0.9 * t), 0.27 * math.cos(0.9 * t) if coupling_m_s else 0

    sub = 20
    h = T / sub
    x = np.array([x0[0], x0[1], 0.0])  # N, u, F
    tau_hat = tau(0.0)
    meas: list[tuple[float, np.ndarray, np.ndarray]] = []
    xs = []
    for k in range(round(duration_s / T)):
        t = k * T
        th, wv, q = attitude(t)
        meas.append(
            (t, np.array([x[0], 0.0, 5.0, 0.0, th, 0.0]), np.array([x[1], 0.0, wv, 0.0, q, 0.0]))
        )
        u_nom = nominal_n if math.sin(2 * math.pi * t / 6.0) >= 0 else -nominal_n
        if k >= dm:
            tm, eta, nu = meas[k - dm]
            if isinstance(flt, SampledCbfSafetyFilter):
                u, _ = flt.step(tm, eta, nu, u_nom, tau_hat)
            else:
                u, _ = flt.step(tm, float(eta[0]), float(nu[0]), u_nom, tau_hat)
        else:
            u = 0.0
        for i in range(sub):
            ti = t + i * h

            def f(s: np.ndarray, tt: float, u: float = u) -> np.ndarray:
                th_i, w_i, _ = attitude(tt)
                force = s[2] if ta > 0 else u
                df = (u - s[2]) / ta if ta > 0 else 0.0
                acc = (-float(drag_force(MODEL, s[1])) + force + tau(tt)) / MODEL.mass_kg
                return np.array([math.cos(th_i) * s[1] + math.sin(th_i) * w_i, acc, df])

            k1 = f(x, ti)
            k2 = f(x + h / 2 * k1, ti + h / 2)
            k3 = f(x + h / 2 * k2, ti + h / 2)
            k4 = f(x + h * k3, ti + h)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            tau_hat += h / 0.2 * (tau(ti) - tau_hat)
            xs.append(x[0])
    return np.array(xs)


# (lag [s], latency [samples]): the filter is told the truth.
INVARIANT_CASES = [
    (0.0, 0),
    (0.0, 1),
    (0.0, 2),
    (0.15, 0),
    (0.15, 1),
    (0.15, 2),
    (0.3, 0),
    (0.3, 1),
]


@pytest.mark.parametrize(("ta", "dm"), INVARIANT_CASES)
def test_never_past_the_forward_edge_under_lag_and_latency(ta: float, dm: int) -> None:
    """x1 at every 3.3 ms sub-step stays below delta_1 (the safety side, no tolerance). The far
    side (the task, held for the assumed actuation only) is passed by at most 4 cm when the
    150 N step, five times the tube's floor, pushes away (measured: 34 mm at 0.3 s of lag with
    one sample of latency, docs/model_cbf_sampled.md)."""
    for seed in range(2):
        # With the default start-up caution (section 4) the structure's side holds too; the far
        # side's 4 cm is the filter's without it (the caution gives up the task side first).
        cautious = _simulate(
            SampledCbfSafetyFilter(_params(ta, dm), T), ta, dm, (-0.115, 0.0), seed
        )
        assert cautious.max() <= BAND[1], (ta, dm, seed, cautious.max())
        p = _params(ta, dm, initial_caution_n=0.0)
        xs = _simulate(SampledCbfSafetyFilter(p, T), ta, dm, (-0.115, 0.0), seed)
        assert xs.max() <= BAND[1], (ta, dm, seed, xs.max())
        assert xs.min() >= BAND[0] - 0.04, (ta, dm, seed, xs.min())


def test_heave_pitch_coupling_is_seen_through_the_full_kinematics() -> None:
    """0.6 m/s of heave at +-0.3 rad of pitch carries up to 0.18 m/s toward the structure. The
    sampled filter (x2 = N_dot) stays below delta_1; the paper's filter (x2 = body surge
    velocity, Tab. V) passes it."""
    x0 = (-0.115, 0.0)
    sampled = _simulate(
        SampledCbfSafetyFilter(_params(0.15, 1), T), 0.15, 1, x0, 0, coupling_m_s=0.6
    )
    paper = _simulate(
        CbfSafetyFilter(CbfParams(), T), 0.15, 1, x0, 0, coupling_m_s=0.6, nominal_n=100.0
    )
    assert sampled.max() <= BAND[1]
    assert paper.max() > BAND[1] + 0.005


def test_after_a_violation_the_vehicle_is_back_in_the_band_within_10_s() -> None:
    """Started 4 cm past delta_1 and 6 cm beyond delta_2: inside within 10 s, no lock-out (the
    start-up caution off: at a start it holds the vehicle back by design, section 4)."""
    for x0 in ((-0.04, 0.0), (-0.21, 0.0)):
        p = _params(0.15, 1, initial_caution_n=0.0)
        flt = SampledCbfSafetyFilter(p, T)
        xs = _simulate(flt, 0.15, 1, x0, seed=1, duration_s=30.0, nominal_n=80.0)
        t = np.arange(xs.size) * T / 20
        inside = (xs >= BAND[0]) & (xs <= BAND[1])
        first = t[np.argmax(inside)]
        assert inside.any() and first <= 10.0, (x0, first)
        assert inside[t >= first + 2.0].mean() > 0.99
