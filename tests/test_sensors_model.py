"""Sensor model (docs/decisions.md D15): noise statistics, truth pass-through, seeding."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from rov_sim.sensors import (
    SensorModel,
    SensorParams,
    rotation_body_to_ned,
    specific_force_body,
    wrap_angle,
)

G = 9.82
N_SAMPLES = 20000


def _noise(model: SensorModel, eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray) -> np.ndarray:
    """(N, 15) matrix of measurement minus truth: eta, nu, specific force."""
    f_true = specific_force_body(eta, nu, nu_dot, G)
    rows = []
    for k in range(N_SAMPLES):
        m = model.sample(k / 15.0, eta, nu, nu_dot)
        rows.append(np.concatenate([m.eta - eta, m.nu - nu, m.specific_force_body - f_true]))
    return np.array(rows)


@pytest.fixture(scope="module")
def noise_matrix() -> tuple[np.ndarray, np.ndarray]:
    # The accelerometer at the sample instant: the noise is then measured against nu_dot.
    params = SensorParams(accelerometer="instantaneous")
    model = SensorModel(params, G, seed=7)
    eta = np.array([-0.1, 0.2, 12.0, 0.01, -0.02, 0.3])
    nu = np.array([0.05, -0.01, -0.06, 0.001, 0.002, -0.003])
    nu_dot = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    sigma = np.concatenate([params.eta_sigma, params.nu_sigma, np.full(3, 0.01)])
    return _noise(model, eta, nu, nu_dot), sigma


def test_defaults_are_design_values() -> None:
    p = SensorParams()
    np.testing.assert_array_equal(p.eta_sigma, [0.003, 0.003, 0.005, 0.002, 0.002, 0.005])
    np.testing.assert_array_equal(p.nu_sigma, [0.003, 0.003, 0.003, 0.001, 0.001, 0.001])
    assert p.linear_acceleration_sigma_m_s2 == 0.01
    assert p.rate_hz == 15.0


def test_noise_mean_is_zero_within_standard_error(noise_matrix: tuple) -> None:
    e, sigma = noise_matrix
    # The sample mean of N iid N(0, s^2) draws has std s/sqrt(N); 5 standard errors gives a
    # false-alarm rate of ~1e-5 per channel for a fixed seed that is checked once anyway.
    se = sigma / math.sqrt(N_SAMPLES)
    assert np.all(np.abs(e.mean(axis=0)) < 5.0 * se)


def test_noise_std_matches_sigma_within_statistical_tolerance(noise_matrix: tuple) -> None:
    e, sigma = noise_matrix
    # Std of the sample standard deviation of a Gaussian is ~ s / sqrt(2 (N-1)).
    se = sigma / math.sqrt(2.0 * (N_SAMPLES - 1))
    assert np.all(np.abs(e.std(axis=0, ddof=1) - sigma) < 5.0 * se)


def test_channels_are_uncorrelated(noise_matrix: tuple) -> None:
    e, _ = noise_matrix
    corr = np.corrcoef(e, rowvar=False)
    off = corr[~np.eye(15, dtype=bool)]
    # Under independence each sample correlation has std ~ 1/sqrt(N).
    assert np.max(np.abs(off)) < 5.0 / math.sqrt(N_SAMPLES)


def test_noise_is_white_in_time(noise_matrix: tuple) -> None:
    e, _ = noise_matrix
    z = (e - e.mean(axis=0)) / e.std(axis=0)
    lag1 = np.mean(z[1:] * z[:-1], axis=0)
    assert np.max(np.abs(lag1)) < 5.0 / math.sqrt(N_SAMPLES)


def test_zero_noise_returns_exact_truth() -> None:
    zero = {
        k: 0.0
        for k in (
            "position_sigma_m",
            "depth_sigma_m",
            "roll_pitch_sigma_rad",
            "yaw_sigma_rad",
            "linear_velocity_sigma_m_s",
            "angular_rate_sigma_rad_s",
            "linear_acceleration_sigma_m_s2",
        )
    }
    model = SensorModel(SensorParams.from_dict(zero), G, seed=1)
    eta = np.array([-0.2, 0.0, 20.0, 0.1, -0.05, 1.0])
    nu = np.array([0.1, 0.2, 0.3, 0.01, 0.02, 0.03])
    nu_dot = np.array([0.5, -0.5, 0.1, 0.0, 0.0, 0.0])
    m = model.sample(3.0, eta, nu, nu_dot)
    assert m.t_s == 3.0
    np.testing.assert_array_equal(m.eta, eta)
    np.testing.assert_array_equal(m.nu, nu)
    np.testing.assert_array_equal(m.angular_rate_body, nu[3:])
    np.testing.assert_array_equal(m.specific_force_body, specific_force_body(eta, nu, nu_dot, G))
    np.testing.assert_array_equal(m.eta_sigma, np.zeros(6))


def test_specific_force_at_rest_and_level_is_minus_g() -> None:
    f = specific_force_body(np.zeros(6), np.zeros(6), np.zeros(6), G)
    np.testing.assert_allclose(f, [0.0, 0.0, -G], atol=1e-15)


def test_specific_force_closed_forms() -> None:
    # Pitched nose-up by theta at rest: gravity projects onto body x as +g sin(theta).
    theta = 0.3
    f = specific_force_body(np.array([0, 0, 0, 0, theta, 0.0]), np.zeros(6), np.zeros(6), G)
    np.testing.assert_allclose(f, [G * math.sin(theta), 0.0, -G * math.cos(theta)], atol=1e-12)
    # Level turn: u = 1 m/s, r = 0.5 rad/s gives the centripetal term omega x v = [0, 0.5, 0].
    nu = np.array([1.0, 0, 0, 0, 0, 0.5])
    f = specific_force_body(np.zeros(6), nu, np.zeros(6), G)
    np.testing.assert_allclose(f, [0.0, 0.5, -G], atol=1e-12)
    # Yaw does not change the gravity projection.
    f = specific_force_body(np.array([0, 0, 0, 0, 0, 2.0]), np.zeros(6), np.zeros(6), G)
    np.testing.assert_allclose(f, [0.0, 0.0, -G], atol=1e-12)


def test_rotation_is_orthonormal_and_matches_composition() -> None:
    phi, theta, psi = 0.2, -0.4, 2.5

    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    r = rotation_body_to_ned(phi, theta, psi)
    np.testing.assert_allclose(r, rz(psi) @ ry(theta) @ rx(phi), atol=1e-14)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)


def test_yaw_is_wrapped() -> None:
    model = SensorModel(SensorParams(yaw_sigma_rad=0.0), G, seed=0)
    m = model.sample(0.0, np.array([0, 0, 0, 0, 0, 3.0 * math.pi / 2.0]), np.zeros(6), np.zeros(6))
    assert m.eta[5] == pytest.approx(-math.pi / 2.0, abs=1e-12)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    w = wrap_angle(np.linspace(-20, 20, 1001))
    assert np.all((w > -math.pi) & (w <= math.pi))


def test_same_seed_identical_different_seed_different() -> None:
    eta, nu, nu_dot = np.zeros(6), np.zeros(6), np.zeros(6)

    def stream(seed: int) -> np.ndarray:
        model = SensorModel(SensorParams(), G, seed=seed)
        return np.array([np.concatenate([model.sample(k, eta, nu, nu_dot).eta]) for k in range(50)])

    np.testing.assert_array_equal(stream(11), stream(11))
    assert not np.array_equal(stream(11), stream(12))


def test_from_dict_validation() -> None:
    assert SensorParams.from_dict({"depth_sigma_m": 0.01}).depth_sigma_m == 0.01
    assert SensorParams.from_dict(None) == SensorParams()
    with pytest.raises(
        ValueError, match=r"sensors\.depth_sigma_m = -1\.0: must be a finite number >= 0"
    ):
        SensorParams.from_dict({"depth_sigma_m": -1.0})
    with pytest.raises(
        ValueError, match=r"sensors\.rate_hz = 0(\.0)?: must be a finite number > 0"
    ):
        SensorParams.from_dict({"rate_hz": 0})
    with pytest.raises(ValueError, match=r"sensors\.depth_sigma: .*unknown key|depth_sigma ="):
        SensorParams.from_dict({"depth_sigma": 0.01})
    with pytest.raises(ValueError, match=r"sensors\.yaw_sigma_rad"):
        SensorParams.from_dict({"yaw_sigma_rad": "big"})
    with pytest.raises(ValueError, match=r"sensors\.yaw_sigma_rad = nan"):
        SensorParams.from_dict({"yaw_sigma_rad": float("nan")})
    with pytest.raises(ValueError, match="gravity"):
        SensorModel(SensorParams(), -1.0, seed=0)


def test_paper_scenario_section_parses() -> None:
    import pathlib

    import yaml

    path = pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"
    section = yaml.safe_load(path.read_text())["sensors"]
    assert SensorParams.from_dict(section) == SensorParams()


def test_scenario_loader_builds_sensor_params() -> None:
    import pathlib

    from rov_sim.plant_config import load_plant_config

    path = pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"
    sc = load_plant_config(path)
    assert isinstance(sc.sensors, SensorParams)
    model = SensorModel(sc.sensors, sc.environment.gravity_m_s2, seed=sc.seed)
    m = model.sample(0.0, np.zeros(6), np.zeros(6), np.zeros(6))
    assert m.specific_force_body[2] == pytest.approx(-9.82, abs=0.1)


def test_interval_mean_accelerometer_reads_the_velocity_change_not_the_peak() -> None:
    """A tether snap: nu_dot of 50 m/s^2 at the sample instant while the velocity changed by
    0.02 m/s over the sample. The interval-mean IMU reads 0.02 / T = 0.3 m/s^2 (+ gravity), the
    instantaneous one the peak."""
    dt = 1.0 / 15.0
    eta = np.zeros(6)
    nu0 = np.zeros(6)
    nu1 = np.array([0.02, 0, 0, 0, 0, 0])
    spike = np.array([50.0, 0, 0, 0, 0, 0])
    zero = SensorParams(
        position_sigma_m=0, depth_sigma_m=0, roll_pitch_sigma_rad=0, yaw_sigma_rad=0,
        linear_velocity_sigma_m_s=0, angular_rate_sigma_rad_s=0,
        linear_acceleration_sigma_m_s2=0,
    )  # fmt: skip
    for mode, expect in (("interval_mean", 0.02 / dt), ("instantaneous", 50.0)):
        model = SensorModel(dataclasses.replace(zero, accelerometer=mode), G, seed=1)
        model.sample(0.0, eta, nu0, np.zeros(6))
        m = model.sample(dt, eta, nu1, spike)
        assert m.specific_force_body[0] == pytest.approx(expect, rel=1e-12)
        assert m.specific_force_body[2] == pytest.approx(-G, rel=1e-12)


def test_heading_wrap_on_a_float_equals_the_array_form() -> None:
    from rov_sim.sensors import _wrap_scalar

    rng = np.random.default_rng(9)
    angles = [*rng.uniform(-12.0, 12.0, 5000).tolist(), math.pi, -math.pi, 0.0, 3 * math.pi]
    for a in angles:
        assert _wrap_scalar(a) == wrap_angle(np.float64(a))
    assert _wrap_scalar(-math.pi) == math.pi
