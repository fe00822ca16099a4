"""rov_msgs_py.cdr_writers: every serialised message the nodes publish against rclpy's own.

For each writer, on random content and on every frame-id length mod 8 (which moves the
alignment of everything after the strings): the bytes have the length rclpy's serialisation
gives, read back into the same message (every field, floats bit for bit), and differ from rclpy's
bytes only where ours are zero (CDR padding, which the middleware leaves unwritten).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from geometry_msgs.msg import AccelStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from rov_msgs_py import cbf_state, cdr_writers, conversions
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import MultiDOFJointTrajectory


def _stamp(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9))


def _same_as_rclpy(ours: bytes, reference: Any) -> None:
    theirs = serialize_message(reference)
    assert isinstance(ours, bytes)
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, type(reference)) == reference
    differing = [i for i in range(len(ours)) if ours[i] != theirs[i]]
    assert all(ours[i] == 0 for i in differing), differing


@pytest.mark.parametrize("n", range(8))
def test_wrench_and_accel(n: int) -> None:
    rng = np.random.default_rng(n)
    frame = "f" * n
    t, tau = _stamp(rng), rng.normal(size=6) * 1e3
    _same_as_rclpy(
        conversions.wrench_to_cdr(t, tau, frame), conversions.wrench_to_msg(t, tau, frame)
    )
    # AccelStamped: the same layout (a header, six float64) under another type.
    ours = cdr_writers.stamped_doubles(t, frame, tau)
    accel = deserialize_message(ours, AccelStamped)
    assert [accel.accel.linear.x, accel.accel.angular.z] == [tau[0], tau[5]]
    assert deserialize_message(ours, WrenchStamped).wrench.torque.y == tau[4]


def test_simulator_accel_message() -> None:
    from rov_sim.simulator_node import accel_to_cdr, accel_to_msg

    nu_dot = np.random.default_rng(3).normal(size=6)
    _same_as_rclpy(accel_to_cdr(123_456_789, nu_dot), accel_to_msg(123_456_789, nu_dot))


@pytest.mark.parametrize("n", range(8))
def test_odometry(n: int) -> None:
    rng = np.random.default_rng(10 + n)
    eta = rng.normal(size=6) * np.array([10, 10, 10, 0.5, 0.5, 3])
    nu = rng.normal(size=6)
    for pose_cov, twist_cov in ((None, None), (rng.random(6), rng.normal(size=(6, 6)))):
        args = (_stamp(rng), eta, nu, pose_cov, twist_cov, "m" * n, "c" * (7 - n))
        _same_as_rclpy(conversions.odometry_to_cdr(*args), conversions.odometry_to_msg(*args))


@pytest.mark.parametrize("n", range(8))
def test_imu(n: int) -> None:
    rng = np.random.default_rng(20 + n)
    args = (
        _stamp(rng),
        rng.normal(size=3) * 0.5,
        rng.normal(size=3),
        rng.normal(size=3) * 9.8,
        rng.random(3),
        rng.normal(size=(3, 3)),
        None,
        "i" * n,
    )
    _same_as_rclpy(conversions.imu_to_cdr(*args), conversions.imu_to_msg(*args))
    assert isinstance(deserialize_message(conversions.imu_to_cdr(*args), Imu), Imu)


def test_clock() -> None:
    for t in (0, 1, 999_999_999, 1_000_000_000, 250 * 10**9 + 66_666_667, (2**31 - 1) * 10**9):
        ours = conversions.clock_to_cdr(t)
        _same_as_rclpy(ours, conversions.clock_to_msg(t))
        assert conversions.clock_from_msg(deserialize_message(ours, Clock)) == t


def test_reference() -> None:
    rng = np.random.default_rng(30)
    for _ in range(5):
        args = (_stamp(rng), rng.normal(size=6) * 0.7, rng.normal(size=6), rng.normal(size=6))
        ours = conversions.reference_to_cdr(*args)
        _same_as_rclpy(ours, conversions.reference_to_msg(*args))
        back = conversions.reference_from_msg(deserialize_message(ours, MultiDOFJointTrajectory))
        np.testing.assert_array_equal(back.eta_ref_dot, args[2])
        np.testing.assert_array_equal(back.eta_ref_ddot, args[3])


@pytest.mark.parametrize("formulation", ["", "a", "ab", "abc", "abcd", "paper_hocbf", "x" * 13])
def test_cbf_state(formulation: str) -> None:
    rng = np.random.default_rng(len(formulation))
    values = {k: float(rng.normal()) for k in cbf_state.FLOAT_LABELS}
    values.update({k: float(rng.integers(0, 2)) for k in cbf_state.FLAG_LABELS})
    values.update(stamp_s=12.5, qp_status=1.0, gamma_rate=float("nan"), active=float("nan"))
    for frame in ("base_link_fsd", "b"):
        kw: dict[str, Any] = {"stamp_ns": _stamp(rng), "frame_id": frame}
        ours = cbf_state.to_cdr(values, formulation=formulation, **kw)
        reference = cbf_state.to_msg(values, formulation=formulation, **kw)
        # NaN != NaN: compare the read-back mapping, then the bytes with the NaN made equal.
        back = cbf_state.from_msg(deserialize_message(ours, cbf_state.message_class()))
        want = cbf_state.from_msg(reference)
        np.testing.assert_array_equal(
            np.array([back[k] for k in want]), np.array([want[k] for k in want])
        )
        assert deserialize_message(ours, cbf_state.message_class()).formulation == formulation
        theirs = serialize_message(reference)
        assert len(ours) == len(theirs)
        differing = [i for i in range(len(ours)) if ours[i] != theirs[i]]
        assert all(ours[i] == 0 for i in differing), differing


def test_stamps_out_of_range_are_refused() -> None:
    with pytest.raises(ValueError, match="int32"):
        conversions.wrench_to_cdr(2**31 * 10**9, np.zeros(6))
    with pytest.raises(TypeError, match="integer"):
        conversions.odometry_to_cdr(1.5, np.zeros(6), np.zeros(6))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shape"):
        conversions.wrench_to_cdr(0, np.zeros(5))


def test_malformed_content_is_refused_before_it_is_sent() -> None:
    # A NUL inside a string: rclpy's message path would cut it, a reader of our bytes would not.
    with pytest.raises(ValueError, match="NUL"):
        conversions.wrench_to_cdr(0, np.zeros(6), "base\x00link")
    # A wrong number of doubles would be a malformed message for every reader.
    with pytest.raises(ValueError, match="the layout takes 6 or 37"):
        cdr_writers.stamped_doubles(0, "f", np.zeros(5))
    with pytest.raises(ValueError, match="the layout takes 85"):
        cdr_writers.odometry(0, "a", "b", np.zeros(84))
    with pytest.raises(ValueError, match="the layout takes 12"):
        cdr_writers.one_point_trajectory(0, "a", "b", np.zeros(7), np.zeros(11))
    # qp_status outside int32: the same ValueError from both writers.
    values = {k: 0.0 for k in cbf_state.CBF_STATE_LABELS} | {"qp_status": float(2**31)}
    for write in (cbf_state.to_msg, cbf_state.to_cdr):
        with pytest.raises(ValueError, match=r"qp_status = 2147483648\.0: must be an int32"):
            write(values, stamp_ns=0)


def _clearance_msg(t_ns: int, frame: str, floats: list[float], samples: int, flags: Any) -> Any:
    from rov_interfaces.msg import Clearance

    m = Clearance()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.header.frame_id = frame
    (
        m.x1_m,
        m.delta_1_m,
        m.delta_2_m,
        m.clearance_m,
        m.face_x1_m,
        m.min_clearance_m,
        m.in_band_fraction,
    ) = floats
    m.samples, m.in_band, m.contact = samples, *flags
    return m


@pytest.mark.parametrize("n", range(8))
def test_clearance(n: int) -> None:
    pytest.importorskip("rov_interfaces")
    rng = np.random.default_rng(n)
    frame = "m" * n
    for flags in ((False, False), (True, False), (False, True), (True, True)):
        t, floats = _stamp(rng), [float(v) for v in rng.normal(size=7)]
        samples = int(rng.integers(0, 2**32))
        ours = cdr_writers.clearance(t, frame, np.array(floats), samples, *flags)
        _same_as_rclpy(ours, _clearance_msg(t, frame, floats, samples, flags))
    # NaN fields (min clearance before the first sample, the in-band fraction before the
    # entry): the same bytes (a NaN never equals itself, so no message comparison).
    floats = [1.0, 2.0, -1.0, 0.5, 1.5, float("nan"), float("nan")]
    ours = cdr_writers.clearance(7, frame, np.array(floats), 0, False, False)
    theirs = serialize_message(_clearance_msg(7, frame, floats, 0, (False, False)))
    assert len(ours) == len(theirs)
    assert all(a == b or a == 0 for a, b in zip(ours, theirs, strict=True))
    with pytest.raises(ValueError, match="uint32"):
        cdr_writers.clearance(0, frame, np.zeros(7), 2**32, False, False)


def _same_as_rclpy_float32(ours: bytes, reference: Any) -> None:
    """:func:`_same_as_rclpy` for a message with float32 fields: the rclpy message holds the
    Python float it was given, the wire its float32, so the comparison is on the read-back
    messages."""
    theirs = serialize_message(reference)
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, type(reference)) == deserialize_message(
        theirs, type(reference)
    )
    differing = [i for i in range(len(ours)) if ours[i] != theirs[i]]
    assert all(ours[i] == 0 for i in differing), differing


@pytest.mark.parametrize("n", range(8))
def test_marker_array(n: int) -> None:
    """The scene's MarkerArray (rov_sim.sim_monitor_node): every marker kind the scene draws,
    with a frame id and texts of every length mod 8, against the rclpy message."""
    from rov_msgs_py import scene
    from rov_msgs_py.structure import StructureParams
    from rov_sim.sim_monitor_node import marker_array

    rng = np.random.default_rng(n)
    eta = rng.normal(size=6)
    tether = rng.normal(size=(3 + n, 3))
    specs = scene.scene_markers(
        eta, band_m=(-1.0, 1.0), structure=StructureParams(), tether_ned=tether, clearance_m=0.5
    )
    t = _stamp(rng)
    _same_as_rclpy_float32(
        cdr_writers.marker_array(t, scene.SCENE_FRAME, specs), marker_array(specs, t)
    )
    # Another frame id and label length move every later field's alignment.
    specs[-1] = scene.MarkerSpec(**{**specs[-1].__dict__, "text": "x" * n})
    ours = cdr_writers.marker_array(t, "f" * n, specs)
    reference = marker_array(specs, t)
    for m in reference.markers:
        m.header.frame_id = "f" * n
    _same_as_rclpy_float32(ours, reference)
    _same_as_rclpy_float32(cdr_writers.marker_array(t, "map", []), marker_array([], t))


def test_accel_view_reads_what_the_message_reads() -> None:
    """The sensors node's /sim/ground_truth/accel arrives as a CDR view (cdr_views.DECODERS):
    the simulator's reader gives the same stamp and the same doubles bit for bit as from the
    rclpy message, and refuses the same wrong frame."""
    from rov_msgs_py.cdr_views import DECODERS
    from rov_sim.simulator_node import accel_from_msg, accel_to_cdr, accel_to_msg

    rng = np.random.default_rng(3)
    for _ in range(20):
        t, nu_dot = _stamp(rng), rng.normal(size=6) * 10.0 ** rng.integers(-8, 8)
        view = DECODERS["geometry_msgs/msg/AccelStamped"](accel_to_cdr(t, nu_dot))
        assert view is not None
        (t_view, a_view), (t_msg, a_msg) = (
            accel_from_msg(view),
            accel_from_msg(accel_to_msg(t, nu_dot)),
        )
        assert t_view == t_msg == t
        assert a_view.tobytes() == a_msg.tobytes() == nu_dot.tobytes()
    wrong = cdr_writers.stamped_doubles(0, "map_ned", np.zeros(6))
    with pytest.raises(ValueError, match="base_link_fsd"):
        accel_from_msg(DECODERS["geometry_msgs/msg/AccelStamped"](wrong))
