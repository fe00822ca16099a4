"""The sampled-data filter's step as it was before the speed work of issue 20 (main c602900), kept
unchanged as the reference of tests/test_closed_loop_sampled_step.py: the optimised
``rov_control.cbf_sampled.SampledCbfSafetyFilter.step`` must give the same results.

A verbatim copy (only renamed) of the tables and the filter class of rov_control/cbf_sampled.py
and of the QP class rov_control.cbf_filter.SurgeQp (OSQP through its public API) at that commit;
the parameter and diagnostics dataclasses and the prediction maps are imported, since the speed
work does not change them.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from rov_control.cbf_filter import (
    OSQP_INFINITY,
    QP_SOLVED,
    finite_inputs,
    invalid_state_diagnostics,
    step_diagnostics,
)
from rov_control.cbf_sampled import (
    HISTORY_SAMPLES,
    SUBSTEPS,
    SampledCbfParams,
    SampledDiagnostics,
    north_state,
)
from rov_control.surge_prediction import (
    N_STATE_PARAMS,
    ActuationVariant,
    LinearSurgeModel,
    position_map,
    tube_shape,
    velocity_error_shape,
)
from rov_msgs_py.structure import forward_reach_m


class ReferenceSurgeQp:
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

    def solve(self, u_nom: float, lo: float, hi: float) -> tuple[float, int, float]:
        """(u_safe [N], OSQP status value, solve time [us]); the closed form (clip) when OSQP
        reports no solution, and OSQP's answer clipped to [lo, hi] (its eps may sit 1e-10
        outside)."""
        t0 = time.perf_counter()
        self._qp.update(
            q=np.array([-2.0 * u_nom]),
            l=np.array([max(lo, -OSQP_INFINITY)]),
            u=np.array([min(hi, OSQP_INFINITY)]),
        )
        result = self._qp.solve(raise_error=False)
        solve_time_us = (time.perf_counter() - t0) * 1e6
        status = int(result.info.status_val)
        if status == QP_SOLVED and result.x is not None and math.isfinite(result.x[0]):
            return float(min(max(result.x[0], lo), hi)), status, solve_time_us
        return min(max(u_nom, lo), hi), status, solve_time_us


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


def _variants(p: SampledCbfParams, t: float) -> tuple[ActuationVariant, ...]:
    d = p.measurement_delay_s + p.command_delay_s
    lags = {p.actuator_time_constant_s}
    if p.actuator_time_constant_s > 0.0 and p.lag_uncertainty > 0.0:
        # The model is the truth x (1 -+ eps): the truth is the model / (1 +- eps).
        lags |= {
            p.actuator_time_constant_s / (1.0 + p.lag_uncertainty),
            p.actuator_time_constant_s / (1.0 - p.lag_uncertainty),
        }
    n = p.latency_uncertainty_samples if p.actuator_time_constant_s > 0.0 else 0
    delays = {max(d + i * t, 0.0) for i in range(-n, n + 1)}
    nominal = ActuationVariant(p.actuator_time_constant_s, d)
    rest = sorted(
        {ActuationVariant(lag, dl) for lag in lags for dl in delays} - {nominal},
        key=lambda v: (v.lag_s, v.delay_s),
    )
    return (nominal, *rest)


def reference_build_tables(p: SampledCbfParams, sample_period_s: float) -> _Tables:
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
    return _Tables(
        variants=variants,
        p_map=np.ascontiguousarray(full[:, : N_STATE_PARAMS + hist]),
        beta=full[:, i_uk].copy(),
        kappa=full[:, i_back].copy(),
        tube=np.concatenate(tubes),
        successor=np.tile(np.array(s_eval) >= t - 1e-9, len(variants))
        & (np.abs(full[:, i_uk]) > 1e-12),
        row_variant=np.repeat(np.arange(len(variants)), n_eval),
        vel_shape=np.concatenate(vels),
        check_steps=check,
        check_map=cmap,
        check_tube=float(tube_shape(model, np.array([check * t]))[0]),
        # Noise at both ends: position twice, the velocity through its propagation.
        check_noise_var=2.0 * p.position_noise_m**2
        + (p.velocity_noise_m_s * float(velocity_error_shape(model, np.array([check * t]))[0]))
        ** 2,
    )


class ReferenceSampledCbfSafetyFilter:
    """Stateful filter: the command history, the error level, gamma, the attitude window, OSQP."""

    def __init__(self, params: SampledCbfParams, sample_period_s: float) -> None:
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise ValueError(f"sample_period_s = {sample_period_s!r}: must be > 0")
        self.sample_period_s = float(sample_period_s)
        self._qp = ReferenceSurgeQp()
        self._params = params
        self._tables = reference_build_tables(params, self.sample_period_s)
        self.reset()

    @property
    def params(self) -> SampledCbfParams:
        return self._params

    @params.setter
    def params(self, value: SampledCbfParams) -> None:
        """A run-time change rebuilds the tables; the history and the adapted levels carry on."""
        self._params = value
        self._tables = reference_build_tables(value, self.sample_period_s)
        if self._err_ms.size != len(self._tables.variants):
            self._err_ms = np.zeros(len(self._tables.variants))

    def reset(self) -> None:
        p = self._params
        self.gamma: float = p.gamma0
        self._gamma_rate_prev = 0.0
        self._t_prev: float | None = None
        self._t_first: float | None = None
        self._t_last_step: float | None = None
        self._history_untrusted = 0  # samples left without error-level checks
        self._u_hist: deque[float] = deque([0.0] * HISTORY_SAMPLES, maxlen=HISTORY_SAMPLES)
        self._coupling_prev: tuple[float, float, float, float] | None = None  # t, c_v, b, u
        self._a_c = 0.0
        self._w_recent: deque[float] = deque(maxlen=3)
        # EWMA of the squared measured prediction error per variant [m^2]
        self._err_ms = np.zeros(len(self._tables.variants))
        self._pending: deque[tuple[int, NDArray[np.float64]]] = deque()
        self._step = 0
        self._reach: deque[tuple[float, float]] = deque()  # (t, reach), window maximum
        self._saturated_retreat = False

    def _initial_caution_n(self, t_s: float) -> float:
        p = self._params
        if self._t_first is None:
            self._t_first = t_s
        if p.initial_caution_n <= 0.0:
            return 0.0
        return p.initial_caution_n * math.exp(
            -max(t_s - self._t_first, 0.0) / p.initial_caution_time_s
        )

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

    def _forward_edge(self, t_s: float, eta: NDArray[np.float64]) -> float:
        """min(delta_1, face - max reach over the window - min clearance) (module docstring 5)."""
        p = self._params
        reach = float(forward_reach_m(eta[4], eta[5], eta[3], p.hull_dimensions_m))
        window = self._reach
        while window and window[-1][1] <= reach:
            window.pop()  # a monotone deque keeps the window's maximum at its left end
        window.append((t_s, reach))
        while window[0][0] < t_s - p.attitude_window_s:
            window.popleft()
        return min(p.delta_1_m, p.face_north_m - window[0][1] - p.min_clearance_m)

    def _error_bound_n(self, x1: float, features: NDArray[np.float64], b: float) -> float:
        """Tube force level from the measured open-loop prediction error (module docstring 4)."""
        p = self._params
        tb = self._tables
        t = self.sample_period_s
        # The variant that predicts best carries the least model error: its error is the
        # disturbance's (the others' model error is covered by the robust set, not the tube).
        best = float(np.min(self._err_ms))
        rms = math.sqrt(best)
        # The measured error holds the sensor noise of both measurements; what is left is the
        # disturbance's share (independent noise: the variances add).
        dist_rms = math.sqrt(max(best - tb.check_noise_var, 0.0))
        level_now = max(
            p.disturbance_error_bound_n, p.error_quantile_factor * dist_rms / tb.check_tube
        )
        if self._history_untrusted > 0:
            self._history_untrusted -= 1
            self._pending.clear()
            return min(level_now, p.disturbance_error_max_n)
        # The prediction made check_steps samples ago, with the commands issued since.
        while self._pending and self._pending[0][0] < self._step - tb.check_steps:
            self._pending.popleft()
        if self._pending and self._pending[0][0] == self._step - tb.check_steps:
            _, old = self._pending.popleft()
            # b u_{k-n} .. b u_{k-1}: the commands issued since that measurement.
            issued = b * np.array(list(self._u_hist)[: tb.check_steps][::-1])
            predicted = tb.check_map[:, : old.size] @ old + tb.check_map[:, old.size :] @ issued
            clip = max(4.0 * rms, 0.02)  # one outlier moves the level by a bounded amount
            err = np.clip(x1 - predicted, -clip, clip)
            a = t / (p.error_adaptation_time_s + t)
            self._err_ms += a * (err * err - self._err_ms)
        self._pending.append((self._step, features))
        return min(level_now, p.disturbance_error_max_n)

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
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        lim = p.thrust_limit_n
        if not (math.isfinite(t_s) and np.isfinite(eta).all() and np.isfinite(nu).all()):
            # No trusted state: retreat for this sample (away from the structure, docs/nodes.md).
            u = -min(p.fallback_retreat_n, lim)
            self._record(u)
            base = invalid_state_diagnostics(t_s, self.gamma, u_nom_n)
            return u, SampledDiagnostics(**{**base.__dict__, "u_safe": u})
        u_nom, tau_hat, invalid = finite_inputs(u_nom_n, tau_hat_n)
        x1, x2, b = north_state(eta, nu)
        b = max(b, 0.1)  # facing away from the pile is outside the model (|psi| < 84 deg)
        m = p.model.mass_kg
        a_c = self._coupling_acceleration(t_s, x2, b, float(nu[0]))
        w_now = b * tau_hat + p.model.drag_linear_n_s_m * (x2 - b * float(nu[0])) + m * a_c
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
        if self._t_last_step is not None and t_s - self._t_last_step > 1.5 * self.sample_period_s:
            self._history_untrusted = HISTORY_SAMPLES  # a gap: what acted in it is unknown
        self._t_last_step = t_s
        level = self._error_bound_n(x1, feat, b)
        self._step += 1

        edge = self._forward_edge(t_s, eta)
        free = tb.p_map @ feat  # x1 on the horizon with u_k = U = 0, every variant
        margin = p.position_margin_m + p.velocity_margin_m_s * tb.vel_shape
        level_f = level + m * self.gamma + self._initial_caution_n(t_s)
        tube_f = level_f * tb.tube + margin
        tube_b = level * tb.tube + margin
        beta, kappa = tb.beta, tb.kappa
        lam = p.decay_rate
        # Forward (eq. 18-20 counterpart): x1 + tube <= edge under u_k then the full retreat.
        back = p.backup_force_fraction * lim  # the backup's force, a margin below the limit
        slack_f = edge - tube_f - free + kappa * b * back  # >= beta b u_k (+ decay)
        h_f = float(np.min(slack_f + beta * b * back))  # h at z_k: retreat from now on
        # Backward (eq. 22-24 counterpart): x1 - tube >= delta_2 under u_k then the full push.
        # The safety side holds for every actuation variant; the task side too by default
        # (task_side_variants: assumed keeps it to the assumed actuation: less activity, but the
        # jet's unannounced step then passed delta_2 by up to 8 mm on 1 seed of 13).
        nom = tb.row_variant == 0 if p.task_side_variants == "assumed" else tb.row_variant >= 0
        slack_b = (free + kappa * b * back - tube_b - p.delta_2_m)[nom]  # >= -beta b u_k
        h_b = float(np.min(slack_b + beta[nom] * b * back))
        # h(z_{k+1}) >= (1 - lambda) h(z_k) (Agrawal & Sreenath) on the successor's horizon,
        # s >= T: the points inside the first sample are fixed by the commands already issued.
        # Outside (h < 0) the condition asks for recovery at the rate lambda, not at once.
        ok = tb.successor
        u_max = float(np.min((slack_f[ok] - (1.0 - lam) * h_f) / (beta[ok] * b)))
        ok_b = tb.successor[nom]
        lam_b = lam if h_b >= 0.0 else p.recovery_rate
        u_min = float(np.max(-(slack_b[ok_b] - (1.0 - lam_b) * h_b) / (beta[nom][ok_b] * b)))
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
        room = self._operability_margin(tube_f, tube_b, edge, b, lim, w)
        base = step_diagnostics(
            t_s, (b1f, b2f, b1b, b2b), self.gamma, rate, u_nom, u_safe, (u_min, u_max),
            (crossed, infeasible), invalid, (status, solve_time_us), lim,
        )  # fmt: skip
        reach = self._reach[-1][1] if self._reach else 0.5 * p.hull_dimensions_m[0]
        return u_safe, SampledDiagnostics(
            **base.__dict__,
            clearance_m=p.face_north_m - x1 - reach,
            forward_edge_m=edge,
            error_bound_n=level_f,
            operability_margin_m=room,
            operability_alarm=room < p.operability_alarm_margin_m,
        )

    def _operability_margin(
        self,
        tube_f: NDArray[np.float64],
        tube_b: NDArray[np.float64],
        edge: float,
        b: float,
        lim: float,
        w: float,
    ) -> float:
        """Room [m] for a vehicle at rest holding the estimated force: the width of the x1
        interval in which both backup conditions hold (x1 enters every trajectory with gain 1)."""
        tb = self._tables
        hold = min(max(-w / b, -lim), lim)
        feat = np.zeros(N_STATE_PARAMS + HISTORY_SAMPLES)
        feat[2] = w
        feat[N_STATE_PARAMS:] = b * hold
        rest = tb.p_map @ feat + tb.beta * b * hold
        if self._params.task_side_variants == "assumed":
            nom = tb.row_variant == 0
        else:
            nom = tb.row_variant >= 0
        back = self._params.backup_force_fraction * lim
        hi = float(np.min(edge - tube_f - rest + tb.kappa * b * back))
        lo = float(np.max((self._params.delta_2_m + tube_b - rest - tb.kappa * b * back)[nom]))
        return hi - lo

    def _record(self, u: float) -> None:
        self._u_hist.appendleft(float(u))

    def record_command(self, u_n: float) -> None:
        """A command issued without a filter step (the stage's fallback on an untrusted sample):
        the predictor's history must hold every command that acts."""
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
