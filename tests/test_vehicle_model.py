"""Vehicle model and kinematics: closed forms and invariants (kinematics, rov_sim.vehicle)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from rov_msgs_py.kinematics import (
    J,
    J_inverse,
    attitude_rate_matrix,
    attitude_rate_matrix_inverse,
    rotation_body_to_ned,
    skew,
)
from rov_sim.environment import EnvironmentParams
from rov_sim.vehicle import InitialState, VehicleModel, VehicleParams

ENV = EnvironmentParams()


def _random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    eta = np.concatenate((rng.normal(size=3), rng.uniform(-1.2, 1.2, size=3)))
    return eta, rng.normal(scale=0.5, size=6)


def test_rotation_is_orthonormal_and_J_round_trips() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        eta, _ = _random_state(rng)
        r = rotation_body_to_ned(*eta[3:])
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(J_inverse(eta) @ J(eta), np.eye(6), atol=1e-12)
        np.testing.assert_allclose(
            attitude_rate_matrix(eta[3], eta[4]) @ attitude_rate_matrix_inverse(eta[3], eta[4]),
            np.eye(3),
            atol=1e-12,
        )


def test_rotation_closed_forms() -> None:
    # 90 deg yaw maps body x (forward) to East; 90 deg pitch (nose up) maps body x to up (-D)
    np.testing.assert_allclose(
        rotation_body_to_ned(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15
    )
    np.testing.assert_allclose(
        rotation_body_to_ned(0, math.pi / 2, 0) @ [1, 0, 0], [0, 0, -1], atol=1e-15
    )
    np.testing.assert_allclose(
        rotation_body_to_ned(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-15
    )


def test_skew_is_cross_product() -> None:
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
    np.testing.assert_array_equal(skew(a), -skew(a).T)


def test_mass_matrix_is_table_iii() -> None:
    m = VehicleModel(VehicleParams(), ENV)
    np.testing.assert_allclose(
        np.diag(m.M), [257.36, 257.36, 445.74, 153.91, 154.47, 164.02], rtol=1e-12
    )
    np.testing.assert_allclose(m.M_inv @ m.M, np.eye(6), atol=1e-15)
    assert m.weight_n == pytest.approx(133.94 * 9.82)
    assert m.buoyancy_n == pytest.approx(1000.0 * 9.82 * 0.134)


def test_coriolis_matrices_are_skew_symmetric_and_do_no_work() -> None:
    m = VehicleModel(VehicleParams(), ENV)
    rng = np.random.default_rng(3)
    for _ in range(20):
        nu = rng.normal(size=6)
        for c in (m.coriolis_rigid_body(nu), m.coriolis_added_mass(nu)):
            np.testing.assert_allclose(c, -c.T, atol=0)
            assert abs(nu @ c @ nu) < 1e-12


def test_damping_is_table_iv() -> None:
    m = VehicleModel(VehicleParams(), ENV)
    nu = np.array([0.5, -0.3, 0.2, 0.1, -0.4, 0.7])
    expected = [
        (189.5 * 0.5 + 31.17) * 0.5,
        (189.5 * 0.3 + 31.17) * -0.3,
        900.1 * 0.2 * abs(0.2) + 371.3 * 0.2,  # Tab. IV heave: quadratic plus linear
        237.9 * 0.1 * 0.1,
        -237.9 * 0.4 * 0.4,
        237.9 * 0.7 * 0.7,
    ]
    np.testing.assert_allclose(m.damping_force(nu), expected, rtol=1e-14)


def test_heave_drag_is_quadratic_plus_linear() -> None:
    # Tab. IV heave row: 900.1 nu3^2 + 371.3 nu3, read with the sign of nu3 like surge/sway:
    # 900.1 w|w| + 371.3 w, not the cubic (900.1 w^2 + 371.3 |w|) w of an earlier reading.
    m = VehicleModel(VehicleParams(), ENV)
    for w in (-1.5, -0.2, 0.06, 0.2, 1.0, 1.5):
        f = m.damping_force(np.array([0.0, 0.0, w, 0.0, 0.0, 0.0]))
        assert f[2] == pytest.approx(900.1 * w * abs(w) + 371.3 * w, rel=1e-14)
        np.testing.assert_array_equal(np.delete(f, 2), 0.0)
    # 1.5 m/s of relative heave (rough-sea particle velocity): 2582 N, not the cubic 3873 N
    f15 = m.damping_force(np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]))[2]
    assert f15 == pytest.approx(2582.175, abs=1e-9)
    # terminal heave speed under 100 N: root of 900.1 w^2 + 371.3 w = 100
    w_inf = (-371.3 + math.sqrt(371.3**2 + 4 * 900.1 * 100.0)) / (2 * 900.1)
    assert w_inf == pytest.approx(0.185714, abs=1e-6)
    x = [0.0] * 8 + [w_inf, 0.0, 0.0, 0.0]
    zero3 = (0.0, 0.0, 0.0)
    nu_dot = m.state_derivative(
        x, zero3, zero3, [0.0, 0.0, 100.0 + (m.buoyancy_n - m.weight_n), 0, 0, 0]
    )
    assert nu_dot[8] == pytest.approx(0.0, abs=1e-12)
    # the same drag acts on the velocity relative to the water: vehicle and water at 0.3 m/s
    x_moving = [0.0] * 8 + [0.3, 0.0, 0.0, 0.0]
    f_rel = m.state_derivative(x_moving, (0.0, 0.0, 0.3), zero3, [0.0] * 6)
    f_rest = m.state_derivative([0.0] * 12, zero3, zero3, [0.0] * 6)
    assert f_rel[8] == pytest.approx(f_rest[8], abs=1e-15)


def test_restoring_closed_form() -> None:
    m = VehicleModel(VehicleParams(), ENV)
    w, b = 133.94 * 9.82, 1000 * 9.82 * 0.134
    phi, theta = 0.1, -0.2
    g = m.restoring_force(np.array([0, 0, 10, phi, theta, 0.3]))
    ct, st, cf, sf = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    expected = [
        (w - b) * st,
        -(w - b) * ct * sf,
        -(w - b) * ct * cf,
        0.012 * b * ct * sf,  # COB above COM: the righting moment opposes the roll
        0.012 * b * st,
        0.0,
    ]
    np.testing.assert_allclose(g, expected, rtol=1e-13, atol=1e-13)


def test_scalar_derivative_equals_matrix_form() -> None:
    m = VehicleModel(VehicleParams(), ENV)
    rng = np.random.default_rng(4)
    for _ in range(50):
        eta, nu = _random_state(rng)
        vw, aw, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(scale=50, size=6)
        xdot = np.array(m.state_derivative([*eta, *nu], tuple(vw), tuple(aw), list(tau)))
        np.testing.assert_allclose(xdot[:6], J(eta) @ nu, rtol=1e-12, atol=1e-12)
        ref = m.M_inv @ (tau + m.generalized_hydrodynamic_force(eta, nu, vw, aw))
        np.testing.assert_allclose(xdot[6:], ref, rtol=1e-12, atol=1e-12)


def test_morison_inertia_on_a_body_at_rest() -> None:
    # nu = 0, level: F = (rho V + m_a) a_w (C_M = 1 + C_A, DNV-RP-C205 6.2) minus g(eta)
    p = VehicleParams()
    m = VehicleModel(p, ENV)
    eta = np.array([0, 0, 10, 0, 0, 0.4])
    a = np.array([0.3, -0.2, 0.1])
    f = m.generalized_hydrodynamic_force(eta, np.zeros(6), np.zeros(3), a)
    ab = rotation_body_to_ned(0, 0, 0.4).T @ a
    expected = np.zeros(6)
    expected[:3] = (1000 * 0.134 + np.array(p.added_mass_kg)) * ab
    np.testing.assert_allclose(f, expected - m.restoring_force(eta), atol=1e-12)


def test_neutrally_buoyant_body_moves_with_the_fluid() -> None:
    # A neutrally buoyant body co-moving with a uniformly accelerating flow keeps co-moving:
    # nu_dot = R^T a_w (no drag, FK + added mass give exactly (m + m_a) a).
    p = replace(VehicleParams(), volume_m3=133.94 / 1000.0, cob_above_com_m=0.0)
    m = VehicleModel(p, ENV)
    eta = np.array([1, 2, 10, 0, 0, 0.7])
    v_w, a_w = np.array([0.2, -0.1, 0.05]), np.array([0.3, 0.1, -0.2])
    rt = rotation_body_to_ned(0, 0, 0.7).T
    nu = np.concatenate((rt @ v_w, np.zeros(3)))
    nu_dot = m.M_inv @ m.generalized_hydrodynamic_force(eta, nu, v_w, a_w)
    np.testing.assert_allclose(nu_dot[:3], rt @ a_w, atol=1e-14)
    np.testing.assert_allclose(nu_dot[3:], 0.0, atol=1e-14)


def test_params_validation_names_the_parameter() -> None:
    with pytest.raises(ValueError, match=r"vehicle\.mass_kg = -1: must be"):
        VehicleParams.from_dict({"mass_kg": -1})
    with pytest.raises(ValueError, match=r"vehicle\.added_mass_kg"):
        VehicleParams.from_dict({"added_mass_kg": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"vehicle\.damping_quadratic"):
        VehicleParams.from_dict({"damping_quadratic": [1, 1, 1, 1, 1, -1]})
    with pytest.raises(ValueError, match=r"vehicle\.masss"):
        VehicleParams.from_dict({"masss": 1.0})
    with pytest.raises(ValueError, match=r"initial\.eta"):
        InitialState.from_dict({"eta": [0, 0, 0, 0, 2.0, 0]})
    with pytest.raises(ValueError, match=r"vehicle\.volume_m3 = True"):
        VehicleParams.from_dict({"volume_m3": True})
    assert VehicleParams.from_dict({}) == VehicleParams()


def test_compiled_attachment_coupling_is_the_rigid_body_transform() -> None:
    # vehicle_jit.attachment_coupling against the matrix forms: F_b = R^T F, M = r x F_b,
    # p_att = p + R r, v_att = R (v + omega x r) (Fossen 2021 Sec. 2.2.1, 3.1).
    from rov_sim import vehicle_jit

    rng = np.random.default_rng(21)
    r = np.array([-0.1, 0.05, -0.15])
    for _ in range(20):
        eta, nu = _random_state(rng)
        force = rng.normal(0.0, 100.0, 3)
        out = vehicle_jit.attachment_coupling(np.concatenate((eta, nu)), r, force)
        rot = rotation_body_to_ned(*eta[3:])
        f_b = rot.T @ force
        np.testing.assert_allclose(out[:3], f_b, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[3:6], np.cross(r, f_b), rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[6:9], eta[:3] + rot @ r, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[9:12], rot @ (nu[:3] + np.cross(nu[3:], r)), atol=1e-12)


def test_compiled_hydrodynamic_forces_equal_three_state_derivatives() -> None:
    # One call for the plant's disturbance decomposition = M nu_dot(tau = 0) in the full water,
    # the current alone and calm water, to the bit.
    from rov_sim import vehicle_jit

    model = VehicleModel(VehicleParams(), EnvironmentParams())
    prm = vehicle_jit.pack_params(model)
    m_diag = np.diag(model.M).copy()
    rng = np.random.default_rng(22)
    for _ in range(10):
        eta, nu = _random_state(rng)
        x = np.concatenate((eta, nu))
        water, current = rng.normal(0.0, 0.5, 6), rng.normal(0.0, 0.3, 3)
        out = vehicle_jit.hydrodynamic_forces(x, water, current, m_diag, prm)
        zero = [0.0] * 6
        for row, (vw, aw) in enumerate(
            ((water[:3], water[3:]), (current, np.zeros(3)), (np.zeros(3), np.zeros(3)))
        ):
            ref = m_diag * np.array(model.state_derivative(list(x), tuple(vw), tuple(aw), zero)[6:])
            np.testing.assert_array_equal(out[row], ref)
