"""Sensor model: what the 15 Hz navigation suite of the vehicle reports (docs/decisions.md D15).

The paper feeds its controllers "realistic noise measured from the ACOMAR" at 15 Hz (Section V)
but does not publish the noise. The defaults below are 1-sigma values of the sensor classes such a
vehicle carries (docs/decisions.md D15): laser/DVL range to the monopile for surge/sway, a
Bar30-class
pressure sensor for depth, an AHRS for attitude, an A50-class DVL for body velocity and a MEMS IMU
for angular rate and specific force. Every channel gets independent, white, zero-mean Gaussian
noise from one seeded ``numpy.random.Generator`` so that a run is reproducible bit for bit.

Measurement delay (``actuation.measurement_delay_s``, docs/model_actuation.md): a transport
delay of whole samples, d = n / rate_hz. The sample TAKEN at t (true state and noise of t) is
DELIVERED by the ``sample`` call at t + d and keeps its stamp ``t_s = t``; the first n calls
deliver None. The noise stream is drawn at the taking, so the delayed series is the undelayed
one shifted by exactly n samples. d = 0 (default) is today's model.

No ROS imports here (numpy in, numpy out); the sensor node converts a ``Measurement`` into
nav_msgs/Odometry and sensor_msgs/Imu.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from rov_msgs_py.fast_init import FieldsWithoutInit
from rov_msgs_py.kinematics import cross, rotation_body_to_ned
from rov_msgs_py.param_schema import Section, param

from rov_sim.delay_line import DelayLine, delay_steps
from rov_sim.random_streams import stream_seed

__all__ = [
    "Measurement",
    "SensorModel",
    "SensorParams",
    "rotation_body_to_ned",
    "specific_force_body",
    "wrap_angle",
]


@dataclass(frozen=True)
class SensorParams(Section):
    """1-sigma white-noise levels per 15 Hz sample (docs/decisions.md, sensor noise) and the
    sample rate."""

    SECTION: ClassVar[str] = "sensors"
    rate_hz: float = param(
        15.0, "sensor sample rate; must equal timing.sample_rate_hz (Section V)", "Hz", gt=0
    )
    position_sigma_m: float = param(
        0.003, "N and E noise (structure-relative surge/sway position)", "m", ge=0
    )
    depth_sigma_m: float = param(0.005, "D noise (pressure sensor)", "m", ge=0)
    roll_pitch_sigma_rad: float = param(0.002, "phi, theta noise", "rad", ge=0)
    yaw_sigma_rad: float = param(0.005, "psi noise", "rad", ge=0)
    linear_velocity_sigma_m_s: float = param(0.003, "u, v, w noise (DVL)", "m/s", ge=0)
    angular_rate_sigma_rad_s: float = param(0.001, "p, q, r noise (gyro)", "rad/s", ge=0)
    linear_acceleration_sigma_m_s2: float = param(
        0.01, "accelerometer noise per axis", "m/s^2", ge=0
    )
    accelerometer: str = param(
        "interval_mean", "interval_mean: the mean specific force over the sample interval (an "
        "anti-aliased IMU); instantaneous: its value at the sample instant",
        choices=("interval_mean", "instantaneous"),
    )  # fmt: skip

    @property
    def eta_sigma(self) -> np.ndarray:
        """1-sigma of each eta channel [N, E, D, phi, theta, psi]."""
        return np.array(
            [
                self.position_sigma_m,
                self.position_sigma_m,
                self.depth_sigma_m,
                self.roll_pitch_sigma_rad,
                self.roll_pitch_sigma_rad,
                self.yaw_sigma_rad,
            ]
        )

    @property
    def nu_sigma(self) -> np.ndarray:
        """1-sigma of each nu channel [u, v, w, p, q, r]."""
        return np.array([self.linear_velocity_sigma_m_s] * 3 + [self.angular_rate_sigma_rad_s] * 3)


@dataclass(frozen=True)
class Measurement(FieldsWithoutInit):
    """One sensor sample. Arrays are float64; sigmas are the 1-sigma used (covariance = sigma^2)."""

    t_s: float
    eta: np.ndarray  # (6,) [N, E, D, phi, theta, psi], map_ned, psi in (-pi, pi]
    nu: np.ndarray  # (6,) [u, v, w, p, q, r], base_link_fsd; nu[3:] is the gyro sample
    specific_force_body: np.ndarray  # (3,) m/s^2, accelerometer at the body origin
    angular_rate_body: np.ndarray  # (3,) rad/s, identical to nu[3:]
    eta_sigma: np.ndarray  # (6,)
    nu_sigma: np.ndarray  # (6,)
    specific_force_sigma: np.ndarray  # (3,)
    angular_rate_sigma: np.ndarray  # (3,)


def _wrap_scalar(angle_rad: float) -> float:
    """:func:`wrap_angle` of one float: numpy's float64 sin and cos are the C library's, as
    math's (the same bits); atan2 stays numpy's (its float64 loop is its own)."""
    wrapped = float(np.arctan2(math.sin(angle_rad), math.cos(angle_rad)))
    return math.pi if wrapped <= -math.pi else wrapped


def wrap_angle(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap to (-pi, pi]; atan2 alone would give [-pi, pi], so -pi is mapped to +pi."""
    wrapped = np.arctan2(np.sin(angle_rad), np.cos(angle_rad))
    wrapped = np.where(wrapped <= -np.pi, np.pi, wrapped)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def specific_force_body(
    eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray, g: float
) -> np.ndarray:
    """Accelerometer reading at the body origin, f = a - g, in body axes (REP-145 convention).

    The inertial acceleration of the origin expressed in body axes is v_dot + omega x v
    (Fossen 2021, eq. 3.11 with r_g = 0); gravity in NED is [0, 0, g], rotated into the body with
    R^T. A level vehicle at rest therefore reads [0, 0, -g] (z body points down).
    """
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    nu_dot = np.asarray(nu_dot, dtype=float)
    rot = rotation_body_to_ned(eta[3], eta[4], eta[5])
    return nu_dot[:3] + cross(nu[3:], nu[:3]) - rot.T @ np.array([0.0, 0.0, g])


class SensorModel:
    """Seeded white-noise sensor suite; ``sample`` is called once per 15 Hz sample.

    ``delay_s`` (>= 0, a multiple of 1/params.rate_hz to 1e-9 s) delays every measurement by
    whole samples (module docstring); 0 = no delay.
    """

    def __init__(
        self, params: SensorParams, g: float, seed: int | None, delay_s: float = 0.0
    ) -> None:
        if not (math.isfinite(g) and g > 0.0):
            raise ValueError(f"environment.gravity_m_s2 = {g!r}: must be > 0 and finite")
        self.params = params
        self.g = float(g)
        self._rng = np.random.default_rng(seed)
        self._prev: tuple[float, np.ndarray] | None = None  # (t, true nu) of the last sample
        self._eta_sigma = params.eta_sigma
        self._nu_sigma = params.nu_sigma
        self._acc_sigma = np.full(3, params.linear_acceleration_sigma_m_s2)
        # All sigmas in the draw's order: one product per sample (element by element the same
        # products as per channel group).
        self._sigma = np.concatenate((self._eta_sigma, self._nu_sigma, self._acc_sigma))
        self._interval_mean = params.accelerometer == "interval_mean"
        self._delay = DelayLine(
            delay_steps(
                "actuation.measurement_delay_s", delay_s, self.sample_period_s, "1/sensors.rate_hz"
            ),
            fill=None,
        )

    @property
    def delay_samples(self) -> int:
        """Measurement delay in samples."""
        return self._delay.length

    @property
    def sample_period_s(self) -> float:
        return 1.0 / self.params.rate_hz

    def sample(
        self, t_s: float, eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray
    ) -> Measurement | None:
        """Measure the true state (eta, nu) and body acceleration nu_dot at time t_s.

        Returns the measurement delivered now: without delay the one just taken; with a delay
        of n samples the one taken n calls ago (stamped with ITS time), None for the first n
        calls.
        """
        return self._delay.push(self.take(t_s, eta, nu, nu_dot))

    def take(self, t_s: float, eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray) -> Measurement:
        """The undelayed measurement at t_s (draws the noise; ``sample`` calls this)."""
        eta = np.asarray(eta, dtype=float).reshape(6)
        nu = np.asarray(nu, dtype=float).reshape(6)
        nu_dot = np.asarray(nu_dot, dtype=float).reshape(6)
        # One draw of 15 numbers per sample in a fixed order keeps the stream reproducible and
        # the channels independent; zero sigma scales the draw to exactly zero.
        z = self._rng.standard_normal(15)
        noise = self._sigma * z  # [eta (6), nu (6), specific force (3)] sigmas times the draw
        eta_m = eta + noise[0:6]
        eta_m[5] = _wrap_scalar(eta_m.item(5))
        nu_m = nu + noise[6:12]
        prev, self._prev = self._prev, (float(t_s), nu.copy())
        dt = float(t_s) - prev[0] if prev is not None else 0.0
        if self._interval_mean and 0.0 < dt <= 1.5 * self.sample_period_s:
            # A MEMS IMU samples at kHz and reports the mean over its output interval: a tether
            # snap of a few milliseconds is its impulse / T, not its peak (which eq. 7 would read
            # as a sustained force for a whole sample). The mean of v_dot is the velocity change.
            nu_dot = nu_dot.copy()
            nu_dot[:3] = (nu[:3] - prev[1][:3]) / dt
        f_true = specific_force_body(eta, nu, nu_dot, self.g)
        f_m = f_true + noise[12:15]
        return Measurement.of_fields(
            t_s=float(t_s),
            eta=eta_m,
            nu=nu_m,
            specific_force_body=f_m,
            angular_rate_body=nu_m[3:].copy(),
            eta_sigma=self._eta_sigma.copy(),
            nu_sigma=self._nu_sigma.copy(),
            specific_force_sigma=self._acc_sigma.copy(),
            angular_rate_sigma=self._nu_sigma[3:].copy(),
        )


def sensor_seed(seed: int) -> int:
    """The sensor-noise stream of a scenario seed (independent of the sea's stream)."""
    return stream_seed(seed, "sensors")
