"""Serialised CDR bytes of the graph's fixed-layout messages, written without rclpy messages.

Why: a node publishes 1-9 messages a sample. Building an rclpy message (a tree of Python objects,
each through its ``__init__``), then having rclpy convert it to its C struct and the middleware
serialise that, costs 15-60 us a message here; ``Publisher.publish`` also takes the serialised
bytes of a message and hands them to the middleware as they are (``publish_raw``), which costs
3 us. The layouts below are few and fixed, so the bytes are written directly: ``struct`` for the
header and the odd integer, one ``tobytes`` for the doubles. The receive side is
``rov_msgs_py.cdr_views``; what a field means (frames, units) stays in ``conversions``.

Layout (OMG CDR version 1, little-endian, as rmw_fastrtps writes it; the rosidl field order):
a 4-byte encapsulation header ``00 01 00 00``, then every primitive aligned to its own size
(at most 8), counted from the first byte after the encapsulation header. A string is a uint32
length that includes the terminating NUL, the UTF-8 bytes, the NUL; a sequence is a uint32
count, then its elements. Padding bytes are written as zeros (the middleware leaves whatever
was in its buffer; readers never look at them), so the bytes equal
``rclpy.serialization.serialize_message`` of the same message everywhere except in padding,
which ``tests/test_msgs_cdr_writers.py`` checks for every message below (same length, the
same message when read back, every differing byte a zero of ours).

Every function takes the stamp as integer nanoseconds and the float fields as float64 arrays
already validated by the caller (``conversions`` checks shapes; the nodes never publish a
non-finite value, docs/reliability.md).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import lru_cache
from typing import Protocol

import numpy as np

from . import stamps

__all__ = [
    "ENCAPSULATION",
    "cbf_state",
    "clearance",
    "clock",
    "marker_array",
    "odometry",
    "one_point_trajectory",
    "stamped_doubles",
]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE: plain CDR, little-endian; options 0
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_U32 = struct.Struct("<I")


def _pad(offset: int, alignment: int) -> int:
    """Zero bytes that bring ``offset`` (payload-relative) to a multiple of ``alignment``."""
    return -offset % alignment


class _Writer:
    """Appends CDR primitives at payload-relative offsets (the slow path: run once per layout
    and frame id, or for the one variable-length tail)."""

    def __init__(self, offset: int = 0) -> None:
        self.buf = bytearray()
        self.offset = offset

    def align(self, alignment: int) -> None:
        n = _pad(self.offset, alignment)
        self.buf += bytes(n)
        self.offset += n

    def raw(self, data: bytes) -> None:
        self.buf += data
        self.offset += len(data)

    def u32(self, value: int) -> None:
        self.align(4)
        self.raw(_U32.pack(value))

    def string(self, text: str) -> None:
        if "\x00" in text:
            # rclpy's message path would cut the string at the NUL; refuse instead of sending
            # bytes a reader decodes differently.
            raise ValueError(f"string {text!r}: must not contain a NUL character")
        data = text.encode("utf-8") + b"\x00"
        self.u32(len(data))
        self.raw(data)


@lru_cache(maxsize=256)
def _strings(offset: int, texts: tuple[str, ...], then_align: int) -> tuple[bytes, int]:
    """The CDR strings ``texts`` written at payload ``offset``, padded to ``then_align``: the
    bytes and the offset after them. Frame ids are constant per publisher, so this
    runs once per (layout, frame) and the hot path is one dictionary lookup."""
    w = _Writer(offset)
    for t in texts:
        w.string(t)
    w.align(then_align)
    return bytes(w.buf), w.offset


def _stamp(t_ns: int) -> bytes:
    return _STAMP.pack(*stamps.ns_to_sec_nanosec(t_ns))


def _f64(values: np.ndarray, sizes: tuple[int, ...]) -> bytes:
    """The float64 fields; ``values`` must have one of the layout's ``sizes`` (a wrong count
    would be a malformed message for every reader)."""
    a = np.ascontiguousarray(values, dtype="<f8")
    if a.size not in sizes:
        raise ValueError(
            f"{a.size} float64 values: the layout takes {' or '.join(map(str, sizes))}"
        )
    return a.tobytes()


def stamped_doubles(t_ns: int, frame_id: str, values: np.ndarray) -> bytes:
    """A std_msgs/Header, then float64 fields only: geometry_msgs/WrenchStamped (6: force,
    torque), geometry_msgs/AccelStamped (6: linear, angular), sensor_msgs/Imu (37: orientation
    x y z w, its covariance 9, angular_velocity 3, its covariance 9, linear_acceleration 3, its
    covariance 9)."""
    strings = _strings(8, (frame_id,), 8)[0]
    return ENCAPSULATION + _stamp(t_ns) + strings + _f64(values, (6, 37))


def odometry(t_ns: int, frame_id: str, child_frame_id: str, values: np.ndarray) -> bytes:
    """nav_msgs/Odometry: header, child_frame_id, then 85 float64 (pose position 3, orientation
    x y z w, pose covariance 36, twist linear 3, angular 3, twist covariance 36)."""
    strings = _strings(8, (frame_id, child_frame_id), 8)[0]
    return ENCAPSULATION + _stamp(t_ns) + strings + _f64(values, (85,))


def clock(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock: one builtin_interfaces/Time."""
    return ENCAPSULATION + _stamp(t_ns)


@lru_cache(maxsize=64)
def _trajectory_prefix(frame_id: str, joint_name: str) -> bytes:
    """Everything of a one-joint, one-point MultiDOFJointTrajectory between the stamp and the
    first double: frame_id, joint_names = [joint_name], points count 1, transforms count 1."""
    w = _Writer(8)
    w.string(frame_id)
    w.u32(1)  # joint_names: one
    w.string(joint_name)
    w.u32(1)  # points: one
    w.u32(1)  # points[0].transforms: one
    w.align(8)
    return bytes(w.buf)


# After the transform (7 doubles, ends 8-aligned): the count of a one-element sequence and the
# 4 zero bytes that align its first double.
_ONE_THEN_ALIGN8 = _U32.pack(1) + bytes(4)


def one_point_trajectory(
    t_ns: int, frame_id: str, joint_name: str, transform: np.ndarray, twists: np.ndarray
) -> bytes:
    """trajectory_msgs/MultiDOFJointTrajectory with one joint and one point whose
    time_from_start is 0: ``transform`` (7: translation, rotation x y z w), ``twists`` (2, 6):
    the velocity and the acceleration (linear, angular)."""
    prefix = _trajectory_prefix(frame_id, joint_name)
    tw = np.frombuffer(_f64(twists, (12,)), dtype="<f8").reshape(2, 6)
    return b"".join(
        (
            ENCAPSULATION,
            _stamp(t_ns),
            prefix,
            _f64(transform, (7,)),
            _ONE_THEN_ALIGN8,
            tw[0].tobytes(),
            _ONE_THEN_ALIGN8,
            tw[1].tobytes(),
            bytes(8),  # time_from_start: builtin_interfaces/Duration 0 s 0 ns
        )
    )


_CBF_TAIL = struct.Struct("<11B")  # 11 bools, one byte each (0 / 1)
_I32 = struct.Struct("<i")


def cbf_state(
    t_ns: int,
    frame_id: str,
    floats: np.ndarray,
    flags: tuple[bool, ...],
    qp_status: int,
    solve_time_us: float,
    formulation: str,
    safety_floats: np.ndarray,
    safety_flags: tuple[bool, ...],
) -> bytes:
    """rov_interfaces/CbfState: header, 10 float64 (b1f b2f b1b b2b gamma gamma_rate u_min u_max
    u_nom u_safe), 11 bools, int32 qp_status, float64 solve_time_us, string formulation, 7
    float64 (clearance_m forward_edge_m error_bound_n operability_margin_m gate_jump
    gate_rejections gate_reason), 3 bools (operability_alarm gate_rejected fallback_active)."""
    head = _strings(8, (frame_id,), 8)
    if len(flags) != 11:
        raise ValueError(f"cbf state: {len(flags)} flags, the message has 11")
    w = _Writer(head[1] + 80 + 11)
    w.align(4)
    w.raw(_I32.pack(qp_status))
    w.align(8)
    w.raw(struct.pack("<d", solve_time_us))
    w.string(formulation)
    w.align(8)
    w.raw(_f64(safety_floats, (7,)))
    if len(safety_flags) != 3:
        raise ValueError(f"cbf state: {len(safety_flags)} safety flags, the message has 3")
    w.raw(bytes(1 if f else 0 for f in safety_flags))
    return b"".join(
        (
            ENCAPSULATION,
            _stamp(t_ns),
            head[0],
            _f64(floats, (10,)),
            _CBF_TAIL.pack(*(1 if f else 0 for f in flags)),
            bytes(w.buf),
        )
    )


_CLEARANCE_TAIL = struct.Struct("<I2B")  # uint32 samples, bool in_band, bool contact


def clearance(
    t_ns: int, frame_id: str, floats: np.ndarray, samples: int, in_band: bool, contact: bool
) -> bytes:
    """rov_interfaces/Clearance: header, 7 float64 (x1_m delta_1_m delta_2_m clearance_m
    face_x1_m min_clearance_m in_band_fraction), uint32 samples, bools in_band and contact.
    The simulator publishes one a sample; as an rclpy message it cost about 25 us (docs/
    executors.md)."""
    if not 0 <= samples < 2**32:
        raise ValueError(f"clearance: samples = {samples}: must be a uint32")
    return b"".join(
        (
            ENCAPSULATION,
            _stamp(t_ns),
            _strings(8, (frame_id,), 8)[0],
            _f64(floats, (7,)),
            # After 7 doubles the offset is a multiple of 8: the uint32 needs no padding.
            _CLEARANCE_TAIL.pack(samples, 1 if in_band else 0, 1 if contact else 0),
        )
    )


class MarkerFields(Protocol):
    """What :func:`marker_array` reads of a marker (``rov_msgs_py.scene.MarkerSpec``)."""

    ns: str
    id: int
    type: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    scale: tuple[float, float, float]
    color: tuple[float, float, float, float]
    points: tuple[tuple[float, float, float], ...]
    text: str


MARKER_ADD = 0  # visualization_msgs/Marker ADD
_MARKER_INTS = struct.Struct("<3i")  # id, type, action
_MARKER_POSE_SCALE = struct.Struct("<10d")  # position 3, orientation x y z w, scale 3
_MARKER_COLOR_LIFETIME = struct.Struct("<4fiIB")  # color r g b a (float32), lifetime, frame_locked


def marker_array(t_ns: int, frame_id: str, markers: Sequence[MarkerFields]) -> bytes:
    """visualization_msgs/MarkerArray of ``markers``, each stamped ``t_ns`` in ``frame_id``,
    action ADD, lifetime 0, frame_locked false, no per-point colours, texture, UV coordinates
    or mesh (what ``rov_sim.sim_monitor_node`` draws). The scene (7 markers, some 40 points)
    as rclpy messages took about 0.5 ms to build and convert, twice a simulated second."""
    sec, nanosec = stamps.ns_to_sec_nanosec(t_ns)
    w = _Writer(0)
    w.u32(len(markers))
    for m in markers:
        w.align(4)
        w.raw(_STAMP.pack(sec, nanosec))
        w.string(frame_id)
        w.string(m.ns)
        w.align(4)
        w.raw(_MARKER_INTS.pack(m.id, m.type, MARKER_ADD))
        w.align(8)
        w.raw(_MARKER_POSE_SCALE.pack(*m.position, *m.orientation, *m.scale))
        w.raw(_MARKER_COLOR_LIFETIME.pack(*m.color, 0, 0, 0))
        w.u32(len(m.points))  # points: geometry_msgs/Point, 3 float64 each
        if m.points:
            w.align(8)
            w.raw(np.asarray(m.points, dtype="<f8").reshape(-1, 3).tobytes())
        w.u32(0)  # colors: none
        w.string("")  # texture_resource
        # texture: sensor_msgs/CompressedImage, all default (stamp 0, frame "", format "", data [])
        w.align(4)
        w.raw(_STAMP.pack(0, 0))
        w.string("")
        w.string("")
        w.u32(0)
        w.u32(0)  # uv_coordinates: none
        w.string(m.text)
        w.string("")  # mesh_resource
        w.string("")  # mesh_file: filename "", data []
        w.u32(0)
        w.raw(b"\x00")  # mesh_use_embedded_materials false
    return ENCAPSULATION + bytes(w.buf)
