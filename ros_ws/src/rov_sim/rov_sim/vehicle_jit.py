"""The vehicle's state derivative in scalar form and the plant's RK4 step, compiled with numba.

The plant's fixed-step RK4 calls the vehicle's state derivative four times per physics step; in
Python floats one call costs about 12 us, which is a fifth of the plant's time budget for the
paper case. This module is the one scalar implementation (``VehicleModel.state_derivative`` calls
it), compiled with numba (IEEE double, no fast-math, so no reassociation or fused multiply-add),
with a whole RK4 step around it: one call per physics step. tests/test_vehicle_model.py holds it
equal to the readable matrix form of ``VehicleModel`` to 1e-12; without numba the same functions
run as Python.

Parameter vector (``pack_params``): m, X_u, Y_v, Z_w, K_p, M_q, N_r (added), I_x, I_y, I_z,
damping linear (6), quadratic (6), cubic (6), W - B, z_b B, rho V, 1 / M_ii (6).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rov_msgs_py.jit import AVAILABLE, njit

from rov_sim.wave_kernel import airy_point

__all__ = [
    "AVAILABLE",
    "attachment_coupling",
    "hydrodynamic_forces",
    "pack_params",
    "rk4_step",
    "rk4_step_in_sea",
    "rk4_step_water",
    "state_derivative",
]


def pack_params(model: Any) -> np.ndarray:
    """The parameter vector of a ``rov_sim.vehicle.VehicleModel`` (module doc)."""
    return np.array(
        [
            model._m,
            model._xu,
            model._yv,
            model._zw,
            model._kp,
            model._mq,
            model._nr,
            model._ix,
            model._iy,
            model._iz,
            *model._dl,
            *model._dq,
            *model._dc,
            model.weight_n - model.buoyancy_n,
            model._zb_b,
            model._rho_v,
            *model._minv,
        ],
        dtype=np.float64,
    )


@njit(cache=True)
def state_derivative(
    x: np.ndarray, vw: np.ndarray, aw: np.ndarray, tau: np.ndarray, prm: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """VehicleModel.state_derivative on arrays: x (12,), vw, aw (3,), tau (6,), prm (37,)."""
    phi, th, psi = x[3], x[4], x[5]
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(th), math.sin(th)
    cp, sp = math.cos(psi), math.sin(psi)
    r11, r12, r13 = cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st
    r21, r22, r23 = sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf
    r31, r32, r33 = -st, ct * sf, ct * cf
    out = np.empty(12)
    out[0] = r11 * u + r12 * v + r13 * w
    out[1] = r21 * u + r22 * v + r23 * w
    out[2] = r31 * u + r32 * v + r33 * w
    qr = sf * q + cf * r
    out[3] = p + qr * st / ct
    out[4] = cf * q - sf * r
    out[5] = qr / ct
    vx, vy, vz = vw[0], vw[1], vw[2]
    ax, ay, az = aw[0], aw[1], aw[2]
    cx = r11 * vx + r21 * vy + r31 * vz
    cy = r12 * vx + r22 * vy + r32 * vz
    cz = r13 * vx + r23 * vy + r33 * vz
    bx = r11 * ax + r21 * ay + r31 * az
    by = r12 * ax + r22 * ay + r32 * az
    bz = r13 * ax + r23 * ay + r33 * az
    ur, vr, wr = u - cx, v - cy, w - cz
    m = prm[0]
    xu, yv, zw = prm[1], prm[2], prm[3]
    kp, mq, nr = prm[4], prm[5], prm[6]
    ix, iy, iz = prm[7], prm[8], prm[9]
    a1, a2, a3 = xu * ur, yv * vr, zw * wr
    f1 = -m * (q * w - r * v) - (q * a3 - r * a2)
    f2 = -m * (r * u - p * w) - (r * a1 - p * a3)
    f3 = -m * (p * v - q * u) - (p * a2 - q * a1)
    f4 = -(iz - iy) * q * r - (vr * a3 - wr * a2) - (nr - mq) * q * r
    f5 = -(ix - iz) * r * p - (wr * a1 - ur * a3) - (kp - nr) * r * p
    f6 = -(iy - ix) * p * q - (ur * a2 - vr * a1) - (mq - kp) * p * q
    f1 -= (prm[10] + prm[16] * abs(ur) + prm[22] * ur * ur) * ur
    f2 -= (prm[11] + prm[17] * abs(vr) + prm[23] * vr * vr) * vr
    f3 -= (prm[12] + prm[18] * abs(wr) + prm[24] * wr * wr) * wr
    f4 -= (prm[13] + prm[19] * abs(p) + prm[25] * p * p) * p
    f5 -= (prm[14] + prm[20] * abs(q) + prm[26] * q * q) * q
    f6 -= (prm[15] + prm[21] * abs(r) + prm[27] * r * r) * r
    wmb = prm[28]
    zbb = prm[29]
    f1 -= wmb * st
    f2 += wmb * ct * sf
    f3 += wmb * ct * cf
    f4 += zbb * ct * sf
    f5 += zbb * st
    rv = prm[30]
    f1 += rv * bx + xu * (bx - (q * cz - r * cy))
    f2 += rv * by + yv * (by - (r * cx - p * cz))
    f3 += rv * bz + zw * (bz - (p * cy - q * cx))
    out[6] = (tau[0] + f1) * prm[31]
    out[7] = (tau[1] + f2) * prm[32]
    out[8] = (tau[2] + f3) * prm[33]
    out[9] = (tau[3] + f4) * prm[34]
    out[10] = (tau[4] + f5) * prm[35]
    out[11] = (tau[5] + f6) * prm[36]
    return out


@njit(cache=True)
def rk4_step(x: np.ndarray, inp: np.ndarray, h: float, prm: np.ndarray) -> np.ndarray:
    """One classical RK4 step of the plant (rov_sim.plant, _physics_step) for x (12,).

    inp (36,): water velocity/acceleration at t, t + h/2, t + h (3 x [v (3), a (3)]), then the
    body wrench at t, t + h/2, t + h (3 x 6).
    """  # pragma: no cover - compiled
    hh = 0.5 * h
    k1 = state_derivative(x, inp[0:3], inp[3:6], inp[18:24], prm)
    x2 = np.empty(12)
    for i in range(12):
        x2[i] = x[i] + hh * k1[i]
    k2 = state_derivative(x2, inp[6:9], inp[9:12], inp[24:30], prm)
    for i in range(12):
        x2[i] = x[i] + hh * k2[i]
    k3 = state_derivative(x2, inp[6:9], inp[9:12], inp[24:30], prm)
    for i in range(12):
        x2[i] = x[i] + h * k3[i]
    k4 = state_derivative(x2, inp[12:15], inp[15:18], inp[30:36], prm)
    h6 = h / 6.0
    out = np.empty(12)
    for i in range(12):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return out


@njit(cache=True)
def rk4_step_water(
    x: np.ndarray,
    water0: np.ndarray,
    water1: np.ndarray,
    tau: np.ndarray,
    h: float,
    prm: np.ndarray,
) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`rk4_step` with the water at t + h/2 from the cubic Hermite interpolant of the water
    at t and t + h (rov_sim.plant._hermite_midpoint, the same arithmetic to the bit).

    water0, water1 (6,): [velocity (3), acceleration (3)] NED at t and t + h; tau (18,): the body
    wrench at t, t + h/2, t + h.
    """
    inp = np.empty(36)
    for i in range(3):
        v0, a0, v1, a1 = water0[i], water0[3 + i], water1[i], water1[3 + i]
        inp[i], inp[3 + i] = v0, a0
        inp[6 + i] = 0.5 * (v0 + v1) + 0.125 * h * (a0 - a1)
        inp[9 + i] = 1.5 / h * (v1 - v0) - 0.25 * (a0 + a1)
        inp[12 + i], inp[15 + i] = v1, a1
    for i in range(18):
        inp[18 + i] = tau[i]
    return rk4_step(x, inp, h, prm)


@njit(cache=True)
def attachment_coupling(
    x: np.ndarray, r_att: np.ndarray, force_ned: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """The tether's rigid-body coupling at the attachment point r_att (3,, body) for x (12,).

    Returns (12,): the body wrench about the origin of the point force force_ned (NED),
    [R^T F; r_att x R^T F], then the attachment's NED position p + R r_att and velocity
    R (v + omega x r_att) (Fossen 2021 Sec. 2.2.1 (zyx R) and Sec. 3.1 (velocity of a point of a
    rigid body)). One compiled call replaces about ten small numpy operations per physics step.
    """
    cf, sf = math.cos(x[3]), math.sin(x[3])
    ct, st = math.cos(x[4]), math.sin(x[4])
    cp, sp = math.cos(x[5]), math.sin(x[5])
    r11, r12, r13 = cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st
    r21, r22, r23 = sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf
    r31, r32, r33 = -st, ct * sf, ct * cf
    rx, ry, rz = r_att[0], r_att[1], r_att[2]
    fn, fe, fd = force_ned[0], force_ned[1], force_ned[2]
    fx = r11 * fn + r21 * fe + r31 * fd
    fy = r12 * fn + r22 * fe + r32 * fd
    fz = r13 * fn + r23 * fe + r33 * fd
    out = np.empty(12)
    out[0], out[1], out[2] = fx, fy, fz
    out[3] = ry * fz - rz * fy
    out[4] = rz * fx - rx * fz
    out[5] = rx * fy - ry * fx
    out[6] = x[0] + r11 * rx + r12 * ry + r13 * rz
    out[7] = x[1] + r21 * rx + r22 * ry + r23 * rz
    out[8] = x[2] + r31 * rx + r32 * ry + r33 * rz
    p, q, r = x[9], x[10], x[11]
    bu = x[6] + q * rz - r * ry
    bv = x[7] + r * rx - p * rz
    bw = x[8] + p * ry - q * rx
    out[9] = r11 * bu + r12 * bv + r13 * bw
    out[10] = r21 * bu + r22 * bv + r23 * bw
    out[11] = r31 * bu + r32 * bv + r33 * bw
    return out


@njit(cache=True)
def hydrodynamic_forces(
    x: np.ndarray, water: np.ndarray, current_ned: np.ndarray, m_diag: np.ndarray, prm: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """(3, 6) body forces F = M nu_dot(tau = 0) of the vehicle at x (12,) for three waters:
    the full water (water (6,) = [current + wave velocity, wave acceleration] NED), the current
    alone (current_ned (3,), no acceleration) and calm water; the plant's disturbance
    decomposition (rov_sim.plant.output). One call instead of three of state_derivative.
    """
    no_tau = np.zeros(6)
    still = np.zeros(3)
    out = np.empty((3, 6))
    full = state_derivative(x, water[0:3], water[3:6], no_tau, prm)
    cur = state_derivative(x, current_ned, still, no_tau, prm)
    calm = state_derivative(x, still, still, no_tau, prm)
    for i in range(6):
        out[0, i] = m_diag[i] * full[6 + i]
        out[1, i] = m_diag[i] * cur[6 + i]
        out[2, i] = m_diag[i] * calm[6 + i]
    return out


@njit(cache=True)
def rk4_step_in_sea(
    x: np.ndarray,
    water_start: np.ndarray,
    t: float,
    h: float,
    current_6: np.ndarray,
    sea: tuple,
    tau: np.ndarray,
    prm: np.ndarray,
) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`rk4_step_water` with the water at the step-start origin x[:3] taken from the sea:
    current_6 + the waves of ``wave_kernel.airy_point`` (``sea``: its arguments after the
    times, as ``WaveField`` holds them) at t + h, and at t too unless water_start (6,) holds
    it already (NaN in water_start[0]: evaluate). The same calls and arithmetic as the plant's
    Python path (rov_sim.plant._physics_step), in one dispatch.
    """
    reuse = not math.isnan(water_start[0])
    times = np.empty(1 if reuse else 2)
    if reuse:
        times[0] = t + h
    else:
        times[0], times[1] = t, t + h
    waves = np.empty((times.shape[0], 6))
    airy_point(x[0:3].copy(), times, sea[0], sea[1], sea[2], sea[3], sea[4], waves)
    water1 = waves[-1] + current_6
    water0 = water_start if reuse else waves[0] + current_6
    return rk4_step_water(x, water0, water1, tau, h, prm)
