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

__all__ = ["AVAILABLE", "pack_params", "rk4_step", "state_derivative"]

try:  # pragma: no cover - exercised by whichever environment runs the tests
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def njit(*_a: Any, **_k: Any) -> Any:
        def wrap(f: Any) -> Any:
            return f

        return wrap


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
