"""Per-variant disturbance estimates (rov_control.estimate_variants): the correction Delta_v is
the difference between the estimate of an observer with variant v's thrust model and the
observer's own, both fed the same measurements and commands (eq. 7 is linear in its input)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rov_control.cbf_sampled import SampledCbfParams, SampledCbfSafetyFilter, build_tables
from rov_control.estimate_variants import VariantEstimates, variant_estimates
from rov_control.observer import DisturbanceObserver, ObserverParams
from rov_control.surge_prediction import ActuationVariant

T = 1.0 / 15.0


def _observer(**kw: object) -> ObserverParams:
    return ObserverParams(**kw)


@pytest.mark.parametrize("accelerometer", ["interval_mean", "instantaneous"])
@pytest.mark.parametrize("observer_input", ["modelled_thrust", "applied"])
def test_delta_is_the_difference_of_two_observers(observer_input: str, accelerometer: str) -> None:
    obs = _observer(
        input=observer_input,
        actuator_time_constant_s=0.075,
        actuation_delay_s=0.0,
        accelerometer=accelerometer,
    )
    lag, delay = (0.075, 0.0) if observer_input == "modelled_thrust" else (0.0, 0.0)
    variants = [
        ActuationVariant(lag, delay),
        ActuationVariant(0.15, T),
        ActuationVariant(0.3, 2 * T),
    ]
    est = VariantEstimates(obs, lag, delay, variants, T)
    # The same observer with each variant's thrust model (input modelled_thrust: the variant's
    # lag and delay) as the reference.
    refs = [
        DisturbanceObserver(
            dataclasses.replace(
                obs, input="modelled_thrust", actuator_time_constant_s=v.lag_s,
                actuation_delay_s=v.delay_s,
            ),
            T,
        )
        for v in variants
    ]  # fmt: skip
    own = DisturbanceObserver(obs, T)
    rng = np.random.default_rng(5)
    u_prev = 0.0
    worst = 0.0
    for k in range(1500):
        t = (k + 1) * T
        u, u_dot = rng.normal(0.0, 0.3), rng.normal(0.0, 0.5)
        tau_own = own.update(t, u, u_dot, u_prev)
        delta = est.advance(u_prev).copy()
        for i, ref in enumerate(refs):
            want = ref.update(t, u, u_dot, u_prev) - tau_own
            worst = max(worst, abs(delta[i] - want))
        u_prev = float(np.clip(rng.normal(0.0, 400.0), -500.0, 500.0))
    assert worst < 1e-9
    # The variant that is the observer's own model carries no state: exactly zero.
    assert delta[0] == 0.0
    assert np.abs(delta[1:]).max() > 10.0  # commands of +-400 N through different lags


def test_constant_command_gives_no_correction() -> None:
    obs = _observer(input="modelled_thrust", actuator_time_constant_s=0.15, actuation_delay_s=T)
    variants = [
        ActuationVariant(0.15, T),
        ActuationVariant(0.075, 0.0),
        ActuationVariant(0.3, 2 * T),
    ]
    est = VariantEstimates(obs, 0.15, T, variants, T)
    for _ in range(400):
        delta = est.advance(250.0)
    # Every thrust model settles on the command: the inputs agree, Delta decays to zero.
    np.testing.assert_allclose(delta, 0.0, atol=1e-9)


def test_nothing_to_correct_gives_none() -> None:
    v = build_tables(SampledCbfParams(actuator_time_constant_s=0.15, measurement_delay_s=T), T)
    assert variant_estimates(None, v.variants, T) is None
    assert variant_estimates(_observer(input="nominal"), v.variants, T) is None
    one = (ActuationVariant(0.15, T),)
    told = _observer(input="modelled_thrust", actuator_time_constant_s=0.15, actuation_delay_s=T)
    assert variant_estimates(told, one, T) is None
    # Ideal actuation, observer fed the applied command: the only variant is its own model.
    ideal = build_tables(SampledCbfParams(), T).variants
    assert variant_estimates(_observer(input="applied"), ideal, T) is None
    assert variant_estimates(told, v.variants, T) is not None


def test_filter_without_a_correction_is_unchanged() -> None:
    """With a single variant equal to the observer's model the filter given the observer gives
    the filter without it, bit for bit."""
    p = SampledCbfParams(
        actuator_time_constant_s=0.15, measurement_delay_s=T, lag_uncertainty=0.0,
        latency_uncertainty_samples=0, variant_estimates="own",
    )  # fmt: skip
    told = _observer(input="modelled_thrust", actuator_time_constant_s=0.15, actuation_delay_s=T)
    a, b = SampledCbfSafetyFilter(p, T), SampledCbfSafetyFilter(p, T, observer=told)
    rng = np.random.default_rng(2)
    for k in range(600):
        eta = np.array([rng.normal(-0.11, 0.02), 0.0, 8.0, 0.0, 0.0, 0.0])
        nu = np.concatenate([rng.normal(0.0, 0.1, 3), np.zeros(3)])
        u_nom, tau_hat = rng.normal(0.0, 300.0), rng.normal(0.0, 100.0)
        ua, _ = a.step(k * T, eta, nu, u_nom, tau_hat)
        ub, _ = b.step(k * T, eta, nu, u_nom, tau_hat)
        assert ua == ub


def test_correction_moves_the_bounds_of_the_variants_only() -> None:
    """The robust set's variants predict with their own estimate: after commands that swing,
    the filter told the observer gives other bounds than the one that is not; with
    ``variant_estimates: shared`` (the default) the same bounds."""
    p = SampledCbfParams(
        actuator_time_constant_s=0.15, measurement_delay_s=T, variant_estimates="own"
    )
    off = dataclasses.replace(p, variant_estimates="shared")
    told = _observer(input="modelled_thrust", actuator_time_constant_s=0.15, actuation_delay_s=T)
    a, b = SampledCbfSafetyFilter(p, T), SampledCbfSafetyFilter(p, T, observer=told)
    c = SampledCbfSafetyFilter(off, T, observer=told)
    eta = np.array([-0.11, 0.0, 8.0, 0.0, 0.0, 0.0])
    differ = 0
    for k in range(60):
        u_nom = 500.0 if (k // 4) % 2 else -500.0
        _, da = a.step(k * T, eta, np.zeros(6), u_nom, 0.0)
        _, db = b.step(k * T, eta, np.zeros(6), u_nom, 0.0)
        _, dc = c.step(k * T, eta, np.zeros(6), u_nom, 0.0)
        differ += (da.u_max != db.u_max) or (da.u_min != db.u_min)
        assert (dc.u_max, dc.u_min) == (da.u_max, da.u_min)
    assert differ > 10
