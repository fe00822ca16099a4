"""6-DOF kinematics with zyx Euler angles (paper eq. (1); Fossen 2021, Sec. 2.2).

eta = [N, E, D, phi, theta, psi] in map_ned, nu = [u, v, w, p, q, r] in base_link_fsd, so that
eta_dot = J(eta) nu with J = blockdiag(R_b^n(Theta), T_Theta(Theta)).

Scalar trigonometry through `math` and one array construction per matrix: these are called at the
physics rate, where a numpy ufunc on three elements costs more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "J",
    "J_inverse",
    "attitude_rate_matrix",
    "attitude_rate_matrix_inverse",
    "cross",
    "rotation_body_to_ned",
    "skew",
    "wrap_angle",
]


def skew(v: np.ndarray) -> np.ndarray:
    """S(v) with S(v) a = v x a; skew-symmetric, S = -S^T (Fossen 2021, Sec. 2.1, eq. (2.10))."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors; numpy.cross costs ~30 us per call through its axis handling."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rotation_body_to_ned(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_b^n = R_z(psi) R_y(theta) R_x(phi), the zyx convention (Fossen 2021, Sec. 2.2.1)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def attitude_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T_Theta: Theta_dot = T_Theta omega (Fossen 2021, Sec. 2.2.1); singular at theta = +-pi/2."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    if abs(cth) < 1e-12:
        raise ValueError(f"theta = {theta}: Euler-angle singularity (|theta| must be < pi/2)")
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def attitude_rate_matrix_inverse(phi: float, theta: float) -> np.ndarray:
    """T_Theta^-1: omega = T_Theta^-1 Theta_dot (Fossen 2021, Sec. 2.2.1), defined everywhere."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [1.0, 0.0, -sth],
            [0.0, cphi, cth * sphi],
            [0.0, -sphi, cth * cphi],
        ]
    )


def J(eta: np.ndarray) -> np.ndarray:
    """J(eta) = blockdiag(R_b^n, T_Theta): eta_dot = J(eta) nu (paper eq. (1); Fossen 2.2.1)."""
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_body_to_ned(eta[3], eta[4], eta[5])
    out[3:, 3:] = attitude_rate_matrix(eta[3], eta[4])
    return out


def J_inverse(eta: np.ndarray) -> np.ndarray:
    """J(eta)^-1 = blockdiag(R^T, T_Theta^-1): R is orthonormal, T has a closed-form inverse."""
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_body_to_ned(eta[3], eta[4], eta[5]).T
    out[3:, 3:] = attitude_rate_matrix_inverse(eta[3], eta[4])
    return out


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Map to [-pi, pi) so that heading errors take the short way round."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
