"""5-DOF sliding-mode controller, local kinematics, reference trajectory, control section."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from reference_sliding_mode import compute_reference
from rov_control.controller_params import ControlParams
from rov_control.reference import ReferenceParams, reference_at
from rov_control.sliding_mode import (
    SlidingModeController,
    SlidingModeParams,
    damping_force,
    restoring_force,
)
from rov_msgs_py.kinematics import J, attitude_rate_matrix, rotation_body_to_ned

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"


def test_rotation_and_J() -> None:
    r = rotation_body_to_ned(0.1, -0.2, 0.3)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # Rotating [1,0,0] by yaw pi/2 gives East.
    assert np.allclose(rotation_body_to_ned(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # T_Theta maps body rates to Euler rates: a pure yaw rate at zero attitude is psi_dot.
    assert np.allclose(attitude_rate_matrix(0, 0) @ [0, 0, 0.5], [0, 0, 0.5])
    assert J(np.zeros(6)) == pytest.approx(np.eye(6))


def _closed_loop(params: SlidingModeParams, eta0: np.ndarray, duration: float):
    """Simple 6-DOF rigid body with diagonal inertia and the same damping, ZOH at 15 Hz."""
    ctrl = SlidingModeController(params)
    inertia = np.r_[257.36, np.array(params.inertia)]
    eta, nu = eta0.copy(), np.zeros(6)
    dt, sub = 1 / 15, 20
    ref = ReferenceParams()
    for k in range(round(duration * 15)):
        eta_r, eta_r_dot, eta_r_ddot = reference_at(ref, k * dt)
        eta_r[0] = eta[0]  # surge is not this controller's axis
        out = ctrl.compute(eta, nu, eta_r, eta_r_dot, eta_r_ddot)
        for _ in range(sub):
            nu_dot = (
                out.tau_body - damping_force(params, nu) - restoring_force(params, eta)
            ) / inertia
            nu = nu + dt / sub * nu_dot
            eta = eta + dt / sub * (J(eta) @ nu)
    return eta, out


def test_smc_tracks_heave_ramp_and_holds_attitude() -> None:
    params = SlidingModeParams()
    eta0 = np.array([-0.1, 0.3, 20.5, 0.05, -0.05, 0.2])
    eta, out = _closed_loop(params, eta0, 20.0)
    eta_r, _, _ = reference_at(ReferenceParams(), 20.0)
    # Ramp-following error of a first-order sliding surface is 0 once s = 0 (ramp is exact).
    assert abs(eta[2] - eta_r[2]) < 5e-3
    assert np.max(np.abs(eta[[1, 3, 4, 5]])) < 5e-3
    assert out.tau_body[0] == 0.0
    assert np.all(np.abs(out.sliding_variable[1:]) < params.boundary_layer)


def test_smc_saturates_at_limits() -> None:
    ctrl = SlidingModeController(SlidingModeParams())
    ref_acc = np.array([0.0, 5.0, 0.0, 0.0, 0.0, 0.0])  # 257 kg * 5 m/s^2 > 500 N
    out = ctrl.compute(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6), ref_acc)
    assert out.tau_body[1] == 500.0 and out.saturated[1]


def test_restoring_force_closed_form() -> None:
    p = SlidingModeParams()
    g = restoring_force(p, np.array([0, 0, 0, 0.1, 0.0, 0.0]))
    wb = p.weight_n - p.buoyancy_n
    # Fossen 2021 eq. (4.6), x_g = y_g = z_g = 0, z_b = -0.012 m.
    assert g[1] == pytest.approx(-wb * math.sin(0.1))
    # (z_g W - z_b B) cos(theta) sin(phi): positive, i.e. restoring on the left-hand side.
    assert g[3] == pytest.approx(0.012 * p.buoyancy_n * math.sin(0.1))


def test_reference_profile() -> None:
    p = ReferenceParams()
    eta, eta_dot, eta_ddot = reference_at(p, 10.0)
    assert eta[:3] == pytest.approx([-0.1, 0.0, 19.4])
    assert eta_dot[2] == pytest.approx(-0.06) and not eta_ddot.any()
    eta, eta_dot, _ = reference_at(p, 300.0)
    assert eta[2] == pytest.approx(5.0) and eta_dot[2] == 0.0
    assert reference_at(p, 250.0 - 1e-9)[0][2] == pytest.approx(5.0, abs=1e-6)


def test_reference_clock_origin_is_the_first_stamp() -> None:
    from rov_control.reference import ReferenceClock

    clock = ReferenceClock()
    t0 = 1_765_000_000_123_456_789  # a system-clock stamp [ns]
    assert clock.time_s(t0) == 0.0 and clock.origin_ns == t0
    assert clock.time_s(t0 + 1_500_000_000) == 1.5
    assert clock.time_s(t0 - 10**9) == -1.0  # before the origin: reference_at holds the start
    assert reference_at(ReferenceParams(), clock.time_s(t0 - 10**9))[0][2] == 20.0
    # Lockstep: the first stamp is sim time 0, so the times are the plain sample times.
    lockstep = ReferenceClock()
    assert [lockstep.time_s(k * 66_666_667) for k in range(3)] == [
        k * 66_666_667 * 1e-9 for k in range(3)
    ]


def test_paper_scenario_parses() -> None:
    d = yaml.safe_load(SCENARIO.read_text())
    c = ControlParams.from_dict(d["control"])
    assert c.cbf.thrust_limit_n == 500.0 and c.sliding_mode.thrust_limits[2] == 100.0
    assert c.nominal.kp == 10.0 and c.observer.model.mass_kg == 257.36
    assert ReferenceParams.from_dict(d["reference"]).end_depth_m == 5.0
    open_loop = ControlParams.from_dict({**d["control"], "mode": "observer_open_loop"})
    assert not open_loop.nominal.disturbance_feedforward and not open_loop.filter_enabled


@pytest.mark.parametrize(
    ("d", "key"),
    [
        ({"mode": "pid"}, "control.mode"),
        ({"thrust_limits": [1, 2, 3]}, "control.thrust_limits"),
        ({"thrust_limits": [500, 0, 500, 100, 100, 100]}, "thrust_limits"),
        ({"cbf": {"t3_s": 0}}, "control.cbf.t3_s"),
        ({"cbf": {"delta_1_m": -0.2}}, "control.cbf.delta_2_m"),
        ({"sliding_mode": {"gain": [1, 2, 3, 4, -5]}}, "control.sliding_mode.gain"),
        ({"surge_model": {"mass_kg": 0}}, "control.surge_model.mass_kg"),
        ({"observr": {}}, "unknown key"),
    ],
)
def test_control_validation(d: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        ControlParams.from_dict(d)


@pytest.mark.parametrize(
    ("d", "key"),
    [({"heave_speed_m_s": 0.0}, "heave_speed_m_s"), ({"attitude_rad": [0, 0]}, "attitude_rad")],
)
def test_reference_validation(d: dict, key: str) -> None:
    with pytest.raises(ValueError, match=f"reference.{key}"):
        ReferenceParams.from_dict(d)


@pytest.mark.parametrize("damping", ["measured", "reference"])
@pytest.mark.parametrize("restoring", [True, False])
@pytest.mark.parametrize("limits", [True, False])
def test_float_form_equals_the_array_form_bit_for_bit(
    damping: str, restoring: bool, limits: bool
) -> None:
    """compute() runs per DOF on floats; compute_reference (tests/reference_sliding_mode.py) is
    the array form it replaced."""
    p = dataclasses.replace(
        SlidingModeParams(),
        damping_compensation=damping,
        restoring_compensation=restoring,
        thrust_limits=(500.0, 500.0, 100.0, 100.0, 100.0) if limits else None,
        damping_cubic=(0.5, 0.0, 1.0, 0.0, 2.0),
    )
    smc = SlidingModeController(p)
    rng = np.random.default_rng(8)
    for _ in range(3000):
        eta = np.concatenate([rng.normal(0.0, 5.0, 3), rng.normal(0.0, 0.6, 3)])
        eta[5] = rng.uniform(-4.0, 4.0)  # headings beyond +-pi: the wrapped error
        nu = rng.normal(0.0, 0.8, 6)
        ref = (eta + rng.normal(0.0, 0.5, 6), rng.normal(0.0, 0.3, 6), rng.normal(0.0, 0.2, 6))
        a = smc.compute(eta, nu, *ref)
        b = compute_reference(smc, eta, nu, *ref)
        np.testing.assert_array_equal(a.tau_body, b.tau_body)
        np.testing.assert_array_equal(a.sliding_variable, b.sliding_variable)
        np.testing.assert_array_equal(a.saturated, b.saturated)
        assert a.discarded_body_x_n == b.discarded_body_x_n
