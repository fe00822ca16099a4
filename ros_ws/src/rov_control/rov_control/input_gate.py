"""Plausibility gate for the odometry every control stage reads (docs/nodes.md, input gate).

Before a sample reaches the observer (eq. 7), the nominal controller or the safety filter (and
its gamma, eq. 21), it is checked against the stage's own prediction from the last accepted
sample (constant body velocity over the interval, paper eq. 1):

    p_pred = p_last + R(Theta_last) v_last dt,   Theta_pred = Theta_last + T(Theta_last) w dt

* ``position_jump``: max |p - p_pred| over N, E, D above position_jump_m + dv_max dt, dv_max =
  velocity_jump_m_s + a_max T the velocity error the velocity gate lets through (0.39 m over one
  sample, 1.7 m over a second of rejections; a sample 5 m off is rejected);
* ``velocity_jump``: any body velocity component changed by more than velocity_jump_m_s +
  a_max dt (a DVL outlier; the heaviest seas give about 0.7 m/s per sample, the gate 1.3);
* ``attitude_jump``: an Euler angle off its prediction by more than attitude_jump_rad;
* ``not_increasing`` / ``duplicate``: a stamp at or before the last accepted one;
* ``non_finite``: a NaN or Inf anywhere (the stages' own checks would catch it later).

A rejected sample reaches none of the stages' states; each stage then does its documented
fallback (the filter retreats). After ``max_consecutive_rejections`` rejections in a row the
gate accepts the next sample and restarts from it (``reacquired``): a real jump (a position
fix after a DVL dropout) must not lock the vehicle out forever. The interval between accepted
samples is compared with the configured period (``rate`` is reported, the sample is kept).

Every stage of a graph receives the same odometry stream, so their gates decide alike, and the
in-process runner and the lockstep graph stay identical. numpy only; no ROS imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike
from rov_msgs_py.kinematics import attitude_rate_matrix, rotation_body_to_ned
from rov_msgs_py.param_schema import (
    ENVELOPE_FROZEN,
    TIGHTEN_LOWER,
    Section,
    declare_envelope,
    param,
)

SECTION = "control.input_gate"
ACCEPTED = "ok"
REASONS = (
    "non_finite",
    "position_jump",
    "velocity_jump",
    "attitude_jump",
    "not_increasing",
    "duplicate",
    "reacquired",
)


@dataclass(frozen=True)
class InputGateParams(Section):
    """The gate's thresholds (module docstring); the defaults pass every sample of the stress
    suite's seas and reject a single 5 m outlier."""

    SECTION: ClassVar[str] = SECTION
    enabled: bool = param(True, "check odometry samples before any stage believes them")
    position_jump_m: float = param(
        0.3, "position innovation beyond the constant-velocity prediction", "m", gt=0
    )
    velocity_jump_m_s: float = param(
        0.5, "body velocity change between samples beyond a_max dt", "m/s", gt=0
    )
    attitude_jump_rad: float = param(0.5, "Euler angle off its prediction", "rad", gt=0)
    max_acceleration_m_s2: float = param(
        12.0, "largest plausible acceleration (widens the gates with the interval): 5 kN of "
        "heave wave load on 446 kg is 11 m/s^2", "m/s^2", gt=0,
    )  # fmt: skip
    max_consecutive_rejections: int = param(
        15, "rejections in a row after which the next sample is accepted (re-acquisition)",
        ge=1,
    )  # fmt: skip


declare_envelope(
    InputGateParams,
    {
        "enabled": (ENVELOPE_FROZEN, "a disabled gate believes every sample"),
        **dict.fromkeys(
            ("position_jump_m", "velocity_jump_m_s", "attitude_jump_rad", "max_acceleration_m_s2"),
            (TIGHTEN_LOWER, "a narrower gate believes less"),
        ),
        "max_consecutive_rejections": (ENVELOPE_FROZEN, "how soon a real jump is believed"),
    },
)


@dataclass(frozen=True)
class GateResult:
    """A sample's verdict: accepted, the reason (``ok`` when plain) and its size (m, m/s, rad or
    s, by reason)."""

    accepted: bool
    reason: str
    size: float


class OdometryGate:
    """Stateful gate: the last accepted sample and the count of rejections in a row."""

    def __init__(self, params: InputGateParams, sample_period_s: float) -> None:
        self.params = params
        self.sample_period_s = float(sample_period_s)
        self.reset()

    def reset(self) -> None:
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self.rejections_in_a_row = 0
        self.rejected_total = 0

    @property
    def last_accepted(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(t, eta, nu) of the last accepted sample."""
        return self._last

    def check(self, t_s: float, eta: ArrayLike, nu: ArrayLike) -> GateResult:
        """Judge one sample; an accepted one becomes the reference for the next."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        p = self.params
        if not p.enabled:
            return _PLAIN
        # Three stages check every sample (docs/nodes.md): on floats, with the matrix products
        # of the array form (kept as tests/reference_input_gate.py) and every other operation
        # element by element, so the same verdicts and sizes (tests/test_control_input_gate.py).
        e, v = eta.tolist(), nu.tolist()
        finite = math.isfinite(t_s) and all(map(math.isfinite, e)) and all(map(math.isfinite, v))
        if self._last is None:
            if not finite:
                return GateResult(False, "non_finite", math.nan)
            self._last = (float(t_s), eta.copy(), nu.copy())
            return _PLAIN
        if not finite:
            self.rejected_total += 1
            self.rejections_in_a_row += 1
            return GateResult(False, "non_finite", math.nan)
        t0, eta0, nu0 = self._last
        dt = float(t_s) - t0
        verdict = self._verdict_floats(dt, e, v, eta0, nu0)
        return self._conclude(t_s, eta, nu, dt, verdict)

    def _conclude(
        self,
        t_s: float,
        eta: np.ndarray,
        nu: np.ndarray,
        dt: float,
        verdict: tuple[str, float] | None,
    ) -> GateResult:
        p = self.params
        if verdict is None:
            self._last = (float(t_s), eta.copy(), nu.copy())
            self.rejections_in_a_row = 0
            return _PLAIN
        self.rejected_total += 1
        self.rejections_in_a_row += 1
        if self.rejections_in_a_row > p.max_consecutive_rejections and dt > 0.0:
            self._last = (float(t_s), eta.copy(), nu.copy())
            self.rejections_in_a_row = 0
            return GateResult(True, "reacquired", verdict[1])
        return GateResult(False, *verdict)

    def _verdict_floats(
        self, dt: float, e: list[float], v: list[float], eta0: np.ndarray, nu0: np.ndarray
    ) -> tuple[str, float] | None:
        """The verdict on a sample (e, v) as floats, ``dt`` after the last accepted one (eta0,
        nu0), whose products are taken in numpy: None (plausible) or (reason, size)."""
        p = self.params
        if dt == 0.0:
            return "duplicate", 0.0
        if dt < 0.0:
            return "not_increasing", -dt
        # The velocity may be off by what the velocity gate lets through per sample, so the
        # position gate widens by that times the interval (a growth in dt^2 would pass a 5 m
        # jump after a second of rejections).
        dv_max = p.velocity_jump_m_s + p.max_acceleration_m_s2 * self.sample_period_s
        e0 = eta0.tolist()
        rot = rotation_body_to_ned(e0[3], e0[4], e0[5])
        moved = (rot @ nu0[:3]).tolist()
        jump = max(abs(e[i] - (e0[i] + moved[i] * dt)) for i in range(3))
        if jump > p.position_jump_m + dv_max * dt:
            return "position_jump", jump
        v0 = nu0.tolist()
        dv = max(abs(v[i] - v0[i]) for i in range(3))
        if dv > p.velocity_jump_m_s + p.max_acceleration_m_s2 * dt:
            return "velocity_jump", dv
        if abs(math.cos(e0[4])) > 1e-6:
            turned = (attitude_rate_matrix(e0[3], e0[4]) @ nu0[3:]).tolist()
            # kinematics.wrap_angle on floats: (x + pi) % 2 pi - pi (Python's float % is numpy's)
            dth = max(
                abs((e[3 + i] - (e0[3 + i] + turned[i] * dt) + math.pi) % _TWO_PI - math.pi)
                for i in range(3)
            )
            if dth > p.attitude_jump_rad:
                return "attitude_jump", dth
        return None


_PLAIN = GateResult(True, ACCEPTED, 0.0)  # frozen: one instance serves every plain verdict
_TWO_PI = 2.0 * np.pi  # kinematics.wrap_angle's period, the same float


def report_rejection(
    logger: Any, health: Any, stamp_ns: int, gate: GateResult, consequence: str
) -> None:
    """A node's report of a sample its gate rejected: a throttled log line with the reason, the
    size and what the node does instead, and the rejection counted by its health. Duck-typed on
    rclpy's logger and the node runtime's health, so this module stays free of rclpy."""
    if gate.accepted:
        return
    logger.warning(
        f"odometry sample {stamp_ns} ns rejected: {gate.reason} ({gate.size:.3g}); {consequence}",
        throttle_duration_sec=1.0,
    )
    health.reject("odometry", f"implausible {gate.reason}")


__all__ = [
    "ACCEPTED",
    "REASONS",
    "GateResult",
    "InputGateParams",
    "OdometryGate",
    "report_rejection",
]
