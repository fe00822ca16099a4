"""Numbers for rov_sim.waves: spectrum, dispersion, spreading, and the seeded Airy wave field."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from rov_sim.waves import (
    WaveField,
    WaveParams,
    jonswap_spectrum,
    spreading_function,
    wave_number,
)
from scipy import integrate

REPO = Path(__file__).resolve().parents[1]
# The paper's spectrum computed independently with the `wavespectra` library (Hasselmann form,
# sigma_a = 0.07, sigma_b = 0.09, scaled to Hs), shipped with the tests.
REFERENCE_CSV = REPO / "tests" / "data" / "jonswap_hs1.8_tp6.75_g3.3.csv"
G = 9.82  # Tab. III
DEPTH = 50.0  # Tab. II
HS, TP, GAMMA = 1.8, 6.75, 3.3
OMEGA_P = 2.0 * math.pi / TP


def _single_component(direction: float = 0.3, **kw: object) -> WaveField:
    params = WaveParams(n_frequencies=1, n_directions=1, main_direction_rad=direction, **kw)
    return WaveField(params, DEPTH, G, seed=7, trig_precision="float64")


# ---------------------------------------------------------------- spectrum


def test_spectrum_integrates_to_hs_squared_over_16() -> None:
    m0 = (
        integrate.quad(
            lambda w: float(jonswap_spectrum(w, HS, TP, GAMMA)), 0.0, OMEGA_P, limit=200
        )[0]
        + integrate.quad(
            lambda w: float(jonswap_spectrum(w, HS, TP, GAMMA)), OMEGA_P, np.inf, limit=200
        )[0]
    )
    assert m0 == pytest.approx(HS**2 / 16.0, rel=1e-8)  # the brief asks 1 %; it is exact


def test_spectrum_peaks_at_two_pi_over_tp() -> None:
    omega = np.linspace(0.3, 3.0, 270001)  # 1e-5 rad/s grid
    s = jonswap_spectrum(omega, HS, TP, GAMMA)
    assert omega[np.argmax(s)] == pytest.approx(OMEGA_P, abs=2e-5)


def test_gamma_one_is_the_bretschneider_closed_form() -> None:
    omega = np.linspace(0.2, 5.0, 500)
    closed = 5.0 / 16.0 * HS**2 * OMEGA_P**4 * omega**-5 * np.exp(-1.25 * (OMEGA_P / omega) ** 4)
    np.testing.assert_allclose(jonswap_spectrum(omega, HS, TP, 1.0), closed, rtol=1e-10)


def test_spectrum_zero_for_non_positive_frequency_and_scales_with_hs_squared() -> None:
    np.testing.assert_array_equal(jonswap_spectrum(np.array([-1.0, 0.0]), HS, TP, GAMMA), 0.0)
    w = np.linspace(0.5, 3.0, 50)
    np.testing.assert_allclose(
        jonswap_spectrum(w, 2 * HS, TP, GAMMA), 4 * jonswap_spectrum(w, HS, TP, GAMMA), rtol=1e-14
    )


def test_spectrum_matches_wavespectra_reference() -> None:
    lines = [ln for ln in REFERENCE_CSV.read_text().splitlines() if not ln.startswith("#")]
    assert lines[0].split(",") == ["omega_rad_s", "S_m2s_per_rad"]
    data = np.loadtxt(lines[1:], delimiter=",")
    omega, s_ref = data[:, 0], data[:, 1]
    s = jonswap_spectrum(omega, HS, TP, GAMMA, sigma_a=0.07, sigma_b=0.09)
    significant = s_ref > 0.01 * s_ref.max()
    assert significant.sum() > 40
    rel = np.abs(s[significant] / s_ref[significant] - 1.0)
    # Measured 6e-6, which is what rounding omega to 6 decimals in the file explains.
    assert rel.max() < 1e-4


# ---------------------------------------------------------------- dispersion


def test_dispersion_residual_is_machine_precision() -> None:
    omega = np.logspace(-3, 1.5, 400)
    for depth in (0.5, 5.0, DEPTH, 4000.0):
        k = wave_number(omega, depth, G)
        residual = np.abs(G * k * np.tanh(k * depth) - omega**2) / omega**2
        assert residual.max() < 1e-13


def test_dispersion_round_trip_from_known_k() -> None:
    k_true = np.logspace(-4, 1.5, 300)
    omega = np.sqrt(G * k_true * np.tanh(k_true * DEPTH))
    np.testing.assert_allclose(wave_number(omega, DEPTH, G), k_true, rtol=1e-13)


def test_dispersion_deep_and_shallow_limits() -> None:
    omega_deep = np.linspace(2.0, 10.0, 20)  # k d > 20 at d = 50 m
    np.testing.assert_allclose(wave_number(omega_deep, DEPTH, G), omega_deep**2 / G, rtol=1e-15)
    np.testing.assert_array_equal(wave_number(omega_deep, math.inf, G), omega_deep**2 / G)
    omega_shallow = np.linspace(1e-4, 1e-3, 10)  # k d < 5e-3
    k = wave_number(omega_shallow, DEPTH, G)
    # x tanh x = x^2 (1 - x^2/3 + ...): k = omega / sqrt(g d) (1 + (kd)^2 / 6 + O((kd)^4))
    np.testing.assert_allclose(
        k, omega_shallow / math.sqrt(G * DEPTH) * (1 + (k * DEPTH) ** 2 / 6), rtol=1e-9
    )
    assert wave_number(0.0, DEPTH, G) == 0.0


# ---------------------------------------------------------------- spreading


@pytest.mark.parametrize("s", [0.7, 1.0, 2.0, 2.5, 10.0, 60.0])
def test_spreading_integrates_to_one(s: float) -> None:
    theta0 = -0.7854
    total = integrate.quad(
        lambda th: float(spreading_function(th, theta0, s)),
        theta0 - math.pi / 2,
        theta0 + math.pi / 2,
        epsabs=1e-13,
    )[0]
    assert total == pytest.approx(1.0, abs=1e-10)


def test_spreading_closed_form_support_and_wrap() -> None:
    th = np.linspace(-1.5, 1.5, 31)
    # s = 1: 2^1 1! 0! / (pi 1!) = 2 / pi;  s = 2 (Tab. II): 2^3 2! 1! / (pi 3!) = 8 / (3 pi)
    np.testing.assert_allclose(spreading_function(th, 0.0, 1.0), 2 / math.pi * np.cos(th) ** 2)
    np.testing.assert_allclose(
        spreading_function(th, 0.0, 2.0), 8 / (3 * math.pi) * np.cos(th) ** 4, rtol=1e-14
    )
    assert spreading_function(math.pi / 2 + 1e-9, 0.0, 2.0) == 0.0
    assert spreading_function(math.pi, 0.0, 2.0) == 0.0
    np.testing.assert_allclose(
        spreading_function(th + 2 * math.pi, 0.0, 2.0), spreading_function(th, 0.0, 2.0)
    )


# ---------------------------------------------------------------- parameters


def test_paper_yaml_section_gives_the_defaults() -> None:
    scenario = yaml.safe_load((REPO / "scenarios" / "paper.yaml").read_text())
    assert WaveParams.from_dict(scenario["waves"]) == WaveParams()
    assert WaveParams.from_dict(None) == WaveParams()


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("hs_m", -1.0, "waves.hs_m = -1.0: must be a finite number >= 0 and <= 30"),
        ("tp_s", 0.0, "waves.tp_s = 0.0"),
        ("gamma", 0.5, "waves.gamma = 0.5"),
        ("spreading_s", 0.0, "waves.spreading_s = 0.0"),
        ("n_frequencies", 2.5, "waves.n_frequencies = 2.5"),
        ("n_directions", 0, "waves.n_directions = 0"),
        ("enabled", "yes", "waves.enabled = 'yes'"),
        ("omega_min_over_peak", 1.2, "waves.omega_min_over_peak = 1.2"),
        ("omega_max_over_peak", float("nan"), "waves.omega_max_over_peak = nan"),
        ("hs", 1.0, "waves.hs = 1.0: unknown key"),
    ],
)
def test_from_dict_rejects_bad_values(key: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        WaveParams.from_dict({key: value})


# ---------------------------------------------------------------- wave field


@pytest.fixture(scope="module")
def paper_field() -> WaveField:
    return WaveField(WaveParams(), DEPTH, G, seed=2024, trig_precision="float64")


def test_field_variance_is_the_band_integral(paper_field: WaveField) -> None:
    p = paper_field.params
    lo, hi = p.omega_min_over_peak * OMEGA_P, p.omega_max_over_peak * OMEGA_P
    band = sum(
        integrate.quad(lambda w: float(jonswap_spectrum(w, HS, TP, GAMMA)), a, b)[0]
        for a, b in ((lo, OMEGA_P), (OMEGA_P, hi))
    )
    assert paper_field.variance_m2 == pytest.approx(band, rel=1e-8)
    assert band / (HS**2 / 16) == pytest.approx(0.99681, abs=1e-5)  # 4 sqrt(m0) = 0.9984 Hs
    assert paper_field.n_components == 40 * 9


def test_three_hour_record_has_the_significant_wave_height(paper_field: WaveField) -> None:
    t = np.arange(0.0, 3 * 3600.0, 0.25)
    eta = paper_field.elevation(3.0, -2.0, t)
    assert eta.shape == t.shape
    assert abs(eta.mean()) < 0.02
    assert 4.0 * eta.std() == pytest.approx(HS, rel=0.05)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_point_statistics_are_ergodic_for_every_seed(seed: int) -> None:
    # With one frequency shared by all directions of a bin this spread +-15 % over these seeds.
    field = WaveField(WaveParams(), DEPTH, G, seed=seed)
    eta = field.elevation(-0.2, 0.0, np.arange(0.0, 3 * 3600.0, 0.5))
    assert 4.0 * eta.std() == pytest.approx(HS, rel=0.05)
    assert 4.0 * eta.std() == pytest.approx(4.0 * math.sqrt(field.variance_m2), rel=0.03)


def test_single_component_matches_airy_closed_form() -> None:
    beta = 0.3
    field = _single_component(beta)
    a, w, k = field.amplitude_m[0], field.omega_rad_s[0], field.k_rad_m[0]
    phi = field.phase_rad[0]
    assert a == pytest.approx(math.sqrt(2 * field.variance_m2), rel=1e-15)
    rng = np.random.default_rng(1)
    pts = np.column_stack(
        (rng.uniform(-30, 30, 25), rng.uniform(-30, 30, 25), np.linspace(0, 50, 25))
    )
    for t in (0.0, 3.7, 1234.5):
        chi = k * (pts[:, 0] * math.cos(beta) + pts[:, 1] * math.sin(beta)) - w * t + phi
        ch = np.cosh(k * (DEPTH - pts[:, 2])) / math.sinh(k * DEPTH)
        sh = np.sinh(k * (DEPTH - pts[:, 2])) / math.sinh(k * DEPTH)
        vel, acc = field.kinematics(pts, t)
        u_h = a * w * ch * np.cos(chi)
        a_h = a * w**2 * ch * np.sin(chi)
        expected_vel = np.column_stack(
            (u_h * math.cos(beta), u_h * math.sin(beta), -a * w * sh * np.sin(chi))
        )
        expected_acc = np.column_stack(
            (a_h * math.cos(beta), a_h * math.sin(beta), a * w**2 * sh * np.cos(chi))
        )
        np.testing.assert_allclose(vel, expected_vel, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(acc, expected_acc, rtol=1e-9, atol=1e-12)
        eta = field.elevation(pts[:, 0], pts[:, 1], t)
        np.testing.assert_allclose(eta, a * np.cos(chi), rtol=1e-9, atol=1e-12)


def test_velocity_amplitude_decays_with_depth_as_cosh_over_sinh() -> None:
    field = _single_component(0.0)
    a, w, k = field.amplitude_m[0], field.omega_rad_s[0], field.k_rad_m[0]
    period = 2 * math.pi / w
    depths = np.array([0.0, 5.0, 10.0, 20.0, 35.0, 50.0])
    pts = np.column_stack((np.zeros(6), np.zeros(6), depths))
    speeds = np.array(
        [np.abs(field.kinematics(pts, t)[0][:, 0]) for t in np.linspace(0, period, 2001)]
    )
    amplitude = speeds.max(axis=0)
    closed = a * w * np.cosh(k * (DEPTH - depths)) / math.sinh(k * DEPTH)
    np.testing.assert_allclose(amplitude, closed, rtol=2e-6)  # 2001 samples of a period


def test_vertical_velocity_is_minus_surface_rise_rate(paper_field: WaveField) -> None:
    # Linear theory: w_up(D = 0) = d eta_w / dt exactly, so w_D = -d eta_w / dt: surface rising
    # means the particle moves up, i.e. a negative D rate.
    h = 1e-4
    pts = np.array([[0.0, 0.0, 0.0], [12.0, -7.0, -0.5]])  # the second one above the surface
    for t in (10.0, 55.5, 200.0):
        d_eta = (
            paper_field.elevation(pts[:, 0], pts[:, 1], t + h)
            - paper_field.elevation(pts[:, 0], pts[:, 1], t - h)
        ) / (2 * h)
        vel, _ = paper_field.kinematics(pts, t)
        np.testing.assert_allclose(vel[:, 2], -d_eta, rtol=1e-6, atol=1e-9)
    field = _single_component(0.0)
    t_rise = (field.phase_rad[0] - math.pi / 2) / field.omega_rad_s[0]  # chi = pi/2: eta rising
    vel, _ = field.kinematics(np.zeros((1, 3)), t_rise)
    assert vel[0, 2] < 0.0


def test_waves_travel_toward_the_main_direction() -> None:
    beta = -0.7854  # Tab. II zeta: toward the North-West
    field = _single_component(beta)
    w, k, phi = field.omega_rad_s[0], field.k_rad_m[0], field.phase_rad[0]
    t_crest = phi / w  # chi = 0 at the origin: crest overhead
    vel, _ = field.kinematics(np.zeros((1, 3)), t_crest)
    assert vel[0, 0] > 0.0 > vel[0, 1]  # under a crest water moves with the wave: N > 0, E < 0
    np.testing.assert_allclose(vel[0, 1] / vel[0, 0], math.tan(beta), rtol=1e-12)
    dt = 0.8
    shift = (w / k) * dt  # phase speed
    eta_later = field.elevation(shift * math.cos(beta), shift * math.sin(beta), t_crest + dt)
    assert eta_later == pytest.approx(field.amplitude_m[0], rel=1e-12)


def test_acceleration_is_the_time_derivative_of_velocity(paper_field: WaveField) -> None:
    h = 1e-3
    pts = np.array([[-0.2, 0.0, 5.0], [-10.0, 3.0, 12.0], [-19.0, 0.0, 0.0], [0.0, 0.0, 20.0]])
    for t in (3.0, 77.7, 240.0):
        _, acc = paper_field.kinematics(pts, t)
        v_plus, _ = paper_field.kinematics(pts, t + h)
        v_minus, _ = paper_field.kinematics(pts, t - h)
        fd = (v_plus - v_minus) / (2 * h)
        # Central-difference error ~ omega^2 h^2 / 6 < 3e-6 of the magnitude for omega <= 3.7
        np.testing.assert_allclose(fd, acc, rtol=0, atol=5e-6 * np.abs(acc).max())


def test_float32_trig_stays_within_a_few_ppm_of_float64(paper_field: WaveField) -> None:
    fast = WaveField(WaveParams(), DEPTH, G, seed=2024)
    assert fast.trig_precision == "float32"
    rng = np.random.default_rng(3)
    pts = np.column_stack(
        (rng.uniform(-25, 5, 40), rng.uniform(-5, 5, 40), rng.uniform(-1, 25, 40))
    )
    worst = 0.0
    for t in np.linspace(0.0, 3 * 3600.0, 30):
        for a, b in zip(fast.kinematics(pts, t), paper_field.kinematics(pts, t), strict=True):
            assert a.dtype == np.float64
            worst = max(worst, float(np.abs(a - b).max() / np.abs(b).max()))
    assert worst < 2e-5


def test_same_seed_is_bit_identical_and_other_seed_differs() -> None:
    pts = np.array([[-0.2, 0.0, 5.0], [1.0, 2.0, 3.0]])
    one = WaveField(WaveParams(), DEPTH, G, seed=11)
    two = WaveField(WaveParams(), DEPTH, G, seed=11)
    other = WaveField(WaveParams(), DEPTH, G, seed=12)
    for name in ("omega_rad_s", "k_rad_m", "direction_rad", "amplitude_m", "phase_rad"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    for t in (0.0, 42.0):
        for a, b in zip(one.kinematics(pts, t), two.kinematics(pts, t), strict=True):
            np.testing.assert_array_equal(a, b)
        assert not np.array_equal(one.kinematics(pts, t)[0], other.kinematics(pts, t)[0])
    assert not np.array_equal(one.phase_rad, other.phase_rad)


def test_disabled_or_calm_waves_give_zeros() -> None:
    pts = np.array([[0.0, 0.0, 5.0], [1.0, 1.0, -1.0], [2.0, 0.0, 60.0]])
    for params in (WaveParams(enabled=False), WaveParams(hs_m=0.0)):
        field = WaveField(params, DEPTH, G, seed=1)
        vel, acc = field.kinematics(pts, 10.0)
        for arr in (vel, acc):
            assert arr.shape == (3, 3) and arr.dtype == np.float64
            assert not arr.any()
        assert not field.elevation(np.zeros(4), np.zeros(4), np.arange(4.0)).any()
        assert field.variance_m2 == 0.0


def test_points_outside_the_water_column_are_clamped(paper_field: WaveField) -> None:
    above = np.array([[3.0, -4.0, -0.7]])
    below = np.array([[3.0, -4.0, 55.0]])
    for t in (1.0, 99.0):
        for got, ref in zip(
            paper_field.kinematics(above, t),
            paper_field.kinematics(np.array([[3.0, -4.0, 0.0]]), t),
            strict=True,
        ):
            np.testing.assert_array_equal(got, ref)
        vel_bed, acc_bed = paper_field.kinematics(below, t)
        assert vel_bed[0, 2] == pytest.approx(0.0, abs=1e-15)  # no flow through the sea bed
        assert acc_bed[0, 2] == pytest.approx(0.0, abs=1e-15)


def test_kinematics_shapes_and_bad_input(paper_field: WaveField) -> None:
    vel, acc = paper_field.kinematics(np.array([-0.2, 0.0, 20.0]), 5.0)
    assert vel.shape == acc.shape == (1, 3)
    vel_n, _ = paper_field.kinematics(np.zeros((0, 3)), 5.0)
    assert vel_n.shape == (0, 3)
    with pytest.raises(ValueError, match="must be"):
        paper_field.kinematics(np.zeros((4, 2)), 0.0)
    with pytest.raises(ValueError, match="trig_precision"):
        WaveField(WaveParams(), DEPTH, G, seed=0, trig_precision="half")
    with pytest.raises(ValueError, match="water_depth_m"):
        WaveField(WaveParams(), -1.0, G, seed=0)


def test_long_crested_option_puts_all_energy_on_the_main_direction() -> None:
    field = WaveField(dataclasses.replace(WaveParams(), n_directions=1), DEPTH, G, seed=5)
    np.testing.assert_array_equal(field.direction_rad, -0.7854)
    short = WaveField(WaveParams(), DEPTH, G, seed=5)
    assert field.variance_m2 == pytest.approx(short.variance_m2, rel=1e-12)


def test_per_row_times_and_point_kinematics_match_the_scalar_call(paper_field: WaveField) -> None:
    # The plant's batched query (one time per row) and its single-point query at two times must
    # give the per-time scalar call's numbers to float32 rounding (a few 1e-6 of the magnitude).
    ref = WaveField(
        paper_field.params, paper_field.depth_m, paper_field.g, paper_field.seed,
        trig_precision="float64",
    )  # fmt: skip
    point = np.array([-0.43, 0.2, 19.81])
    times = np.array([12.0, 12.0 + 1.0 / 60.0])
    rows = np.array([[3.0, -1.0, 2.0], point, point])
    row_t = np.array([12.0, *times])
    v_rows, a_rows = paper_field.kinematics(rows, row_t)
    v_pt, a_pt = paper_field.point_kinematics(point, times)
    for i, t in enumerate(row_t):
        v_ref, a_ref = ref.kinematics(rows[i], float(t))
        np.testing.assert_allclose(v_rows[i], v_ref[0], rtol=0, atol=2e-6)
        np.testing.assert_allclose(a_rows[i], a_ref[0], rtol=0, atol=2e-6)
    for i, t in enumerate(times):
        v_ref, a_ref = ref.kinematics(point, float(t))
        np.testing.assert_allclose(v_pt[i], v_ref[0], rtol=0, atol=2e-6)
        np.testing.assert_allclose(a_pt[i], a_ref[0], rtol=0, atol=2e-6)
    assert np.abs(v_pt).max() > 1e-3  # not trivially zero at 20 m
    with pytest.raises(ValueError, match="t_s has shape"):
        paper_field.kinematics(rows, np.zeros(2))


# ------------------------------------------------------------------ compiled point kernel
# float64: the phases of a 3 h record are ~6000 cycles, formed in float64 (~1e-12 of a cycle)
# along two routes (directly, or through omega dt): 2e-11 of the magnitude.
@pytest.mark.parametrize("precision, tol", [("float64", 2e-11), ("float32", 2e-6)])
def test_compiled_point_kinematics_matches_the_numpy_form(precision: str, tol: float) -> None:
    # rov_sim.wave_kernel against the array form it replaces (use_jit=False), relative to the
    # largest magnitude: the same sum in another order, so equal to the rounding of the precision.
    jit = WaveField(WaveParams(), DEPTH, G, seed=2024, trig_precision=precision)
    ref = WaveField(WaveParams(), DEPTH, G, seed=2024, trig_precision=precision, use_jit=False)
    assert jit.jit_sea is not None and ref.jit_sea is None
    rng = np.random.default_rng(5)
    worst = 0.0
    for point in ([-0.2, 0.0, 20.0], [-19.0, 3.0, 0.0], [2.0, -1.0, -0.5], [0.0, 0.0, 49.9]):
        for t0 in rng.uniform(0.0, 3 * 3600.0, 8):
            # one time, two (t, t + h: the plant's query, second row by the angle identities)
            # and an uneven set (several offsets through the one-entry rotation cache)
            for times in ([t0], [t0, t0 + 1 / 60], [t0, t0 + 0.3, t0 - 2.0, t0 + 0.3]):
                for a, b in zip(
                    jit.point_kinematics(np.array(point), np.array(times)),
                    ref.point_kinematics(np.array(point), np.array(times)),
                    strict=True,
                ):
                    worst = max(worst, float(np.abs(a - b).max() / np.abs(b).max()))
    assert 0.0 < worst < tol


def test_compiled_point_kinematics_does_not_depend_on_the_rotation_cache() -> None:
    # The cos / sin(omega dt) cache holds one offset; whatever it held before, a query returns
    # the same bits (it is a pure function of dt), so the plant's results do not depend on
    # which queries came earlier.
    point, times = np.array([-0.2, 0.0, 20.0]), np.array([100.0, 100.0 + 1 / 60])
    fresh = WaveField(WaveParams(), DEPTH, G, seed=3)
    used = WaveField(WaveParams(), DEPTH, G, seed=3)
    used.point_kinematics(point, np.array([5.0, 5.7, 6.1]))
    for a, b in zip(
        fresh.point_kinematics(point, times), used.point_kinematics(point, times), strict=True
    ):
        np.testing.assert_array_equal(a, b)


def test_compiled_point_kinematics_is_the_airy_closed_form_for_one_component() -> None:
    # One frequency, one direction, Hs set so a is known: the kernel against the textbook
    # cosh / sinh form (DNV-RP-C205 Table 3-1) at mid depth, NED (D down).
    params = dataclasses.replace(
        WaveParams(), n_frequencies=1, n_directions=1, omega_min_over_peak=0.99,
        omega_max_over_peak=1.01,
    )  # fmt: skip
    field = WaveField(params, DEPTH, G, seed=9, trig_precision="float64")
    a, w, k = field.amplitude_m[0], field.omega_rad_s[0], field.k_rad_m[0]
    beta, phi = field.direction_rad[0], field.phase_rad[0]
    n, e, d, t = 3.0, -2.0, 12.0, 41.0
    chi = k * (n * math.cos(beta) + e * math.sin(beta)) - w * t + phi
    ch, sh = math.cosh(k * (DEPTH - d)) / math.sinh(k * DEPTH), math.sinh(k * (DEPTH - d))
    sh /= math.sinh(k * DEPTH)
    vel, acc = field.point_kinematics(np.array([n, e, d]), np.array([t]))
    u, au = a * w * ch * math.cos(chi), a * w * w * ch * math.sin(chi)
    expected_v = [u * math.cos(beta), u * math.sin(beta), -a * w * sh * math.sin(chi)]
    expected_a = [au * math.cos(beta), au * math.sin(beta), a * w * w * sh * math.cos(chi)]
    np.testing.assert_allclose(vel[0], expected_v, rtol=0, atol=1e-14)
    np.testing.assert_allclose(acc[0], expected_a, rtol=0, atol=1e-14)
