"""The odometry gate in its array form: the reference of tests/test_control_input_gate.py, which
checks that ``rov_control.input_gate.OdometryGate.check`` (on floats) gives the same verdicts,
sizes and accepted samples.

Moved here unchanged from ``OdometryGate.check_reference`` and ``OdometryGate._verdict``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from rov_control.input_gate import ACCEPTED, GateResult, OdometryGate
from rov_msgs_py.kinematics import attitude_rate_matrix, rotation_body_to_ned, wrap_angle


class ReferenceOdometryGate(OdometryGate):
    """:class:`OdometryGate` with :meth:`check_reference`, its check in array form."""

    def check_reference(self, t_s: float, eta: ArrayLike, nu: ArrayLike) -> GateResult:
        """:meth:`check` in its array form."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        p = self.params
        if not p.enabled:
            return GateResult(True, ACCEPTED, 0.0)
        if self._last is None:
            if not (math.isfinite(t_s) and np.isfinite(eta).all() and np.isfinite(nu).all()):
                return GateResult(False, "non_finite", math.nan)
            self._last = (float(t_s), eta.copy(), nu.copy())
            return GateResult(True, ACCEPTED, 0.0)
        if not (math.isfinite(t_s) and np.isfinite(eta).all() and np.isfinite(nu).all()):
            self.rejected_total += 1
            self.rejections_in_a_row += 1
            return GateResult(False, "non_finite", math.nan)
        t0, eta0, nu0 = self._last
        dt = float(t_s) - t0
        return self._conclude(t_s, eta, nu, dt, self._verdict(dt, eta, nu, eta0, nu0))

    def _verdict(
        self, dt: float, eta: np.ndarray, nu: np.ndarray, eta0: np.ndarray, nu0: np.ndarray
    ) -> tuple[str, float] | None:
        p = self.params
        if dt == 0.0:
            return "duplicate", 0.0
        if dt < 0.0:
            return "not_increasing", -dt
        # The position gate widens with the velocity's tolerance (input_gate says why).
        dv_max = p.velocity_jump_m_s + p.max_acceleration_m_s2 * self.sample_period_s
        rot = rotation_body_to_ned(eta0[3], eta0[4], eta0[5])
        p_pred = eta0[:3] + rot @ nu0[:3] * dt
        jump = float(np.max(np.abs(eta[:3] - p_pred)))
        if jump > p.position_jump_m + dv_max * dt:
            return "position_jump", jump
        dv = float(np.max(np.abs(nu[:3] - nu0[:3])))
        if dv > p.velocity_jump_m_s + p.max_acceleration_m_s2 * dt:
            return "velocity_jump", dv
        if abs(math.cos(eta0[4])) > 1e-6:
            theta_pred = eta0[3:] + attitude_rate_matrix(eta0[3], eta0[4]) @ nu0[3:] * dt
            dth = float(np.max(np.abs(wrap_angle(eta[3:] - theta_pred))))
            if dth > p.attitude_jump_rad:
                return "attitude_jump", dth
        return None
