"""Reference trajectory of the paper's case (Section V): hold surge, climb in heave, hold attitude.

eta_ref(t) = [surge_m, sway_m, D(t), phi, theta, psi] with D(t) moving from start_depth_m towards
end_depth_m at heave_speed_m_s from start_time_s, then holding. The velocity steps at the start
and end of the climb; eta_ref_ddot is reported as 0 (the Dirac impulses of a velocity step are
not representable and the controllers must not see them).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rov_control.validation import (
    as_float,
    check_non_negative,
    check_positive,
    check_vector,
    reject_unknown_keys,
    set_checked,
)

SECTION = "reference"


@dataclass(frozen=True)
class ReferenceParams:
    surge_m: float = -0.1
    sway_m: float = 0.0
    start_depth_m: float = 20.0
    end_depth_m: float = 5.0
    heave_speed_m_s: float = 0.06
    attitude_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_time_s: float = 0.0

    def __post_init__(self) -> None:
        for key in ("surge_m", "sway_m", "start_time_s"):
            object.__setattr__(self, key, as_float(f"{SECTION}.{key}", getattr(self, key)))
        for key in ("start_depth_m", "end_depth_m"):
            set_checked(self, SECTION, key, check_non_negative)
        object.__setattr__(
            self,
            "heave_speed_m_s",
            check_positive(f"{SECTION}.heave_speed_m_s", self.heave_speed_m_s),
        )
        object.__setattr__(
            self, "attitude_rad", check_vector(f"{SECTION}.attitude_rad", self.attitude_rad, 3)
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ReferenceParams:
        reject_unknown_keys(SECTION, d, cls.__dataclass_fields__)
        return cls(**dict(d))


def reference_at(
    params: ReferenceParams, t_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(eta_ref, eta_ref_dot, eta_ref_ddot) at time t_s, each (6,) in map_ned / Euler angles."""
    travel = params.end_depth_m - params.start_depth_m
    duration = abs(travel) / params.heave_speed_m_s
    tau = min(max(t_s - params.start_time_s, 0.0), duration)
    direction = float(np.sign(travel))
    depth = params.start_depth_m + direction * params.heave_speed_m_s * tau
    moving = params.start_time_s <= t_s < params.start_time_s + duration
    eta = np.array([params.surge_m, params.sway_m, depth, *params.attitude_rad])
    eta_dot = np.zeros(6)
    eta_dot[2] = direction * params.heave_speed_m_s if moving else 0.0
    return eta, eta_dot, np.zeros(6)
