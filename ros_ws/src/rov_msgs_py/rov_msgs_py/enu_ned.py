"""Frame math: NED/FSD (Fossen, marine REP draft) <-> ENU/FLU (REP-103 / REP-105), quaternions.

Pure numpy/scipy/math. World frames: `map_ned` (x North, y East, z Down) and `map` (x East, y North,
z Up). Body frames: `base_link_fsd` (x forward, y starboard, z down) and `base_link` (x forward,
y left/port, z up).

Both changes of basis are proper rotations (det = +1), so they apply unchanged to vectors and to
pseudo-vectors (angular velocity, torque):
- world: A = [[0, 1, 0], [1, 0, 0], [0, 0, -1]], a rotation of pi about (1, 1, 0)/sqrt(2);
- body:  B = diag(1, -1, -1), a rotation of pi about the body x axis.
Both are their own inverse (A A = B B = I), so one function serves each direction.

Attitude: Fossen (2021) section 2.2.1, zyx convention, R_b^n = R_z(psi) R_y(theta) R_x(phi)
(eq. 2.18), theta in (-pi/2, pi/2). Quaternions use the ROS field order (x, y, z, w) and are
returned with w >= 0 (q and -q are the same attitude). An attitude in the REP-103 family is
R_FLU^ENU = A R_FSD^NED B.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

# Change of basis NED -> ENU (and ENU -> NED): swap x/y, flip z.
A_NED_ENU: np.ndarray = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# Change of basis FSD -> FLU (and FLU -> FSD): flip y and z.
B_FSD_FLU: np.ndarray = np.diag([1.0, -1.0, -1.0])


def _vec3(v: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name}: must have last dimension 3, got shape {a.shape}")
    return a


# Permutation and sign flips only: done by indexing so that every conversion is bit-exact and
# its own inverse (no 0 * x + 1 * y rounding of a matrix product; -0.0 and NaN survive too).
def ned_to_enu(v_ned: np.ndarray) -> np.ndarray:
    """World vector (position, velocity, force, angular velocity ...) NED -> ENU."""
    v = _vec3(v_ned, "v_ned")
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def enu_to_ned(v_enu: np.ndarray) -> np.ndarray:
    """World vector ENU -> NED (A is its own inverse)."""
    return ned_to_enu(v_enu)


def fsd_to_flu(v_fsd: np.ndarray) -> np.ndarray:
    """Body vector (velocity, angular rate, force, torque, specific force) FSD -> FLU."""
    v = _vec3(v_fsd, "v_fsd")
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def flu_to_fsd(v_flu: np.ndarray) -> np.ndarray:
    """Body vector FLU -> FSD (B is its own inverse)."""
    return fsd_to_flu(v_flu)


def wrench_fsd_to_flu(tau_fsd: np.ndarray) -> np.ndarray:
    """Body wrench [X, Y, Z, K, M, N] FSD -> FLU; force and torque both rotate by B."""
    t = np.asarray(tau_fsd, dtype=np.float64)
    if t.shape[-1:] != (6,):
        raise ValueError(f"tau_fsd: must have last dimension 6, got shape {t.shape}")
    return np.concatenate([fsd_to_flu(t[..., :3]), fsd_to_flu(t[..., 3:])], axis=-1)


def wrench_flu_to_fsd(tau_flu: np.ndarray) -> np.ndarray:
    """Body wrench FLU -> FSD."""
    return wrench_fsd_to_flu(tau_flu)


def _block6(m3: np.ndarray) -> np.ndarray:
    t = np.zeros((6, 6))
    t[:3, :3] = m3
    t[3:, 3:] = m3
    return t


def _permute_covariance(cov: np.ndarray, m3: np.ndarray, name: str) -> np.ndarray:
    c = np.asarray(cov, dtype=np.float64)
    n = c.shape[-1]
    if c.shape[-2:] != (n, n) or n not in (3, 6):
        raise ValueError(f"{name}: must be (3, 3) or (6, 6), got shape {c.shape}")
    t = m3 if n == 3 else _block6(m3)
    # T is a signed permutation: T C T^T only reorders entries and flips signs, so compute it by
    # indexing to stay bit-exact.
    idx = np.argmax(np.abs(t), axis=1)
    sign = t[np.arange(n), idx]
    return c[..., idx[:, None], idx[None, :]] * sign[:, None] * sign[None, :]


def covariance_ned_to_enu(cov_ned: np.ndarray) -> np.ndarray:
    """Covariance of a world vector (3x3) or of a world pose/twist (6x6, rotations about world
    axes as in geometry_msgs/PoseWithCovariance): C_enu = T C T^T, T = blkdiag(A, A)."""
    return _permute_covariance(cov_ned, A_NED_ENU, "cov_ned")


def covariance_enu_to_ned(cov_enu: np.ndarray) -> np.ndarray:
    """Inverse of `covariance_ned_to_enu`."""
    return _permute_covariance(cov_enu, A_NED_ENU, "cov_enu")


def covariance_fsd_to_flu(cov_fsd: np.ndarray) -> np.ndarray:
    """Covariance of a body vector or body twist: C_flu = T C T^T, T = blkdiag(B, B)."""
    return _permute_covariance(cov_fsd, B_FSD_FLU, "cov_fsd")


def covariance_flu_to_fsd(cov_flu: np.ndarray) -> np.ndarray:
    """Inverse of `covariance_fsd_to_flu`."""
    return _permute_covariance(cov_flu, B_FSD_FLU, "cov_flu")


def canonical_quaternion(q_xyzw: np.ndarray) -> np.ndarray:
    """The same attitude with w >= 0 (q and -q are one rotation)."""
    q = np.array(q_xyzw, dtype=np.float64)
    flip = q[..., 3] < 0.0
    q[flip] = -q[flip]
    return q


def _euler_to_quaternion_1(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """(x, y, z, w) with w >= 0 of R_z(psi) R_y(theta) R_x(phi): q = q_z(psi) q_y(theta) q_x(phi)
    expanded in the half angles (Fossen 2021 eq. 2.69-2.70 for the composition)."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    w = cf * ct * cp + sf * st * sp
    x = sf * ct * cp - cf * st * sp
    y = cf * st * cp + sf * ct * sp
    z = cf * ct * sp - sf * st * cp
    return (-x, -y, -z, -w) if w < 0.0 else (x, y, z, w)


def _quaternion_to_euler_1(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """[phi, theta, psi] of the normalised quaternion, from the rotation matrix entries
    (Fossen 2021 eq. 2.72): phi = atan2(R32, R33), psi = atan2(R21, R11) and
    theta = atan2(-R31, |(R11, R21)|), which unlike asin(-R31) stays accurate near |theta| = pi/2.
    """
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    r11 = 1.0 - 2.0 * (y * y + z * z)
    r21 = 2.0 * (x * y + w * z)
    r31 = 2.0 * (x * z - w * y)
    r32 = 2.0 * (y * z + w * x)
    r33 = 1.0 - 2.0 * (x * x + y * y)
    return math.atan2(r32, r33), math.atan2(-r31, math.hypot(r11, r21)), math.atan2(r21, r11)


# The attitude conversions run on every message a node reads or writes (about ten per sample),
# so they are closed forms on Python floats (about 2.5 us a call against 21-28 us for scipy's
# Rotation), and arrays go through the same scalar function element by element: a batch and a
# single call give the same bits, which the lockstep graph's identity with the in-process runner
# relies on (rov_bringup.closed_loop.as_published). They agree with scipy to 1e-15 (tests).
def euler_to_quaternion(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of the zyx Euler angles (Fossen 2021 eq. 2.18,
    2.69); broadcast inputs give (..., 4)."""
    if np.ndim(phi) == 0 and np.ndim(theta) == 0 and np.ndim(psi) == 0:
        return np.array(_euler_to_quaternion_1(float(phi), float(theta), float(psi)))
    f, t, p = np.broadcast_arrays(
        np.asarray(phi, dtype=np.float64),
        np.asarray(theta, dtype=np.float64),
        np.asarray(psi, dtype=np.float64),
    )
    rows = [
        _euler_to_quaternion_1(a, b, c)
        for a, b, c in zip(f.ravel().tolist(), t.ravel().tolist(), p.ravel().tolist(), strict=True)
    ]
    return np.array(rows, dtype=np.float64).reshape((*f.shape, 4))


def euler_round_trip(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """zyx Euler angles -> quaternion -> Euler angles on floats: ``quaternion_to_euler(
    euler_to_quaternion(phi, theta, psi))`` without its arrays (the same two scalar functions,
    so the same bits), what a node reads back from a message it was sent."""
    q = _euler_to_quaternion_1(phi, theta, psi)
    if not (all(math.isfinite(c) for c in q) and any(q)):
        quaternion_to_euler(np.array(q))  # raises its ValueError
    return _quaternion_to_euler_1(*q)


def quaternion_to_euler(q_xyzw: np.ndarray) -> np.ndarray:
    """(..., 3) array [phi, theta, psi] of a quaternion (x, y, z, w); normalises the input."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q_xyzw: must have last dimension 4, got shape {q.shape}")
    rows = [q.tolist()] if q.ndim == 1 else q.reshape(-1, 4).tolist()
    for row in rows:
        if not all(math.isfinite(c) for c in row) or not any(row):
            raise ValueError("q_xyzw: must be finite and non-zero")
    if q.ndim == 1:
        return np.array(_quaternion_to_euler_1(*rows[0]))
    rows = [_quaternion_to_euler_1(*row) for row in rows]
    return np.array(rows, dtype=np.float64).reshape((*q.shape[:-1], 3))


def rotation_matrix_body_to_world(q_xyzw: np.ndarray) -> np.ndarray:
    """R_b^n of a quaternion (body vector -> world vector)."""
    return Rotation.from_quat(np.asarray(q_xyzw, dtype=np.float64)).as_matrix()


def quaternion_ned_to_enu(q_ned_fsd: np.ndarray) -> np.ndarray:
    """Attitude of base_link_fsd in map_ned -> attitude of base_link in map: A R B."""
    r = Rotation.from_quat(np.asarray(q_ned_fsd, dtype=np.float64)).as_matrix()
    return canonical_quaternion(Rotation.from_matrix(A_NED_ENU @ r @ B_FSD_FLU).as_quat())


def quaternion_enu_to_ned(q_enu_flu: np.ndarray) -> np.ndarray:
    """Inverse of `quaternion_ned_to_enu` (A and B are involutions)."""
    return quaternion_ned_to_enu(q_enu_flu)


def yaw_ned_to_enu(psi_ned: np.ndarray) -> np.ndarray:
    """Heading from North, clockwise (NED) -> yaw from East, counter-clockwise (ENU), wrapped
    to (-pi, pi]. Valid for the level case; for full attitude use `quaternion_ned_to_enu`."""
    y = np.pi / 2.0 - np.asarray(psi_ned, dtype=np.float64)
    return np.pi - np.mod(np.pi - y, 2.0 * np.pi)


def eta_ned_to_pose_enu(eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """eta = [N, E, D, phi, theta, psi] -> (position ENU (3,), quaternion of base_link in map)."""
    e = np.asarray(eta, dtype=np.float64)
    if e.shape != (6,):
        raise ValueError(f"eta: must have shape (6,), got {e.shape}")
    q = euler_to_quaternion(e[3], e[4], e[5])
    return ned_to_enu(e[:3]), quaternion_ned_to_enu(q)


def pose_enu_to_eta_ned(position_enu: np.ndarray, q_enu_flu: np.ndarray) -> np.ndarray:
    """Inverse of `eta_ned_to_pose_enu`."""
    p = enu_to_ned(position_enu)
    ang = quaternion_to_euler(quaternion_enu_to_ned(q_enu_flu))
    return np.concatenate([p, ang])


def nu_fsd_to_flu(nu: np.ndarray) -> np.ndarray:
    """Body velocity nu = [u, v, w, p, q, r] FSD -> FLU twist [vx, vy, vz, wx, wy, wz]."""
    return wrench_fsd_to_flu(nu)


def nu_flu_to_fsd(twist_flu: np.ndarray) -> np.ndarray:
    """Body twist FLU -> nu FSD."""
    return wrench_fsd_to_flu(twist_flu)
