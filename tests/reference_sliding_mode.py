"""The 5-DOF sliding-mode law in the array form of rov_control.sliding_mode's module docstring:
the reference of tests/test_control_sliding_mode.py, which checks that
``SlidingModeController.compute`` (per DOF on floats) gives the same numbers bit for bit.

Moved here unchanged from ``SlidingModeController.compute_reference`` (only the controller became
an argument and its arrays come from its parameters, as its constructor made them).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from rov_control.sliding_mode import (
    SlidingModeController,
    SlidingModeOutput,
    damping_force,
    damping_matrix_force,
    restoring_force,
)
from rov_msgs_py.kinematics import J, rotation_body_to_ned, wrap_angle

_IDX = np.arange(1, 6)  # indices of the five DOFs in eta / nu / tau


def compute_reference(
    smc: SlidingModeController,
    eta: ArrayLike,
    nu: ArrayLike,
    eta_ref: ArrayLike,
    eta_ref_dot: ArrayLike,
    eta_ref_ddot: ArrayLike,
) -> SlidingModeOutput:
    """``smc.compute`` in the array form of the module docstring."""
    params = smc.params
    lam = np.array(params.lambda_per_s)
    inertia = np.array(params.inertia)
    gain = np.array(params.gain)
    phi = np.array(params.boundary_layer)
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    eta_ref = np.asarray(eta_ref, dtype=float)
    j = J(np.asarray(eta, dtype=float))
    e = eta_ref - eta
    e[3:] = wrap_angle(e[3:])
    e_dot = np.asarray(eta_ref_dot, dtype=float) - j @ nu
    s = np.zeros(6)
    s[_IDX] = e_dot[_IDX] + lam * e[_IDX]
    tau_eta = np.zeros(6)  # surge row left at 0: not this controller's axis
    tau_eta[_IDX] = inertia * (
        np.asarray(eta_ref_ddot, dtype=float)[_IDX] + lam * e_dot[_IDX]
    ) + gain * np.clip(s[_IDX] / phi, -1.0, 1.0)
    if params.damping_compensation == "reference":
        # Slotine & Li's reference velocity nu_r = J^-1 (eta_d_dot + lambda e), translations
        # only (rov_control.sliding_mode.SlidingModeController.compute says why).
        eta_r_dot = np.asarray(eta_ref_dot, dtype=float).copy()
        eta_r_dot[_IDX] += lam * e[_IDX]
        nu_r = np.asarray(nu, dtype=float).copy()
        nu_r[:3] = rotation_body_to_ned(eta[3], eta[4], eta[5]).T @ eta_r_dot[:3]
        tau = j.T @ tau_eta + damping_matrix_force(params, nu, nu_r)
    else:
        tau = j.T @ tau_eta + damping_force(params, nu)
    if params.restoring_compensation:
        tau += restoring_force(params, eta) * np.r_[0.0, np.ones(5)]
    discarded = float(tau[0])
    tau[0] = 0.0
    saturated = np.zeros(6, dtype=bool)
    if params.thrust_limits is not None:
        lim = np.array(params.thrust_limits)
        saturated[_IDX] = np.abs(tau[_IDX]) >= lim
        tau[_IDX] = np.clip(tau[_IDX], -lim, lim)
    return SlidingModeOutput(tau, s, saturated, discarded)
