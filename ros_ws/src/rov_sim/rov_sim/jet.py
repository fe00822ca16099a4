"""Water-jet reaction force of the cleaning tool (paper Section V, DESIGN.md 6.14).

The jet points at the structure (body +x), so its reaction pushes the vehicle away from it: a force
of -force_n along body x, switched on at on_time_s. The paper uses a step; an optional linear ramp
of ramp_s seconds is offered for studies of smoother tool start-up (0 = the paper's step).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rov_sim.scenario import check_keys, read_bool, read_float

__all__ = ["JetParams", "jet_force_n", "jet_wrench_body"]

# A switch time that is a multiple of the physics step (20 s = 1200 steps of 1/60 s) lands on
# k*h, which rounding can put a few 1e-15 s early; 1 ns of tolerance keeps the step on its sample.
_SWITCH_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class JetParams:
    """The `jet` section (DESIGN.md 6.14)."""

    enabled: bool = True
    force_n: float = 150.0  # Section V
    on_time_s: float = 20.0  # Section V
    ramp_s: float = 0.0  # 0: a step (paper)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> JetParams:
        d = {} if d is None else d
        s = "jet"
        base = cls()
        check_keys(s, d, ("enabled", "force_n", "on_time_s", "ramp_s"))
        return cls(
            enabled=read_bool(s, "enabled", d.get("enabled", base.enabled)),
            force_n=read_float(s, "force_n", d.get("force_n", base.force_n), ge=0),
            on_time_s=read_float(s, "on_time_s", d.get("on_time_s", base.on_time_s), ge=0),
            ramp_s=read_float(s, "ramp_s", d.get("ramp_s", base.ramp_s), ge=0),
        )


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
