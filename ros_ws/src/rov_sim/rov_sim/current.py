"""Ocean current: constant, irrotational, uniform in depth (paper eq. (4), Assumption 4).

The current is given the way sea states are reported: a speed and the direction it comes FROM
(docs/decisions.md D12, "0.2 m/s from the North-West"). It flows toward from_direction + pi:

    v_c = speed [cos(from + pi), sin(from + pi), 0]   in map_ned (eq. (4), D_dot_c = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from rov_msgs_py.param_schema import Section, param

__all__ = ["CurrentParams", "current_velocity_ned"]


@dataclass(frozen=True)
class CurrentParams(Section):
    """The `current` section (docs/decisions.md, current)."""

    SECTION: ClassVar[str] = "current"
    enabled: bool = param(True, "current on/off")
    speed_m_s: float = param(0.2, "current speed, uniform in depth (Section V)", "m/s", ge=0)
    from_direction_rad: float = param(
        -0.7854,
        "direction the current comes FROM, from North toward East (-pi/4: North-West)",
        "rad",
        ge=-2.0 * math.pi,
        le=2.0 * math.pi,
    )


def current_velocity_ned(params: CurrentParams) -> np.ndarray:
    """Current velocity in map_ned, (3,); zero when the current is disabled (eq. (4))."""
    if not params.enabled:
        return np.zeros(3)
    to = params.from_direction_rad + math.pi
    return np.array([params.speed_m_s * math.cos(to), params.speed_m_s * math.sin(to), 0.0])
