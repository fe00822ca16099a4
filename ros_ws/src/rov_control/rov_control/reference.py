"""Reference trajectory of the paper's case (Section V): hold surge, climb in heave, hold attitude.

eta_ref(t) = [surge_m, sway_m, D(t), phi, theta, psi] with D(t) moving from start_depth_m towards
end_depth_m at heave_speed_m_s from start_time_s, then holding. The velocity steps at the start
and end of the climb; eta_ref_ddot is reported as 0 (the Dirac impulses of a velocity step are
not representable and the controllers must not see them).

Time origin (docs/interface.md, vehicle driver contract): t = 0 of the reference is the stamp of
the first odometry sample the reference sees (:class:`ReferenceClock`), in every time mode. In
lockstep that stamp is sim time 0, so nothing changes there; against the wall clock (a real
driver stamping with the system clock, ~1.7e9 s) the reference starts at start_depth_m (the
paper's initial pose) instead of being already at the end of the climb. The in-process runner
uses the same clock, so the two stay bit-identical.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from rov_msgs_py.param_schema import Section, param
from rov_msgs_py.sample_sync import sample_time_s

SECTION = "reference"


@dataclass(frozen=True)
class ReferenceParams(Section):
    """The paper's reference (Section V): hold surge and sway, climb in heave, attitude fixed."""

    SECTION: ClassVar[str] = "reference"
    surge_m: float = param(-0.1, "surge position reference x1_ref (Section V)", "m")
    sway_m: float = param(0.0, "sway position reference", "m")
    start_depth_m: float = param(20.0, "depth at the start of the climb", "m", ge=0)
    end_depth_m: float = param(5.0, "depth at the end of the climb", "m", ge=0)
    heave_speed_m_s: float = param(0.06, "climb speed (Section V)", "m/s", gt=0)
    attitude_rad: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), "roll, pitch, yaw reference", "rad", length=3
    )
    start_time_s: float = param(
        0.0, "start of the climb, after the reference clock's origin", "s", ge=0
    )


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


class ReferenceClock:
    """The reference's time: seconds since the first odometry stamp it was given.

    The origin is taken once, from the first stamp, and kept for the life of the node (a
    later stamp before it, e.g. a driver restart with an older clock, gives t < 0: the
    reference holds its start value, reference_at clamps the climb to [0, duration]).
    Differences are taken in integer nanoseconds, then converted exactly like the node's and
    the runner's sample times (:func:`rov_msgs_py.sample_sync.sample_time_s`).
    """

    def __init__(self) -> None:
        self.origin_ns: int | None = None

    def time_s(self, t_ns: int) -> float:
        """Reference time of a sample stamped t_ns; the first call fixes the origin."""
        if self.origin_ns is None:
            self.origin_ns = int(t_ns)
        return sample_time_s(int(t_ns) - self.origin_ns)
