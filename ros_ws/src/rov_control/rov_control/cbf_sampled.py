"""Sampled-data adaptive CBF for the structure-relative position: a robust backup barrier.

A variant of the paper's adaptive HOCBF filter (eq. 18-25, :mod:`rov_control.cbf_filter`) that
keeps the paper's two-sided band [delta_2, delta_1], its observer estimate tau_hat (eq. 7) and its
gamma law (eq. 21), and is posed so that its guarantee holds with the sampling, the thrust limit,
a thruster lag and latency, and the full kinematics. The derivation, the invariance argument and
the parameters are in docs/model_cbf_sampled.md; in short, per sample k:

1. State from the full kinematics (paper eq. 1): x1 = N, x2 = N_dot = (J(Theta) nu)_1 with the
   measured attitude, so the North velocity that heave and sway carry through pitch and yaw
   (w sin(theta) ...) is in the barrier's state, and b = cos(theta) cos(psi) scales the surge
   force's share along North. The other forces are one term w = b tau_hat (eq. 7) + c c_v + m a_c
   (c_v = N_dot - b u the coupling velocity, a_c its rate, from the last two samples).
2. Prediction (:mod:`rov_control.surge_prediction`; Molnar, Kiss, Ames & Orosz, "Safety-Critical
   Control with Input Delay in Dynamic Environment", predictor feedback): the measured state is
   propagated over the measurement and command delay with the commands already issued, the
   thruster lag state reconstructed from them.
3. Backup barrier (Chen, Jankovic, Santillo & Ames, "Backup Control Barrier Functions:
   Formulation and Comparative Study", 2021; discrete form of Agrawal & Sreenath, "Discrete
   Control Barrier Functions for Safety-Critical Control of Discrete Systems"): the command u_k
   is admissible toward the structure if, after one sample of u_k, the full retreat (-L, the
   thrust limit) keeps x1 below the forward edge on the whole horizon, for every disturbance in a
   tube around the estimate; and away from it if the full push (+L) keeps x1 above delta_2. Both
   conditions are affine in u_k, so U_f (eq. 20) and U_b (eq. 24) stay half-lines and the QP (25)
   stays one-dimensional (OSQP, warm-started, docs/decisions.md D9). h(z_{k+1}) >= (1 - lambda)
   h(z_k) with the decay rate lambda = ``decay_rate``.
4. Robustness: every condition holds for each actuation variant of a set (the assumed lag
   x (1 -+ ``lag_uncertainty``), the assumed delay +- ``latency_uncertainty_samples``), and the
   tube's force level adapts to the filter's own measured prediction errors (bounded, with a
   fixed time constant, outliers clipped), so the standoff from the structure grows with the
   measured disturbance level ahead of a violation.
5. Forward edge: the smaller of delta_1 and the x1 at which the hull's most forward corner, at the
   largest forward reach of the attitude seen over ``attitude_window_s``, comes within
   ``min_clearance_m`` of the pile's face (rov_msgs_py.structure).
6. gamma (eq. 21) with B1f = x1 - delta_1 and B2f = x2 + B1f / T1 on the measured state, bounded
   to [0, gamma_max], its rate clipped, frozen while the command is already the full retreat
   (anti-windup); it adds m gamma to the forward tube, the counterpart of "- gamma" in U_f.
7. Conflict policy: when U_f and U_b do not intersect, the forward (structure-side) bound is kept
   and the command is the admissible value nearest U_b; the thrust limit always wins; the nominal
   command is never passed through a violated bound.

Operability: the width of the interval of x1 in which a vehicle at rest satisfies both conditions
(``operability_margin_m``); below ``operability_alarm_margin_m`` the band cannot be held with the
measured disturbance and the alarm is raised before the band is lost.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rov_msgs_py.param_schema import (
    ENVELOPE_FROZEN,
    TIGHTEN_LOWER,
    TIGHTEN_RAISE,
    Section,
    declare_envelope,
    param,
    subsection,
)
from rov_msgs_py.structure import HULL_DIMENSIONS_M

from rov_control.backup_kernel import backup_bounds, update_error_level
from rov_control.cbf_filter import (
    QP_NOT_SOLVED,
    CbfDiagnostics,
    SurgeQp,
    check_band,
    checked_thrust_limit,
    finite_inputs,
    invalid_state_diagnostics,
    step_diagnostics,
)
from rov_control.estimate_variants import VariantEstimates, variant_estimates
from rov_control.observer import ObserverParams
from rov_control.surge_model import SurgeModelParams
from rov_control.surge_prediction import (
    N_STATE_PARAMS,
    ActuationVariant,
    LinearSurgeModel,
    W,
    position_map,
    tube_shape,
    velocity_error_shape,
)

SECTION = "control.sampled_cbf"
# Commands kept to rebuild the lag state (their share decays as exp(-H T / T_a)).
HISTORY_SAMPLES = 30
SUBSTEPS = 2  # barrier evaluations per sample on the backup horizon (the peak between samples)


@dataclass(frozen=True)
class SampledCbfParams(Section):
    """Sampled-data adaptive CBF parameters (docs/model_cbf_sampled.md). The defaults are the
    paper's ideal actuation; a scenario with thrusters or latency sets actuator_time_constant_s
    and measurement_delay_s (scenarios/paper_actuated.yaml) with control.observer.input:
    modelled_thrust."""

    SECTION: ClassVar[str] = "control.sampled_cbf"
    delta_1_m: float = param(-0.08, "forward band edge (from control.cbf.delta_1_m)", "m",
                             derived=True)  # fmt: skip
    delta_2_m: float = param(-0.15, "backward band edge (from control.cbf.delta_2_m)", "m",
                             derived=True)  # fmt: skip
    actuator_time_constant_s: float = param(
        0.0, "thruster lag T_a the filter assumes (0: instantaneous)", "s", ge=0, le=2
    )
    measurement_delay_s: float = param(
        0.0, "age of the measurement when the filter runs", "s", ge=0, le=2
    )
    command_delay_s: float = param(0.0, "from the filter's output to the command acting", "s",
                                   ge=0, le=2)  # fmt: skip
    lag_uncertainty: float = param(
        0.5, "relative error of the assumed lag the filter is robust to", ge=0, lt=1
    )
    latency_uncertainty_samples: int = param(
        1, "error of the assumed delay, in samples, the filter is robust to", ge=0, le=3
    )
    task_side_variants: str = param(
        "all", "the backward (task) condition for every actuation variant or the assumed one",
        choices=("all", "assumed"),
    )  # fmt: skip
    horizon_s: float = param(2.0, "backup horizon (the retreat must stop the vehicle within it)",
                             "s", gt=0, le=10)  # fmt: skip
    backup_force_fraction: float = param(
        1.0, "the backup's retreat / push as a fraction of the thrust limit", gt=0, le=1
    )
    decay_rate: float = param(
        0.5, "discrete CBF decay lambda: h(k+1) >= (1 - lambda) h(k)", gt=0, le=1
    )
    recovery_rate: float = param(
        0.05, "decay rate of the backward condition while it is violated (gentle return)",
        gt=0, le=1,
    )  # fmt: skip
    disturbance_error_bound_n: float = param(
        50.0, "floor of the tube's force level (the estimate's error in calm water, and room "
        "for an unannounced step such as the jet's 150 N)", "N", ge=0,
    )  # fmt: skip
    disturbance_error_max_n: float = param(
        400.0, "ceiling of the adapted tube force level", "N", gt=0
    )
    error_adaptation_time_s: float = param(
        20.0, "time constant of the measured prediction-error level", "s", gt=0
    )
    error_quantile_factor: float = param(
        3.0, "tube level = factor x the RMS measured prediction error (as a held force)", gt=0
    )
    initial_caution_n: float = param(
        250.0, "extra force toward the structure in the forward tube at the filter's first sample, "
        "decaying with initial_caution_time_s: the prior before the prediction error is "
        "measured (docs/model_cbf_sampled.md section 4)", "N", ge=0,
    )  # fmt: skip
    initial_caution_time_s: float = param(
        10.0, "decay time constant of initial_caution_n", "s", gt=0
    )
    variant_estimates: str = param(
        "shared", "the disturbance estimate of each actuation variant: the received one for "
        "all (shared) or the one its own thrust would have given (own; docs/model_cbf_sampled.md "
        "section 4)", choices=("shared", "own"),
    )  # fmt: skip
    position_noise_m: float = param(
        0.003, "1-sigma noise of the measured x1 (sensors.position_sigma_m)", "m", ge=0
    )
    velocity_noise_m_s: float = param(
        0.003, "1-sigma noise of the measured velocity (sensors.linear_velocity_sigma_m_s)",
        "m/s", ge=0,
    )  # fmt: skip
    position_margin_m: float = param(0.004, "position measurement error margin", "m", ge=0)
    velocity_margin_m_s: float = param(0.005, "North velocity error margin", "m/s", ge=0)
    min_clearance_m: float = param(
        0.02, "smallest hull-to-face clearance the forward edge keeps", "m", ge=0
    )
    attitude_window_s: float = param(
        10.0, "window of the largest forward reach of the hull (pitch, yaw, roll)", "s", ge=0
    )
    face_north_m: float = param(0.23, "North of the pile's face (from structure.face_north_m)", "m")
    hull_dimensions_m: tuple[float, ...] = param(
        HULL_DIMENSIONS_M, "hull L, W, H (from vehicle.dimensions_m)", "m", gt=0, length=3
    )
    coupling_filter_time_s: float = param(
        0.1, "low-pass time constant of the coupling acceleration a_c", "s", ge=0
    )
    coupling_acceleration_max_m_s2: float = param(
        2.0, "bound on |a_c| (a larger one is an outlier)", "m/s^2", gt=0
    )
    t1_s: float = param(0.5, "T1 of B2f = x2 + B1f / T1 in the gamma law (eq. 19, 21)", "s", gt=0)
    k1: float = param(2.0, "k1 of eq. (21): decay inside K", "m/s^2 per m/s", ge=0)
    k2: float = param(25.0, "k2 of eq. (21) (Tab. V)", "m/s^2 per m/s", ge=0)
    k3: float = param(100.0, "k3 of eq. (21) (Tab. V)", "m/s^2 per m", ge=0)
    gamma0: float = param(0.0, "gamma(0)", "m/s^2", ge=0)
    gamma_max_m_s2: float = param(1.0, "upper bound on gamma (anti-windup)", "m/s^2", gt=0)
    gamma_rate_max_m_s3: float = param(
        2.0, "bound on |d gamma / dt| (one bad sample cannot throw gamma)", "m/s^3", gt=0
    )
    fallback_retreat_n: float = param(
        200.0, "surge retreat on a sample without a trusted state (control.fallback's value)",
        "N", ge=0,
    )  # fmt: skip
    operability_alarm_margin_m: float = param(
        0.01, "operability alarm below this room for the vehicle at rest", "m", ge=0
    )
    thrust_limit_n: float = param(
        500.0, "from control.thrust_limits[0] (the backup uses it)", "N", derived=True
    )
    model: SurgeModelParams = subsection(SurgeModelParams, derived=True)

    def check(self) -> None:
        s = SECTION
        check_band(s, self.delta_2_m, self.delta_1_m)
        lim = checked_thrust_limit(self.thrust_limit_n)
        if self.disturbance_error_max_n < self.disturbance_error_bound_n:
            raise ValueError(
                f"{s}.disturbance_error_max_n = {self.disturbance_error_max_n!r}: must be >= "
                f"{s}.disturbance_error_bound_n = {self.disturbance_error_bound_n!r}"
            )
        if self.gamma0 > self.gamma_max_m_s2:
            raise ValueError(
                f"{s}.gamma0 = {self.gamma0!r}: must be <= {s}.gamma_max_m_s2 = "
                f"{self.gamma_max_m_s2!r}"
            )
        object.__setattr__(self, "thrust_limit_n", lim)
        object.__setattr__(self, "delta_1_m", float(self.delta_1_m))
        object.__setattr__(self, "delta_2_m", float(self.delta_2_m))


_MODEL = "the actuation and sensors the predictor assumes: a change would loosen it unseen"
_ROBUST = "a wider set or a larger margin is more robust"
_LAW = "the barrier's and gamma's dynamics (eq. 21): no direction is always safer"
declare_envelope(
    SampledCbfParams,
    {
        **dict.fromkeys(
            (
                "actuator_time_constant_s",
                "measurement_delay_s",
                "command_delay_s",
                "position_noise_m",
                "velocity_noise_m_s",
                "hull_dimensions_m",
                "coupling_filter_time_s",
                "coupling_acceleration_max_m_s2",
            ),
            (ENVELOPE_FROZEN, _MODEL),
        ),
        **dict.fromkeys(
            (
                "lag_uncertainty",
                "latency_uncertainty_samples",
                "disturbance_error_bound_n",
                "disturbance_error_max_n",
                "error_quantile_factor",
                "position_margin_m",
                "velocity_margin_m_s",
                "min_clearance_m",
                "attitude_window_s",
                "operability_alarm_margin_m",
                "initial_caution_n",
            ),
            (TIGHTEN_RAISE, _ROBUST),
        ),
        "backup_force_fraction": (TIGHTEN_LOWER, "a weaker assumed retreat brakes earlier"),
        "decay_rate": (TIGHTEN_LOWER, "a slower decay keeps the barrier farther from zero"),
        "face_north_m": (TIGHTEN_LOWER, "a face assumed nearer keeps the hull farther off"),
        **dict.fromkeys(
            (
                "task_side_variants",
                "horizon_s",
                "recovery_rate",
                "error_adaptation_time_s",
                "initial_caution_time_s",
                "t1_s",
                "k1",
                "k2",
                "k3",
                "gamma0",
                "gamma_max_m_s2",
                "gamma_rate_max_m_s3",
                "fallback_retreat_n",
                "variant_estimates",
            ),
            (ENVELOPE_FROZEN, _LAW),
        ),
    },
)


@dataclass(frozen=True)
class SampledDiagnostics(CbfDiagnostics):
    """A step of the sampled-data filter: the paper filter's diagnostics plus its own."""

    clearance_m: float = math.nan
    forward_edge_m: float = math.nan
    error_bound_n: float = math.nan
    operability_margin_m: float = math.nan
    operability_alarm: bool = False


def north_state(eta: NDArray[np.float64], nu: NDArray[np.float64]) -> tuple[float, float, float]:
    """(x1, x2, b): North position, North velocity (J(Theta) nu)_1 (paper eq. 1; Fossen 2021
    eq. 2.18, first row of R_b^n) and b = R_11 = cos(theta) cos(psi)."""
    return _north_state([float(x) for x in eta[:6]], [float(x) for x in nu[:3]])


def _first_row(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """(R_11, R_12, R_13): the first row of R_b^n (Fossen 2021 eq. 2.18) on floats, the North
    component of a body-frame vector; the step computes it once for the state and the reach."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth


def _north_state(eta: list[float], nu: list[float]) -> tuple[float, float, float]:
    """:func:`north_state` on lists of floats (the step's form)."""
    return _north_of_row(eta, nu, _first_row(eta[3], eta[4], eta[5]))


def _north_of_row(
    eta: list[float], nu: list[float], row: tuple[float, float, float]
) -> tuple[float, float, float]:
    r11, r12, r13 = row
    x2 = r11 * nu[0] + r12 * nu[1] + r13 * nu[2]
    return eta[0], x2, r11


@dataclass(frozen=True)
class _Tables:
    """Everything the step evaluates, precomputed for one parameter set (module docstring)."""

    variants: tuple[ActuationVariant, ...]
    # Backup barrier, all variants stacked: x1(s_j) = P @ p + beta * b u_k + kappa * b U.
    p_map: NDArray[np.float64]  # (V J, n_p)
    beta: NDArray[np.float64]  # (V J,)
    kappa: NDArray[np.float64]  # (V J,)
    tube: NDArray[np.float64]  # (V J,) H0 at the age D_v + s_j [m/N]
    successor: NDArray[np.bool_]  # (V J,) s_j >= T: the horizon of h(z_{k+1})
    row_variant: NDArray[np.int_]  # (V J,) the variant of each row
    vel_shape: NDArray[np.float64]  # (V J,)
    # Open-loop prediction of the measurement ``check_steps`` samples ahead, every variant.
    check_steps: int
    check_map: NDArray[np.float64]  # (V, n_p + check_steps)
    check_tube: float  # H0 at the check horizon [m/N]
    check_noise_var: float  # variance of that error from the sensor noise alone [m^2]
    # Derived once from the above and the parameters, for the step (no per-sample masks):
    # The backward condition's rows are the first n_nominal: all (task_side_variants: all) or
    # the assumed variant's (assumed; build_tables stacks it first).
    n_nominal: int
    margin: NDArray[np.float64]  # (V J,) position_margin + velocity_margin * vel_shape [m]
    successor_rows: NDArray[np.intp]  # indices of ``successor``
    successor_rows_nominal: NDArray[np.intp]  # indices of ``successor`` among the nominal rows
    check_old: NDArray[np.float64]  # check_map's columns of the stored parameter vector (a view)
    check_new: NDArray[np.float64]  # its columns of the commands issued since (a view)


def _variants(p: SampledCbfParams, t: float) -> tuple[ActuationVariant, ...]:
    d = p.measurement_delay_s + p.command_delay_s
    lags = {p.actuator_time_constant_s}
    if p.actuator_time_constant_s > 0.0 and p.lag_uncertainty > 0.0:
        # The model is the truth x (1 -+ eps): the truth is the model / (1 +- eps).
        lags |= {
            p.actuator_time_constant_s / (1.0 + p.lag_uncertainty),
            p.actuator_time_constant_s / (1.0 - p.lag_uncertainty),
        }
    # Without a lag the command acts on x2 at once, and a variant one sample late makes the
    # bound on u_k a function of u_(k-1) with gain <= -1: the filter rings at the Nyquist
    # frequency (docs/model_cbf_sampled.md, section 4). The delay variants need the lag.
    n = p.latency_uncertainty_samples if p.actuator_time_constant_s > 0.0 else 0
    delays = {max(d + i * t, 0.0) for i in range(-n, n + 1)}
    nominal = ActuationVariant(p.actuator_time_constant_s, d)
    rest = sorted(
        {ActuationVariant(lag, dl) for lag in lags for dl in delays} - {nominal},
        key=lambda v: (v.lag_s, v.delay_s),
    )
    return (nominal, *rest)


def build_tables(p: SampledCbfParams, sample_period_s: float) -> _Tables:
    """Precompute the maps of the module docstring for the parameter set ``p``."""
    t = float(sample_period_s)
    model = LinearSurgeModel(p.model.mass_kg, p.model.drag_linear_n_s_m)
    hist = HISTORY_SAMPLES
    n_p = N_STATE_PARAMS + hist + 2  # ..., b u_k, b U
    i_uk, i_back = n_p - 2, n_p - 1
    n_eval = max(1, math.ceil(p.horizon_s / t * SUBSTEPS))
    s_eval = [(j + 1) * t / SUBSTEPS for j in range(n_eval)]
    variants = _variants(p, t)
    rows, tubes, vels = [], [], []
    for v in variants:
        q = position_map(model, v, t, hist, [i_uk, i_back], s_eval, n_p)
        rows.append(q)
        age = v.delay_s + np.array(s_eval)
        tubes.append(tube_shape(model, age))
        vels.append(velocity_error_shape(model, age))
    full = np.vstack(rows)
    # Measured prediction error: x1 at the measurement check_steps samples later, from this one.
    nominal = variants[0]
    check = max(1, round((nominal.delay_s + t + nominal.lag_s) / t))
    n_c = N_STATE_PARAMS + hist + check
    future = [N_STATE_PARAMS + hist + i for i in range(check)]
    cmap = np.vstack(
        [position_map(model, v, t, hist, future, [-v.delay_s + check * t], n_c) for v in variants]
    )
    successor = np.tile(np.array(s_eval) >= t - 1e-9, len(variants)) & (
        np.abs(full[:, i_uk]) > 1e-12
    )
    row_variant = np.repeat(np.arange(len(variants)), n_eval)
    # The rows the backward (task-side) condition holds on: every variant's, or the assumed
    # variant's only (the first n_eval: variants are stacked with the assumed one first).
    n_task = n_eval if p.task_side_variants == "assumed" else full.shape[0]
    vel_shape = np.concatenate(vels)
    n_old = N_STATE_PARAMS + hist
    return _Tables(
        variants=variants,
        p_map=np.ascontiguousarray(full[:, : N_STATE_PARAMS + hist]),
        beta=full[:, i_uk].copy(),
        kappa=full[:, i_back].copy(),
        tube=np.concatenate(tubes),
        successor=successor,
        row_variant=row_variant,
        vel_shape=vel_shape,
        check_steps=check,
        check_map=cmap,
        check_tube=float(tube_shape(model, np.array([check * t]))[0]),
        # Noise at both ends: position twice, the velocity through its propagation.
        check_noise_var=2.0 * p.position_noise_m**2
        + (p.velocity_noise_m_s * float(velocity_error_shape(model, np.array([check * t]))[0]))
        ** 2,
        n_nominal=n_task,
        # The same operations the step did per sample (so the same numbers): a constant.
        margin=p.position_margin_m + p.velocity_margin_m_s * vel_shape,
        successor_rows=np.flatnonzero(successor),
        successor_rows_nominal=np.flatnonzero(successor[:n_task]),
        check_old=cmap[:, :n_old],
        check_new=cmap[:, n_old:],
    )


def _forward_reach(theta: float, psi: float, phi: float, half: tuple[float, ...]) -> float:
    """``rov_msgs_py.structure.forward_reach_m`` on floats, the same operations in the same order
    (numpy's float64 cos and sin are the C library's, as math's: the same bits; the tests hold
    both equal), without its nine 0-d array operations (about 15 us)."""
    return _reach_of_row(_first_row(phi, theta, psi), half)


def _reach_of_row(row: tuple[float, float, float], half: tuple[float, ...]) -> float:
    r11, r12, r13 = row
    return abs(r11) * half[0] + abs(r12) * half[1] + abs(r13) * half[2]


class _Work:
    """The step's scratch arrays (the products' results, the kernel's inputs and outputs)."""

    def __init__(self, tb: _Tables) -> None:
        self.products = np.empty((2, tb.p_map.shape[0]))  # rows: P p, P p_rest
        self.free, self.rest = self.products[0], self.products[1]
        self.rest_feat = np.zeros(tb.p_map.shape[1])
        self.scalars, self.bounds = np.empty(9), np.empty(6)
        # The tables' rows the kernel reads, in one array (the same numbers).
        self.rows = np.vstack((tb.tube, tb.margin, tb.beta, tb.kappa))
        # x1's gain on w per row, and the variant of each row: a per-variant estimate enters
        # as w_v = w + b Delta_v (rov_control.estimate_variants).
        self.w_col = tb.p_map[:, W].copy()
        self.check_w_col = tb.check_old[:, W].copy()


class SampledCbfSafetyFilter:
    """Stateful filter: the command history, the error level, gamma, the attitude window, OSQP.

    The step is written for speed (issue 20: p99 <= 150 us) with the arithmetic of the plain
    form (tests/reference_cbf_sampled.py, the step as first written) operation for operation:
    constant parts in the tables, the backward condition's rows as a slice instead of a
    boolean mask, each shared product formed once, scalars as floats. Its results equal the plain
    form's bit for bit (tests/test_closed_loop_sampled_step.py).
    """

    def __init__(
        self,
        params: SampledCbfParams,
        sample_period_s: float,
        observer: ObserverParams | None = None,
    ) -> None:
        """``observer``: the configuration of the observer whose estimate the filter is given
        (control.observer); with it every actuation variant predicts with the estimate that
        variant's thrust would have given (rov_control.estimate_variants). Without it every
        variant uses the estimate as received."""
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise ValueError(f"sample_period_s = {sample_period_s!r}: must be > 0")
        self.sample_period_s = float(sample_period_s)
        self._qp = SurgeQp()
        self._params = params
        self._observer = observer
        self._tables = build_tables(params, self.sample_period_s)
        self._work = _Work(self._tables)
        self._half_hull = tuple(0.5 * float(v) for v in params.hull_dimensions_m)
        self.reset()
        # Compile the kernel (or load numba's on-disk cache) here, not inside the first step.
        tb, wk = self._tables, self._work
        backup_bounds(
            wk.products, wk.rows, tb.successor_rows, tb.successor_rows_nominal, tb.n_nominal,
            np.ones(9), wk.bounds,
        )  # fmt: skip
        update_error_level(np.zeros(1), 0.0, np.zeros(1), 1.0, 0.5)

    @property
    def params(self) -> SampledCbfParams:
        return self._params

    @params.setter
    def params(self, value: SampledCbfParams) -> None:
        """A run-time change rebuilds the tables; the history and the adapted levels carry on."""
        self._params = value
        self._tables = build_tables(value, self.sample_period_s)
        self._work = _Work(self._tables)
        self._half_hull = tuple(0.5 * float(v) for v in value.hull_dimensions_m)
        if self._err_ms.size != len(self._tables.variants):
            self._err_ms = np.zeros(len(self._tables.variants))
        # The variants may have changed: new thrust models, brought up to date with the
        # commands kept (30 samples: many lag and observer time constants).
        self._estimates = self._new_estimates()
        if self._estimates is not None:
            for u in reversed(self._u_hist):
                self._estimates.advance(u)

    def _new_estimates(self) -> VariantEstimates | None:
        if self._params.variant_estimates == "shared":
            return None
        return variant_estimates(self._observer, self._tables.variants, self.sample_period_s)

    def reset(self) -> None:
        p = self._params
        self.gamma: float = p.gamma0
        self._gamma_rate_prev = 0.0
        self._t_prev: float | None = None
        self._t_first: float | None = None  # the first trusted sample (initial caution's origin)
        self._t_last_step: float | None = None
        self._history_untrusted = 0  # samples left without error-level checks
        self._u_hist: deque[float] = deque([0.0] * HISTORY_SAMPLES, maxlen=HISTORY_SAMPLES)
        self._coupling_prev: tuple[float, float, float, float] | None = None  # t, c_v, b, u
        self._a_c = 0.0
        self._w_recent: deque[float] = deque(maxlen=3)
        # EWMA of the squared measured prediction error per variant [m^2]
        self._err_ms = np.zeros(len(self._tables.variants))
        self._pending: deque[tuple[int, NDArray[np.float64], NDArray[np.float64] | None]] = deque()
        self._step = 0
        self._reach: deque[tuple[float, float]] = deque()  # (t, reach), window maximum
        self._saturated_retreat = False
        self._estimates = self._new_estimates()

    def _advance_estimates(self) -> NDArray[np.float64] | None:
        """Delta_v for this sample (once per sample, with the previous command, as the
        observer advances its thrust model), or None without a correction."""
        est = self._estimates
        return None if est is None else est.advance(self._u_hist[0])

    # -- measured quantities ----------------------------------------------------------------
    def _coupling_acceleration(self, t_s: float, x2: float, b: float, u: float) -> float:
        """a_c = d/dt (N_dot - b u) + b_dot u from the last two samples, low-passed and bounded;
        reset after a gap (it is only meaningful over one sample)."""
        p = self._params
        c_v = x2 - b * u
        prev = self._coupling_prev
        self._coupling_prev = (t_s, c_v, b, u)
        if prev is None:
            return self._a_c
        dt = t_s - prev[0]
        if not (0.0 < dt <= 1.5 * self.sample_period_s):
            self._a_c = 0.0
            return 0.0
        raw = (c_v - prev[1]) / dt + (b - prev[2]) / dt * u
        lim = p.coupling_acceleration_max_m_s2
        raw = min(max(raw, -lim), lim)
        tau = p.coupling_filter_time_s
        k = dt / (tau + dt) if tau > 0.0 else 1.0
        self._a_c += k * (raw - self._a_c)
        return self._a_c

    def _forward_edge(self, t_s: float, row: tuple[float, float, float]) -> float:
        """min(delta_1, face - max reach over the window - min clearance) (module docstring 5);
        ``row`` = :func:`_first_row` of the measured attitude."""
        p = self._params
        reach = _reach_of_row(row, self._half_hull)
        window = self._reach
        while window and window[-1][1] <= reach:
            window.pop()  # a monotone deque keeps the window's maximum at its left end
        window.append((t_s, reach))
        while window[0][0] < t_s - p.attitude_window_s:
            window.popleft()
        return min(p.delta_1_m, p.face_north_m - window[0][1] - p.min_clearance_m)

    def _error_bound_n(
        self,
        x1: float,
        features: NDArray[np.float64],
        b: float,
        b_delta: NDArray[np.float64] | None,
    ) -> float:
        """Tube force level from the measured open-loop prediction error (module docstring 4);
        ``b_delta``: b Delta_v, each variant's estimate correction (None: none)."""
        p = self._params
        tb = self._tables
        t = self.sample_period_s
        # The variant that predicts best carries the least model error: its error is the
        # disturbance's (the others' model error is covered by the robust set, not the tube).
        best = float(self._err_ms.min())
        rms = math.sqrt(best)
        # The measured error holds the sensor noise of both measurements; what is left is the
        # disturbance's share (independent noise: the variances add).
        dist_rms = math.sqrt(max(best - tb.check_noise_var, 0.0))
        level_now = max(
            p.disturbance_error_bound_n, p.error_quantile_factor * dist_rms / tb.check_tube
        )
        pending = self._pending
        if self._history_untrusted > 0:
            # After a fallback or a gap in the filter's own steps the command history holds
            # commands it did not choose, or that may not have acted (the last hop's retreat):
            # a prediction over it measures the fault, not the sea (module docstring 4).
            self._history_untrusted -= 1
            pending.clear()
            return min(level_now, p.disturbance_error_max_n)
        # The prediction made check_steps samples ago, with the commands issued since.
        while pending and pending[0][0] < self._step - tb.check_steps:
            pending.popleft()
        if pending and pending[0][0] == self._step - tb.check_steps:
            _, old, old_b_delta = pending.popleft()
            # b u_{k-n} .. b u_{k-1}: the commands issued since that measurement.
            issued = b * np.array(list(itertools.islice(self._u_hist, tb.check_steps))[::-1])
            predicted = tb.check_old @ old + tb.check_new @ issued
            if old_b_delta is not None and old_b_delta.size == predicted.size:
                # (A prediction made before a change of the variant set has no counterpart.)
                # Each variant predicted with its own estimate (w_v = w + b Delta_v).
                predicted = predicted + self._work.check_w_col * old_b_delta
            clip = max(4.0 * rms, 0.02)  # one outlier moves the level by a bounded amount
            # err_ms += a (e^2 - err_ms), e = clip(x1 - predicted, -clip, clip) (compiled)
            update_error_level(
                self._err_ms, x1, predicted, clip, t / (p.error_adaptation_time_s + t)
            )
        pending.append((self._step, features, b_delta))
        return min(level_now, p.disturbance_error_max_n)

    def _initial_caution_n(self, t_s: float) -> float:
        """The forward tube's prior (module docstring 4): initial_caution_n at the first trusted
        sample, decaying with initial_caution_time_s, so that the structure's side is covered
        while the measured prediction error is still being learnt."""
        p = self._params
        if self._t_first is None:
            self._t_first = t_s
        if p.initial_caution_n <= 0.0:
            return 0.0
        age = max(t_s - self._t_first, 0.0)
        return p.initial_caution_n * math.exp(-age / p.initial_caution_time_s)

    # -- the step ----------------------------------------------------------------------------
    def step(
        self,
        t_s: float,
        eta: ArrayLike,
        nu: ArrayLike,
        u_nom_n: float,
        tau_hat_n: float = 0.0,
    ) -> tuple[float, SampledDiagnostics]:
        """Filter u_nom with the (delayed) measurement (eta, nu); returns (u_safe [N], diag)."""
        p = self._params
        tb = self._tables
        e = np.asarray(eta, dtype=float).tolist()
        v = np.asarray(nu, dtype=float).tolist()
        lim = p.thrust_limit_n
        delta = self._advance_estimates()
        if not (math.isfinite(t_s) and all(map(math.isfinite, e)) and all(map(math.isfinite, v))):
            # No trusted state: retreat for this sample (away from the structure, docs/nodes.md).
            u = -min(p.fallback_retreat_n, lim)
            self._record(u)
            base = invalid_state_diagnostics(t_s, self.gamma, u_nom_n)
            return u, SampledDiagnostics(**{**base.__dict__, "u_safe": u})
        u_nom, tau_hat, invalid = finite_inputs(u_nom_n, tau_hat_n)
        row = _first_row(e[3], e[4], e[5])
        x1, x2, b = _north_of_row(e, v, row)
        b = max(b, 0.1)  # facing away from the pile is outside the model (|psi| < 84 deg)
        m = p.model.mass_kg
        a_c = self._coupling_acceleration(t_s, x2, b, v[0])
        w_now = b * tau_hat + p.model.drag_linear_n_s_m * (x2 - b * v[0]) + m * a_c
        # Median of the last three: an impulsive force (a tether snap) sampled by the IMU reads
        # as a sustained one for a whole sample in eq. (7); a step (the jet) passes one sample
        # late.
        self._w_recent.append(w_now)
        w = sorted(self._w_recent)[len(self._w_recent) // 2]

        self._integrate_gamma(t_s)
        hist = np.fromiter(self._u_hist, dtype=float, count=HISTORY_SAMPLES)  # u_{k-1} first
        feat = np.empty(N_STATE_PARAMS + HISTORY_SAMPLES)
        feat[0], feat[1], feat[2] = x1, x2, w
        feat[N_STATE_PARAMS:] = b * hist
        b_delta = None if delta is None else b * delta
        if self._t_last_step is not None and t_s - self._t_last_step > 1.5 * self.sample_period_s:
            self._history_untrusted = HISTORY_SAMPLES  # a gap: what acted in it is unknown
        self._t_last_step = t_s
        level = self._error_bound_n(x1, feat, b, b_delta)
        self._step += 1

        edge = self._forward_edge(t_s, row)
        # Backup conditions (module docstring 3): the forward one (eq. 18-20 counterpart, x1 +
        # tube <= edge under u_k then the full retreat) for every actuation variant, the
        # backward one (eq. 22-24, x1 - tube >= delta_2 under u_k then the full push) for every
        # variant too by default (task_side_variants: assumed keeps it to the assumed actuation:
        # less activity, but the jet's unannounced step then passed delta_2 by up to 8 mm on 1
        # seed of 13); h(z_{k+1}) >= (1 - lambda) h(z_k) (Agrawal & Sreenath) on the successor's
        # horizon s >= T (the points inside the first sample are fixed by the commands already
        # issued); outside (h < 0) the condition asks for recovery at its rate, not at once.
        # The element-wise part runs compiled (rov_control.backup_kernel: the same operations
        # as the plain numpy form, tests/reference_cbf_sampled.py); the products stay here.
        wk = self._work
        back = p.backup_force_fraction * lim  # the backup's force, a margin below the limit
        np.matmul(tb.p_map, feat, out=wk.free)  # x1 on the horizon, u_k = U = 0
        if b_delta is not None:
            wk.free += wk.w_col * b_delta[tb.row_variant]  # each variant with its estimate
        # The operability margin's vehicle at rest holding the estimated force w.
        hold = min(max(-w / b, -lim), lim)
        rest_feat = wk.rest_feat  # zeros but for w and the held command
        rest_feat[2] = w
        rest_feat[N_STATE_PARAMS:] = b * hold
        np.matmul(tb.p_map, rest_feat, out=wk.rest)
        sc = wk.scalars
        # The forward tube's level: the measured one, gamma's force toward the structure (the
        # counterpart of "- gamma" in U_f, eq. 20) and the initial caution (section 4).
        level_f = level + m * self.gamma + self._initial_caution_n(t_s)
        sc[0], sc[1], sc[2], sc[3], sc[4] = level_f, level, edge, b, back
        sc[5], sc[6], sc[7], sc[8] = p.decay_rate, p.recovery_rate, p.delta_2_m, hold
        bounds = wk.bounds
        backup_bounds(
            wk.products, wk.rows, tb.successor_rows, tb.successor_rows_nominal, tb.n_nominal, sc,
            bounds,
        )  # fmt: skip
        # (h_f and h_b, the barrier values at z_k, enter through the bounds.)
        _, _, u_max, u_min, room_hi, room_lo = bounds.tolist()
        crossed = u_min > u_max
        if crossed:
            # Forward wins: the command nearest U_b that still satisfies U_f.
            lo = hi = min(max(u_max, -lim), lim)
        else:
            lo, hi = min(max(u_min, -lim), lim), min(max(u_max, -lim), lim)
        infeasible = u_max < -lim or u_min > lim
        u_safe, status, solve_time_us = self._qp.solve(u_nom, lo, hi)
        self._saturated_retreat = u_safe <= -lim + 1e-6 and (crossed or u_max <= -lim + 1e-6)
        self._record(u_safe)

        b1f = x1 - p.delta_1_m  # eq. (18)
        b2f = x2 + b1f / p.t1_s  # eq. (19)
        b1b = p.delta_2_m - x1  # eq. (22)
        b2b = -x2 + b1b / p.t1_s  # eq. (23)
        rate = p.k1 * min(0.0, b2f) + p.k2 * max(0.0, b2f) + p.k3 * max(0.0, b1f)  # eq. (21)
        rate = min(max(rate, -p.gamma_rate_max_m_s3), p.gamma_rate_max_m_s3)
        if self._saturated_retreat:
            rate = min(rate, 0.0)  # anti-windup: nothing more can be done toward safety
        self._gamma_rate_prev = rate
        # Room [m] for a vehicle at rest holding the estimated force: the width of the x1
        # interval in which both backup conditions hold (x1 enters every trajectory with gain 1).
        room = room_hi - room_lo
        reach = self._reach[-1][1] if self._reach else 0.5 * p.hull_dimensions_m[0]
        base = step_diagnostics(
            t_s, (b1f, b2f, b1b, b2b), self.gamma, rate, u_nom, u_safe, (u_min, u_max),
            (crossed, infeasible), invalid, (status, solve_time_us), lim,
        )  # fmt: skip
        return u_safe, SampledDiagnostics.of_values(
            (
                *base.values(),
                p.face_north_m - x1 - reach,  # clearance_m
                edge,  # forward_edge_m
                level_f,  # error_bound_n
                room,  # operability_margin_m
                room < p.operability_alarm_margin_m,  # operability_alarm
            )
        )

    def _record(self, u: float) -> None:
        self._u_hist.appendleft(float(u))

    def record_command(self, u_n: float) -> None:
        """A command issued without a filter step (the stage's fallback on an untrusted sample):
        the predictor's history must hold every command that acts."""
        self._advance_estimates()
        self._record(u_n)
        self._step += 1
        self._history_untrusted = HISTORY_SAMPLES

    def _integrate_gamma(self, t_s: float) -> None:
        """eq. (21), the rate of the previous sample held over the interval, bounded."""
        p = self._params
        if self._t_prev is not None and t_s > self._t_prev:
            g = self.gamma + (t_s - self._t_prev) * self._gamma_rate_prev
            self.gamma = min(max(g, 0.0), p.gamma_max_m_s2)
        self._t_prev = t_s if self._t_prev is None else max(self._t_prev, t_s)


__all__ = [
    "QP_NOT_SOLVED",
    "SampledCbfParams",
    "SampledCbfSafetyFilter",
    "SampledDiagnostics",
    "build_tables",
    "north_state",
]
