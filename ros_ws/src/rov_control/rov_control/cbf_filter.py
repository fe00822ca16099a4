"""Adaptive high-order CBF safety filter for surge: eq. (18)-(25); docs/decisions.md D4, D9-D10,
D16.

Barrier functions on the design model (5)-(6), x = [x1, x2], f2 = -d(x2) x2 / m, g2 = 1/m:

    forward (structure side, eq. 18-19):   B1f = x1 - delta_1
                                           B2f = L_f B1f + B1f / T1 = x2 + B1f / T1
    backward (eq. 22-23, typos fixed as in docs/decisions.md D4):
                                           B1b = delta_2 - x1
                                           B2b = L_f B1b + B1b / T3 = -x2 + B1b / T3

Lie derivatives (Definition 1): grad B2f = [1/T1, 1], grad B2b = [-1/T3, -1], hence

    L_f B2f = x2 / T1 + f2,    L_g B2f = 1 / m
    L_f B2b = -x2 / T3 - f2,   L_g B2b = -1 / m

The input sets are half-lines in the scalar surge force u:

    U_f (eq. 20): L_f B2f + L_g B2f u <= -B2f / T2 - gamma
                  <=>  u <= u_max = m (-B2f/T2 - gamma - x2/T1 - f2)
    U_b (eq. 24): L_f B2b + L_g B2b u <= -B2b / T4
                  <=>  u >= u_min = m (B2b/T4 - x2/T3 - f2)

gamma follows eq. (21) exactly: gamma_dot = k1 min(0, B2f) + k2 max(0, B2f) + k3 max(0, B1f),
gamma(0) = gamma0. The rate evaluated at sample k is held over [t_k, t_{k+1}) (the same zero-order
hold the command gets), and for a piecewise-constant rate forward Euler with the actual dt is the
exact integral: gamma_{k+1} = gamma_k + (t_{k+1} - t_k) Gamma(x_k). Optional clamps gamma_min /
gamma_max are off by default: the paper lets gamma go negative inside K (docs/decisions.md D10).

QP (25): min (u - u_nom)^2 over the feasible interval, solved by one persistent, warm-started OSQP
problem (docs/decisions.md D9) updated with q, l, u each step. Conflict policy:

* bounds crossed (u_min > u_max): the forward (collision) constraint wins; the lower bound is
  dropped and ``bounds_crossed`` is set.
* thrust limit |u| <= L (docs/decisions.md D16): physical, so it always wins. The CBF interval is
  intersected with [-L, L]; if the CBF interval lies entirely outside, the command is the limit
  nearest to it and ``cbf_infeasible`` is set. ``saturated`` is set whenever the command sits on
  the limit (|u_safe| >= L - 1e-6 N), whether the CBF or u_nom pushed it there.
* NaN/Inf state or time: the command is 0 N (thrusters idle: the fallback that adds no energy),
  gamma is held, ``invalid_input`` is set. NaN/Inf u_nom with a valid state: u_nom is replaced by
  0 N and the CBF constraints still apply; ``invalid_input`` is set.
* OSQP not solved (never seen in tests): the closed form (clip) is used and ``qp_status`` carries
  OSQP's status value.

The closed form :func:`closed_form_safe_input` implements the same policy and is the test oracle.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields
from functools import cache
from typing import Any, ClassVar, Self

import numpy as np
import osqp
import scipy.sparse as sp
from rov_msgs_py.param_schema import (
    ENVELOPE_FROZEN,
    TIGHTEN_LOWER,
    TIGHTEN_RAISE,
    Section,
    param,
    subsection,
)

from rov_control.surge_model import SurgeModelParams, drag_force

SECTION = "control.cbf"
FORMULATIONS = ("paper", "sampled")
OSQP_INFINITY = 1e30  # OSQP treats |bound| >= 1e30 as unbounded
ACTIVE_TOLERANCE_N = 1e-6  # docs/metrics.md, filter_active_fraction
SATURATION_TOLERANCE_N = 1e-6
QP_NOT_SOLVED = int(osqp.SolverStatus.OSQP_UNSOLVED)
QP_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
# Why the decay rates and gamma's law are frozen at run time (rov_msgs_py.param_schema).
_DECAY_WHY = (
    "the barrier's decay rate: larger gives up the restoring action past the edge, smaller "
    "breaks the sampled loop"
)
_GAIN_WHY = "gamma's adaptation law eq. (21): e.g. k3 = 0 stops gamma from growing past the edge"


@dataclass(frozen=True)
class CbfParams(Section):
    """Tab. V values; thrust limit from control.thrust_limits[0] (docs/decisions.md, limits)."""

    SECTION: ClassVar[str] = "control.cbf"
    formulation: str = param(
        "paper", "paper: eq. (18)-(25) as published; sampled: the sampled-data variant",
        choices=FORMULATIONS,
    )  # fmt: skip
    # The envelope (rov_msgs_py.param_schema): the band edges may only narrow at run time; the
    # decay rates and gamma's gains are frozen (neither direction is always safer: a large T1
    # gives up the restoring action past delta_1, a small one is the sampled loop's instability,
    # docs/MODEL.md; k3 = 0 stops gamma from growing past the edge).
    delta_1_m: float = param(
        -0.08, "forward (structure-side) band edge delta_1; x1 = 0 is the bow on the face", "m",
        lt=0, envelope=TIGHTEN_LOWER,
        envelope_why="delta_1 is the structure-side edge: lower keeps the vehicle farther off",
    )  # fmt: skip
    delta_2_m: float = param(
        -0.15, "backward band edge delta_2", "m", envelope=TIGHTEN_RAISE,
        envelope_why="a higher delta_2 narrows the band",
    )  # fmt: skip
    t1_s: float = param(0.01, "T1 of eq. (19) (Tab. V)", "s", gt=0, envelope=ENVELOPE_FROZEN,
                        envelope_why=_DECAY_WHY)  # fmt: skip
    t2_s: float = param(0.4, "T2 of eq. (20) (Tab. V)", "s", gt=0, envelope=ENVELOPE_FROZEN,
                        envelope_why=_DECAY_WHY)  # fmt: skip
    t3_s: float = param(0.01, "T3 of eq. (23) (Tab. V)", "s", gt=0, envelope=ENVELOPE_FROZEN,
                        envelope_why=_DECAY_WHY)  # fmt: skip
    t4_s: float = param(0.4, "T4 of eq. (24) (Tab. V)", "s", gt=0, envelope=ENVELOPE_FROZEN,
                        envelope_why=_DECAY_WHY)  # fmt: skip
    k1: float = param(0.01, "k1 of eq. (21) (Tab. V)", "m/s^2 per m/s", ge=0,
                      envelope=ENVELOPE_FROZEN, envelope_why=_GAIN_WHY)  # fmt: skip
    k2: float = param(25.0, "k2 of eq. (21) (Tab. V)", "m/s^2 per m/s", ge=0,
                      envelope=ENVELOPE_FROZEN, envelope_why=_GAIN_WHY)  # fmt: skip
    k3: float = param(100.0, "k3 of eq. (21) (Tab. V)", "m/s^2 per m", ge=0,
                      envelope=ENVELOPE_FROZEN, envelope_why=_GAIN_WHY)  # fmt: skip
    gamma0: float = param(1.0, "gamma(0) (Tab. V)", "m/s^2", envelope=ENVELOPE_FROZEN,
                          envelope_why=_GAIN_WHY)  # fmt: skip
    # A larger gamma tightens U_f (eq. 20: "- gamma"): a clamp may only move up at run time;
    # unset is no clamp (gamma_min: -inf, the loosest; gamma_max: +inf, the tightest).
    gamma_min: float | None = param(
        None, "lower clamp on gamma (the paper: none)", "m/s^2", envelope=TIGHTEN_RAISE,
        unset_as=-math.inf, envelope_why="a larger gamma tightens the forward constraint",
    )  # fmt: skip
    gamma_max: float | None = param(
        None, "upper clamp on gamma (the paper: none)", "m/s^2", envelope=TIGHTEN_RAISE,
        unset_as=math.inf, envelope_why="a larger gamma tightens the forward constraint",
    )  # fmt: skip
    # Add the observer estimate to the constraints (u + tau_hat in eq. 20, 24). Off: the paper
    # leaves tau_dis out of the CBF and relies on gamma for robustness.
    use_disturbance_estimate: bool = param(
        False, "put the observer's estimate into the constraints (the paper: off)"
    )
    thrust_limit_n: float | None = param(
        500.0, "from control.thrust_limits[0]", "N", gt=0, derived=True
    )
    model: SurgeModelParams = subsection(SurgeModelParams, derived=True)

    def check(self) -> None:
        s = SECTION
        check_band(s, self.delta_2_m, self.delta_1_m)
        if self.gamma_min is not None and self.gamma_max is not None:
            if self.gamma_min > self.gamma_max:
                raise ValueError(
                    f"{s}.gamma_min = {self.gamma_min!r}: "
                    f"must be <= {s}.gamma_max = {self.gamma_max!r}"
                )
        if self.gamma_min is not None and self.gamma0 < self.gamma_min:
            raise ValueError(f"{s}.gamma0 = {self.gamma0!r}: must be >= {self.gamma_min!r}")
        if self.gamma_max is not None and self.gamma0 > self.gamma_max:
            raise ValueError(f"{s}.gamma0 = {self.gamma0!r}: must be <= {self.gamma_max!r}")
        if self.thrust_limit_n is not None:
            object.__setattr__(self, "thrust_limit_n", checked_thrust_limit(self.thrust_limit_n))


def check_band(section: str, delta_2_m: float, delta_1_m: float) -> None:
    """The band of both filters' sections: delta_2_m < delta_1_m."""
    if delta_2_m >= delta_1_m:
        raise ValueError(
            f"{section}.delta_2_m = {delta_2_m!r}: must be < {section}.delta_1_m = {delta_1_m!r}"
        )


def checked_thrust_limit(lim: Any) -> float:
    """The surge thrust limit both filters derive from control.thrust_limits[0], as a float;
    ValueError unless a finite number > 0."""
    if not (isinstance(lim, int | float) and math.isfinite(lim) and lim > 0):
        raise ValueError(f"control.thrust_limits[0] = {lim!r}: must be > 0")
    return float(lim)


@cache
def _field_names(cls: type) -> tuple[str, ...]:
    """A dataclass's field names, once per class (``fields`` costs microseconds per call)."""
    return tuple(f.name for f in fields(cls))


@dataclass(frozen=True)
class CbfDiagnostics:
    """One filter step. The filter node maps it onto the /rov/cbf/state labels
    (rov_msgs_py.cbf_state), which add the node's own flags."""

    stamp_s: float
    B1f: float
    B2f: float
    B1b: float
    B2b: float
    gamma: float
    gamma_rate: float
    u_nom: float
    u_safe: float
    u_min: float
    u_max: float
    active: bool
    bounds_crossed: bool
    saturated: bool
    cbf_infeasible: bool
    invalid_input: bool
    qp_status: int
    solve_time_us: float

    @classmethod
    def labels(cls) -> tuple[str, ...]:
        return _field_names(cls)

    def values(self) -> tuple[float | bool | int, ...]:
        """The field values in :meth:`labels` order, as they are (no copy: all are scalars)."""
        return tuple(self.__dict__[name] for name in self.labels())

    def to_array(self) -> np.ndarray:
        """float64 vector in :meth:`labels` order (booleans as 0/1)."""
        return np.array([float(v) for v in self.values()])

    @classmethod
    def of_values(cls, values: Sequence[float | bool | int]) -> Self:
        """The instance with these field values in :meth:`labels` order, built without the
        frozen dataclass's __init__ (one object.__setattr__ per field: about 6 us of the filter
        step's budget for 23 fields); the result equals ``cls(*values)``."""
        names = cls.labels()
        if len(values) != len(names):
            raise TypeError(f"{cls.__name__}: {len(values)} values for {len(names)} fields")
        obj = object.__new__(cls)
        obj.__dict__.update(zip(names, values, strict=True))
        return obj


def barrier_values(
    params: CbfParams, x1_m: float, x2_m_s: float
) -> tuple[float, float, float, float]:
    """(B1f, B2f, B1b, B2b), eq. (18), (19), (22), (23) with docs/decisions.md D4."""
    b1f = x1_m - params.delta_1_m
    b2f = x2_m_s + b1f / params.t1_s
    b1b = params.delta_2_m - x1_m
    b2b = -x2_m_s + b1b / params.t3_s
    return b1f, b2f, b1b, b2b


def input_bounds(
    params: CbfParams, x1_m: float, x2_m_s: float, gamma: float, tau_hat_n: float = 0.0
) -> tuple[float, float]:
    """(u_min, u_max) from U_b (eq. 24) and U_f (eq. 20); see the module docstring."""
    _, b2f, _, b2b = barrier_values(params, x1_m, x2_m_s)
    m = params.model.mass_kg
    f2 = -float(drag_force(params.model, x2_m_s)) / m
    u_max = m * (-b2f / params.t2_s - gamma - x2_m_s / params.t1_s - f2)
    u_min = m * (b2b / params.t4_s - x2_m_s / params.t3_s - f2)
    if params.use_disturbance_estimate:
        u_max -= tau_hat_n
        u_min -= tau_hat_n
    return u_min, u_max


def gamma_rate(params: CbfParams, b1f: float, b2f: float) -> float:
    """Gamma(x, gamma) of eq. (21)."""
    return params.k1 * min(0.0, b2f) + params.k2 * max(0.0, b2f) + params.k3 * max(0.0, b1f)


def feasible_interval(
    u_min: float, u_max: float, thrust_limit_n: float | None
) -> tuple[float, float, bool, bool]:
    """The interval the QP is posed on: (lo, hi, bounds_crossed, cbf_infeasible).

    Crossed bounds drop the lower (backward) bound; the thrust limit then clips both ends, so an
    interval entirely outside [-L, L] collapses onto the nearest limit.
    """
    crossed = u_min > u_max
    lo = -math.inf if crossed else u_min
    hi = u_max
    if thrust_limit_n is None:
        return lo, hi, crossed, False
    lim = thrust_limit_n
    infeasible = hi < -lim or lo > lim
    return min(max(lo, -lim), lim), min(max(hi, -lim), lim), crossed, infeasible


def closed_form_safe_input(
    u_nom: float, u_min: float, u_max: float, thrust_limit_n: float | None
) -> float:
    """Exact minimiser of the 1-D QP (25): u_nom clipped to :func:`feasible_interval`."""
    lo, hi, _, _ = feasible_interval(u_min, u_max, thrust_limit_n)
    return min(max(u_nom, lo), hi)


class SurgeQp:
    """The 1-D QP (25), min (u - u_nom)^2 on [lo, hi], as one persistent, warm-started OSQP
    problem (docs/decisions.md D9); shared by the paper's and the sampled-data filter."""

    def __init__(self) -> None:
        self._qp = osqp.OSQP()
        # min 0.5 P u^2 + q u with P = 2, q = -2 u_nom  ==  min (u - u_nom)^2 up to a constant.
        self._qp.setup(
            sp.csc_matrix(np.array([[2.0]])),
            np.array([0.0]),
            sp.csc_matrix(np.array([[1.0]])),
            np.array([-OSQP_INFINITY]),
            np.array([OSQP_INFINITY]),
            verbose=False,
            polishing=False,  # polishing prints a line per solve (docs/decisions.md, environment)
            warm_starting=True,
            # The bounds reach 1e5 N without a thrust limit; eps_rel * |z| must stay below the
            # 1e-6 N agreement with the closed form that the tests demand.
            eps_abs=1e-10,
            eps_rel=1e-13,
            max_iter=4000,
        )

        # The solver object of the OSQP wrapper (osqp 1.x, pinned): its update_data_vec and
        # solve are what OSQP.update and OSQP.solve call, without the wrapper's per-call
        # bookkeeping (the derivative cache, the info namespace: 45 of the 55 us of a step).
        # The same C calls on the same numbers, so the same solution bit for bit
        # (tests/test_closed_loop_sampled_step.py); the public API when it is absent.
        solver = getattr(self._qp, "_solver", None)
        self._solver = solver if hasattr(solver, "update_data_vec") else None
        self._q, self._l, self._u = np.zeros(1), np.zeros(1), np.zeros(1)

    def solve(self, u_nom: float, lo: float, hi: float) -> tuple[float, int, float]:
        """(u_safe [N], OSQP status value, solve time [us]); the closed form (clip) when OSQP
        reports no solution, and OSQP's answer clipped to [lo, hi] (its eps may sit 1e-10
        outside)."""
        t0 = time.perf_counter()
        solver = self._solver
        if solver is not None:
            # The bounds already lie in [-OSQP_INFINITY, OSQP_INFINITY]: OSQP.update's clamp to
            # its OSQP_INFTY (the same 1e30) would leave them as they are. update_data_vec copies.
            self._q[0] = -2.0 * u_nom
            self._l[0] = max(lo, -OSQP_INFINITY)
            self._u[0] = min(hi, OSQP_INFINITY)
            solver.update_data_vec(q=self._q, l=self._l, u=self._u)
            solver.solve()
            status = int(solver.info.status_val)
            x = solver.solution.x
        else:
            self._qp.update(
                q=np.array([-2.0 * u_nom]),
                l=np.array([max(lo, -OSQP_INFINITY)]),
                u=np.array([min(hi, OSQP_INFINITY)]),
            )
            result = self._qp.solve(raise_error=False)
            status = int(result.info.status_val)
            x = result.x
        solve_time_us = (time.perf_counter() - t0) * 1e6
        if status == QP_SOLVED and x is not None and math.isfinite(x[0]):
            return float(min(max(x[0], lo), hi)), status, solve_time_us
        return min(max(u_nom, lo), hi), status, solve_time_us


def step_diagnostics(
    t_s: float,
    barriers: tuple[float, float, float, float],
    gamma: float,
    gamma_rate_value: float,
    u_nom: float,
    u_safe: float,
    bounds: tuple[float, float],
    interval_flags: tuple[bool, bool],
    invalid: bool,
    qp: tuple[int, float],
    thrust_limit_n: float | None,
) -> CbfDiagnostics:
    """The diagnostics of one solved step; ``active`` and ``saturated`` by one definition
    (``interval_flags`` = (bounds_crossed, cbf_infeasible), ``qp`` = (status, solve time)).
    The sampled filter extends its :meth:`CbfDiagnostics.values` with its own fields."""
    lim = thrust_limit_n
    saturated = lim is not None and abs(u_safe) >= lim - SATURATION_TOLERANCE_N
    crossed, infeasible = interval_flags
    return CbfDiagnostics.of_values(
        (
            t_s, *barriers, gamma, gamma_rate_value, u_nom, u_safe, *bounds,
            abs(u_safe - u_nom) > ACTIVE_TOLERANCE_N, crossed, saturated, infeasible, invalid,
            *qp,
        )
    )  # fmt: skip


def finite_inputs(u_nom_n: float, tau_hat_n: float) -> tuple[float, float, bool]:
    """(u_nom, tau_hat, invalid): a NaN/Inf nominal or estimate is replaced by 0 N (the CBF
    constraints still apply) and flagged ``invalid_input``."""
    invalid = not (math.isfinite(u_nom_n) and math.isfinite(tau_hat_n))
    u_nom = u_nom_n if math.isfinite(u_nom_n) else 0.0
    tau_hat = tau_hat_n if math.isfinite(tau_hat_n) else 0.0
    return u_nom, tau_hat, invalid


def held_gamma_step(
    gamma: float,
    rate_prev: float,
    t_prev: float | None,
    t_s: float,
    gamma_min: float | None = None,
    gamma_max: float | None = None,
) -> tuple[float, float]:
    """(gamma, t_prev) at t_s: eq. (21) with the rate of the previous sample held over the
    interval (exact for a piecewise-constant rate), optional clamps; time never goes back."""
    if t_prev is not None and t_s > t_prev:
        gamma += (t_s - t_prev) * rate_prev
        if gamma_min is not None:
            gamma = max(gamma, gamma_min)
        if gamma_max is not None:
            gamma = min(gamma, gamma_max)
    return gamma, (t_s if t_prev is None else max(t_prev, t_s))


def invalid_state_diagnostics(t_s: float, gamma: float, u_nom_n: float) -> CbfDiagnostics:
    """A step on a NaN/Inf state or time: 0 N commanded (thrusters idle, the fallback that adds
    no energy), gamma held, ``invalid_input`` set."""
    nan = math.nan
    active = abs(u_nom_n) > ACTIVE_TOLERANCE_N if math.isfinite(u_nom_n) else True
    return CbfDiagnostics(
        t_s, nan, nan, nan, nan, gamma, nan, u_nom_n, 0.0, nan, nan,
        active, False, False, False, True, QP_NOT_SOLVED, 0.0,
    )  # fmt: skip


class CbfSafetyFilter:
    """Stateful filter: gamma, the previous sample time and the persistent OSQP problem."""

    def __init__(self, params: CbfParams, sample_period_s: float) -> None:
        self.params = params
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise ValueError(f"sample_period_s = {sample_period_s!r}: must be > 0")
        self.sample_period_s = float(sample_period_s)
        self._qp = SurgeQp()
        self.reset()

    def reset(self) -> None:
        self.gamma: float = self.params.gamma0
        self._gamma_rate_prev: float = 0.0
        self._t_prev: float | None = None

    def _integrate_gamma(self, t_s: float) -> None:
        p = self.params
        self.gamma, self._t_prev = held_gamma_step(
            self.gamma, self._gamma_rate_prev, self._t_prev, t_s, p.gamma_min, p.gamma_max
        )

    def step(
        self, t_s: float, x1_m: float, x2_m_s: float, u_nom_n: float, tau_hat_n: float = 0.0
    ) -> tuple[float, CbfDiagnostics]:
        """Filter u_nom at sample t_k with the measured state; returns (u_safe [N], diagnostics)."""
        p = self.params
        if not (math.isfinite(t_s) and math.isfinite(x1_m) and math.isfinite(x2_m_s)):
            return 0.0, invalid_state_diagnostics(t_s, self.gamma, u_nom_n)
        u_nom, tau_hat, invalid = finite_inputs(u_nom_n, tau_hat_n)

        self._integrate_gamma(t_s)
        b1f, b2f, b1b, b2b = barrier_values(p, x1_m, x2_m_s)
        u_min, u_max = input_bounds(p, x1_m, x2_m_s, self.gamma, tau_hat)
        lo, hi, crossed, infeasible = feasible_interval(u_min, u_max, p.thrust_limit_n)

        u_safe, status, solve_time_us = self._qp.solve(u_nom, lo, hi)
        rate = gamma_rate(p, b1f, b2f)
        self._gamma_rate_prev = rate
        diag = step_diagnostics(
            t_s, (b1f, b2f, b1b, b2b), self.gamma, rate, u_nom, u_safe, (u_min, u_max),
            (crossed, infeasible), invalid, (status, solve_time_us), p.thrust_limit_n,
        )  # fmt: skip
        return u_safe, diag
