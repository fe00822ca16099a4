"""numpy <-> message conversions: bit-exact vector fields, exact stamps, REP-103 input."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rov_msgs_py import conversions as cv
from rov_msgs_py import enu_ned, frames, stamps

RNG = np.random.default_rng(42)


def _cov(n: int) -> np.ndarray:
    a = RNG.normal(size=(n, n))
    return a @ a.T


def test_stamp_conversions_exact() -> None:
    for t in (0, 1, 66_666_667, 250_000_000_000, 2**31 * 10**9 - 1, -5):
        msg = cv.ns_to_time(t)
        assert 0 <= msg.nanosec < 10**9
        assert cv.time_to_ns(msg) == t
    assert cv.time_to_ns(cv.seconds_to_time(0.1)) == 100_000_000
    assert cv.time_to_seconds(Time(sec=12, nanosec=500_000_000)) == 12.5
    with pytest.raises(TypeError, match="t_ns"):
        cv.wrench_to_msg(0.5, np.zeros(6))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="int32"):
        cv.ns_to_time(2**31 * 10**9)


def test_odometry_round_trip() -> None:
    eta = np.array([-0.2, 0.013, 19.87, 0.01, -0.02, 0.03])
    nu = RNG.normal(size=6)
    pc, tc = _cov(6), _cov(6)
    msg = cv.odometry_to_msg(123_456_789_012, eta, nu, pc, tc)
    assert msg.header.frame_id == frames.MAP_NED and msg.child_frame_id == frames.BASE_LINK_FSD
    s = cv.odometry_from_msg(msg)
    assert s.t_ns == 123_456_789_012
    assert np.array_equal(s.eta[:3], eta[:3]) and np.array_equal(s.nu, nu)
    assert np.array_equal(s.pose_covariance, pc) and np.array_equal(s.twist_covariance, tc)
    assert np.max(np.abs(s.eta[3:] - eta[3:])) < 1e-16 * 10
    diag = cv.odometry_from_msg(cv.odometry_to_msg(0, eta, nu, np.arange(6.0)))
    assert np.array_equal(diag.pose_covariance, np.diag(np.arange(6.0)))
    assert np.array_equal(diag.twist_covariance, np.zeros((6, 6)))


def test_odometry_from_rep103_driver() -> None:
    eta = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.3])
    nu = RNG.normal(size=6)
    pc, tc = _cov(6), _cov(6)
    p_enu, q_enu = enu_ned.eta_ned_to_pose_enu(eta)
    msg = cv.odometry_to_msg(7, eta, nu, pc, tc)
    msg.header.frame_id, msg.child_frame_id = frames.MAP_ENU, frames.BASE_LINK_FLU
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = p_enu
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in q_enu)
    tw = enu_ned.nu_fsd_to_flu(nu)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = tw[:3]
    msg.twist.twist.angular.x, msg.twist.twist.angular.y, msg.twist.twist.angular.z = tw[3:]
    msg.pose.covariance = enu_ned.covariance_ned_to_enu(pc).reshape(36)
    msg.twist.covariance = enu_ned.covariance_fsd_to_flu(tc).reshape(36)
    s = cv.odometry_from_msg(msg)
    assert np.array_equal(s.eta[:3], eta[:3]) and np.array_equal(s.nu, nu)
    assert np.allclose(s.eta[3:], eta[3:], atol=1e-14, rtol=0)
    assert np.array_equal(s.pose_covariance, pc) and np.array_equal(s.twist_covariance, tc)
    msg.header.frame_id = "odom"
    with pytest.raises(ValueError, match="odom"):
        cv.odometry_from_msg(msg)


def test_imu_round_trip_and_flu() -> None:
    euler = np.array([0.02, -0.01, 1.2])
    w, f = RNG.normal(size=3), np.array([0.1, -0.2, -9.82])
    oc, wc, fc = _cov(3), _cov(3), _cov(3)
    s = cv.imu_from_msg(cv.imu_to_msg(5, euler, w, f, oc, wc, fc))
    assert s.t_ns == 5
    assert np.array_equal(s.angular_rate_body, w) and np.array_equal(s.specific_force_body, f)
    assert np.array_equal(s.angular_velocity_covariance, wc)
    assert np.array_equal(s.linear_acceleration_covariance, fc)
    assert np.array_equal(s.orientation_covariance, oc)
    assert np.allclose(s.euler, euler, atol=1e-15, rtol=0)
    flu = cv.imu_to_msg(5, euler, w, f)
    flu.header.frame_id = frames.BASE_LINK_FLU
    q = enu_ned.quaternion_ned_to_enu(enu_ned.euler_to_quaternion(*euler))
    flu.orientation.x, flu.orientation.y, flu.orientation.z, flu.orientation.w = map(float, q)
    wf, ff = enu_ned.fsd_to_flu(w), enu_ned.fsd_to_flu(f)
    flu.angular_velocity.x, flu.angular_velocity.y, flu.angular_velocity.z = wf
    flu.linear_acceleration.x, flu.linear_acceleration.y, flu.linear_acceleration.z = ff
    s2 = cv.imu_from_msg(flu)
    assert np.array_equal(s2.angular_rate_body, w) and np.array_equal(s2.specific_force_body, f)
    assert np.allclose(s2.euler, euler, atol=1e-14, rtol=0)


def test_wrench_clock_reference_round_trips() -> None:
    tau = RNG.normal(size=6) * 100
    t, back = cv.wrench_from_msg(cv.wrench_to_msg(stamps.sample_time_ns(300, 15.0), tau))
    assert t == 20_000_000_000 and np.array_equal(back, tau)
    flu = cv.wrench_to_msg(1, enu_ned.wrench_fsd_to_flu(tau), frame_id=frames.BASE_LINK_FLU)
    assert np.array_equal(cv.wrench_from_msg(flu)[1], tau)
    bad = WrenchStamped()
    bad.header.frame_id = "map_ned"
    with pytest.raises(ValueError, match="map_ned"):
        cv.wrench_from_msg(bad)
    assert cv.clock_from_msg(cv.clock_to_msg(987_654_321_123)) == 987_654_321_123
    eta = np.array([-0.1, 0.0, 12.3, 0.0, 0.01, -0.02])
    ed, edd = np.array([0, 0, -0.06, 0, 0, 0.0]), RNG.normal(size=6)
    r = cv.reference_from_msg(cv.reference_to_msg(42, eta, ed, edd))
    assert (
        r.t_ns == 42 and np.array_equal(r.eta_ref_dot, ed) and np.array_equal(r.eta_ref_ddot, edd)
    )
    assert np.array_equal(r.eta_ref[:3], eta[:3])
    assert np.allclose(r.eta_ref[3:], eta[3:], atol=1e-15, rtol=0)


def test_validation_helpers() -> None:
    msg = cv.odometry_to_msg(1, np.zeros(6), np.zeros(6))
    assert cv.is_finite_message(msg)
    msg.twist.covariance[7] = np.nan
    assert not cv.is_finite_message(msg)
    w = cv.wrench_to_msg(1, np.zeros(6))
    w.wrench.torque.z = float("inf")
    assert not cv.is_finite_message(w)
    assert cv.check_stamp_order(0, cv.wrench_to_msg(1, np.zeros(6)))
    assert not cv.check_stamp_order(1, cv.wrench_to_msg(1, np.zeros(6)))
    assert cv.check_stamp_order(1, cv.wrench_to_msg(1, np.zeros(6)), strict=False)
    assert cv.stamp_ns(cv.clock_to_msg(9)) == 9


def test_finite_check_finds_a_non_finite_value_in_every_float_field() -> None:
    """The per-class plan of ``is_finite_message`` covers every float of the graph's messages:
    a NaN / inf planted in any one of them is found (and the clean message passes)."""
    import math

    from rov_msgs_py import cbf_state

    def float_slots(msg: object, prefix: str = "") -> list[tuple[object, str, int | None]]:
        out: list[tuple[object, str, int | None]] = []
        for field, kind in msg.get_fields_and_field_types().items():  # type: ignore[attr-defined]
            value = getattr(msg, field)
            if kind in ("float", "double"):
                out.append((msg, field, None))
            elif kind.startswith(("float[", "double[", "sequence<float", "sequence<double")):
                out.extend((msg, field, i) for i in range(len(value)))
            elif isinstance(value, list):
                for v in value:
                    if hasattr(v, "get_fields_and_field_types"):
                        out.extend(float_slots(v))
            elif hasattr(value, "get_fields_and_field_types"):
                out.extend(float_slots(value))
        return out

    z = np.zeros(6)
    makers = [
        lambda: cv.odometry_to_msg(1, z, z),
        lambda: cv.wrench_to_msg(1, z),
        lambda: cv.reference_to_msg(1, z, z, z),
        lambda: cbf_state.to_msg(
            {"stamp_s": 1.0, **dict.fromkeys(cbf_state.FLOAT_LABELS, 0.0)}
            | dict.fromkeys(cbf_state.FLAG_LABELS, 0.0)
            | dict.fromkeys(cbf_state.SAFETY_FLOAT_LABELS, 0.0)
            | {"qp_status": 0.0}
        ),
    ]
    checked = 0
    for make in makers:
        assert cv.is_finite_message(make())
        for n, bad in enumerate((math.nan, math.inf, -math.inf)):
            for k in range(len(float_slots(make()))):
                msg = make()
                owner, field, index = float_slots(msg)[k]
                if index is None:
                    setattr(owner, field, bad)
                else:
                    getattr(owner, field)[index] = bad
                assert not cv.is_finite_message(msg), (type(msg).__name__, field, index, n)
                checked += 1
    # Odometry 7 + 7 + 72, wrench 6, reference 7 + 6 + 6, cbf state 10 + 7 floats, each 3
    # times.
    assert checked == 3 * (86 + 6 + 19 + 17)
