"""The three per-sample stages of the control chain, as both the nodes and the in-process runner
call them.

Each ROS node (observer, nominal controller, safety filter) owns exactly one stage and calls it
once per sensor sample; the in-process runner (rov_sim.closed_loop) calls the same three stages in
the same order. Keeping the glue between the math modules here, and nowhere else, is what makes the
lockstep graph reproduce the in-process run sample for sample (docs/decisions.md, time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rov_control.cbf_filter import CbfDiagnostics, CbfSafetyFilter
from rov_control.cbf_sampled import SampledCbfSafetyFilter
from rov_control.controller_params import ControlParams
from rov_control.input_gate import ACCEPTED, GateResult, OdometryGate
from rov_control.nominal_controller import nominal_surge_force
from rov_control.observer import DisturbanceObserver, surge_acceleration_from_imu
from rov_control.sliding_mode import SlidingModeController, surge_sliding_mode_force

PLAUSIBLE = GateResult(True, ACCEPTED, 0.0)


class ObserverStage:
    """Disturbance observer, eq. (7), fed by one odometry + IMU sample (decisions D6-D8)."""

    def __init__(self, params: ControlParams, sample_period_s: float) -> None:
        self.params = params
        self.observer = DisturbanceObserver(params.observer, sample_period_s)
        self.gate = OdometryGate(params.input_gate, sample_period_s)
        self.last_gate = PLAUSIBLE

    def update_params(self, params: ControlParams) -> None:
        """Parameters changed at run time (only ``runtime`` fields differ: the gains); the
        estimate and the thrust-model state carry on."""
        self.params = params
        self.observer.params = params.observer
        self.gate.params = params.input_gate

    def update(
        self,
        t_s: float,
        eta: ArrayLike,
        nu: ArrayLike,
        specific_force_body: ArrayLike,
        angular_rate_body: ArrayLike,
        tau_applied_prev_surge_n: float,
        tau_nominal_prev_surge_n: float | None = None,
    ) -> float:
        """tau_hat at t_k [N]; inputs are the measurements of sample k and the surge commands of
        sample k-1 (the force that acted over the interval ending at t_k)."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        self.last_gate = self.gate.check(t_s, eta, nu)
        if not self.last_gate.accepted:
            # An implausible sample reaches no state: eq. (7) holds its estimate (a NaN input);
            # the thrust model still advances, the command was issued.
            return self.observer.update(
                t_s, math.nan, math.nan, tau_applied_prev_surge_n, tau_nominal_prev_surge_n
            )
        u_dot = None
        if self.params.observer.acceleration_source == "imu":
            # The IMU's angular rate is the better omega for the omega x v term (docs/decisions.md
            # D8).
            u_dot = surge_acceleration_from_imu(
                specific_force_body,
                angular_rate_body,
                nu[:3],
                float(eta[3]),
                float(eta[4]),
                self.params.observer.gravity_m_s2,
            )
        return self.observer.update(
            t_s, float(nu[0]), u_dot, tau_applied_prev_surge_n, tau_nominal_prev_surge_n
        )


class NominalStage:
    """Nominal wrench: Lyapunov surge law eq. (15)/(17) (docs/decisions.md D3) in body x,
    sliding-mode
    control of the other five DOFs (paper Section IV, refs [26], [28])."""

    def __init__(self, params: ControlParams, sample_period_s: float | None = None) -> None:
        self.params = params
        self.sliding_mode = SlidingModeController(params.sliding_mode)
        self.gate = (
            None if sample_period_s is None else OdometryGate(params.input_gate, sample_period_s)
        )
        self.last_gate = PLAUSIBLE

    def update_params(self, params: ControlParams) -> None:
        """Parameters changed at run time (gains, limits); both laws are stateless."""
        self.params = params
        self.sliding_mode = SlidingModeController(params.sliding_mode)
        if self.gate is not None:
            self.gate.params = params.input_gate

    def compute(
        self,
        eta: ArrayLike,
        nu: ArrayLike,
        eta_ref: ArrayLike,
        eta_ref_dot: ArrayLike,
        eta_ref_ddot: ArrayLike,
        tau_hat_surge_n: float,
        t_s: float | None = None,
    ) -> NDArray[np.float64]:
        """The nominal wrench; with a gate (a sample period at construction) and ``t_s`` an
        implausible sample is replaced by the last accepted one (the laws are stateless: the
        command it gave is given again)."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        if self.gate is not None and t_s is not None:
            self.last_gate = self.gate.check(t_s, eta, nu)
            last = self.gate.last_accepted
            if not self.last_gate.accepted and last is not None:
                eta, nu = last[1], last[2]
        tau = self.sliding_mode.compute(eta, nu, eta_ref, eta_ref_dot, eta_ref_ddot).tau_body.copy()
        # Control design model (5): x1 = eta_1 (structure-relative surge position), x2 = nu_1;
        # (x1, x2, x1d, x2d, x2d_dot) for either surge law.
        surge = (
            float(eta[0]),
            float(nu[0]),
            float(np.asarray(eta_ref)[0]),
            float(np.asarray(eta_ref_dot)[0]),
            float(np.asarray(eta_ref_ddot)[0]),
        )
        if self.params.mode == "sliding_mode":
            # Comparison study: the SMC law on surge in place of eq. (15)/(17) + filter.
            ff = self.params.nominal.disturbance_feedforward
            tau[0] = surge_sliding_mode_force(
                self.params.sliding_mode,
                self.params.surge_model,
                *surge,
                tau_hat_surge_n if ff else 0.0,
            )
            return tau
        tau[0] = nominal_surge_force(self.params.nominal, *surge, tau_hat_surge_n)
        return tau


@dataclass(frozen=True)
class FilterOutput:
    tau_applied: NDArray[np.float64]
    diagnostics: CbfDiagnostics | None
    gate: GateResult = PLAUSIBLE
    fallback: str | None = None  # "retreat" / "hold" while the inputs are not trusted


class FilterStage:
    """Adaptive HOCBF safety filter eq. (18)-(25) on surge, thrust limits on all DOFs
    (docs/decisions.md D9, D16). In modes without the filter the surge command passes through,
    clipped to its thrust limit."""

    def __init__(self, params: ControlParams, sample_period_s: float) -> None:
        self.params = params
        # control.cbf.formulation: the paper's filter as published, or the sampled-data variant
        # (docs/model_cbf_sampled.md); both share the step() interface and the diagnostics.
        if params.cbf.formulation == "sampled":
            # Told the observer's configuration: each actuation variant then predicts with the
            # estimate its own thrust would have given (rov_control.estimate_variants).
            self.filter = SampledCbfSafetyFilter(
                params.sampled_cbf, sample_period_s, observer=params.observer
            )
        else:
            self.filter = CbfSafetyFilter(params.cbf, sample_period_s)
        self._limits = np.asarray(params.thrust_limits, dtype=float)
        self._neg_limits = -self._limits
        self.sample_period_s = float(sample_period_s)
        self.gate = OdometryGate(params.input_gate, sample_period_s)
        self._untrusted_since_s: float | None = None
        self._last_issued_s: float | None = None

    def update_params(self, params: ControlParams) -> None:
        """Parameters changed at run time (only ``runtime`` fields differ: band edges, gains,
        gamma clamps, thrust limits); gamma, the command history and the QP carry on."""
        self.params = params
        if isinstance(self.filter, SampledCbfSafetyFilter):
            self.filter.params = params.sampled_cbf
        else:
            self.filter.params = params.cbf
        self._limits = np.asarray(params.thrust_limits, dtype=float)
        self._neg_limits = -self._limits
        self.gate.params = params.input_gate

    def record_issued(self, surge_n: float, t_s: float) -> None:
        """A command the node issued without a step (the stale-odometry safe command): the
        sampled filter's predictor history gets one entry per sample period it covers."""
        if not isinstance(self.filter, SampledCbfSafetyFilter):
            return
        last = self._last_issued_s
        n = 1 if last is None else int(max(t_s - last, 0.0) / self.sample_period_s)
        for _ in range(min(n, 30)):
            self.filter.record_command(surge_n)
        if n >= 1 or last is None:
            self._last_issued_s = t_s

    def fallback_surge_n(self, untrusted_for_s: float) -> tuple[float, str]:
        """(surge force, mode) after ``untrusted_for_s`` without a trusted sample: the retreat
        along body -x (away from the structure) for retreat_duration_s, then the hold (the same
        policy and values as the last hop's watchdog: docs/nodes.md, fallback)."""
        fb = self.params.fallback
        if untrusted_for_s <= fb.retreat_duration_s:
            return -fb.retreat_force_n, "retreat"
        return -fb.hold_force_n, "hold"

    def step(
        self, t_s: float, eta: ArrayLike, nu: ArrayLike, tau_nominal: ArrayLike, tau_hat_n: float
    ) -> FilterOutput:
        tau = np.array(tau_nominal, dtype=float)
        u_nom = tau.item(0)
        # A non-finite nominal entry must never reach the thrusters: zero it (safe fallback).
        if not all(map(math.isfinite, tau.tolist())):
            tau[~np.isfinite(tau)] = 0.0
        gate = self.gate.check(t_s, eta, nu)
        if not gate.accepted:
            # Not believed: no filter step (gamma and the error level untouched); the retreat.
            if self._untrusted_since_s is None:
                self._untrusted_since_s = t_s
            force, mode = self.fallback_surge_n(max(t_s - self._untrusted_since_s, 0.0))
            tau[0] = force
            if isinstance(self.filter, SampledCbfSafetyFilter):
                self.filter.record_command(force)  # its predictor must know what was issued
            return FilterOutput(self._clip(tau), None, gate, mode)
        self._untrusted_since_s = None
        if self.params.filter_enabled:
            if isinstance(self.filter, SampledCbfSafetyFilter):
                # The sampled filter's barrier is on North with the full kinematics (eta, nu).
                u_safe, diag = self.filter.step(t_s, eta, nu, u_nom, tau_hat_n)
            else:
                u_safe, diag = self.filter.step(
                    t_s, float(np.asarray(eta)[0]), float(np.asarray(nu)[0]), u_nom, tau_hat_n
                )
            tau[0] = u_safe
        else:
            diag = None
        return FilterOutput(self._clip(tau), diag, gate)

    def _clip(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """numpy.clip(tau, -limits, limits)'s result, without its Python-level dispatch."""
        return np.minimum(np.maximum(tau, self._neg_limits), self._limits)
