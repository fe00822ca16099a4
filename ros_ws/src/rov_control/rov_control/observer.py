"""Surge disturbance observer, paper eq. (7) with docs/decisions.md D6-D8.

Continuous law (eq. 7, with a = b for an unbiased steady state, docs/decisions.md D7):

    tau_hat_dot = -a tau_hat + b y(t),   y = m u_dot + d(u) u - u_in

For the design model (5), m u_dot + d(u) u = u_in + tau_dis, so y is a measurement of tau_dis and
tau_hat is tau_dis seen through the first-order low-pass b / (s + a).

Discretisation (exact zero-order hold, docs/decisions.md D7). The controller only has samples at
t_k. Hold
y at its sample y_k over (t_{k-1}, t_k] and solve the linear ODE exactly over dt_k = t_k - t_{k-1}:

    tau_hat(t_k) = exp(-a dt_k) tau_hat(t_{k-1}) + int_0^{dt_k} exp(-a s) b y_k ds
                 = exp(-a dt_k) tau_hat_{k-1} + (b / a) (1 - exp(-a dt_k)) y_k

This is stable for every dt (|exp(-a dt)| < 1), unlike forward Euler which needs dt < 2/a, and is
exact for a piecewise-constant y. The actual dt_k is used, so irregular sample intervals are fine.

Which u_in: m u_dot_k + d(u_k) u_k balances the force that acted over the interval ending at t_k.
With a zero-order-hold actuator that is the command issued at t_{k-1}. Input option ``applied``
(default, docs/decisions.md D6) uses the previous *applied* command (the safety filter's output,
what
the thrusters really produced); ``nominal`` uses the previous nominal command, the paper's literal
eq. (7). With ``nominal`` the estimate absorbs the filter's correction u_safe - u_nom as if it
were a disturbance.

Input ``modelled_thrust`` (docs/model_cbf_sampled.md, "observer input"): with a thruster lag T_a
and a latency D between a command's stamp and the instant it starts to act (measurement plus
command delay), the force behind the acceleration measured at t_k is not the previous command but
the thrust F(t_k) of the first-order lag T_a F' = u(t - D) - F driven by the applied commands
(the thruster model of docs/model_actuation.md, Fossen 2021 Ch. 11). Feeding the applied command
instead makes tau_hat absorb F - u (a high-pass of the command) and closes a loop through the
feed-forward. :class:`ThrustModel` reconstructs F(t_k) exactly for a piecewise-constant command
history (D = N T + rho, the lag solved in closed form per piece); with T_a = 0 and D = 0 it is
the ``applied`` input.

Acceleration source (docs/decisions.md D8): ``imu`` derives u_dot from the accelerometer with
:func:`surge_acceleration_from_imu`; ``differentiated_velocity`` uses the backward difference
(u_k - u_{k-1}) / dt_k of the measured surge velocity (noisier: the velocity noise is divided by
dt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike
from rov_msgs_py.kinematics import rotation_body_to_ned
from rov_msgs_py.param_schema import ENVELOPE_FROZEN, Section, param, subsection

from rov_control.surge_model import SurgeModelParams, drag_force

SECTION = "control.observer"
INPUT_OPTIONS = ("applied", "nominal", "modelled_thrust")
ACCELERATION_SOURCES = ("imu", "differentiated_velocity")

# Observer status values (attribute DisturbanceObserver.status after each update).
STATUS_OK = "ok"
STATUS_INVALID_INPUT = "invalid_input"  # NaN/Inf input: estimate held
STATUS_NON_INCREASING_TIME = "non_increasing_time"  # t_k <= t_{k-1}: estimate held
STATUS_WARMING_UP = "warming_up"  # first sample with differentiated velocity: no u_dot yet


_OBSERVER_WHY = "the estimation error bound the safety filter assumes rests on the observer's gains"


@dataclass(frozen=True)
class ObserverParams(Section):
    """eq. (7) gains and options. a = b = 10 1/s: about 0.5 s settling (Fig. 2a,
    docs/decisions.md, observer)."""

    SECTION: ClassVar[str] = "control.observer"
    # Envelope, frozen at run time (rov_msgs_py.param_schema): the estimate's error bound
    # (control.sampled_cbf.disturbance_error_bound_n) and the filter's feed-forward rest on the
    # observer's convergence, and neither direction of a gain is always better (faster is
    # noisier).
    a_per_s: float = param(10.0, "observer gain a of eq. (7)", "1/s", gt=0,
                           envelope=ENVELOPE_FROZEN, envelope_why=_OBSERVER_WHY)  # fmt: skip
    b_per_s: float = param(10.0, "observer gain b of eq. (7) (a = b: unbiased)", "1/s", gt=0,
                           envelope=ENVELOPE_FROZEN, envelope_why=_OBSERVER_WHY)  # fmt: skip
    input: str = param(
        "applied", "force fed to eq. (7): the applied wrench, the nominal one (paper) or the "
        "modelled thrust (applied wrench through the assumed delay and lag)",
        choices=INPUT_OPTIONS,
    )  # fmt: skip
    # Input modelled_thrust only (docs/model_cbf_sampled.md, observer input): the thrust the
    # vehicle received at the measured instant, reconstructed from the applied commands.
    actuator_time_constant_s: float = param(
        0.0, "thruster lag T_a assumed by input modelled_thrust (0: no lag)", "s", ge=0
    )
    actuation_delay_s: float = param(
        0.0, "input modelled_thrust: from a command's stamp to the command acting "
        "(measurement + command latency)", "s", ge=0,
    )  # fmt: skip
    acceleration_source: str = param(
        "imu", "surge acceleration from the IMU or from differentiated velocity",
        choices=ACCELERATION_SOURCES,
    )  # fmt: skip
    accelerometer: str = param(
        "interval_mean", "what the IMU reports: the mean over its sample interval (eq. 7 then "
        "balances it with the interval's mean thrust and drag) or the instantaneous value",
        choices=("interval_mean", "instantaneous"),
    )  # fmt: skip
    initial_estimate_n: float = param(0.0, "initial estimate (the paper: 0, Fig. 2b)", "N")
    gravity_m_s2: float = param(9.82, "from environment.gravity_m_s2", "m/s^2", gt=0,
                                derived=True)  # fmt: skip
    model: SurgeModelParams = subsection(SurgeModelParams, derived=True)


def surge_acceleration_from_imu(
    specific_force_body: ArrayLike,
    angular_rate_body: ArrayLike,
    velocity_body: ArrayLike,
    phi: float,
    theta: float,
    g: float,
) -> float:
    """Surge acceleration u_dot from an accelerometer sample.

    An accelerometer at the body origin reads the specific force (REP-145, docs/CONTRACTS.md
    sensors): f = v_dot + omega x v - R^T [0, 0, g] (Fossen 2021 section 14.4, the body-frame
    acceleration v_dot + omega x v minus gravity). Solving for the body-fixed derivative:

        u_dot = f_x + (R^T [0, 0, g])_x - (omega x v)_x = f_x - g sin(theta) - (q w - r v)

    psi drops out since R^T [0, 0, g] only depends on roll and pitch.
    """
    f = np.asarray(specific_force_body, dtype=float)
    omega = np.asarray(angular_rate_body, dtype=float)
    v = np.asarray(velocity_body, dtype=float)
    gravity_body = rotation_body_to_ned(phi, theta, 0.0).T @ np.array([0.0, 0.0, g])
    # (omega x v)_x = q w - r v, in the operation order of numpy.cross (same bits, no call).
    return float(f[0] + gravity_body[0] - (omega[1] * v[2] - omega[2] * v[1]))


class ThrustModel:
    """Modelled surge thrust F(t_k) from the applied commands, one :meth:`advance` per sample.

    The command stamped s (the time of the measurement it was computed from) acts over
    [s + D, s + D + T); the lag T_a F' = u - F is solved exactly over each piece. Call
    :meth:`advance` at sample k with the command stamped t_{k-1}; it returns F(t_k). Commands
    before the first call are 0 (idle thrusters), as the plant holds them.
    """

    def __init__(self, time_constant_s: float, delay_s: float, sample_period_s: float) -> None:
        self.time_constant_s = float(time_constant_s)
        self.sample_period_s = float(sample_period_s)
        t = self.sample_period_s
        n = math.floor(delay_s / t + 1e-9)
        rho = delay_s - n * t
        if rho < 1e-9 * t:
            rho = 0.0
        self._n, self._rho = n, rho
        self.reset()

    def reset(self) -> None:
        self.thrust_n: float = 0.0
        self.mean_thrust_n: float = 0.0  # the mean of F over the last interval
        # The last n + 2 commands, oldest first (index -1: stamped t_{k-1}).
        self._hist: list[float] = [0.0] * (self._n + 2)

    def _integral(self, f: float, u: float, h: float) -> float:
        """int_0^h F dt of the lag from F = f toward u (exact)."""
        if h <= 0.0:
            return 0.0
        if self.time_constant_s <= 0.0:
            return u * h
        ta = self.time_constant_s
        return u * h + (f - u) * ta * (1.0 - math.exp(-h / ta))

    def _lag(self, f: float, u: float, h: float) -> float:
        if h <= 0.0:
            return f
        if self.time_constant_s <= 0.0:
            return u
        a = math.exp(-h / self.time_constant_s)
        return a * f + (1.0 - a) * u

    def advance(self, command_prev_n: float) -> float:
        """Record the command stamped t_{k-1} and return the modelled thrust F(t_k) [N]."""
        self._hist.append(command_prev_n if math.isfinite(command_prev_n) else 0.0)
        del self._hist[0]
        n, rho, t = self._n, self._rho, self.sample_period_s
        # Over (t_{k-1}, t_k]: the command stamped t_{k-2-n} for rho, then the one stamped
        # t_{k-1-n} for T - rho.
        u_new = self._hist[-1 - n]
        u_old = self._hist[-2 - n]
        area = self._integral(self.thrust_n, u_old, rho)
        f = self._lag(self.thrust_n, u_old, rho)
        area += self._integral(f, u_new, t - rho)
        self.thrust_n = self._lag(f, u_new, t - rho)
        self.mean_thrust_n = area / t
        return self.thrust_n


class DisturbanceObserver:
    """Exact-ZOH discrete eq. (7); one :meth:`update` per sensor sample."""

    def __init__(self, params: ObserverParams, sample_period_s: float) -> None:
        self.params = params
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise ValueError(f"sample_period_s = {sample_period_s!r}: must be > 0")
        self.sample_period_s = float(sample_period_s)
        self.reset()

    def reset(self) -> None:
        self.tau_hat_n: float = self.params.initial_estimate_n
        self.status: str = STATUS_OK
        self._t_prev: float | None = None
        self._u_prev: float | None = None
        self.thrust_model = ThrustModel(
            self.params.actuator_time_constant_s,
            self.params.actuation_delay_s,
            self.sample_period_s,
        )

    def update(
        self,
        t_s: float,
        u_m_s: float,
        u_dot_m_s2: float | None,
        tau_applied_prev_n: float,
        tau_nominal_prev_n: float | None = None,
    ) -> float:
        """Advance to sample t_k and return tau_hat_k [N].

        u_m_s: measured surge velocity u_k; u_dot_m_s2: surge acceleration (required for the
        ``imu`` source, ignored for ``differentiated_velocity``); tau_applied_prev_n /
        tau_nominal_prev_n: the applied / nominal surge command stamped t_{k-1} (without
        latency the one that acted over (t_{k-1}, t_k]; ``tau_nominal_prev_n`` is required with
        input ``nominal``; ``modelled_thrust`` passes the applied one through
        :class:`ThrustModel`).
        Invalid input (NaN/Inf, time not increasing) leaves the estimate unchanged and sets
        :attr:`status`; the call never raises for bad *data*.
        """
        p = self.params
        if p.input == "nominal":
            if tau_nominal_prev_n is None:
                raise ValueError("observer input 'nominal' needs tau_nominal_prev_n")
            u_in = tau_nominal_prev_n
        elif p.input == "modelled_thrust":
            # Advanced once per sample whatever else happens: the command was issued.
            u_in = self.thrust_model.advance(tau_applied_prev_n)
            if p.accelerometer == "interval_mean":
                u_in = self.thrust_model.mean_thrust_n  # the force behind the mean acceleration
        else:
            u_in = tau_applied_prev_n
        uses_imu = p.acceleration_source == "imu"
        values = [t_s, u_m_s, u_in] + ([u_dot_m_s2] if uses_imu else [])
        if not all(v is not None and math.isfinite(v) for v in values):
            self.status = STATUS_INVALID_INPUT
            return self.tau_hat_n
        if self._t_prev is None:
            # First sample: no interval behind it; the nominal period stands in for dt.
            dt = self.sample_period_s
        else:
            dt = t_s - self._t_prev
            if dt <= 0.0:
                self.status = STATUS_NON_INCREASING_TIME
                return self.tau_hat_n
        if uses_imu:
            u_dot = float(u_dot_m_s2)  # type: ignore[arg-type]
        elif self._u_prev is None:
            self._t_prev, self._u_prev = t_s, u_m_s
            self.status = STATUS_WARMING_UP
            return self.tau_hat_n
        else:
            u_dot = (u_m_s - self._u_prev) / dt
        m = p.model.mass_kg
        drag = float(drag_force(p.model, u_m_s))
        if uses_imu and p.accelerometer == "interval_mean" and self._u_prev is not None:
            # The mean acceleration over the interval balances the mean forces over it: the
            # drag at its two ends, averaged (trapezoid).
            drag = 0.5 * (drag + float(drag_force(p.model, self._u_prev)))
        y = m * u_dot + drag - u_in
        decay = math.exp(-p.a_per_s * dt)
        self.tau_hat_n = decay * self.tau_hat_n + (p.b_per_s / p.a_per_s) * (1.0 - decay) * y
        self._t_prev, self._u_prev = t_s, u_m_s
        self.status = STATUS_OK
        return self.tau_hat_n
