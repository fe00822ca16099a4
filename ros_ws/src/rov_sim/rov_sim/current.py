"""Ocean current: constant, irrotational, uniform in depth (paper eq. (4), Assumption 4).

The current is given the way sea states are reported: a speed and the direction it comes FROM
(DESIGN.md 6.12, "0.2 m/s from the North-West"). It therefore flows toward from_direction + pi:

    v_c = speed [cos(from + pi), sin(from + pi), 0]   in map_ned (eq. (4), D_dot_c = 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rov_sim.scenario import check_keys, read_bool, read_float

__all__ = ["CurrentParams", "current_velocity_ned"]


@dataclass(frozen=True)
class CurrentParams:
    """The `current` section (DESIGN.md 6.12)."""

    enabled: bool = True
    speed_m_s: float = 0.2  # Section V
    from_direction_rad: float = -0.7854  # North-West, measured from North toward East

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> CurrentParams:
        d = {} if d is None else d
        s = "current"
        base = cls()
        check_keys(s, d, ("enabled", "speed_m_s", "from_direction_rad"))
        return cls(
            enabled=read_bool(s, "enabled", d.get("enabled", base.enabled)),
            speed_m_s=read_float(s, "speed_m_s", d.get("speed_m_s", base.speed_m_s), ge=0),
            from_direction_rad=read_float(
                s,
                "from_direction_rad",
                d.get("from_direction_rad", base.from_direction_rad),
                ge=-2.0 * math.pi,
                le=2.0 * math.pi,
            ),
        )


def current_velocity_ned(params: CurrentParams) -> np.ndarray:
    """Current velocity in map_ned, (3,); zero when the current is disabled (eq. (4))."""
    if not params.enabled:
        return np.zeros(3)
    to = params.from_direction_rad + math.pi
    return np.array([params.speed_m_s * math.cos(to), params.speed_m_s * math.sin(to), 0.0])
