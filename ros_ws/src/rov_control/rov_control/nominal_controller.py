"""Lyapunov-based nominal surge controller, paper eq. (8)-(17) with DESIGN.md 6.3 and 6.5.

Derivation. With e = x1d - x1, e_dot = x2d - x2 (eq. 10-11), sigma = e_dot + c0 e (eq. 9) and
V = sigma^2 / 2 (eq. 8), the design model (5)-(6) gives

    sigma_dot = x2d_dot - x2_dot + c0 e_dot
              = x2d_dot - f2(x) - g2 (u + tau_dis) + c0 e_dot,   f2 = -d(x2) x2 / m, g2 = 1/m   (14)

Requiring sigma_dot = -(alpha / sqrt 2) sigma (eq. 12, 16) and solving for u with the estimate
tau_hat in place of tau_dis:

    u = m (x2d_dot + k_d e_dot + k_p e) + d(x2) x2 - tau_hat

so the paper's g(x)^{-1} is m and its "-f(x)" term contributes +d(x2) x2 (the drag is cancelled,
eq. 15). The estimate enters with a minus sign: eq. (7) drives tau_hat towards +tau_dis, and the
printed eq. (17) u_nom = u_pd + tau_hat would double the disturbance (DESIGN.md 6.3). With exact
cancellation the error obeys the linear ODE

    e_ddot + k_d e_dot + k_p e = 0

k_p = 10 and k_d = 3.17 are taken from Tab. V as gains in their own right: no real (c0, alpha)
give this pair through k_d = c0 + alpha/sqrt 2, k_p = alpha c0 / sqrt 2 (DESIGN.md 6.5).
(zeta = k_d / (2 sqrt k_p) = 0.50, omega_n = 3.16 rad/s.)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rov_control.surge_model import SurgeModelParams, drag_force
from rov_control.validation import (
    check_bool,
    check_non_negative,
    reject_unknown_keys,
    set_checked,
)

SECTION = "control.nominal"


@dataclass(frozen=True)
class NominalParams:
    kp: float = 10.0  # [1/s^2], Tab. V
    kd: float = 3.17  # [1/s], Tab. V
    # False for the observer_open_loop mode (Fig. 2): the estimate is computed but not fed forward.
    disturbance_feedforward: bool = True
    model: SurgeModelParams = field(default_factory=SurgeModelParams)

    def __post_init__(self) -> None:
        for key in ("kp", "kd"):
            set_checked(self, SECTION, key, check_non_negative)
        check_bool(f"{SECTION}.disturbance_feedforward", self.disturbance_feedforward)
        if not isinstance(self.model, SurgeModelParams):
            raise ValueError(f"{SECTION}.model = {self.model!r}: must be a SurgeModelParams")

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], model: SurgeModelParams | None = None
    ) -> NominalParams:
        reject_unknown_keys(SECTION, d, ("kp", "kd", "disturbance_feedforward"))
        return cls(**dict(d), model=model if model is not None else SurgeModelParams())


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
    """u_nom = u_pd - tau_hat (eq. 17 with the sign of DESIGN.md 6.3) [N].

    Without feed-forward (``disturbance_feedforward = False``) this is u_pd alone.
    """
    u_pd = pd_surge_force(params, x1_m, x2_m_s, x1d_m, x2d_m_s, x2d_dot_m_s2)
    return u_pd - tau_hat_n if params.disturbance_feedforward else u_pd
