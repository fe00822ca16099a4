"""Lyapunov-based nominal surge controller, paper eq. (8)-(17) with docs/decisions.md D3 and 6.5.

Derivation. With e = x1d - x1, e_dot = x2d - x2 (eq. 10-11), sigma = e_dot + c0 e (eq. 9) and
V = sigma^2 / 2 (eq. 8), the design model (5)-(6) gives

    sigma_dot = x2d_dot - x2_dot + c0 e_dot
              = x2d_dot - f2(x) - g2 (u + tau_dis) + c0 e_dot,   f2 = -d(x2) x2 / m, g2 = 1/m   (14)

Requiring sigma_dot = -(alpha / sqrt 2) sigma (eq. 12, 16) and solving for u with the estimate
tau_hat in place of tau_dis:

    u = m (x2d_dot + k_d e_dot + k_p e) + d(x2) x2 - tau_hat

so the paper's g(x)^{-1} is m and its "-f(x)" term contributes +d(x2) x2 (the drag is cancelled,
eq. 15). The estimate enters with a minus sign: eq. (7) drives tau_hat towards +tau_dis, and the
printed eq. (17) u_nom = u_pd + tau_hat would double the disturbance (docs/decisions.md D3). With
exact
cancellation the error obeys the linear ODE

    e_ddot + k_d e_dot + k_p e = 0

k_p = 10 and k_d = 3.17 are taken from Tab. V as gains in their own right: no real (c0, alpha)
give this pair through k_d = c0 + alpha/sqrt 2, k_p = alpha c0 / sqrt 2 (docs/decisions.md D5).
(zeta = k_d / (2 sqrt k_p) = 0.50, omega_n = 3.16 rad/s.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from rov_msgs_py.param_schema import Section, param, subsection

from rov_control.surge_model import SurgeModelParams, drag_force

SECTION = "control.nominal"


@dataclass(frozen=True)
class NominalParams(Section):
    """Gains of the Lyapunov surge law eq. (15) (Tab. V gives k_p, k_d directly)."""

    SECTION: ClassVar[str] = "control.nominal"
    kp: float = param(10.0, "position gain k_p (Tab. V)", "1/s^2", ge=0, runtime=True)
    kd: float = param(3.17, "velocity gain k_d (Tab. V)", "1/s", ge=0, runtime=True)
    # False for the observer_open_loop mode (Fig. 2): the estimate is computed but not fed forward.
    disturbance_feedforward: bool = param(True, "subtract the observer's estimate (eq. 17)")
    model: SurgeModelParams = subsection(SurgeModelParams, derived=True)


def pd_surge_force(
    params: NominalParams,
    x1_m: float,
    x2_m_s: float,
    x1d_m: float,
    x2d_m_s: float,
    x2d_dot_m_s2: float,
) -> float:
    """u_pd of eq. (15): m (x2d_dot + k_d e_dot + k_p e) + d(x2) x2 [N]."""
    e = x1d_m - x1_m
    e_dot = x2d_m_s - x2_m_s
    m = params.model.mass_kg
    return float(
        m * (x2d_dot_m_s2 + params.kd * e_dot + params.kp * e) + drag_force(params.model, x2_m_s)
    )


def nominal_surge_force(
    params: NominalParams,
    x1_m: float,
    x2_m_s: float,
    x1d_m: float,
    x2d_m_s: float,
    x2d_dot_m_s2: float,
    tau_hat_n: float,
) -> float:
    """u_nom = u_pd - tau_hat (eq. 17 with the sign of docs/decisions.md D3) [N].

    Without feed-forward (``disturbance_feedforward = False``) this is u_pd alone.
    """
    u_pd = pd_surge_force(params, x1_m, x2_m_s, x1d_m, x2d_m_s, x2d_dot_m_s2)
    return u_pd - tau_hat_n if params.disturbance_feedforward else u_pd
