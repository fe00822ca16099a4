"""Thruster layout, thrust allocation, thruster dynamics and the `actuation` scenario section.

docs/model_actuation.md is the reference for every choice below. In short:

- Layout: thruster i sits at r_i (body frame, base_link_fsd, about the COM) and pushes along the
  unit vector e_i with force f_i in [-max_force_n_i, max_force_n_i]. The configuration matrix
  T (6 x n) has the columns [e_i; r_i x e_i] (Fossen 2021, Ch. 11, thrust configuration matrix),
  so the body wrench is tau = T f.
- Allocation: the weighted pseudo-inverse f = W^-1 T^T (T W^-1 T^T)^-1 tau (Fossen 2021,
  Ch. 11, unconstrained weighted least-norm allocation), computed as W^-1/2 pinv(T W^-1/2) so
  that a layout of rank < 6 still allocates the least-squares part of the wrench it can produce.
- Saturation: `surge_priority` (default) keeps the surge force exact when the layout can produce
  it and scales only the rest of the wrench; `uniform` scales the whole thruster vector. Both
  keep the sign of every wrench component and put no thruster above its limit.
- Dynamics: T_a f' = f_cmd - f per thruster (first-order lag; Yoerger, Cooke & Slotine 1990;
  Fossen 2021 Ch. 11), optionally rate limited, f' = sat_R((f_cmd - f)/T_a), and with a dead
  band on the command. The response over a step of constant command is solved in closed form
  (`thruster_response`), so the thruster state is exact on any grid.

numpy only; no ROS imports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from rov_msgs_py.param_schema import Section, param

from rov_sim.delay_line import DelayLine, delay_steps

__all__ = [
    "DEFAULT_LAYOUT",
    "DEFAULT_MAX_FORCE_N",
    "MODELS",
    "PRIORITY_ORDER",
    "SATURATIONS",
    "ActuationParams",
    "Actuator",
    "ThrustAllocator",
    "Thruster",
    "apply_dead_band",
    "configuration_matrix",
    "thruster_response",
]

MODELS = ("ideal", "thrusters")
SATURATIONS = ("surge_priority", "uniform")
DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
# surge_priority: surge first (the CBF's safety-critical DOF), then pitch and roll, then sway,
# heave and yaw. The attitude comes before heave: with COB only 12 mm above COM the restoring
# moment at 0.5 rad is 8 N m against wave moments of 200 N m, and a pitched hull both moves its
# corners toward the structure and turns heave velocity into North velocity. With heave first, a
# saturated heave (wave loads of 1.5-5 kN against 500 N) left pitch no thrust: at the shallow end
# in Hs 3.5 m the vehicle pitched past 1 rad and the hull hit the pile (docs/model_actuation.md).
PRIORITY_ORDER = (0, 4, 3, 1, 2, 5)

# Four horizontal thrusters at 45 deg: each adds f cos(45 deg) to the surge force, so a pure surge
# limit of 500 N (control.thrust_limits[0], the paper's CBF limit) needs 500 / (4 cos 45 deg)
# = 125 sqrt(2) = 176.78 N per thruster. The vertical thrusters are the same unit.
DEFAULT_MAX_FORCE_N = 125.0 * math.sqrt(2.0)
_C45 = math.sqrt(0.5)


@dataclass(frozen=True)
class Thruster:
    """One thruster: position (m) and unit direction in base_link_fsd, force limit (N) and its
    allocation weight (larger = more expensive to use; 1 = neutral)."""

    position_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    max_force_n: float = DEFAULT_MAX_FORCE_N
    weight: float = 1.0

    @classmethod
    def from_dict(cls, section: str, d: Mapping[str, Any]) -> Thruster:
        if not isinstance(d, Mapping):
            raise ValueError(f"{section} = {d!r}: must be a mapping")
        for key in ("position_m", "direction"):
            if key not in d:
                raise ValueError(f"{section}.{key} = None: must be a list of 3 numbers")
        try:
            spec = _ThrusterSection.from_dict(d)
        except ValueError as exc:  # name the list entry, not the generic section
            raise ValueError(str(exc).replace(_ThrusterSection.SECTION, section, 1)) from None
        e = spec.direction
        norm = math.sqrt(sum(x * x for x in e))
        if not norm > 1e-9:
            raise ValueError(f"{section}.direction = {list(e)}: must be a non-zero vector")
        return cls(
            position_m=spec.position_m,
            direction=tuple(x / norm for x in e),  # normalised: only the direction is meant
            max_force_n=spec.max_force_n,
            weight=spec.weight,
        )


@dataclass(frozen=True)
class _ThrusterSection(Section):
    """One entry of ``actuation.layout`` as the user writes it."""

    SECTION: ClassVar[str] = "actuation.layout[]"
    position_m: tuple[float, float, float] = param((0.0, 0.0, 0.0), "position, body", "m", length=3)
    direction: tuple[float, float, float] = param(
        (1.0, 0.0, 0.0), "thrust direction, body", length=3
    )
    max_force_n: float = param(DEFAULT_MAX_FORCE_N, "force limit", "N", gt=0)
    weight: float = param(1.0, "allocation weight (larger = used less)", gt=0)


def _default_layout() -> tuple[Thruster, ...]:
    """Vectored 8-thruster layout of a 0.46 x 0.58 x 0.38 m (L x W x H) work-class-light ROV.

    Horizontal thrusters in the plane of the COM (z = 0) at (+-0.13, +-0.18) m, 45 deg to the
    surge axis, all pushing forward for positive thrust; the two diagonals are mirror images so
    that surge, sway and yaw are decoupled. Vertical thrusters (+z = down) at (+-0.19, +-0.25,
    -0.10) m, near the frame corners, for heave, roll and pitch.
    """
    a, b, c = 0.13, 0.18, _C45
    horizontal = (
        Thruster((a, b, 0.0), (c, -c, 0.0)),  # front starboard
        Thruster((a, -b, 0.0), (c, c, 0.0)),  # front port
        Thruster((-a, b, 0.0), (c, c, 0.0)),  # rear starboard
        Thruster((-a, -b, 0.0), (c, -c, 0.0)),  # rear port
    )
    xv, yv, zv = 0.19, 0.25, -0.10
    vertical = tuple(
        Thruster((sx * xv, sy * yv, zv), (0.0, 0.0, 1.0))
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))
    )
    return horizontal + vertical


DEFAULT_LAYOUT: tuple[Thruster, ...] = _default_layout()


def configuration_matrix(layout: Sequence[Thruster]) -> np.ndarray:
    """T (6 x n): column i = [e_i; r_i x e_i], so that tau = T f (Fossen 2021, Ch. 11)."""
    cols = []
    for th in layout:
        e = np.asarray(th.direction, dtype=float)
        r = np.asarray(th.position_m, dtype=float)
        cols.append(np.concatenate((e, np.cross(r, e))))
    return np.array(cols, dtype=float).T.reshape(6, len(cols))


class ThrustAllocator:
    """Weighted pseudo-inverse allocation with per-thruster limits and a saturation strategy."""

    def __init__(self, layout: Sequence[Thruster], saturation: str = "surge_priority") -> None:
        if len(layout) == 0:
            raise ValueError("actuation.layout = []: must hold at least one thruster")
        if saturation not in SATURATIONS:
            raise ValueError(
                f"actuation.saturation = {saturation!r}: must be one of {', '.join(SATURATIONS)}"
            )
        self.layout = tuple(layout)
        self.saturation = saturation
        self.T = configuration_matrix(self.layout)
        self.limits_n = np.array([th.max_force_n for th in self.layout], dtype=float)
        w_isqrt = np.diag(1.0 / np.sqrt([th.weight for th in self.layout]))
        # W^-1/2 pinv(T W^-1/2) = W^-1 T^T (T W^-1 T^T)^-1 when T has rank 6 (Fossen's form); for
        # rank < 6 it is the weighted least-norm, least-squares solution.
        a = w_isqrt @ np.linalg.pinv(self.T @ w_isqrt, rcond=1e-10)
        # Round-off entries (1e-17 of a thruster the DOF does not use) would let a saturated
        # thruster block an independent DOF in surge_priority: zero them.
        a[np.abs(a) < 1e-12 * np.max(np.abs(a))] = 0.0
        self.A = a
        self.rank = int(np.linalg.matrix_rank(self.T, tol=1e-10))

    @property
    def n(self) -> int:
        return len(self.layout)

    def unreachable_wrench_directions(self) -> np.ndarray:
        """Orthonormal basis (6 x (6 - rank)) of the body wrenches the layout cannot produce
        (the left null space of T); allocation drops these components (least squares)."""
        u = np.linalg.svd(self.T)[0]
        return u[:, self.rank :]

    def single_dof_limit(self, dof: int) -> float:
        """Largest |tau_dof| the unsaturated allocation reaches with the other DOFs at zero:
        min_i limit_i / |A_i,dof| (N or N m). 0 for a DOF the layout cannot produce."""
        col = np.abs(self.A[:, dof])
        used = col > 1e-12
        if not np.any(used):
            return 0.0
        return float(np.min(self.limits_n[used] / col[used]))

    def allocate_unconstrained(self, tau: np.ndarray) -> np.ndarray:
        """f = A tau, no limits."""
        return self.A @ np.asarray(tau, dtype=float)

    def allocate(self, tau: np.ndarray) -> np.ndarray:
        """Thruster forces (n,) for the body wrench tau (6,), within the limits.

        A feasible tau (A tau within the limits) is returned unchanged, so T f = tau for any
        feasible tau in the range of T. Otherwise:
        - ``uniform``: f = A tau / max_i(|f_i| / limit_i): the achieved wrench is the command
          scaled by one factor, direction of the whole wrench kept;
        - ``surge_priority``: f = sum_j s_j A_j tau_j over the DOFs in PRIORITY_ORDER (surge,
          pitch, roll, sway, heave, yaw), each s_j in [0, 1] the largest factor the thruster
          capacity left by the DOFs before it allows: the surge force is delivered exactly
          whenever the layout can deliver it alone, a DOF on other thrusters (heave on the
          verticals) is not cut by a saturated one, and every component keeps its sign.
        A clip removes the last-ulp excess of the scaled thruster.
        """
        tau = np.asarray(tau, dtype=float).reshape(6)
        lim = self.limits_n
        if self.saturation == "uniform":
            f = self.A @ tau
            ratio = float(np.max(np.abs(f) / lim))
            if ratio > 1.0:
                f = f / ratio
            return np.clip(f, -lim, lim)
        f = self.A @ tau
        if np.all(np.abs(f) <= lim):
            return f
        # Sequential: add each DOF's allocated part, scaled by the largest s_j in [0, 1] that
        # keeps every thruster within its limit given what the DOFs before it already use.
        # For a part d with d_i != 0: s_j <= (lim_i - sign(d_i) f_i) / |d_i| (the other bound
        # holds for s_j >= 0 because |f_i| <= lim_i).
        f = np.zeros(self.n)
        for j in PRIORITY_ORDER:
            if tau[j] == 0.0:
                continue
            part = self.A[:, j] * tau[j]
            mag = np.abs(part)
            used = mag > 0.0
            if not np.any(used):
                continue
            room = np.maximum(lim[used] - np.sign(part[used]) * f[used], 0.0)
            s_j = min(1.0, float(np.min(room / mag[used])))
            f = np.clip(f + s_j * part, -lim, lim)
        return f

    def wrench(self, f: np.ndarray) -> np.ndarray:
        """Body wrench T f (6,) of the thruster forces f (n,)."""
        return self.T @ np.asarray(f, dtype=float)


def apply_dead_band(f_cmd: np.ndarray, dead_band_n: float) -> np.ndarray:
    """Commands with |f_cmd| <= dead_band_n produce no thrust; larger ones are unchanged."""
    f_cmd = np.asarray(f_cmd, dtype=float)
    if dead_band_n <= 0.0:
        return f_cmd
    return np.where(np.abs(f_cmd) <= dead_band_n, 0.0, f_cmd)


def thruster_response(
    f0: np.ndarray,
    f_cmd: np.ndarray,
    t_s: float,
    time_constant_s: float,
    rate_limit_n_s: float | None = None,
) -> np.ndarray:
    """Thruster force after t_s >= 0 under a constant command, in closed form.

    Model: f' = (f_cmd - f) / T_a, or with a rate limit R, f' = sat_R((f_cmd - f) / T_a).
    - no rate limit: f(t) = f_cmd + (f0 - f_cmd) exp(-t / T_a);
    - rate limit: while |f_cmd - f| > R T_a the force ramps at R toward f_cmd, which takes
      t_1 = (|e0| - R T_a) / R, then decays as above from the error R T_a;
    - T_a = 0: instantaneous (f = f_cmd), or with a rate limit a pure ramp at R that stops at
      f_cmd.
    """
    f0 = np.asarray(f0, dtype=float)
    f_cmd = np.asarray(f_cmd, dtype=float)
    tc = time_constant_s
    if not rate_limit_n_s:
        if tc == 0.0:
            return f_cmd.copy()
        return f_cmd + (f0 - f_cmd) * math.exp(-t_s / tc)
    rate = rate_limit_n_s
    e0 = f_cmd - f0
    mag = np.abs(e0)
    sgn = np.sign(e0)
    if tc == 0.0:
        return f0 + sgn * np.minimum(rate * t_s, mag)
    knee = rate * tc  # |error| below which the lag alone is slower than the rate limit
    t1 = np.maximum((mag - knee) / rate, 0.0)
    ramp = f0 + sgn * rate * np.minimum(t_s, t1)
    err = sgn * np.minimum(mag, knee) * np.exp(-np.maximum(t_s - t1, 0.0) / tc)
    return np.where(t_s <= t1, ramp, f_cmd - err)


# --------------------------------------------------------------------------------------------
# The `actuation` scenario section
# --------------------------------------------------------------------------------------------
_PHYSICS_STEP_NAME = "timing.physics_step_s"
_SAMPLE_PERIOD_NAME = "1/timing.sample_rate_hz"


@dataclass(frozen=True)
class ActuationParams(Section):
    """The `actuation` section (docs/model_actuation.md). The defaults are the paper's plant: the
    commanded wrench acts instantly and exactly, no delays."""

    SECTION: ClassVar[str] = "actuation"
    model: str = param(
        "ideal", "ideal: the command acts instantly; thrusters: allocation + lag", choices=MODELS
    )
    time_constant_s: float = param(
        0.15, "first-order thruster lag T_a (0 = instantaneous)", "s", ge=0, le=10
    )
    rate_limit_n_s: float | None = param(
        None, "|df/dt| limit per thruster (null or 0 = off)", "N/s", ge=0
    )
    dead_band_n: float = param(0.0, "|f_cmd| at or below this gives no thrust", "N", ge=0)
    saturation: str = param(
        "surge_priority", "how an infeasible wrench is scaled", choices=SATURATIONS
    )
    layout: tuple[Thruster, ...] = param(
        DEFAULT_LAYOUT, "thrusters: list of {position_m, direction, max_force_n}", derived=True
    )
    command_delay_s: float = param(
        0.0, "wrench command -> plant transport delay (multiple of timing.physics_step_s)", "s",
        ge=0, le=10,
    )  # fmt: skip
    measurement_delay_s: float = param(
        0.0, "sensor sample -> controller delay (multiple of the sample period)", "s", ge=0, le=10
    )

    def check(self) -> None:
        if self.rate_limit_n_s == 0.0:
            object.__setattr__(self, "rate_limit_n_s", None)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None = None, timing: Any = None) -> Any:
        """Parse and validate; with ``timing`` (TimingParams) the delays are also checked to be
        multiples of timing.physics_step_s (command) and 1/timing.sample_rate_hz (measurement).
        """
        d = {} if d is None else d
        if not isinstance(d, Mapping):
            raise ValueError(f"actuation = {d!r}: must be a mapping")
        rest = {k: v for k, v in d.items() if k != "layout"}
        raw_layout = d.get("layout")
        if raw_layout is None:
            layout = DEFAULT_LAYOUT
        else:
            if isinstance(raw_layout, str | bytes | Mapping) or not isinstance(
                raw_layout, Sequence
            ):
                raise ValueError(
                    f"actuation.layout = {raw_layout!r}: must be a list of "
                    "{position_m, direction, max_force_n} mappings"
                )
            if len(raw_layout) == 0:
                raise ValueError("actuation.layout = []: must hold at least one thruster")
            layout = tuple(
                Thruster.from_dict(f"actuation.layout[{i}]", item)
                for i, item in enumerate(raw_layout)
            )
        params = super().from_dict(rest, layout=layout)
        if timing is not None:
            params.command_delay_steps(timing.physics_step_s)
            params.measurement_delay_samples(1.0 / timing.sample_rate_hz)
        return params

    def command_delay_steps(self, physics_step_s: float) -> int:
        """command_delay_s in physics steps (ValueError unless a multiple to 1e-9 s)."""
        return delay_steps(
            "actuation.command_delay_s", self.command_delay_s, physics_step_s, _PHYSICS_STEP_NAME
        )

    def measurement_delay_samples(self, sample_period_s: float) -> int:
        """measurement_delay_s in sensor samples (ValueError unless a multiple to 1e-9 s)."""
        return delay_steps(
            "actuation.measurement_delay_s",
            self.measurement_delay_s,
            sample_period_s,
            _SAMPLE_PERIOD_NAME,
        )

    def is_pass_through(self) -> bool:
        """True for the ideal model without command delay: the plant takes today's code path."""
        return self.model == "ideal" and self.command_delay_s == 0.0


class Actuator:
    """Command delay + allocation + thruster dynamics on the plant's physics grid.

    ``advance(tau_cmd)`` is called once per physics step [t_n, t_n + h] with the commanded wrench
    held over that step; it returns the achieved body wrench at t_n, t_n + h/2 and t_n + h (the
    RK4 stage times). The thruster state is advanced exactly (``thruster_response``) under the
    per-thruster command of the step (delayed wrench -> allocation -> dead band), so the vehicle
    sees the exact thruster output at every stage time.
    With ``model: ideal`` only the delay acts and the three wrenches are the delayed command.
    """

    def __init__(self, params: ActuationParams, physics_step_s: float) -> None:
        self.params = params
        self.h = float(physics_step_s)
        self.delay = DelayLine(params.command_delay_steps(self.h), fill=np.zeros(6))
        self.ideal = params.model == "ideal"
        self.allocator = ThrustAllocator(params.layout, params.saturation)
        n = self.allocator.n
        self.force_n = np.zeros(n)  # thruster forces now
        self.force_cmd_n = np.zeros(n)  # per-thruster command of the last step
        self.wrench = np.zeros(6)  # achieved wrench now
        self._last_tau: tuple[float, ...] | None = None

    def advance(self, tau_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau_d = self.delay.push(np.asarray(tau_cmd, dtype=float))
        if self.ideal:
            self.wrench = np.array(tau_d, dtype=float)
            return self.wrench, self.wrench, self.wrench
        key = tuple(tau_d.tolist())
        if key != self._last_tau:  # the command changes at samples, not at every physics step
            self._last_tau = key
            self.force_cmd_n = apply_dead_band(
                self.allocator.allocate(tau_d), self.params.dead_band_n
            )
        p = self.params
        T = self.allocator.T
        if p.time_constant_s == 0.0 and not p.rate_limit_n_s:
            # instantaneous thrusters jump at t_n: the step sees the new force from its start
            w0 = T @ self.force_cmd_n
        else:
            w0 = self.wrench  # f is continuous
        f_mid = thruster_response(
            self.force_n, self.force_cmd_n, 0.5 * self.h, p.time_constant_s, p.rate_limit_n_s
        )
        f_end = thruster_response(
            self.force_n, self.force_cmd_n, self.h, p.time_constant_s, p.rate_limit_n_s
        )
        self.force_n = f_end
        self.wrench = T @ f_end
        return w0, T @ f_mid, self.wrench
