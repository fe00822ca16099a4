"""The disturbance estimate an observer would give under each actuation variant of the filter.

The observer (eq. 7, :mod:`rov_control.observer`) subtracts a thrust F_obs from the measured
inertia and drag: y = m u_dot + d(u) u - F_obs. When the thrusters are slower or later than the
thrust model it uses, the difference F_true - F_obs is read as disturbance: tau_hat carries the
low-passed thrust error, up to hundreds of newtons while the commands swing (measured: 300 N of
estimate error against a 20 N true disturbance with the lag 50 % under the truth and one sample
of latency missing, docs/model_cbf_sampled.md section 13). A filter that predicts with the
variant v's thrust but the observer's estimate then combines two inconsistent models: the very
variant that is the truth is given a wrong disturbance.

Eq. (7) is linear in its input, so the estimate an observer with variant v's thrust model F_v
would have produced from the same measurements is

    tau_hat_v = tau_hat + Delta_v,
    Delta_v(t_k) = exp(-a dt) Delta_v(t_{k-1}) + (b / a) (1 - exp(-a dt)) (F_obs(t_k) - F_v(t_k))

(the exact zero-order-hold step of eq. 7, docs/decisions.md D7, driven by the difference of the
two inputs). :class:`VariantEstimates` runs one :class:`~rov_control.observer.ThrustModel` per
variant next to the observer's own and returns Delta per variant and sample. A variant whose
thrust model equals the observer's gets exactly 0.0 (no arithmetic on it), so the assumed
variant, when the observer is told the same actuation, predicts with the observer's estimate
bit for bit.

The observer's input ``nominal`` (the paper's literal eq. 7, fed the nominal command) cannot be
reconstructed from the applied commands the filter issues: no correction (``None`` from
:func:`variant_estimates`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rov_control.observer import ObserverParams, ThrustModel
from rov_control.surge_prediction import ActuationVariant


class VariantEstimates:
    """Delta_v of the module docstring for every variant; one :meth:`advance` per sample."""

    def __init__(
        self,
        observer: ObserverParams,
        observer_lag_s: float,
        observer_delay_s: float,
        variants: Sequence[ActuationVariant],
        sample_period_s: float,
    ) -> None:
        t = float(sample_period_s)
        self._decay = math.exp(-observer.a_per_s * t)
        self._gain = (observer.b_per_s / observer.a_per_s) * (1.0 - self._decay)
        # The force behind the measured acceleration: the interval's mean thrust with an
        # accelerometer that reports the interval's mean (the observer's own choice, eq. 7).
        self._mean = observer.accelerometer == "interval_mean"
        self._observer_model = ThrustModel(observer_lag_s, observer_delay_s, t)
        own = ActuationVariant(float(observer_lag_s), float(observer_delay_s))
        # Only the variants that differ from the observer's model carry a state.
        self._models: list[tuple[int, ThrustModel]] = [
            (i, ThrustModel(v.lag_s, v.delay_s, t))
            for i, v in enumerate(variants)
            if not _same_model(v, own, t)
        ]
        self.delta_n: NDArray[np.float64] = np.zeros(len(variants))

    @property
    def active(self) -> bool:
        """Whether any variant differs from the observer's thrust model."""
        return bool(self._models)

    def advance(self, command_prev_n: float) -> NDArray[np.float64]:
        """Record the command stamped t_{k-1} (as the observer does) and return Delta [N]."""
        obs = self._observer_model
        obs.advance(command_prev_n)
        f_obs = obs.mean_thrust_n if self._mean else obs.thrust_n
        delta = self.delta_n
        for i, model in self._models:
            model.advance(command_prev_n)
            f_v = model.mean_thrust_n if self._mean else model.thrust_n
            # The observer subtracts F_obs where the truth v puts F_v: y_v = y + F_obs - F_v.
            delta[i] = self._decay * delta[i] + self._gain * (f_obs - f_v)
        return delta


def _same_model(v: ActuationVariant, own: ActuationVariant, t: float) -> bool:
    """Same lag and the same delay to a nanosecond's share of the period (the ThrustModel splits
    the delay in whole samples and a remainder with that tolerance)."""
    return v.lag_s == own.lag_s and abs(v.delay_s - own.delay_s) < 1e-9 * t


def variant_estimates(
    observer: ObserverParams | None,
    variants: Sequence[ActuationVariant],
    sample_period_s: float,
) -> VariantEstimates | None:
    """The corrections for an observer configuration, or None where there is nothing to
    correct (no observer given, its input ``nominal``, or every variant is its own model)."""
    if observer is None or observer.input == "nominal":
        return None
    if observer.input == "modelled_thrust":
        lag, delay = observer.actuator_time_constant_s, observer.actuation_delay_s
    else:  # applied: the previous command is the force, an instantaneous model
        lag, delay = 0.0, 0.0
    est = VariantEstimates(observer, lag, delay, variants, sample_period_s)
    return est if est.active else None


__all__ = ["VariantEstimates", "variant_estimates"]
