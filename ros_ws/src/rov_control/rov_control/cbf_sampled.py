"""Sampled-data adaptive CBF for surge: zero-order hold, first-order thruster lag, known delays.

A variant of the paper's adaptive HOCBF filter (eq. 18-25, :mod:`rov_control.cbf_filter`) that is
posed in discrete time on the exact zero-order-hold (ZOH) discretisation of the surge model, so its
guarantee holds at the control rate instead of only in the limit T -> 0. The derivation, the
invariance condition and the parameter table are in docs/model_cbf_sampled.md; in short:

1. Model (paper eq. 5-6) with thruster lag: m x2' = -d(x2) x2 + F + tau_dis, x1' = x2,
   T_a F' = u - F (T_a = 0: F = u). The drag is linearised about the current (predicted)
   velocity v0: d(x2) x2 ~ c0 x2 - d_quad |v0| v0, c0 = d_lin + 2 d_quad |v0|.
2. Augmented state z = [x1, x2, (F,) w] with w = tau_hat + d_quad |v0| v0 held constant over a
   sample (the estimate of eq. 7 plus the linearisation offset). Exact ZOH: z+ = Phi z + G u +
   (disturbance-error terms), Phi and G from one matrix exponential (Van Loan).
3. Predictor (Molnar, Kiss, Ames & Orosz, "Safety-Critical Control with Input Delay in Dynamic
   Environment"; Kiss, Das, Molnar & Ames, "Integral Control Barrier Functions with Input Delay:
   Prediction, Feasibility, and Robustness"): the state measured D_m seconds ago is propagated
   over D_m + D_c with the commands this filter already issued, to the instant at which the
   command u_k starts to act. The lag state F is not measured: it is reconstructed from the same
   command history. A worst-case prediction-error bound enters every constraint as a margin.
4. High-order discrete CBF (Agrawal & Sreenath, "Discrete Control Barrier Functions for
   Safety-Critical Control of Discrete Systems with Application to Bipedal Robot Navigation";
   high-order chain as in the continuous HOCBF of eq. 18-19): psi_0 = h, psi_{i+1}(z) =
   psi_i(Phi z) - (1 - lambda_{i+1}) psi_i(z) - (robustness margins). All r levels are enforced:
   psi_i(z_{k+1}) >= (1 - lambda_{i+1}) psi_i(z_k), i = 0..r-1 (r = 2 without lag, 3 with), each
   an affine inequality in the scalar u_k, so the QP stays one-dimensional.
5. gamma (eq. 21) tightens the top forward level by max(gamma, 0) T^2 (the discrete counterpart
   of "- gamma" in U_f, eq. 20); the barrier values fed to eq. (21) are B1f = x1 - delta_1 and
   B2f = -psi_1^f / T (the paper's sign: <= 0 is safe; for T_a = 0, B2f ~ x2 + B1f / (T/lambda_1),
   eq. 19 with T1 = T / lambda_1).

Conflict and bad-input policy are those of :class:`rov_control.cbf_filter.CbfSafetyFilter`
(forward constraint wins, the thrust limit always wins, NaN state -> 0 N), implemented by the
shared :func:`feasible_interval` / :func:`closed_form_safe_input`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from rov_msgs_py.param_schema import Section, param, subsection

from rov_control.cbf_filter import (
    CbfDiagnostics,
    SurgeQp,
    closed_form_safe_input,
    feasible_interval,
    finite_inputs,
    held_gamma_step,
    invalid_state_diagnostics,
    step_diagnostics,
)
from rov_control.surge_model import SurgeModelParams

SECTION = "control.sampled_cbf"
# Sub-intervals per segment for the L1 norm of the disturbance-to-barrier kernel (the worst-case
# effect of a bounded, time-varying error over one interval; see docs/model_cbf_sampled.md).
MARGIN_SUBDIVISIONS = 8
# |coefficient of u_k| [m/N] below which a level does not depend on u_k (never met in practice).
COEFFICIENT_EPS = 1e-15


@dataclass(frozen=True)
class SampledCbfParams(Section):
    """Sampled-data adaptive CBF parameters (docs/model_cbf_sampled.md); defaults: the paper's
    ideal actuation (no thruster lag, no latency). A scenario with thrusters or latency sets
    actuator_time_constant_s / measurement_delay_s (scenarios/paper_actuated.yaml), together with
    control.observer.input: modelled_thrust (the estimate must not contain F - u: the predictor
    already models the lag)."""

    SECTION: ClassVar[str] = "control.sampled_cbf"
    delta_1_m: float = param(-0.08, "forward band edge (from control.cbf.delta_1_m)", "m",
                             derived=True)  # fmt: skip
    delta_2_m: float = param(-0.15, "backward band edge (from control.cbf.delta_2_m)", "m",
                             derived=True)  # fmt: skip
    # Discrete CBF decay rates (Agrawal & Sreenath): h(k+1) >= (1 - lambda) h(k), 0 < lambda <= 1.
    lambda_1: float = param(0.5, "position-level decay rate (T1 = T / lambda_1)", gt=0, le=1)
    lambda_2: float = param(0.7, "velocity-level decay rate (T2 = T / lambda_2)", gt=0, le=1)
    lambda_3: float = param(0.9, "thrust-level decay rate (with a lag only)", gt=0, le=1)
    actuator_time_constant_s: float = param(
        0.0, "thruster lag T_a the filter assumes (0: F = u)", "s", ge=0
    )
    measurement_delay_s: float = param(
        0.0, "age of the measured state when the filter runs", "s", ge=0
    )
    command_delay_s: float = param(0.0, "from the filter's output to the command acting", "s", ge=0)
    # |tau_dis(t) - tau_hat_k| <= bound + rate |t - t_k| (includes the drag linearisation error).
    disturbance_error_bound_n: float = param(
        50.0, "bound on the observer's estimation error", "N", ge=0
    )
    disturbance_rate_bound_n_s: float = param(
        60.0, "bound on the disturbance's rate of change", "N/s", ge=0
    )
    k1: float = param(0.01, "k1 of eq. (21)", ge=0)
    k2: float = param(25.0, "k2 of eq. (21)", ge=0)
    k3: float = param(100.0, "k3 of eq. (21)", ge=0)
    # [m/s^2], eq. (20). 0: the margins above carry the robustness; gamma only grows (eq. 21) if
    # the state leaves K, i.e. if the stated bounds were violated.
    gamma0: float = param(0.0, "gamma(0); 0: the margins carry the robustness", "m/s^2")
    thrust_limit_n: float = param(
        500.0, "from control.thrust_limits[0] (the margins use it)", "N", derived=True
    )
    model: SurgeModelParams = subsection(SurgeModelParams, derived=True)

    def check(self) -> None:
        s = SECTION
        if self.delta_2_m >= self.delta_1_m:
            raise ValueError(
                f"{s}.delta_2_m = {self.delta_2_m!r}: must be < {s}.delta_1_m = {self.delta_1_m!r}"
            )
        lim = self.thrust_limit_n
        if not (isinstance(lim, int | float) and math.isfinite(lim) and lim > 0):
            raise ValueError(f"control.thrust_limits[0] = {lim!r}: must be > 0")
        object.__setattr__(self, "thrust_limit_n", float(lim))
        object.__setattr__(self, "delta_1_m", float(self.delta_1_m))
        object.__setattr__(self, "delta_2_m", float(self.delta_2_m))

    @property
    def order(self) -> int:
        """r: integrators between u and x1 (2, or 3 with the thruster lag)."""
        return 3 if self.actuator_time_constant_s > 0.0 else 2

    @property
    def lambdas(self) -> tuple[float, ...]:
        return (self.lambda_1, self.lambda_2, self.lambda_3)[: self.order]


# --------------------------------------------------------------------------------------------
# Model: exact ZOH discretisation of the linearised, lag-augmented surge model
# --------------------------------------------------------------------------------------------


def linearised_drag(model: SurgeModelParams, v0_m_s: float) -> tuple[float, float]:
    """(c0 [N s/m], offset [N]) with d(x2) x2 ~ c0 x2 - offset about x2 = v0 (eq. 6 drag).

    c0 = d_lin + 2 d_quad |v0| (tangent); offset = d_quad |v0| v0. The remainder is
    d_quad (|x2| x2 - |v0| v0 - 2 |v0| (x2 - v0)), at most d_quad (x2 - v0)^2 in magnitude.
    """
    c0 = model.drag_linear_n_s_m + 2.0 * model.drag_quadratic_n_s2_m2 * abs(v0_m_s)
    return c0, model.drag_quadratic_n_s2_m2 * abs(v0_m_s) * v0_m_s


def zoh_matrices(
    model: SurgeModelParams, actuator_time_constant_s: float, c0_n_s_m: float, h_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(Phi, G_u, G_e) of z(t+h) = Phi z(t) + G_u u + G_e e for u, e constant over [t, t+h].

    z = [x1, x2, F, w] (lag) or [x1, x2, w] (T_a = 0); w is a constant force state (tau_hat plus
    the linearisation offset), e an additive force error. Continuous model:
        x1' = x2,  m x2' = -c0 x2 + F + w + e,  T_a F' = u - F,  w' = 0    (paper eq. 5-6 + lag)
    Exact ZOH via the exponential of the augmented matrix [[A, B], [0, 0]] (Van Loan).
    """
    m = model.mass_kg
    ta = actuator_time_constant_s
    if ta > 0.0:
        a = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [0.0, -c0_n_s_m / m, 1.0 / m, 1.0 / m],
                [0.0, 0.0, -1.0 / ta, 0.0],
                [0.0, 0.0, 0.0, 0.0],
            ]
        )
        b = np.array([[0.0, 0.0], [0.0, 1.0 / m], [1.0 / ta, 0.0], [0.0, 0.0]])
    else:
        a = np.array([[0.0, 1.0, 0.0], [0.0, -c0_n_s_m / m, 1.0 / m], [0.0, 0.0, 0.0]])
        b = np.array([[0.0, 0.0], [1.0 / m, 1.0 / m], [0.0, 0.0]])
    n = a.shape[0]
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = a
    big[:n, n:] = b
    e = scipy.linalg.expm(big * h_s)
    return e[:n, :n], e[:n, n], e[:n, n + 1]


def _error_kernel(
    model: SurgeModelParams, ta: float, c0: float, h: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(Phi(h), K) with K[j] the state response to a unit error on sub-interval j of [0, h]."""
    n_sub = MARGIN_SUBDIVISIONS
    phi_s, _, ge_s = zoh_matrices(model, ta, c0, h / n_sub)
    cols = []
    acc = ge_s.copy()
    for _ in range(n_sub):  # the last sub-interval's error has propagated 0 sub-steps
        cols.append(acc.copy())
        acc = phi_s @ acc
    phi = np.linalg.matrix_power(phi_s, n_sub)
    return phi, np.array(cols[::-1])


# --------------------------------------------------------------------------------------------
# Barrier chain and the constraints on u_k (closed form)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BarrierChain:
    """psi_i(z) = a[i] @ z + b[i], i = 0..r-1, for one direction; g[i] = a[i] @ G_u."""

    a: NDArray[np.float64]  # (r + 1, n): row r is the top constraint's linear form
    b: NDArray[np.float64]  # (r + 1,)
    g: NDArray[np.float64]  # (r,)


def barrier_chain(
    params: SampledCbfParams,
    phi: NDArray[np.float64],
    g_u: NDArray[np.float64],
    step_kernel: NDArray[np.float64],
    pred_kernel: NDArray[np.float64],
    forward: bool,
) -> BarrierChain:
    """High-order discrete CBF chain (Agrawal & Sreenath; HOCBF chain of eq. 18-19, 22-23).

    psi_0 = delta_1 - x1 (forward, = -B1f of eq. 18) or x1 - delta_2 (backward, = -B1b, eq. 22).
    psi_{i+1}(z) = psi_i(Phi z) - (1 - lambda_{i+1}) psi_i(z) - m_i - 2 p_i, where
      m_i = e_step sum_j |a_i K_step[j]| + |a_i[w]| rate T   (one-step disturbance error, w drift)
      p_i = e_pred sum_j |a_{i+1} K_pred[j]|                  (predictor error, Molnar et al.)
    The kernels passed in are already scaled by e_step / e_pred. Row r of ``a``/``b`` is the
    level r-1 constraint's form psi_r (not itself a barrier); ``b`` excludes gamma.
    """
    n = phi.shape[0]
    r = params.order
    lam = params.lambdas
    a = np.zeros((r + 1, n))
    b = np.zeros(r + 1)
    a[0, 0] = -1.0 if forward else 1.0
    b[0] = params.delta_1_m if forward else -params.delta_2_m
    drift = params.disturbance_rate_bound_n_s  # w state drift bound [N/s] (times T below)
    for i in range(r):
        a[i + 1] = (phi - (1.0 - lam[i]) * np.eye(n)).T @ a[i]
        m_i = float(np.abs(step_kernel @ a[i]).sum()) + abs(a[i, -1]) * drift
        p_i = float(np.abs(pred_kernel @ a[i + 1]).sum())
        b[i + 1] = lam[i] * b[i] - m_i - 2.0 * p_i
    g = a[:r] @ g_u
    return BarrierChain(a, b, g)


def chain_bounds(
    chain: BarrierChain,
    pred_kernel: NDArray[np.float64],
    z_hat: NDArray[np.float64],
    top_tightening: float,
) -> tuple[float, float]:
    """(lower, upper) bound on u_k from psi_i(z_{k+1}) >= (1 - lambda_{i+1}) psi_i(z_k), all i.

    Level i in terms of the predicted state z_hat (true state within the prediction error):
        psi_{i+1}(z_hat) + p_i + g_i u_k >= (top_tightening if i = r-1 else 0)
    (p_i added back once: psi_{i+1} holds 2 p_i, one is consumed by the error of z_hat itself.)
    """
    lo, hi = -math.inf, math.inf
    r = chain.g.size
    for i in range(r):
        p_i = float(np.abs(pred_kernel @ chain.a[i + 1]).sum())
        rhs = (top_tightening if i == r - 1 else 0.0) - (chain.a[i + 1] @ z_hat + chain.b[i + 1])
        rhs -= p_i
        gi = float(chain.g[i])
        if gi < -COEFFICIENT_EPS:
            hi = min(hi, rhs / gi)
        elif gi > COEFFICIENT_EPS:
            lo = max(lo, rhs / gi)
    return lo, hi


@dataclass(frozen=True)
class Prediction:
    """Predicted state at the instant u_k starts to act, and its scaled error kernel."""

    z_hat: NDArray[np.float64]
    pred_kernel: NDArray[np.float64]  # rows: responses to a unit error, times e_pred


def sampled_input_bounds(
    params: SampledCbfParams,
    sample_period_s: float,
    z_hat: NDArray[np.float64],
    gamma: float,
    pred_kernel: NDArray[np.float64] | None = None,
) -> tuple[float, float, BarrierChain, BarrierChain]:
    """Closed-form (u_min, u_max) and the two chains at the predicted state ``z_hat``.

    The drag is linearised about z_hat[1]; z_hat[-1] must be tau_hat plus the linearisation
    offset about z_hat[1] (see :func:`augmented_state`). u_min is the backward bound (eq. 22-24),
    u_max the forward one (eq. 18-20) tightened by max(gamma, 0) T^2.
    """
    p = params
    t = sample_period_s
    ta = p.actuator_time_constant_s
    c0, _ = linearised_drag(p.model, float(z_hat[1]))
    _, g_u, _ = zoh_matrices(p.model, ta, c0, t)
    phi, k_step = _error_kernel(p.model, ta, c0, t)
    e_step = p.disturbance_error_bound_n + p.disturbance_rate_bound_n_s * (p.command_delay_s + t)
    k_step = k_step * e_step
    if pred_kernel is None:
        pred_kernel = np.zeros((1, phi.shape[0]))
    fwd = barrier_chain(p, phi, g_u, k_step, pred_kernel, forward=True)
    bwd = barrier_chain(p, phi, g_u, k_step, pred_kernel, forward=False)
    # gamma tightens only the top forward level, like "- gamma" in U_f (eq. 20); a negative
    # gamma (eq. 21 lets it decrease inside K) would loosen it and is not applied.
    f_lo, u_max = chain_bounds(fwd, pred_kernel, z_hat, max(gamma, 0.0) * t * t)
    u_min, b_hi = chain_bounds(bwd, pred_kernel, z_hat, 0.0)
    # Coefficients have the expected sign (forward: upper bounds only); keep any stray one.
    return max(u_min, f_lo), min(u_max, b_hi), fwd, bwd


def augmented_state(
    params: SampledCbfParams, x1_m: float, x2_m_s: float, thrust_n: float, tau_hat_n: float
) -> NDArray[np.float64]:
    """z = [x1, x2, (F,) w], w = tau_hat + d_quad |x2| x2 (drag linearised about x2)."""
    _, offset = linearised_drag(params.model, x2_m_s)
    w = tau_hat_n + offset
    if params.actuator_time_constant_s > 0.0:
        return np.array([x1_m, x2_m_s, thrust_n, w])
    return np.array([x1_m, x2_m_s, w])


def safe_set_levels(
    params: SampledCbfParams,
    sample_period_s: float,
    x1_m: float,
    x2_m_s: float,
    thrust_n: float = 0.0,
    tau_hat_n: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(psi^f_0..r-1, psi^b_0..r-1) at a state without delay; all >= 0 <=> the state is in K.

    K is the set whose forward invariance the filter guarantees (docs/model_cbf_sampled.md);
    the prediction margins of a delayed filter are included via its delays.
    """
    z = augmented_state(params, x1_m, x2_m_s, thrust_n, tau_hat_n)
    kernel = _prediction_kernel_only(params, sample_period_s, x2_m_s)
    _, _, fwd, bwd = sampled_input_bounds(params, sample_period_s, z, params.gamma0, kernel)
    r = params.order
    return fwd.a[:r] @ z + fwd.b[:r], bwd.a[:r] @ z + bwd.b[:r]


def _prediction_kernel_only(
    params: SampledCbfParams, sample_period_s: float, v0: float
) -> NDArray[np.float64]:
    """The scaled prediction-error kernel of a delay window with the drag frozen at v0."""
    n_full, rho = _split_delay(params, sample_period_s)
    ta = params.actuator_time_constant_s
    c0, _ = linearised_drag(params.model, v0)
    segs = ([rho] if rho > 0.0 else []) + [sample_period_s] * n_full
    return _stack_kernels(params, [(c0, h) for h in segs], ta)


def _split_delay(params: SampledCbfParams, t: float) -> tuple[int, float]:
    """D = D_m + D_c = N T + rho, 0 <= rho < T (rho below 1e-9 T counts as 0)."""
    d = params.measurement_delay_s + params.command_delay_s
    n = math.floor(d / t + 1e-9)
    rho = d - n * t
    if rho < 1e-9 * t:
        rho = 0.0
    return n, rho


def _stack_kernels(
    params: SampledCbfParams, segments: list[tuple[float, float]], ta: float
) -> NDArray[np.float64]:
    """Error responses at the window end for consecutive segments (c0, h), scaled by e_pred."""
    n = 4 if ta > 0.0 else 3
    rows: list[NDArray[np.float64]] = []
    for c0, h in segments:
        phi, k = _error_kernel(params.model, ta, c0, h)
        rows = [phi @ row for row in rows]
        rows.extend(list(k))
    if not rows:
        return np.zeros((1, n))
    p = params
    e_pred = p.disturbance_error_bound_n + p.disturbance_rate_bound_n_s * max(
        p.measurement_delay_s, p.command_delay_s
    )
    return np.array(rows) * e_pred


def sampled_safe_input(
    params: SampledCbfParams,
    sample_period_s: float,
    z_hat: NDArray[np.float64],
    gamma: float,
    u_nom_n: float,
    pred_kernel: NDArray[np.float64] | None = None,
) -> float:
    """Test oracle: the exact minimiser of (u - u_nom)^2 over the sampled CBF interval."""
    u_min, u_max, _, _ = sampled_input_bounds(params, sample_period_s, z_hat, gamma, pred_kernel)
    return closed_form_safe_input(u_nom_n, u_min, u_max, params.thrust_limit_n)


# --------------------------------------------------------------------------------------------
# The filter
# --------------------------------------------------------------------------------------------


class SampledCbfSafetyFilter:
    """Stateful sampled-data filter: gamma, the issued-command history, the lag state, OSQP."""

    def __init__(self, params: SampledCbfParams, sample_period_s: float) -> None:
        self.params = params
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise ValueError(f"sample_period_s = {sample_period_s!r}: must be > 0")
        self.sample_period_s = float(sample_period_s)
        self._n_full, self._rho = _split_delay(params, self.sample_period_s)
        self._qp = SurgeQp()
        self.reset()

    def reset(self) -> None:
        self.gamma: float = self.params.gamma0
        self._gamma_rate_prev: float = 0.0
        self._t_prev: float | None = None
        # Issued commands u_j and the lag state F_j at the instant u_j starts to act, j = 0, 1, ..
        # Before the first step the thrusters are idle (u = F = 0).
        self._u_hist: list[float] = []
        self._f_hist: list[float] = [0.0]
        self.last_prediction: Prediction | None = None

    # -- command history ------------------------------------------------------------------------
    def _u(self, j: int) -> float:
        return self._u_hist[j] if 0 <= j < len(self._u_hist) else 0.0

    def _f(self, j: int) -> float:
        return self._f_hist[j] if 0 <= j < len(self._f_hist) else 0.0

    def _record(self, u: float) -> None:
        ta = self.params.actuator_time_constant_s
        a = math.exp(-self.sample_period_s / ta) if ta > 0.0 else 0.0
        self._f_hist.append(a * self._f_hist[-1] + (1.0 - a) * u)  # exact lag ZOH
        self._u_hist.append(u)
        keep = self._n_full + 3
        if len(self._u_hist) > keep:  # bounded memory; indices stay relative to the tail
            drop = len(self._u_hist) - keep
            del self._u_hist[:drop]
            del self._f_hist[:drop]

    def _predict(self, x1: float, x2: float, tau_hat: float) -> Prediction:
        """Predictor (Molnar et al.): propagate the measurement over D_m + D_c, commands known."""
        p = self.params
        t = self.sample_period_s
        ta = p.actuator_time_constant_s
        k = len(self._u_hist)  # index of the command being computed now
        n_full, rho = self._n_full, self._rho
        j0 = k - n_full - (1 if rho > 0.0 else 0)
        f0 = self._f(j0)
        if ta > 0.0 and rho > 0.0:  # lag state at the measurement instant (T - rho into j0)
            s0 = t - rho
            a0 = math.exp(-s0 / ta)
            f0 = a0 * f0 + (1.0 - a0) * self._u(j0)
        segments = ([(rho, j0)] if rho > 0.0 else []) + [
            (t, j) for j in range(k - n_full, k)
        ]  # (length, index of the acting command)
        z = augmented_state(p, x1, x2, f0, tau_hat)
        seg_drag: list[tuple[float, float]] = []
        for h, j in segments:
            c0, off = linearised_drag(p.model, float(z[1]))  # re-linearise per segment
            z[-1] = tau_hat + off
            phi, g_u, _ = zoh_matrices(p.model, ta, c0, h)
            z = phi @ z + g_u * self._u(j)
            seg_drag.append((c0, h))
        if ta > 0.0:
            z[2] = self._f(k)  # exact: the lag state depends on the commands only
        z = augmented_state(p, float(z[0]), float(z[1]), float(z[2]) if ta > 0 else 0.0, tau_hat)
        kernel = _stack_kernels(p, seg_drag, ta)
        return Prediction(z, kernel)

    def _integrate_gamma(self, t_s: float) -> None:
        # eq. (21), the rate of the previous sample held over the interval
        self.gamma, self._t_prev = held_gamma_step(
            self.gamma, self._gamma_rate_prev, self._t_prev, t_s
        )

    def step(
        self, t_s: float, x1_m: float, x2_m_s: float, u_nom_n: float, tau_hat_n: float = 0.0
    ) -> tuple[float, CbfDiagnostics]:
        """Filter u_nom with the (delayed) measurement; returns (u_safe [N], diagnostics)."""
        p = self.params
        if not (math.isfinite(t_s) and math.isfinite(x1_m) and math.isfinite(x2_m_s)):
            self._record(0.0)  # 0 N is what is issued; the predictor must know it
            return 0.0, invalid_state_diagnostics(t_s, self.gamma, u_nom_n)
        u_nom, tau_hat, invalid = finite_inputs(u_nom_n, tau_hat_n)

        self._integrate_gamma(t_s)
        pred = self._predict(x1_m, x2_m_s, tau_hat)
        self.last_prediction = pred
        u_min, u_max, fwd, bwd = sampled_input_bounds(
            p, self.sample_period_s, pred.z_hat, self.gamma, pred.pred_kernel
        )
        lo, hi, crossed, infeasible = feasible_interval(u_min, u_max, p.thrust_limit_n)

        u_safe, status, solve_time_us = self._qp.solve(u_nom, lo, hi)
        self._record(u_safe)

        z = pred.z_hat
        t = self.sample_period_s
        b1f = float(z[0]) - p.delta_1_m  # eq. (18) at the predicted state
        b2f = -float(fwd.a[1] @ z + fwd.b[1]) / t  # discrete counterpart of eq. (19)
        b1b = p.delta_2_m - float(z[0])  # eq. (22)
        b2b = -float(bwd.a[1] @ z + bwd.b[1]) / t  # eq. (23)
        rate = p.k1 * min(0.0, b2f) + p.k2 * max(0.0, b2f) + p.k3 * max(0.0, b1f)  # eq. (21)
        self._gamma_rate_prev = rate
        diag = step_diagnostics(
            t_s, (b1f, b2f, b1b, b2b), self.gamma, rate, u_nom, u_safe, (u_min, u_max),
            (crossed, infeasible), invalid, (status, solve_time_us), p.thrust_limit_n,
        )  # fmt: skip
        return u_safe, diag
