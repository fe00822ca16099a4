"""Water-jet reaction force of the cleaning tool (paper Section V, docs/decisions.md D14).

The jet points at the structure (body +x), so its reaction pushes the vehicle away from it: a force
of -force_n along body x, switched on at on_time_s. The paper uses a step; an optional linear ramp
of ramp_s seconds is offered for studies of smoother tool start-up (0 = the paper's step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from rov_msgs_py.param_schema import Section, param

__all__ = ["JetParams", "jet_force_n", "jet_wrench_body"]

# A switch time that is a multiple of the physics step (20 s = 1200 steps of 1/60 s) lands on
# k*h, which rounding can put a few 1e-15 s early; 1 ns of tolerance keeps the step on its sample.
_SWITCH_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class JetParams(Section):
    """The `jet` section (docs/decisions.md, water jet)."""

    SECTION: ClassVar[str] = "jet"
    enabled: bool = param(True, "water jet on/off")
    force_n: float = param(150.0, "jet reaction force, acting along -x body (Section V)", "N", ge=0)
    on_time_s: float = param(20.0, "time the jet switches on (Section V)", "s", ge=0)
    ramp_s: float = param(0.0, "linear ramp-up time; 0 = the paper's step", "s", ge=0)


def jet_force_n(params: JetParams, t_s: float) -> float:
    """Magnitude of the reaction force at t_s (>= 0; it acts along -x_body)."""
    if not params.enabled:
        return 0.0
    dt = t_s - params.on_time_s
    if dt < -_SWITCH_TOLERANCE_S:
        return 0.0
    if params.ramp_s > 0.0 and dt < params.ramp_s:
        return params.force_n * max(dt, 0.0) / params.ramp_s
    return params.force_n


def jet_wrench_body(params: JetParams, t_s: float) -> np.ndarray:
    """Body wrench of the jet, (6,): [-F, 0, 0, 0, 0, 0] (applied on the x axis, no moment)."""
    out = np.zeros(6)
    out[0] = -jet_force_n(params, t_s)
    return out
