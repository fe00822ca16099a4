"""The Airy kinematics sum of ``rov_sim.waves.WaveField`` at one point, compiled with numba.

The plant asks the sea for the water velocity and acceleration at the vehicle origin at t and
t + h every physics step (60 Hz). Each query is a sum over the m = 360 regular components of the
paper's sea; in numpy it takes about twenty array operations whose call overhead (about 30 us a
query) outweighs their arithmetic (a few us). This module does the same sum as compiled loops
with no temporary arrays beyond four (m,) scratch rows.

The sum is the one of ``WaveField.kinematics`` (Airy finite-depth theory, DNV-RP-C205 (2021)
Table 3-1; Fossen 2021 section 10.2), per component j with
chi = k_j (N cos beta_j + E sin beta_j) - omega_j t + phi_j and D clipped to [0, d]:

    horizontal velocity   a omega cosh(k(d - D)) / sinh(kd) cos(chi) (cos beta, sin beta)
    D velocity           -a omega sinh(k(d - D)) / sinh(kd) sin(chi)
    horizontal accel.     a omega^2 cosh(k(d - D)) / sinh(kd) sin(chi) (cos beta, sin beta)
    D acceleration        a omega^2 sinh(k(d - D)) / sinh(kd) cos(chi)

with cosh(k(d - D)) / sinh(kd) = (e^{-kD} + e^{-k(2d - D)}) / (1 - e^{-2kd}) (and the minus sign
for sinh), the overflow-free form; 1 / (1 - e^{-2kd}) is folded into the amplitudes.

Two savings over the array form, both exact identities:
- the depth profiles are formed once per query (the point is fixed), in float64;
- cos and sin of chi are evaluated at the first time only; at a later time t0 + dt they follow
  from chi(t0 + dt) = chi(t0) - omega dt by the angle-difference identities, with cos / sin of
  omega dt kept in a cache for the last dt (the plant's dt is always the physics step h).
The phase is formed and reduced to one cycle in float64 as in numpy; with ``trig32`` (the field's
``trig_precision = "float32"``) cos and sin of chi are evaluated in float32, everything else in
float64. Against the numpy path the results agree to 2e-6 of the magnitude (float32) or 2e-11
(float64: over a 3 h record the phases, thousands of cycles, are formed along two routes), not to
the bit: the order of the sum differs (tests/test_waves_model.py). Compiled without fast-math;
without numba the same function runs as Python (slowly, for tests only).
"""

from __future__ import annotations

import math

import numpy as np
from rov_msgs_py.jit import AVAILABLE, njit

__all__ = ["AVAILABLE", "COMPONENT_ROWS", "airy_point"]

# The rows of airy_point's components array, in order.
COMPONENT_ROWS: tuple[str, ...] = (
    "k_n_cyc",
    "k_e_cyc",
    "phase_cyc",
    "omega_cyc",
    "k_rad_m",
    "exp_2kd",
    "amp_v",
    "cos_beta",
    "sin_beta",
    "omega_rad_s",
)


_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def airy_point(
    point: np.ndarray,
    times: np.ndarray,
    components: np.ndarray,
    depth_m: float,
    trig32: bool,
    rotation: np.ndarray,
    rotation_dt: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Velocity and acceleration (NED) into out (k, 6) at one point (3,) for times (k,).

    components (10, m), one row each (``COMPONENT_ROWS``): wave numbers per cycle along N and E
    (k cos beta / 2 pi, k sin beta / 2 pi), phase and frequency in cycles, k, e^{-2kd},
    amp_v = a omega / (1 - e^{-2kd}), cos and sin of the direction, omega; one array keeps the
    call's dispatch cost low. rotation (2, m) and rotation_dt (1,) are the caller's cache of
    cos / sin(omega dt) for the last time offset dt used (module doc).
    """
    k_n_cyc, k_e_cyc = components[0], components[1]
    phase_cyc, omega_cyc = components[2], components[3]
    k_rad_m, exp_2kd, amp_v = components[4], components[5], components[6]
    cos_beta, sin_beta, omega_rad_s = components[7], components[8], components[9]
    m = k_rad_m.shape[0]
    depth = min(max(point[2], 0.0), depth_m)
    # Depth profiles once for the point. e^{-k(2d - D)} = e^{-2kd} / e^{-kD} saves one exponential
    # a component; where e^{-kD} underflows (kD > ~745), e^{-k(2d - D)} <= e^{-kD} is zero too.
    ch = np.empty(m)
    sh = np.empty(m)
    for j in range(m):
        e0 = math.exp(-k_rad_m[j] * depth)
        e1 = exp_2kd[j] / e0 if e0 > 0.0 else 0.0
        ch[j] = e0 + e1
        sh[j] = e0 - e1
    c0 = np.empty(m)
    s0 = np.empty(m)
    space_n, space_e, t0 = point[0], point[1], times[0]
    for j in range(m):
        cyc = space_n * k_n_cyc[j] + space_e * k_e_cyc[j] + (phase_cyc[j] - omega_cyc[j] * t0)
        cyc -= np.rint(cyc)
        if trig32:
            chi32 = np.float32(_TWO_PI) * np.float32(cyc)
            c0[j] = math.cos(chi32)
            s0[j] = math.sin(chi32)
        else:
            chi = _TWO_PI * cyc
            c0[j] = math.cos(chi)
            s0[j] = math.sin(chi)
    for i in range(times.shape[0]):
        dt = times[i] - t0
        if i > 0 and dt != rotation_dt[0]:
            for j in range(m):
                cyc = omega_cyc[j] * dt
                cyc -= np.rint(cyc)
                rotation[0, j] = math.cos(_TWO_PI * cyc)
                rotation[1, j] = math.sin(_TWO_PI * cyc)
            rotation_dt[0] = dt
        vn = ve = vd = an = ae = ad = 0.0
        for j in range(m):
            if i == 0:
                c, s = c0[j], s0[j]
            else:
                # chi(t0 + dt) = chi(t0) - omega dt: the angle-difference identities.
                cr, sr = rotation[0, j], rotation[1, j]
                c = c0[j] * cr + s0[j] * sr
                s = s0[j] * cr - c0[j] * sr
            av = amp_v[j]
            horizontal_v = av * ch[j] * c
            horizontal_a = av * omega_rad_s[j] * ch[j] * s
            vn += horizontal_v * cos_beta[j]
            ve += horizontal_v * sin_beta[j]
            vd -= av * sh[j] * s
            an += horizontal_a * cos_beta[j]
            ae += horizontal_a * sin_beta[j]
            ad += av * omega_rad_s[j] * sh[j] * c
        out[i, 0] = vn
        out[i, 1] = ve
        out[i, 2] = vd
        out[i, 3] = an
        out[i, 4] = ae
        out[i, 5] = ad
