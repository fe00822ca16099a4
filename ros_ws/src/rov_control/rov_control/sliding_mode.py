"""Sliding-mode control of sway, heave, roll, pitch and yaw (paper Section IV, refs [26], [28]).

The paper only says the five non-surge DOFs are "stabilized on the reference by a sliding mode
controller"; it gives no gains. This is the standard first-order sliding surface with a boundary
layer (Slotine & Li 1991, ch. 7.1-7.2; Fossen 2021 section 16.1, with the per-DOF decoupled form),
written in the NED / Euler-angle coordinates in which the references are given:

    e = eta_d - eta (angles wrapped),  e_dot = eta_d_dot - J(eta) nu,  s = e_dot + lambda e
    tau_eta,i = M_ii (eta_d_ddot,i + lambda_i e_dot,i) + K_i sat(s_i / phi_i)
    tau = J(eta)^T tau_eta + [D(nu) nu + g(eta)]_{non-surge rows}

* M_ii = m + m_a (sway, heave) or I + I_a (roll, pitch, yaw), Tab. III (docs/decisions.md D2); the
  NED-coordinate inertia J^-T M J^-1 is taken as its small-angle diagonal.
* The damping compensation is D(nu) nu with the Tab. IV coefficients on the measured body
  velocity (default ``damping_compensation: measured``). Off the sliding surface it cancels the
  drag that opposes a wave's push (a wave lifting the vehicle at 2 m/s: the saturated heave
  thrust then pushes with the wave). ``reference`` applies the damping at the measured velocity
  to Slotine & Li's reference velocity nu_r = R^T (eta_d_dot + lambda e) in sway and heave (the
  attitude rows keep D(nu) nu; on the surface nu_r = nu), which never does that; measured over 8
  seeds at the shallow end in Hs 3.5 m it held the band less well (2 of 8 seeds against 3 of 8,
  worst 432 mm beyond delta_2 against 38 mm): the harder heave thrust leaves the vertical
  thrusters less room for the attitude (docs/model_control.md). The relative velocity is unknown
  to the controller; the current is left to the robust term.
* sat() with boundary layer phi replaces sign() to limit chatter (Slotine & Li 7.2); inside the
  layer the robust term is a proportional gain K/phi on s.
* J^T maps the generalized NED forces to the body wrench (power balance tau . nu = tau_eta .
  eta_dot, Fossen 2021 section 2.2); rov_control keeps its own copy of J (no rov_sim import).
* Restoring compensation g(eta) (Fossen 2021 eq. 4.6) is optional and on by default.

Combination with the surge chain: the body-x entry of the returned wrench is 0. Surge is the
Lyapunov law (15)-(17) filtered by the CBF (25); anything the SMC would put on body x (only
non-zero for non-zero attitude) is reported as ``discarded_body_x_n`` and not applied, so that
no surge force bypasses the safety filter. The full wrench is [u_safe, tau_smc[1:]].

``control.mode: sliding_mode`` (the comparison study, docs/results.md) replaces the Lyapunov law
and the filter on surge by the same law on x1 (:func:`surge_sliding_mode_force`): s = e_dot +
lambda e, u = m (x1d_ddot + lambda e_dot) + d(x2) x2 + K sat(s / phi) - tau_hat, with the surge
design model (5)-(6) for m and d and the observer's estimate fed forward as in eq. (17) (D3) when
``control.nominal.disturbance_feedforward`` is on. Defaults: the sway row's lambda, K and phi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rov_msgs_py.kinematics import (
    attitude_rate_matrix,
    cross,
    rotation_body_to_ned,
)
from rov_msgs_py.param_schema import Section, param

from rov_control.surge_model import SurgeModelParams, drag_force

SECTION = "control.sliding_mode"
DOFS = ("sway", "heave", "roll", "pitch", "yaw")
_IDX = np.arange(1, 6)  # indices of the five DOFs in eta / nu / tau
_TWO_PI = 2.0 * np.pi  # kinematics.wrap_angle's period, the same float


@dataclass(frozen=True)
class SlidingModeParams(Section):
    """Per-DOF tuples ordered sway, heave, roll, pitch, yaw. Gains are this project's choice."""

    SECTION: ClassVar[str] = "control.sliding_mode"
    # Tab. III: m + m_a,y, m + m_a,z, I_xx + I_a, I_yy + I_a, I_zz + I_a (kg, kg m^2).
    inertia: tuple[float, ...] = param(
        (257.36, 445.74, 153.91, 154.47, 164.02), "rigid-body + added inertia (Tab. III)",
        "kg, kg m^2", gt=0, length=5,
    )  # fmt: skip
    # Tab. IV (docs/decisions.md, drag): force = (lin + quad |v| + cubic v^2) v.
    damping_linear: tuple[float, ...] = param(
        (31.17, 371.3, 0.0, 0.0, 0.0), "linear damping (Tab. IV)", "N s/m, N m s", ge=0, length=5
    )
    damping_quadratic: tuple[float, ...] = param(
        (189.5, 900.1, 237.9, 237.9, 237.9), "quadratic damping (Tab. IV)", "N s^2/m^2",
        ge=0, length=5,
    )  # fmt: skip
    damping_cubic: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 0.0, 0.0),
        "cubic damping (zero: heave is quadratic + linear, D1)",
        "N s^3/m^3",
        ge=0,
        length=5,
    )
    # Sliding-surface slope [1/s]: error time constant 1 s in translation, 0.5 s in attitude.
    lambda_per_s: tuple[float, ...] = param(
        (1.0, 1.0, 2.0, 2.0, 2.0), "sliding-surface slope", "1/s", gt=0, length=5, runtime=True
    )
    # Robust gain K [N, N m]: above the slowly varying residual after the observer-free model
    # (current drag on sway ~ 20 N, tether and wave loads of the order of 100 N near the surface).
    gain: tuple[float, ...] = param(
        (200.0, 300.0, 30.0, 30.0, 30.0), "robust gain K", "N, N m", ge=0, length=5, runtime=True
    )
    # Boundary layer phi on s [m/s, rad/s]: K/phi is a 15 Hz-stable gain on s (K T / (phi M) < 1).
    boundary_layer: tuple[float, ...] = param(
        (0.1, 0.1, 0.1, 0.1, 0.1), "boundary layer phi on s", "m/s, rad/s", gt=0, length=5,
        runtime=True,
    )  # fmt: skip
    # Surge row, used only in control.mode: sliding_mode (the sway row's values).
    surge_lambda_per_s: float = param(
        1.0, "surge sliding-surface slope (mode sliding_mode)", "1/s", gt=0, runtime=True
    )
    surge_gain_n: float = param(
        200.0, "surge robust gain K (mode sliding_mode)", "N", ge=0, runtime=True
    )
    surge_boundary_layer_m_s: float = param(
        0.1, "surge boundary layer phi on s (mode sliding_mode)", "m/s", gt=0, runtime=True
    )
    restoring_compensation: bool = param(True, "cancel the restoring forces g(eta)")
    damping_compensation: str = param(
        "measured", "measured: D(nu) nu; reference: D(nu) nu_r in sway and heave (Slotine & Li)",
        choices=("measured", "reference"),
    )  # fmt: skip
    weight_n: float = param(1315.2908, "W = m g (Tab. III)", "N", ge=0)
    buoyancy_n: float = param(1315.88, "B = rho g V (Tab. III)", "N", ge=0)
    cog_body_m: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), "centre of gravity in the body frame", "m", length=3
    )
    cob_body_m: tuple[float, float, float] = param(
        (0.0, 0.0, -0.012), "centre of buoyancy in the body frame (0.012 m above, FSD)", "m",
        length=3,
    )  # fmt: skip
    # |tau_i| limits for sway..yaw, control.thrust_limits[1:] (docs/decisions.md); None = off.
    thrust_limits: tuple[float, ...] | None = param(
        (500.0, 500.0, 100.0, 100.0, 100.0), "from control.thrust_limits[1:]", "N, N m",
        gt=0, length=5, derived=True,
    )  # fmt: skip

    def check(self) -> None:
        lim = self.thrust_limits
        if lim is not None:
            if len(lim) != 5 or not all(math.isfinite(v) and v > 0 for v in lim):
                raise ValueError(f"control.thrust_limits[1:] = {list(lim)}: must be 5 numbers > 0")
            object.__setattr__(self, "thrust_limits", tuple(float(v) for v in lim))


@dataclass(frozen=True)
class SlidingModeOutput:
    tau_body: NDArray[np.float64]  # (6,), body-x entry 0 (surge belongs to the CBF chain)
    sliding_variable: NDArray[np.float64]  # (6,) s, entry 0 unused (0)
    saturated: NDArray[np.bool_]  # (6,), entry 0 False
    discarded_body_x_n: float


def restoring_force(
    params: SlidingModeParams, eta: ArrayLike, rot: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """g(eta), Fossen 2021 eq. (4.6): weight and buoyancy, body frame, left-hand side of (4.1).

    ``rot``: R_b^n of eta's attitude if the caller has it (rotation_body_to_ned's array, not a
    view: the same operands, so the same products)."""
    eta = np.asarray(eta, dtype=float)
    if rot is None:
        rot = rotation_body_to_ned(eta[3], eta[4], eta[5])
    r_ned_to_body = rot.T
    f_w = r_ned_to_body @ np.array([0.0, 0.0, params.weight_n])
    f_b = r_ned_to_body @ np.array([0.0, 0.0, -params.buoyancy_n])
    force = f_w + f_b
    moment = cross(params.cog_body_m, f_w) + cross(params.cob_body_m, f_b)
    return -np.concatenate([force, moment])


def damping_force(params: SlidingModeParams, nu: ArrayLike) -> NDArray[np.float64]:
    """Diagonal D(nu) nu for sway..yaw (Tab. IV, docs/decisions.md D1); surge row 0."""
    v = np.asarray(nu, dtype=float)[_IDX]
    lin = np.asarray(params.damping_linear)
    quad = np.asarray(params.damping_quadratic)
    cub = np.asarray(params.damping_cubic)
    out = np.zeros(6)
    out[_IDX] = (lin + quad * np.abs(v) + cub * v * v) * v
    return out


def damping_matrix_force(
    params: SlidingModeParams, nu: ArrayLike, nu_r: ArrayLike
) -> NDArray[np.float64]:
    """D(nu) nu_r for sway..yaw: the diagonal damping at the measured velocity applied to the
    reference velocity (Slotine & Li 1991 ch. 9.2; Fossen 2021 section 16.1); surge row 0."""
    v = np.asarray(nu, dtype=float)[_IDX]
    lin = np.asarray(params.damping_linear)
    quad = np.asarray(params.damping_quadratic)
    cub = np.asarray(params.damping_cubic)
    out = np.zeros(6)
    out[_IDX] = (lin + quad * np.abs(v) + cub * v * v) * np.asarray(nu_r, dtype=float)[_IDX]
    return out


class SlidingModeController:
    """Stateless 5-DOF SMC; :meth:`compute` once per sample."""

    def __init__(self, params: SlidingModeParams) -> None:
        self.params = params
        self._lam = np.array(params.lambda_per_s)
        # Per DOF sway..yaw as floats, for compute().
        rows = (params.lambda_per_s, params.inertia, params.gain, params.boundary_layer)
        self._rows = tuple(zip(*rows, strict=True))
        self._damping = tuple(
            zip(params.damping_linear, params.damping_quadratic, params.damping_cubic, strict=True)
        )

    def compute(
        self,
        eta: ArrayLike,
        nu: ArrayLike,
        eta_ref: ArrayLike,
        eta_ref_dot: ArrayLike,
        eta_ref_ddot: ArrayLike,
    ) -> SlidingModeOutput:
        # On floats per DOF (a numpy operation on five elements costs more than its
        # arithmetic): the operations of the array form of the module docstring (kept as
        # tests/reference_sliding_mode.py), element by element in the same order, and the same
        # matrix products, so the same numbers (tests/test_control_sliding_mode.py).
        p = self.params
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        e_l, n_l = eta.tolist(), nu.tolist()
        r_l = np.asarray(eta_ref, dtype=float).tolist()
        rd_l = np.asarray(eta_ref_dot, dtype=float).tolist()
        rdd_l = np.asarray(eta_ref_ddot, dtype=float).tolist()
        # J(eta) built here around R_b^n, which the restoring force below reuses (one rotation
        # a sample instead of two; kinematics.J's operations).
        rot = rotation_body_to_ned(eta[3], eta[4], eta[5])
        j = np.zeros((6, 6))
        j[:3, :3] = rot
        j[3:, 3:] = attitude_rate_matrix(eta[3], eta[4])
        jn = (j @ nu).tolist()
        e = [r - x for r, x in zip(r_l, e_l, strict=True)]
        e[3:] = [(a + math.pi) % _TWO_PI - math.pi for a in e[3:]]  # kinematics.wrap_angle
        e_dot = [rd - q for rd, q in zip(rd_l, jn, strict=True)]
        s = [0.0] * 6
        tau_eta = [0.0] * 6  # surge row left at 0: not this controller's axis
        for k, (lam, inertia, gain, phi) in enumerate(self._rows, start=1):
            s[k] = e_dot[k] + lam * e[k]
            sat = min(max(s[k] / phi, -1.0), 1.0)
            tau_eta[k] = inertia * (rdd_l[k] + lam * e_dot[k]) + gain * sat
        if p.damping_compensation == "reference":
            # Slotine & Li's reference velocity nu_r = J^-1 (eta_d_dot + lambda e): D(nu) nu_r
            # equals D(nu) nu on the sliding surface and, off it, never cancels the drag that
            # opposes an unwanted motion (a wave lifting the vehicle at 2 m/s: D(nu) nu would
            # command the saturated heave thrust upward, with the wave).
            # Translations only: the attitude rows keep D(nu) nu (their reference velocity goes
            # through T_Theta^-1, singular at 90 deg of pitch). Kept in array form.
            eta_r_dot = np.asarray(eta_ref_dot, dtype=float).copy()
            eta_r_dot[_IDX] += self._lam * np.array(e)[_IDX]
            nu_r = nu.copy()
            nu_r[:3] = rotation_body_to_ned(eta[3], eta[4], eta[5]).T @ eta_r_dot[:3]
            damping = damping_matrix_force(p, nu, nu_r).tolist()
        else:
            damping = [0.0] * 6
            for k, (lin, quad, cub) in enumerate(self._damping, start=1):
                v = n_l[k]
                damping[k] = (lin + quad * abs(v) + cub * v * v) * v
        tau = [a + d for a, d in zip((j.T @ np.array(tau_eta)).tolist(), damping, strict=True)]
        if p.restoring_compensation:
            g = restoring_force(p, eta, rot).tolist()
            tau = [tau[0] + g[0] * 0.0, *(a + b for a, b in zip(tau[1:], g[1:], strict=True))]
        discarded = tau[0]
        tau[0] = 0.0
        saturated = [False] * 6
        if p.thrust_limits is not None:
            for k, lim in enumerate(p.thrust_limits, start=1):
                saturated[k] = abs(tau[k]) >= lim
                tau[k] = min(max(tau[k], -lim), lim)
        return SlidingModeOutput(np.array(tau), np.array(s), np.array(saturated), discarded)


def surge_sliding_mode_force(
    params: SlidingModeParams,
    model: SurgeModelParams,
    x1_m: float,
    x2_m_s: float,
    x1d_m: float,
    x2d_m_s: float,
    x2d_dot_m_s2: float,
    tau_hat_n: float = 0.0,
) -> float:
    """Boundary-layer SMC of surge on the design model (5)-(6) [N] (``control.mode:
    sliding_mode``): m (x1d_ddot + lambda e_dot) + d(x2) x2 + K sat(s / phi) - tau_hat."""
    e = x1d_m - x1_m
    e_dot = x2d_m_s - x2_m_s
    lam = params.surge_lambda_per_s
    s = e_dot + lam * e
    sat = min(1.0, max(-1.0, s / params.surge_boundary_layer_m_s))
    u = (
        model.mass_kg * (x2d_dot_m_s2 + lam * e_dot)
        + float(drag_force(model, x2_m_s))
        + params.surge_gain_n * sat
    )
    return float(u - tau_hat_n)
