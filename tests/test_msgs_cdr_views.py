"""rov_msgs_py.cdr_views: the CDR view of nav_msgs/Odometry against rclpy's deserialisation."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rov_msgs_py import conversions
from rov_msgs_py.cdr_views import N_DOUBLES, decode_odometry, decode_wrench

FIELDS = ("eta", "nu", "pose_covariance", "twist_covariance", "quaternion")


def _message(rng: np.random.Generator, frame_id: str, child: str) -> Odometry:
    eta = rng.normal(size=6)
    eta[3:] *= 0.5
    return conversions.odometry_to_msg(
        int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9)),
        eta,
        rng.normal(size=6),
        pose_covariance=rng.normal(size=(6, 6)),
        twist_covariance=rng.normal(size=(6, 6)),
        frame_id=frame_id,
        child_frame_id=child,
    )


@pytest.mark.parametrize("n_frame", range(0, 9))
def test_view_gives_the_same_sample_as_the_message_bit_for_bit(n_frame: int) -> None:
    # Every string length mod 4 and mod 8 moves the alignment of the child string and of the
    # doubles; the marine frames take the fast path, the REP-103 frames the message path.
    rng = np.random.default_rng(n_frame)
    for frame_id, child in (("map_ned", "base_link_fsd"), ("map", "base_link")):
        msg = _message(rng, frame_id, child)
        data = serialize_message(msg)
        view = decode_odometry(data)
        assert view is not None and view.values.shape == (N_DOUBLES,)
        assert view.header.frame_id == frame_id and view.child_frame_id == child
        assert conversions.stamp_ns(view) == conversions.stamp_ns(msg)
        a, b = conversions.odometry_from_msg(msg), conversions.odometry_from_msg(view)
        assert a.t_ns == b.t_ns
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # Unknown frames are refused by the same code as the message's.
    for frame_id, child in (("x" * n_frame, "base_link_fsd"), ("map_ned", "y" * n_frame)):
        view = decode_odometry(serialize_message(_message(rng, frame_id, child)))
        assert view is not None
        with pytest.raises(ValueError, match="must be"):
            conversions.odometry_from_msg(view)


def test_non_finite_fields_are_seen_in_every_position() -> None:
    base = serialize_message(_message(np.random.default_rng(1), "map_ned", "base_link_fsd"))
    assert conversions.is_finite_message(decode_odometry(base))
    msg = deserialize_message(base, Odometry)
    for k, bad in enumerate((np.nan, np.inf, -np.inf)):
        m = deserialize_message(base, Odometry)
        cov = np.array(m.twist.covariance)
        cov[35 - k] = bad
        m.twist.covariance = cov
        assert not conversions.is_finite_message(decode_odometry(serialize_message(m)))
    msg.pose.pose.position.x = float("nan")
    assert not conversions.is_finite_message(decode_odometry(serialize_message(msg)))


def test_malformed_or_foreign_buffers_are_not_decoded() -> None:
    data = serialize_message(_message(np.random.default_rng(2), "map_ned", "base_link_fsd"))
    assert decode_odometry(data) is not None
    assert decode_odometry(b"") is None
    assert decode_odometry(data[:-8]) is None  # truncated
    assert decode_odometry(data + bytes(8)) is None  # longer than an Odometry
    assert decode_odometry(b"\x00\x00" + data[2:]) is None  # big-endian encapsulation
    assert decode_odometry(b"\x00\x07" + data[2:]) is None  # XCDR2
    broken = bytearray(data)
    broken[12:16] = (10**6).to_bytes(4, "little")  # frame_id longer than the buffer
    assert decode_odometry(bytes(broken)) is None


@pytest.mark.parametrize("frame_id", ["base_link_fsd", "base_link", "", "abc", "wrong_frame"])
def test_wrench_view_gives_the_same_wrench_as_the_message(frame_id: str) -> None:
    rng = np.random.default_rng(len(frame_id))
    tau = rng.normal(0.0, 100.0, 6)
    msg = conversions.wrench_to_msg(1_700_000_000_123_456_789, tau, frame_id)
    data = serialize_message(msg)
    view = decode_wrench(data)
    assert view is not None and view.header.frame_id == frame_id
    assert conversions.stamp_ns(view) == conversions.stamp_ns(msg)
    assert conversions.is_finite_message(view)
    if frame_id in ("base_link_fsd", "base_link"):
        a, b = conversions.wrench_from_msg(msg), conversions.wrench_from_msg(view)
        assert a[0] == b[0]
        np.testing.assert_array_equal(a[1], b[1])
    else:
        for m in (msg, view):
            with pytest.raises(ValueError, match="must be 'base_link_fsd' or 'base_link'"):
                conversions.wrench_from_msg(m)
    assert decode_wrench(data[:-4]) is None and decode_wrench(data + bytes(8)) is None
    bad = deserialize_message(data, type(msg))
    bad.wrench.torque.z = float("inf")
    assert not conversions.is_finite_message(decode_wrench(serialize_message(bad)))


def test_raw_subscription_keeps_the_message_info_for_two_parameter_callbacks() -> None:
    import time

    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rov_msgs_py.cdr_views import WrenchCdr
    from rov_msgs_py.node_io import lean_subscription

    context = rclpy.context.Context()
    rclpy.init(context=context)
    got: list[tuple[object, object]] = []
    try:
        node = rclpy.create_node("cdr_view_probe", context=context)
        sub = lean_subscription(
            node, WrenchStamped, "/cdr_probe", lambda m, info: got.append((m, info)), 10
        )
        assert sub.raw
        pub = node.create_publisher(WrenchStamped, "cdr_probe", 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        pub.publish(conversions.wrench_to_msg(5, np.arange(6.0)))
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    ((msg, info),) = got
    assert isinstance(msg, WrenchCdr) and conversions.wrench_from_msg(msg)[1].tolist() == list(
        np.arange(6.0)
    )
    assert int(info["source_timestamp"]) > 0


IMU_FIELDS = (
    "t_ns",
    "quaternion",
    "euler",
    "angular_rate_body",
    "specific_force_body",
    "orientation_covariance",
    "angular_velocity_covariance",
    "linear_acceleration_covariance",
)


@pytest.mark.parametrize("n_frame", range(0, 9))
def test_imu_view_gives_the_same_sample_as_the_message_bit_for_bit(n_frame: int) -> None:
    from rov_msgs_py.cdr_views import decode_imu

    rng = np.random.default_rng(40 + n_frame)
    args = (rng.normal(size=3) * 0.5, rng.normal(size=3), rng.normal(size=3) * 9.8)
    covs = (rng.random(3), rng.normal(size=(3, 3)), rng.random(3))
    for frame_id in ("base_link_fsd", "base_link"):
        msg = conversions.imu_to_msg(123_000_000_007, *args, *covs, frame_id=frame_id)
        view = decode_imu(serialize_message(msg))
        assert view is not None and view.header.frame_id == frame_id
        assert conversions.is_finite_message(view)
        a, b = conversions.imu_from_msg(msg), conversions.imu_from_msg(view)
        for name in IMU_FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # Another frame: refused by the same code as the message's; a bad value seen anywhere.
    msg = conversions.imu_to_msg(5, *args, *covs, frame_id="x" * n_frame)
    data = serialize_message(msg)
    for m in (msg, decode_imu(data)):
        with pytest.raises(ValueError, match="must be 'base_link_fsd' or 'base_link'"):
            conversions.imu_from_msg(m)
    assert decode_imu(data[:-8]) is None and decode_imu(data + bytes(8)) is None
    msg.linear_acceleration_covariance[8] = float("nan")
    assert not conversions.is_finite_message(decode_imu(serialize_message(msg)))


def test_reference_view_gives_the_same_sample_as_the_message_bit_for_bit() -> None:
    from rov_msgs_py.cdr_views import decode_one_point_trajectory

    rng = np.random.default_rng(50)
    for _ in range(20):
        eta = rng.normal(size=6) * np.array([10, 10, 10, 0.5, 0.5, 3])
        msg = conversions.reference_to_msg(
            int(rng.integers(0, 2**40)), eta, rng.normal(size=6), rng.normal(size=6)
        )
        view = decode_one_point_trajectory(serialize_message(msg))
        assert view is not None and conversions.is_finite_message(view)
        a, b = conversions.reference_from_msg(msg), conversions.reference_from_msg(view)
        assert a.t_ns == b.t_ns == conversions.stamp_ns(view)
        for name in ("eta_ref", "eta_ref_dot", "eta_ref_ddot"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # Other joint names: a view, refused like the message; other layouts: no view (rclpy
    # deserialises, reference_from_msg refuses the message).
    for names in ([], ["base_link_fsd", "other"], ["other"]):
        msg.joint_names = names
        view = decode_one_point_trajectory(serialize_message(msg))
        assert view is not None and list(view.joint_names) == names
        for m in (msg, view):
            with pytest.raises(ValueError, match="joint_names"):
                conversions.reference_from_msg(m)
    msg.joint_names = ["base_link_fsd"]
    two = deserialize_message(serialize_message(msg), type(msg))
    two.points = [msg.points[0], msg.points[0]]
    assert decode_one_point_trajectory(serialize_message(two)) is None
    no_acc = deserialize_message(serialize_message(msg), type(msg))
    no_acc.points[0].accelerations = []
    assert decode_one_point_trajectory(serialize_message(no_acc)) is None
    data = serialize_message(msg)
    assert decode_one_point_trajectory(data[:-4]) is None
    assert decode_one_point_trajectory(data + bytes(8)) is None
    bad = deserialize_message(data, type(msg))
    bad.points[0].velocities[0].angular.z = float("-inf")
    assert not conversions.is_finite_message(decode_one_point_trajectory(serialize_message(bad)))


def test_undecodable_raw_bytes_are_dropped_not_raised() -> None:
    """A buffer neither the view nor rclpy can read (a truncated Imu from a broken driver) is
    dropped with a warning, as a typed subscription drops it; the node's callback never sees
    it and nothing is raised into the executor."""
    import rclpy
    from rov_msgs_py.cdr_views import ImuCdr
    from rov_msgs_py.node_io import lean_subscription
    from sensor_msgs.msg import Imu

    context = rclpy.context.Context()
    rclpy.init(context=context)
    got: list[object] = []
    try:
        node = rclpy.create_node("cdr_view_drop_probe", context=context)
        sub = lean_subscription(node, Imu, "/cdr_drop_probe", got.append, 10)
        good = serialize_message(conversions.imu_to_msg(7, np.zeros(3), np.ones(3), np.ones(3)))
        for bad in (good[:20], b"\x00\x01\x00\x00" + bytes(3), b"\x00\x01\x00\x00\xff\xff\xff\xff"):
            sub.callback(bad)
        assert got == []
        sub.callback(good)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    ((msg,),) = [got]
    assert isinstance(msg, ImuCdr) and conversions.stamp_ns(msg) == 7
