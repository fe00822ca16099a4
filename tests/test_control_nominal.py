"""Nominal surge law (15)/(17): error dynamics s^2 + k_d s + k_p, sign of the feed-forward."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rov_control.nominal_controller import NominalParams, nominal_surge_force, pd_surge_force
from rov_control.surge_model import SurgeModelParams, dynamics
from scipy.integrate import solve_ivp


def _analytic_error(t: np.ndarray, e0: float, e0_dot: float, kp: float, kd: float) -> np.ndarray:
    """Solution of e'' + kd e' + kp e = 0 for the underdamped Tab. V pair (zeta = 0.50)."""
    alpha = kd / 2.0
    wd = math.sqrt(kp - alpha**2)
    return np.exp(-alpha * t) * (e0 * np.cos(wd * t) + (e0_dot + alpha * e0) / wd * np.sin(wd * t))


@pytest.mark.parametrize("tau_dis", [0.0, -150.0])
def test_error_decays_as_characteristic_polynomial(tau_dis: float) -> None:
    params = NominalParams()
    model = SurgeModelParams()
    x1d = -0.1

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        # tau_hat = tau_dis: the estimate has converged (the observer is tested on its own).
        u = nominal_surge_force(params, x[0], x[1], x1d, 0.0, 0.0, tau_dis)
        return dynamics(model, x, u, tau_dis)

    t = np.linspace(0.0, 6.0, 301)
    sol = solve_ivp(rhs, (0.0, 6.0), [-0.2, 0.3], t_eval=t, rtol=1e-11, atol=1e-13)
    e = x1d - sol.y[0]
    expected = _analytic_error(t, 0.1, -0.3, params.kp, params.kd)
    assert np.max(np.abs(e - expected)) < 1e-8


def test_feedforward_sign_and_open_loop_mode() -> None:
    p = NominalParams()
    u_pd = pd_surge_force(p, -0.12, 0.04, -0.1, 0.0, 0.0)
    m = 257.36
    drag = (31.17 + 189.5 * 0.04) * 0.04
    assert u_pd == pytest.approx(m * (3.17 * -0.04 + 10.0 * 0.02) + drag, rel=1e-12)
    # docs/decisions.md D3: the estimate of a +80 N disturbance is cancelled by -80 N.
    assert nominal_surge_force(p, -0.12, 0.04, -0.1, 0.0, 0.0, 80.0) == pytest.approx(u_pd - 80.0)
    p_open = NominalParams(disturbance_feedforward=False)
    assert nominal_surge_force(p_open, -0.12, 0.04, -0.1, 0.0, 0.0, 80.0) == pytest.approx(u_pd)


@pytest.mark.parametrize(
    ("d", "key"), [({"kp": -1.0}, "kp"), ({"kd": "x"}, "kd"), ({"ki": 1}, "ki")]
)
def test_validation(d: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key):
        NominalParams.from_dict(d)
