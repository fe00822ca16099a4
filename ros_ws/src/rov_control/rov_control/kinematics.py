"""Euler-angle kinematics needed on the controller side (Fossen 2021 section 2.2).

rov_control must not import rov_sim (real vehicles replace the simulator), so the few lines of
kinematics the controllers need live here. zyx convention, eta = [N, E, D, phi, theta, psi].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def rotation_body_to_ned(phi: float, theta: float, psi: float) -> NDArray[np.float64]:
    """R_b^n(Theta_nb), Fossen 2021 eq. (2.18)."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def attitude_rate_matrix(phi: float, theta: float) -> NDArray[np.float64]:
    """T_Theta, Fossen 2021 eq. (2.28): Theta_dot = T omega; singular at |theta| = pi/2."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, tth = np.cos(theta), np.tan(theta)
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def jacobian(eta: ArrayLike) -> NDArray[np.float64]:
    """J_Theta(eta), Fossen 2021 eq. (2.40): eta_dot = J(eta) nu."""
    eta = np.asarray(eta, dtype=float)
    j = np.zeros((6, 6))
    j[:3, :3] = rotation_body_to_ned(eta[3], eta[4], eta[5])
    j[3:, 3:] = attitude_rate_matrix(eta[3], eta[4])
    return j


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Map to [-pi, pi) so that yaw errors take the short way round."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
