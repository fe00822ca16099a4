"""rov_msgs_py.odometry_cdr: the CDR view of nav_msgs/Odometry against rclpy's deserialisation."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rov_msgs_py import conversions
from rov_msgs_py.odometry_cdr import N_DOUBLES, decode_odometry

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
