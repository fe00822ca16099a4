"""Fixed-layout messages read straight from their CDR bytes: nav_msgs/Odometry, WrenchStamped,
sensor_msgs/Imu and the reference's one-point trajectory_msgs/MultiDOFJointTrajectory.

Why: every sample, four control nodes and the sensors node each receive one Odometry, and three
nodes a WrenchStamped (the simulator and the observer /rov/wrench, the filter the nominal
wrench, the controller the estimate). rclpy
deserialises a message into a tree of Python objects (Header, Time, PoseWithCovariance, Pose,
Point, Quaternion, TwistWithCovariance, Twist, two Vector3 and two 36-float arrays, each built
through its Python ``__init__``): about 40 us an Odometry and 16 us a WrenchStamped here, most
of what a trivial node spends per sample. Both are fixed-layout apart from their strings, so
their doubles are one ``numpy.frombuffer`` at a computed offset (2 us).

Layout (OMG CDR, XCDR1 as ROS 2 writes it; rosidl's ``nav_msgs/msg/Odometry`` field order):
4-byte encapsulation header (``00 01``: little-endian plain CDR), then, aligned relative to the
first byte after it: int32 sec, uint32 nanosec, string frame_id (uint32 length with the NUL,
the bytes, the NUL), string child_frame_id (aligned to 4), then 85 float64 aligned to 8: pose
position (3) and orientation (x, y, z, w), pose covariance (36), twist linear (3) and angular
(3), twist covariance (36). WrenchStamped: the same header, then 6 float64 aligned to 8: force
(x, y, z), torque (x, y, z). Imu: the header, then 37 float64 (the observer's IMU input, 19 us
as a message). MultiDOFJointTrajectory: the header, joint_names (uint32 count, strings), points
(count), per point transforms, velocities and accelerations (each a count, then 7, 6 and 6
float64 aligned to 8) and time_from_start (int32, uint32); only the one-point, one-of-each form
the reference uses is decoded (31 us as a message, the controller's reference input).

Anything else (big-endian or XCDR2 encapsulation, a truncated or over-long buffer, a string
that is not NUL-terminated UTF-8) is not decoded here: a decoder returns None and
the subscription falls back to rclpy's deserialisation, so a foreign publisher's message is
judged by the same code as before (``rov_msgs_py.node_io.lean_subscription``).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

__all__ = [
    "DECODERS",
    "N_DOUBLES",
    "N_IMU_DOUBLES",
    "HeaderView",
    "ImuCdr",
    "OdometryCdr",
    "StampView",
    "TrajectoryPointCdr",
    "WrenchCdr",
    "decode_imu",
    "decode_odometry",
    "decode_one_point_trajectory",
    "decode_wrench",
]

CDR_LE = b"\x00\x01"
N_DOUBLES = 85  # 7 pose + 36 pose covariance + 6 twist + 36 twist covariance
_HEAD = struct.Struct("<iI")  # sec, nanosec (builtin_interfaces Time and Duration)
_LEN = struct.Struct("<I")


class StampView(NamedTuple):
    sec: int
    nanosec: int


class HeaderView(NamedTuple):
    stamp: StampView
    frame_id: str


class OdometryCdr(NamedTuple):
    """The decoded message: ``header`` and ``child_frame_id`` as in the rclpy message (what
    ``conversions.stamp_ns`` reads), the 85 doubles in wire order (read-only view)."""

    header: HeaderView
    child_frame_id: str
    values: np.ndarray

    @property
    def finite(self) -> bool:
        """Every float field finite (the message has no others)."""
        return bool(np.isfinite(self.values).all())


def _aligned(off: int, n: int) -> int:
    """``off`` (a buffer index) moved up to a multiple of ``n``, counted from the first byte
    after the 4-byte encapsulation header, as CDR aligns."""
    return 4 + ((off - 4 + n - 1) & -n)


def _string(data: bytes, off: int) -> tuple[str, int] | None:
    """(text, offset after it) of the CDR string at ``off``; None if malformed."""
    if off + 4 > len(data):
        return None
    (n,) = _LEN.unpack_from(data, off)
    end = off + 4 + n
    if n < 1 or end > len(data) or data[end - 1] != 0:
        return None
    try:
        return data[off + 4 : end - 1].decode("utf-8"), end
    except UnicodeDecodeError:
        return None


def _header(data: bytes) -> tuple[HeaderView, int] | None:
    """The std_msgs/Header at the start of the payload and the offset after it, or None."""
    if len(data) < 16 or data[:2] != CDR_LE:
        return None
    sec, nanosec = _HEAD.unpack_from(data, 4)
    frame = _string(data, 12)
    if frame is None:
        return None
    return HeaderView(StampView(sec, nanosec), frame[0]), frame[1]


def header_stamp_ns(data: bytes) -> int | None:
    """The header stamp [ns] of a serialised message that starts with a std_msgs/Header (little-
    endian plain CDR), or None: what the launcher's stamp check reads without decoding."""
    if len(data) < 12 or data[:2] != CDR_LE:
        return None
    sec, nanosec = _HEAD.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def _doubles(data: bytes, off: int, n: int) -> np.ndarray | None:
    """n float64 at ``off`` aligned to 8 (relative to the payload), ending the message."""
    off = _aligned(off, 8)
    # CDR may pad the end to a multiple of 4, never more.
    if not 0 <= len(data) - (off + 8 * n) < 4:
        return None
    return np.frombuffer(data, dtype="<f8", count=n, offset=off)


def decode_odometry(data: bytes) -> OdometryCdr | None:
    """The Odometry in ``data`` (serialised CDR, as a raw subscription delivers it), or None."""
    head = _header(data)
    if head is None:
        return None
    header, off = head
    off = _aligned(off, 4)  # alignment counts from the first byte after encapsulation
    child = _string(data, off)
    if child is None:
        return None
    values = _doubles(data, child[1], N_DOUBLES)
    if values is None:
        return None
    return OdometryCdr(header, child[0], values)


class WrenchCdr(NamedTuple):
    """A decoded WrenchStamped: ``header`` as in the rclpy message, ``values`` = [force,
    torque] (6,) in wire order (read-only view)."""

    header: HeaderView
    values: np.ndarray

    @property
    def finite(self) -> bool:
        return bool(np.isfinite(self.values).all())


def decode_wrench(data: bytes) -> WrenchCdr | None:
    """The WrenchStamped in ``data`` (serialised CDR), or None."""
    head = _header(data)
    if head is None:
        return None
    values = _doubles(data, head[1], 6)
    return None if values is None else WrenchCdr(head[0], values)


N_IMU_DOUBLES = 37  # orientation 4 + covariance 9, angular velocity 3 + 9, acceleration 3 + 9


class ImuCdr(NamedTuple):
    """A decoded sensor_msgs/Imu: ``header``, ``values`` (37,) in wire order: orientation x y z
    w, its covariance (9), angular velocity (3), its covariance, linear acceleration (3), its
    covariance (read-only view)."""

    header: HeaderView
    values: np.ndarray

    @property
    def finite(self) -> bool:
        return bool(np.isfinite(self.values).all())


def decode_imu(data: bytes) -> ImuCdr | None:
    """The Imu in ``data`` (serialised CDR: a header and 37 float64), or None."""
    head = _header(data)
    if head is None:
        return None
    values = _doubles(data, head[1], N_IMU_DOUBLES)
    return None if values is None else ImuCdr(head[0], values)


class TrajectoryPointCdr(NamedTuple):
    """A decoded trajectory_msgs/MultiDOFJointTrajectory of exactly one point with one
    transform, one velocity and one acceleration (the reference's layout): ``values`` (19,) =
    translation (3), rotation x y z w, velocity linear and angular (6), acceleration (6)."""

    header: HeaderView
    joint_names: tuple[str, ...]
    values: np.ndarray
    time_from_start: StampView

    @property
    def finite(self) -> bool:
        return bool(np.isfinite(self.values).all())


def _count(data: bytes, off: int) -> tuple[int, int] | None:
    """(uint32 sequence length at ``off`` aligned to 4, offset after it), or None."""
    off = _aligned(off, 4)
    if off + 4 > len(data):
        return None
    return _LEN.unpack_from(data, off)[0], off + 4


def _aligned_doubles(data: bytes, off: int, n: int) -> tuple[np.ndarray, int] | None:
    off = _aligned(off, 8)
    if off + 8 * n > len(data):
        return None
    return np.frombuffer(data, dtype="<f8", count=n, offset=off), off + 8 * n


def decode_one_point_trajectory(data: bytes) -> TrajectoryPointCdr | None:
    """The one-point trajectory in ``data``, or None for any other layout (more points or
    transforms, a malformed buffer: rclpy then deserialises it and the reader judges the
    message)."""
    head = _header(data)
    if head is None:
        return None
    header, off = head
    c = _count(data, off)
    if c is None or c[0] > 64:
        return None
    names: list[str] = []
    off = c[1]
    for _ in range(c[0]):
        name = _string(data, _aligned(off, 4))
        if name is None:
            return None
        names.append(name[0])
        off = name[1]
    parts: list[np.ndarray] = []
    for n_doubles in (None, 7, 6, 6):  # points, transforms, velocities, accelerations
        c = _count(data, off)
        if c is None or c[0] != 1:
            return None
        off = c[1]
        if n_doubles is not None:
            d = _aligned_doubles(data, off, n_doubles)
            if d is None:
                return None
            parts.append(d[0])
            off = d[1]
    off = _aligned(off, 4)
    if not 0 <= len(data) - (off + 8) < 4:
        return None
    sec, nanosec = _HEAD.unpack_from(data, off)
    return TrajectoryPointCdr(header, tuple(names), np.concatenate(parts), StampView(sec, nanosec))


# Message type name (rosidl "pkg/msg/Name") -> decoder of its raw subscriptions.
DECODERS = {
    "nav_msgs/msg/Odometry": decode_odometry,
    "geometry_msgs/msg/WrenchStamped": decode_wrench,
    # The same layout (a header, then 6 float64: linear, angular): the sensors node's truth
    # acceleration, one a sample (rclpy's deserialisation built 5 message objects for it).
    "geometry_msgs/msg/AccelStamped": decode_wrench,
    "sensor_msgs/msg/Imu": decode_imu,
    "trajectory_msgs/msg/MultiDOFJointTrajectory": decode_one_point_trajectory,
}
