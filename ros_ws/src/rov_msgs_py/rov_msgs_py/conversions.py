"""numpy <-> ROS message conversions for every topic of docs/decisions.md, topics.

Node modules call these and nothing else to touch message fields, so the frame and field mapping
lives in one place (docs/interface.md). Inside the graph everything is in `map_ned` /
`base_link_fsd` (docs/decisions.md, frames); the `*_from_msg` readers also accept the REP-103 frames
(`map` / `base_link`) of a real driver and convert them with `enu_ned`.

Vector fields round-trip bit-exactly (a float64 is copied, never recomputed). Attitude travels as
a quaternion, so Euler angles round-trip to a few ulp only (Fossen 2021 eq. 2.69 and back).
Stamps are integer nanoseconds (`stamps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from . import cdr_writers, enu_ned, frames, stamps
from .cdr_views import HeaderView, ImuCdr, OdometryCdr, StampView, TrajectoryPointCdr, WrenchCdr

REFERENCE_JOINT_NAME: str = frames.BASE_LINK_FSD


# ---------------------------------------------------------------- stamps
def time_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return stamps.sec_nanosec_to_ns(stamp.sec, stamp.nanosec)


def ns_to_time(t_ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (exact)."""
    sec, nanosec = stamps.ns_to_sec_nanosec(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def time_to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time -> float seconds (for plotting; compare stamps as ns)."""
    return stamps.ns_to_seconds(time_to_ns(stamp))


def seconds_to_time(t_s: float) -> Time:
    """Float seconds -> builtin_interfaces/Time, rounded once to the nearest nanosecond."""
    return ns_to_time(stamps.seconds_to_ns(t_s))


def header(t_ns: int, frame_id: str) -> Header:
    """std_msgs/Header with an exact stamp."""
    return Header(stamp=ns_to_time(_ns(t_ns)), frame_id=frame_id)


def fill_header(h: Header, t_ns: int, frame_id: str) -> None:
    """Fill a message's own Header in place: a node builds ~15 messages a sample, and filling the
    default sub-messages costs about half of constructing new ones (measured)."""
    h.stamp.sec, h.stamp.nanosec = stamps.ns_to_sec_nanosec(_ns(t_ns))
    h.frame_id = frame_id


def check_ns(t_ns: Any) -> int:
    """``t_ns`` as an int; TypeError for anything but an integer number of nanoseconds."""
    return _ns(t_ns)


def _ns(t_ns: Any) -> int:
    if not isinstance(t_ns, Integral) or isinstance(t_ns, bool):
        raise TypeError(
            f"t_ns = {t_ns!r}: stamps are integer nanoseconds; use stamps.seconds_to_ns(t_s)"
        )
    return int(t_ns)


def _arr(v: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name}: must have shape {shape}, got {a.shape}")
    return a


def _set_v3(target: Any, v: np.ndarray) -> None:
    target.x, target.y, target.z = float(v[0]), float(v[1]), float(v[2])


def _set_quat(target: Any, q: np.ndarray) -> None:
    target.x, target.y, target.z, target.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])


def _from_v3(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def _from_quat(q: Any) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], dtype=np.float64)


def _cov(c: Any, n: int, name: str) -> np.ndarray:
    """Covariance argument: None -> zeros (ROS: 'unknown' is -1 in [0], but zeros = unset)."""
    if c is None:
        return np.zeros((n, n))
    a = np.asarray(c, dtype=np.float64)
    if a.shape == (n,):
        return np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name}: must be ({n}, {n}) or its diagonal ({n},), got {a.shape}")
    return a


def _put_cov(v: np.ndarray, start: int, c: Any, n: int, name: str) -> None:
    """Write covariance ``c`` (None, (n,) diagonal or (n, n)) row-major into v[start:start+n*n]
    (already zero): a diagonal straight onto the diagonal, as `_cov` would give it."""
    if c is None:
        return
    a = np.asarray(c, dtype=np.float64)
    if a.shape == (n,):
        v[start : start + n * n : n + 1] = a
    else:
        v[start : start + n * n] = _cov(a, n, name).reshape(n * n)


@dataclass(frozen=True)
class _Stamped:
    """The stamp of a message's content, first field of every sample below."""

    t_ns: int

    @property
    def t_s(self) -> float:
        return stamps.ns_to_seconds(self.t_ns)


# ---------------------------------------------------------------- odometry
@dataclass(frozen=True)
class OdometrySample(_Stamped):
    """Content of a nav_msgs/Odometry in the marine frames."""

    eta: np.ndarray  # (6,) [N, E, D, phi, theta, psi] in map_ned
    nu: np.ndarray  # (6,) [u, v, w, p, q, r] in base_link_fsd
    pose_covariance: np.ndarray  # (6, 6) of [N, E, D, phi, theta, psi]
    twist_covariance: np.ndarray  # (6, 6) of nu
    quaternion: np.ndarray  # (4,) x, y, z, w of base_link_fsd in map_ned


def odometry_values(
    eta: np.ndarray,
    nu: np.ndarray,
    pose_covariance: np.ndarray | None = None,
    twist_covariance: np.ndarray | None = None,
) -> np.ndarray:
    """The 85 float64 of an Odometry in message order (position, orientation x y z w, pose
    covariance, twist linear, angular, twist covariance): the one mapping of eta, nu to its
    fields, shared by `odometry_to_msg` and `odometry_to_cdr`."""
    e = _arr(eta, (6,), "eta")
    n = _arr(nu, (6,), "nu")
    v = np.zeros(85)
    v[0:3] = e[:3]
    v[3:7] = enu_ned.euler_to_quaternion(e[3], e[4], e[5])
    # None: all-zero covariance (ROS: zeros = unset).
    _put_cov(v, 7, pose_covariance, 6, "pose_covariance")
    v[43:49] = n
    _put_cov(v, 49, twist_covariance, 6, "twist_covariance")
    return v


def odometry_to_msg(
    t_ns: int,
    eta: np.ndarray,
    nu: np.ndarray,
    pose_covariance: np.ndarray | None = None,
    twist_covariance: np.ndarray | None = None,
    frame_id: str = frames.MAP_NED,
    child_frame_id: str = frames.BASE_LINK_FSD,
) -> Odometry:
    """Odometry with pose eta in map_ned and twist nu in base_link_fsd (docs/decisions.md, frames).

    The covariance rows/columns follow ROS (x, y, z, rotation about x, y, z); for small angles
    the Euler-angle variances of the sensor model are used for the rotation block.
    Covariances may be given as full (6, 6) or as their diagonal (6,).
    """
    values = odometry_values(eta, nu, pose_covariance, twist_covariance)
    stamp = StampView(*stamps.ns_to_sec_nanosec(_ns(t_ns)))
    return _odometry_message(OdometryCdr(HeaderView(stamp, frame_id), child_frame_id, values))


def odometry_to_cdr(
    t_ns: int,
    eta: np.ndarray,
    nu: np.ndarray,
    pose_covariance: np.ndarray | None = None,
    twist_covariance: np.ndarray | None = None,
    frame_id: str = frames.MAP_NED,
    child_frame_id: str = frames.BASE_LINK_FSD,
) -> bytes:
    """The serialised bytes of `odometry_to_msg`'s message, for ``Publisher.publish`` (it takes
    bytes as they are: about 7 us against 34 us for building and converting the message;
    rov_msgs_py.cdr_writers)."""
    values = odometry_values(eta, nu, pose_covariance, twist_covariance)
    return cdr_writers.odometry(_ns(t_ns), frame_id, child_frame_id, values)


def _odometry_message(view: OdometryCdr) -> Odometry:
    """The rclpy Odometry with the content of a CDR view (a reader's rare path: non-marine
    frames) or of `odometry_values` (`odometry_to_msg`)."""
    v = view.values.tolist()
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = view.header.stamp
    msg.header.frame_id = view.header.frame_id
    msg.child_frame_id = view.child_frame_id
    _set_v3(msg.pose.pose.position, v[0:3])
    _set_quat(msg.pose.pose.orientation, v[3:7])
    msg.pose.covariance = np.array(v[7:43])
    _set_v3(msg.twist.twist.linear, v[43:46])
    _set_v3(msg.twist.twist.angular, v[46:49])
    msg.twist.covariance = np.array(v[49:85])
    return msg


def odometry_from_msg(msg: Odometry | OdometryCdr) -> OdometrySample:
    """Marine-frame content of an Odometry; REP-103 `map`/`base_link` input is converted.

    ``msg`` may also be the CDR view of a raw subscription (rov_msgs_py.cdr_views); in the
    marine frames it gives the same numbers, bit for bit.
    """
    if isinstance(msg, OdometryCdr):
        if msg.header.frame_id == frames.MAP_NED and msg.child_frame_id == frames.BASE_LINK_FSD:
            v = msg.values
            q = v[3:7].copy()
            return OdometrySample(
                t_ns=stamps.sec_nanosec_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec),
                eta=np.concatenate([v[0:3], enu_ned.quaternion_to_euler(q)]),
                nu=v[43:49].copy(),
                pose_covariance=v[7:43].reshape(6, 6).copy(),
                twist_covariance=v[49:85].reshape(6, 6).copy(),
                quaternion=q,
            )
        # Other frames: through the message object, where the frame conversions live.
        msg = _odometry_message(msg)
    pos = np.array(
        [msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z],
        dtype=np.float64,
    )
    q = _from_quat(msg.pose.pose.orientation)
    lin = _from_v3(msg.twist.twist.linear)
    ang = _from_v3(msg.twist.twist.angular)
    pcov = np.array(msg.pose.covariance, dtype=np.float64).reshape(6, 6)
    tcov = np.array(msg.twist.covariance, dtype=np.float64).reshape(6, 6)
    world, body = msg.header.frame_id, msg.child_frame_id
    if world == frames.MAP_ENU:
        pos = enu_ned.enu_to_ned(pos)
        pcov = enu_ned.covariance_enu_to_ned(pcov)
    elif world != frames.MAP_NED:
        raise ValueError(f"odometry header.frame_id = {world!r}: must be 'map_ned' or 'map'")
    if body == frames.BASE_LINK_FLU:
        lin, ang = enu_ned.flu_to_fsd(lin), enu_ned.flu_to_fsd(ang)
        tcov = enu_ned.covariance_flu_to_fsd(tcov)
    elif body != frames.BASE_LINK_FSD:
        raise ValueError(
            f"odometry child_frame_id = {body!r}: must be 'base_link_fsd' or 'base_link'"
        )
    if world == frames.MAP_ENU or body == frames.BASE_LINK_FLU:
        r = enu_ned.rotation_matrix_body_to_world(q)
        a = enu_ned.A_NED_ENU if world == frames.MAP_ENU else np.eye(3)
        b = enu_ned.B_FSD_FLU if body == frames.BASE_LINK_FLU else np.eye(3)
        from scipy.spatial.transform import Rotation

        q = enu_ned.canonical_quaternion(Rotation.from_matrix(a @ r @ b).as_quat())
    ang_e = enu_ned.quaternion_to_euler(q)
    return OdometrySample(
        t_ns=time_to_ns(msg.header.stamp),
        eta=np.concatenate([pos, ang_e]),
        nu=np.concatenate([lin, ang]),
        pose_covariance=pcov,
        twist_covariance=tcov,
        quaternion=q,
    )


# ---------------------------------------------------------------- imu
@dataclass(frozen=True)
class ImuSample(_Stamped):
    """Content of a sensor_msgs/Imu in base_link_fsd."""

    quaternion: np.ndarray  # (4,) x, y, z, w of base_link_fsd in map_ned
    euler: np.ndarray  # (3,) [phi, theta, psi]
    angular_rate_body: np.ndarray  # (3,) [p, q, r]
    specific_force_body: np.ndarray  # (3,) accelerometer reading, REP-145
    orientation_covariance: np.ndarray  # (3, 3)
    angular_velocity_covariance: np.ndarray  # (3, 3)
    linear_acceleration_covariance: np.ndarray  # (3, 3)


def imu_values(
    euler: np.ndarray,
    angular_rate_body: np.ndarray,
    specific_force_body: np.ndarray,
    orientation_covariance: np.ndarray | None = None,
    angular_velocity_covariance: np.ndarray | None = None,
    linear_acceleration_covariance: np.ndarray | None = None,
) -> np.ndarray:
    """The 37 float64 of an Imu in message order (orientation x y z w, its covariance 9,
    angular velocity 3, its covariance 9, linear acceleration 3, its covariance 9), shared by
    `imu_to_msg` and `imu_to_cdr`."""
    ang = _arr(euler, (3,), "euler")
    v = np.zeros(37)
    v[0:4] = enu_ned.euler_to_quaternion(ang[0], ang[1], ang[2])
    _put_cov(v, 4, orientation_covariance, 3, "orientation_covariance")
    v[13:16] = _arr(angular_rate_body, (3,), "angular_rate_body")
    _put_cov(v, 16, angular_velocity_covariance, 3, "angular_velocity_covariance")
    v[25:28] = _arr(specific_force_body, (3,), "specific_force_body")
    _put_cov(v, 28, linear_acceleration_covariance, 3, "linear_acceleration_covariance")
    return v


def imu_to_msg(
    t_ns: int,
    euler: np.ndarray,
    angular_rate_body: np.ndarray,
    specific_force_body: np.ndarray,
    orientation_covariance: np.ndarray | None = None,
    angular_velocity_covariance: np.ndarray | None = None,
    linear_acceleration_covariance: np.ndarray | None = None,
    frame_id: str = frames.BASE_LINK_FSD,
) -> Imu:
    """Imu in base_link_fsd: orientation relative to map_ned, rates and specific force in body.

    linear_acceleration is the specific force an accelerometer measures (REP-145: gravity
    included, +g up when level, i.e. -g along body z of FSD).
    """
    v = imu_values(
        euler,
        angular_rate_body,
        specific_force_body,
        orientation_covariance,
        angular_velocity_covariance,
        linear_acceleration_covariance,
    ).tolist()
    msg = Imu()
    fill_header(msg.header, t_ns, frame_id)
    _set_quat(msg.orientation, v[0:4])
    msg.orientation_covariance = np.array(v[4:13])
    _set_v3(msg.angular_velocity, v[13:16])
    msg.angular_velocity_covariance = np.array(v[16:25])
    _set_v3(msg.linear_acceleration, v[25:28])
    msg.linear_acceleration_covariance = np.array(v[28:37])
    return msg


def imu_to_cdr(
    t_ns: int,
    euler: np.ndarray,
    angular_rate_body: np.ndarray,
    specific_force_body: np.ndarray,
    orientation_covariance: np.ndarray | None = None,
    angular_velocity_covariance: np.ndarray | None = None,
    linear_acceleration_covariance: np.ndarray | None = None,
    frame_id: str = frames.BASE_LINK_FSD,
) -> bytes:
    """The serialised bytes of `imu_to_msg`'s message (rov_msgs_py.cdr_writers)."""
    v = imu_values(
        euler,
        angular_rate_body,
        specific_force_body,
        orientation_covariance,
        angular_velocity_covariance,
        linear_acceleration_covariance,
    )
    return cdr_writers.stamped_doubles(_ns(t_ns), frame_id, v)


def imu_from_msg(msg: Imu | ImuCdr) -> ImuSample:
    """Marine-frame content of an Imu; a `base_link` (FLU, attitude in ENU) message is converted.
    ``msg`` may also be the CDR view of a raw subscription (rov_msgs_py.cdr_views)."""
    if type(msg) is ImuCdr:
        v = msg.values
        q, oc = v[0:4].copy(), v[4:13].reshape(3, 3).copy()
        w, wc = v[13:16].copy(), v[16:25].reshape(3, 3).copy()
        f, fc = v[25:28].copy(), v[28:37].reshape(3, 3).copy()
    else:
        q = _from_quat(msg.orientation)
        w = _from_v3(msg.angular_velocity)
        f = _from_v3(msg.linear_acceleration)
        oc = np.array(msg.orientation_covariance, dtype=np.float64).reshape(3, 3)
        wc = np.array(msg.angular_velocity_covariance, dtype=np.float64).reshape(3, 3)
        fc = np.array(msg.linear_acceleration_covariance, dtype=np.float64).reshape(3, 3)
    if msg.header.frame_id == frames.BASE_LINK_FLU:
        q = enu_ned.quaternion_enu_to_ned(q)
        w, f = enu_ned.flu_to_fsd(w), enu_ned.flu_to_fsd(f)
        wc, fc = enu_ned.covariance_flu_to_fsd(wc), enu_ned.covariance_flu_to_fsd(fc)
        oc = enu_ned.covariance_enu_to_ned(oc)
    elif msg.header.frame_id != frames.BASE_LINK_FSD:
        raise ValueError(
            f"imu header.frame_id = {msg.header.frame_id!r}: must be 'base_link_fsd' or 'base_link'"
        )
    return ImuSample(
        t_ns=time_to_ns(msg.header.stamp),
        quaternion=q,
        euler=enu_ned.quaternion_to_euler(q),
        angular_rate_body=w,
        specific_force_body=f,
        orientation_covariance=oc,
        angular_velocity_covariance=wc,
        linear_acceleration_covariance=fc,
    )


# ---------------------------------------------------------------- wrench
def wrench_to_msg(
    t_ns: int, tau: np.ndarray, frame_id: str = frames.BASE_LINK_FSD
) -> WrenchStamped:
    """WrenchStamped of a body wrench tau = [X, Y, Z, K, M, N] (SNAME) in base_link_fsd."""
    t = _arr(tau, (6,), "tau")
    msg = WrenchStamped()
    fill_header(msg.header, t_ns, frame_id)
    _set_v3(msg.wrench.force, t[:3])
    _set_v3(msg.wrench.torque, t[3:])
    return msg


def wrench_to_cdr(t_ns: int, tau: np.ndarray, frame_id: str = frames.BASE_LINK_FSD) -> bytes:
    """The serialised bytes of `wrench_to_msg`'s message (rov_msgs_py.cdr_writers): 2 us
    against about 13 us for the message and its conversion, nine times a sample."""
    return cdr_writers.stamped_doubles(_ns(t_ns), frame_id, _arr(tau, (6,), "tau"))


def wrench_from_msg(msg: WrenchStamped | WrenchCdr) -> tuple[int, np.ndarray]:
    """(t_ns, tau (6,)) in base_link_fsd; a `base_link` (FLU) wrench is converted. ``msg`` may
    also be the CDR view of a raw subscription (rov_msgs_py.cdr_views): the same numbers."""
    if isinstance(msg, WrenchCdr):
        tau = msg.values.copy()
    else:
        tau = np.concatenate([_from_v3(msg.wrench.force), _from_v3(msg.wrench.torque)])
    if msg.header.frame_id == frames.BASE_LINK_FLU:
        tau = enu_ned.wrench_flu_to_fsd(tau)
    elif msg.header.frame_id != frames.BASE_LINK_FSD:
        raise ValueError(
            f"wrench header.frame_id = {msg.header.frame_id!r}: "
            "must be 'base_link_fsd' or 'base_link'"
        )
    return time_to_ns(msg.header.stamp), tau


# ---------------------------------------------------------------- clock
def clock_to_msg(t_ns: int) -> Clock:
    """rosgraph_msgs/Clock at an exact time."""
    return Clock(clock=ns_to_time(_ns(t_ns)))


def clock_to_cdr(t_ns: int) -> bytes:
    """The serialised bytes of `clock_to_msg`'s message (rov_msgs_py.cdr_writers)."""
    return cdr_writers.clock(_ns(t_ns))


def clock_from_msg(msg: Clock) -> int:
    """Integer nanoseconds of a Clock message."""
    return time_to_ns(msg.clock)


# ---------------------------------------------------------------- reference
@dataclass(frozen=True)
class ReferenceSample(_Stamped):
    """Content of the /rov/reference message (see `reference_to_msg`)."""

    eta_ref: np.ndarray  # (6,)
    eta_ref_dot: np.ndarray  # (6,)
    eta_ref_ddot: np.ndarray  # (6,)


def reference_to_msg(
    t_ns: int, eta_ref: np.ndarray, eta_ref_dot: np.ndarray, eta_ref_ddot: np.ndarray
) -> MultiDOFJointTrajectory:
    """The reference as a one-point trajectory_msgs/MultiDOFJointTrajectory in map_ned.

    joint_names = ['base_link_fsd']; header.stamp = the time the reference is valid for;
    points[0].time_from_start = 0. transforms[0] carries eta_ref (translation [N, E, D],
    rotation = quaternion of [phi, theta, psi]); velocities[0] and accelerations[0] carry
    d/dt eta_ref and d^2/dt^2 eta_ref as Twists: linear = NED rates, angular = EULER ANGLE
    rates (not body rates: the controllers work in eta, eq. (9)-(11)). Velocities and
    accelerations round-trip bit-exactly.
    """
    transform, twists = _reference_fields(eta_ref, eta_ref_dot, eta_ref_ddot)
    tr, ve, ac = transform.tolist(), twists[0].tolist(), twists[1].tolist()
    msg = MultiDOFJointTrajectory()
    fill_header(msg.header, t_ns, frames.MAP_NED)
    msg.joint_names = [REFERENCE_JOINT_NAME]
    point = MultiDOFJointTrajectoryPoint()
    transform_msg, velocity, acceleration = Transform(), Twist(), Twist()
    _set_v3(transform_msg.translation, tr[:3])
    _set_quat(transform_msg.rotation, tr[3:])
    _set_v3(velocity.linear, ve[:3])
    _set_v3(velocity.angular, ve[3:])
    _set_v3(acceleration.linear, ac[:3])
    _set_v3(acceleration.angular, ac[3:])
    point.transforms = [transform_msg]
    point.velocities = [velocity]
    point.accelerations = [acceleration]
    msg.points = [point]
    return msg


def _reference_fields(
    eta_ref: np.ndarray, eta_ref_dot: np.ndarray, eta_ref_ddot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(transform (7,): translation, rotation x y z w; twists (2, 6): velocity, acceleration) of
    a reference, shared by `reference_to_msg` and `reference_to_cdr`."""
    e = _arr(eta_ref, (6,), "eta_ref")
    transform = np.concatenate([e[:3], enu_ned.euler_to_quaternion(e[3], e[4], e[5])])
    twists = np.stack(
        [_arr(eta_ref_dot, (6,), "eta_ref_dot"), _arr(eta_ref_ddot, (6,), "eta_ref_ddot")]
    )
    return transform, twists


def reference_to_cdr(
    t_ns: int, eta_ref: np.ndarray, eta_ref_dot: np.ndarray, eta_ref_ddot: np.ndarray
) -> bytes:
    """The serialised bytes of `reference_to_msg`'s message (rov_msgs_py.cdr_writers)."""
    transform, twists = _reference_fields(eta_ref, eta_ref_dot, eta_ref_ddot)
    return cdr_writers.one_point_trajectory(
        _ns(t_ns), frames.MAP_NED, REFERENCE_JOINT_NAME, transform, twists
    )


def reference_from_msg(msg: MultiDOFJointTrajectory | TrajectoryPointCdr) -> ReferenceSample:
    """Inverse of `reference_to_msg`; raises ValueError on any other layout. ``msg`` may also be
    the CDR view of a raw subscription (rov_msgs_py.cdr_views: the one-point layout only)."""
    if msg.header.frame_id != frames.MAP_NED:
        raise ValueError(f"reference header.frame_id = {msg.header.frame_id!r}: must be 'map_ned'")
    if type(msg) is TrajectoryPointCdr:
        if list(msg.joint_names) != [REFERENCE_JOINT_NAME]:
            raise ValueError(
                "reference: must have joint_names ['base_link_fsd'] and exactly 1 point"
            )
        v = msg.values
        eta = np.concatenate([v[0:3], enu_ned.quaternion_to_euler(v[3:7])])
        return ReferenceSample(time_to_ns(msg.header.stamp), eta, v[7:13].copy(), v[13:19].copy())
    if list(msg.joint_names) != [REFERENCE_JOINT_NAME] or len(msg.points) != 1:
        raise ValueError("reference: must have joint_names ['base_link_fsd'] and exactly 1 point")
    p = msg.points[0]
    if len(p.transforms) != 1 or len(p.velocities) != 1 or len(p.accelerations) != 1:
        raise ValueError("reference point: must have 1 transform, 1 velocity, 1 acceleration")
    tr = p.transforms[0]
    eta = np.concatenate(
        [_from_v3(tr.translation), enu_ned.quaternion_to_euler(_from_quat(tr.rotation))]
    )
    vel = np.concatenate([_from_v3(p.velocities[0].linear), _from_v3(p.velocities[0].angular)])
    acc = np.concatenate(
        [_from_v3(p.accelerations[0].linear), _from_v3(p.accelerations[0].angular)]
    )
    return ReferenceSample(time_to_ns(msg.header.stamp), eta, vel, acc)


# ---------------------------------------------------------------- validation
_VIEWS = (OdometryCdr, WrenchCdr, ImuCdr, TrajectoryPointCdr)


def is_finite_message(msg: Any) -> bool:
    """True when every floating-point field of a ROS message (recursively) is finite.

    Every input of every node passes through this, so a ROS message is checked with a plan built
    once per message class (:func:`_finite_plan`): its float fields read in one C call and its
    float arrays checked whole, instead of a Python recursion over every field of every message
    (that recursion was ~0.1 ms per Odometry, a quarter of a trivial node's callback time).
    """
    if type(msg) in _VIEWS:
        return msg.finite
    plan = _finite_plans.get(type(msg))
    if plan is None:
        if not hasattr(msg, "get_fields_and_field_types"):
            return _is_finite_value(msg)
        plan = _finite_plans[type(msg)] = _finite_plan(msg)
    scalars, arrays, others = plan
    if scalars is not None:
        values = scalars(msg)
        if isinstance(values, float):
            values = (values,)
        if not all(map(math.isfinite, values)):
            return False
    return all(_is_finite_value(get(msg)) for get in arrays) and all(
        _is_finite_value(get(msg)) for get in others
    )


def _is_finite_value(value: Any) -> bool:
    """The recursive check of one value (message, float, sequence, array)."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, np.ndarray):
        return bool(np.all(np.isfinite(value))) if value.dtype.kind == "f" else True
    if isinstance(value, (list, tuple)):
        return all(_is_finite_value(m) for m in value)
    if hasattr(value, "get_fields_and_field_types"):
        return is_finite_message(value)
    # array.array of float32/float64 sequences
    if hasattr(value, "typecode") and value.typecode in ("f", "d"):
        return all(math.isfinite(x) for x in value)
    return True


_FLOAT_TYPES = ("float", "double")
_NON_FLOAT_TYPES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "octet",
        "string",
        "wstring",
        *(f"{u}int{n}" for u in ("", "u") for n in (8, 16, 32, 64)),
    ]
)


def _holds_no_float(kind: str) -> bool:
    """True for an integer / bool / string field or an array / sequence of them."""
    base = kind.removeprefix("sequence<").split(",")[0].rstrip(">").split("[")[0]
    return base.split("<")[0] in _NON_FLOAT_TYPES


_finite_plans: dict[type, tuple[Any, list[Any], list[Any]]] = {}


def _finite_plan(msg: Any) -> tuple[Any, list[Any], list[Any]]:
    """(getter of every float scalar field, nested ones included, as one ``attrgetter``; getters
    of the float arrays; getters of everything else that may hold a float: sequences of
    messages, unknown types). Integer, bool and string fields hold no float and are skipped."""
    import operator

    scalar_paths: list[str] = []
    arrays: list[Any] = []
    others: list[Any] = []

    def walk(obj: Any, prefix: str) -> None:
        for field, kind in obj.get_fields_and_field_types().items():
            path = f"{prefix}{field}"
            if kind in _FLOAT_TYPES:
                scalar_paths.append(path)
            elif kind.startswith(("float[", "double[", "sequence<float", "sequence<double")):
                arrays.append(operator.attrgetter(path))
            elif "/" in kind and "[" not in kind and "sequence<" not in kind:
                walk(getattr(obj, field), f"{path}.")  # a nested message: always present
            elif "/" in kind:
                others.append(operator.attrgetter(path))  # a sequence / array of messages
            elif not _holds_no_float(kind):
                others.append(operator.attrgetter(path))  # unknown: the generic check

    walk(msg, "")
    scalars = operator.attrgetter(*scalar_paths) if scalar_paths else None
    return scalars, arrays, others


def stamp_ns(msg: Any) -> int:
    """Stamp of any message with a header, of a Clock, or the stamp_s of a cbf state array."""
    if hasattr(msg, "header"):
        return time_to_ns(msg.header.stamp)
    if isinstance(msg, Clock):
        return clock_from_msg(msg)
    raise TypeError(f"{type(msg).__name__}: message has no header stamp")


def check_stamp_order(prev_ns: int | None, msg: Any, *, strict: bool = True) -> bool:
    """True when the stamp of `msg` follows prev_ns (strictly unless strict=False)."""
    return stamps.check_stamp_order(prev_ns, stamp_ns(msg), strict=strict)
