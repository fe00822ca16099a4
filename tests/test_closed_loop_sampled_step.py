"""The sampled-data filter's optimised step (issue 20) against the step as first written.

``tests/reference_cbf_sampled.py`` keeps the filter (tables, step, QP through OSQP's public API)
as it was before the speed work; the optimised ``SampledCbfSafetyFilter.step`` must give the same
command and diagnostics. The issue asks for 1e-9; the optimisation keeps every operation of the
plain form, so the two agree bit for bit, and that is asserted too (the closed loop's identity
with its recording, tests/test_closed_loop_identity.py, depends on it). No timing here: the step's
time is measured by scripts/bench_control.py.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np
import pytest
from reference_cbf_sampled import ReferenceSampledCbfSafetyFilter
from rov_bringup.closed_loop import run_closed_loop
from rov_control import cbf_sampled
from rov_control.cbf_filter import QP_SOLVED
from rov_control.cbf_sampled import SampledCbfParams, SampledCbfSafetyFilter, SampledDiagnostics
from rov_msgs_py.structure import forward_reach_m
from test_closed_loop_identity import case_scenario

T = 1.0 / 15.0
# Measured wall-clock time, not a result.
NOT_COMPARED = {"solve_time_us"}
Step = tuple[float, np.ndarray, np.ndarray, float, float]


def _params(ta: float, dm: int, **kw: object) -> SampledCbfParams:
    return SampledCbfParams(actuator_time_constant_s=ta, measurement_delay_s=dm * T, **kw)


PARAMS = {
    "ideal": _params(0.0, 0),
    "paper_actuated": _params(0.15, 1),
    "slow_two_samples": _params(0.3, 2, latency_uncertainty_samples=2, gamma0=0.4),
    "no_robust_set": _params(0.15, 1, lag_uncertainty=0.0, latency_uncertainty_samples=0),
    "task_side_assumed": _params(0.15, 1, task_side_variants="assumed"),
    "initial_caution": _params(0.15, 1, initial_caution_n=250.0, initial_caution_time_s=3.0),
}


def random_inputs(n: int, seed: int) -> Iterator[Step]:
    """n filter inputs around the band, with excursions far outside it, large attitudes, time
    gaps and repeats, and non-finite states and commands now and then."""
    rng = np.random.default_rng(seed)
    t = 0.0
    for k in range(n):
        r = rng.uniform()
        t += T if r < 0.9 else (3 * T if r < 0.95 else 0.0)  # gaps and repeated stamps
        x1 = rng.normal(-0.11, 0.03) if rng.uniform() < 0.9 else rng.uniform(-1.0, 0.3)
        eta = np.array(
            [
                x1,
                rng.normal(0.0, 0.2),
                rng.uniform(5.0, 20.0),
                rng.normal(0.0, 0.15),
                rng.normal(0.0, 0.25),
                rng.normal(0.0, 0.1) if rng.uniform() < 0.95 else rng.uniform(-1.6, 1.6),
            ]
        )
        nu = np.concatenate([rng.normal(0.0, 0.2, 3), rng.normal(0.0, 0.3, 3)])
        u_nom, tau_hat = rng.normal(0.0, 300.0), rng.normal(0.0, 150.0)
        if k % 997 == 500:
            eta[rng.integers(6)] = math.nan
        if k % 613 == 300:
            nu[rng.integers(6)] = math.inf
        if k % 401 == 200:
            u_nom = math.nan
        if k % 701 == 350:
            tau_hat = -math.inf
        yield (math.nan if k % 1499 == 1000 else t), eta, nu, u_nom, tau_hat


def assert_same_steps(
    steps: list[Step], params: SampledCbfParams, change: SampledCbfParams | None = None
) -> int:
    """Feed both filters the same steps (``change``: a run-time parameter change half-way);
    assert equal outputs and return how many QPs OSQP solved."""
    fast = SampledCbfSafetyFilter(params, T)
    ref = ReferenceSampledCbfSafetyFilter(params, T)
    names = [n for n in SampledDiagnostics.labels() if n not in NOT_COMPARED]
    got, want = [], []
    solved = 0
    for k, (t, eta, nu, u_nom, tau_hat) in enumerate(steps):
        if change is not None and k == len(steps) // 2:
            fast.params = change
            ref.params = change
        u_fast, d_fast = fast.step(t, eta.copy(), nu.copy(), u_nom, tau_hat)
        u_ref, d_ref = ref.step(t, eta.copy(), nu.copy(), u_nom, tau_hat)
        assert type(d_fast) is SampledDiagnostics
        got.append([u_fast, *(getattr(d_fast, n) for n in names)])
        want.append([u_ref, *(getattr(d_ref, n) for n in names)])
        solved += d_fast.qp_status == QP_SOLVED
    a, b = np.array(got, dtype=float), np.array(want, dtype=float)
    # The criterion, then the stronger one the optimisation keeps.
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9, equal_nan=True)
    np.testing.assert_array_equal(a, b)
    assert fast.gamma == ref.gamma
    np.testing.assert_array_equal(fast._err_ms, ref._err_ms)
    return solved


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_randomised_sequence_gives_the_reference_results(name: str) -> None:
    steps = list(random_inputs(4000, seed=sorted(PARAMS).index(name)))
    solved = assert_same_steps(steps, PARAMS[name])
    # OSQP solves the QP of every step with a trusted state (the contract: the persistent,
    # warm-started OSQP problem stays in the step).
    assert solved >= 0.97 * len(steps)


def test_run_time_parameter_change_gives_the_reference_results() -> None:
    before = PARAMS["paper_actuated"]
    after = dataclasses.replace(
        before, decay_rate=0.3, horizon_s=1.5, latency_uncertainty_samples=2
    )
    assert_same_steps(list(random_inputs(3000, seed=11)), before, after)


def test_closed_loop_sequence_gives_the_reference_results(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The inputs the filter got in 30 s of paper_actuated with the sampled filter (the jet's
    step at 20 s included), replayed into both."""
    steps: list[Step] = []
    original = SampledCbfSafetyFilter.step

    def recording(self, t_s, eta, nu, u_nom_n, tau_hat_n=0.0):  # type: ignore[no-untyped-def]
        steps.append((t_s, np.array(eta, dtype=float), np.array(nu, dtype=float), u_nom_n,
                      tau_hat_n))  # fmt: skip
        return original(self, t_s, eta, nu, u_nom_n, tau_hat_n)

    monkeypatch.setattr(SampledCbfSafetyFilter, "step", recording)
    sc = case_scenario("paper_actuated_sampled", duration_s=30.0)
    run_closed_loop(sc)
    monkeypatch.undo()
    assert len(steps) == 449  # one sample of measurement latency
    solved = assert_same_steps(steps, sc.control.sampled_cbf)
    assert solved == len(steps)


def test_scalar_forward_reach_equals_the_array_form() -> None:
    rng = np.random.default_rng(3)
    half = (0.23, 0.29, 0.19)
    for theta, psi, phi in rng.normal(0.0, 0.8, (20000, 3)):
        want = forward_reach_m(theta, psi, phi, (0.46, 0.58, 0.38))
        assert cbf_sampled._forward_reach(theta, psi, phi, half) == want
