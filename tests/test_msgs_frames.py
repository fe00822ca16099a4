"""Frame math, stamps, topic and QoS contract of rov_msgs_py (pure numpy, no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from rov_msgs_py import enu_ned, frames, qos, stamps, topics
from scipy.spatial.transform import Rotation

RNG = np.random.default_rng(20240611)


def test_basis_changes_are_proper_involutions() -> None:
    for m in (enu_ned.A_NED_ENU, enu_ned.B_FSD_FLU):
        assert np.array_equal(m @ m, np.eye(3))
        assert np.linalg.det(m) == pytest.approx(1.0, abs=0.0)


def test_vector_round_trips_bit_exact() -> None:
    v = RNG.normal(size=(50, 3)) * 10.0 ** RNG.integers(-8, 8, size=(50, 1))
    assert np.array_equal(enu_ned.enu_to_ned(enu_ned.ned_to_enu(v)), v)
    assert np.array_equal(enu_ned.flu_to_fsd(enu_ned.fsd_to_flu(v)), v)
    w = RNG.normal(size=(20, 6))
    assert np.array_equal(enu_ned.wrench_flu_to_fsd(enu_ned.wrench_fsd_to_flu(w)), w)
    # Same numbers as the matrix product (pure permutation / sign changes).
    assert np.array_equal(enu_ned.ned_to_enu(v), v @ enu_ned.A_NED_ENU.T)
    assert np.array_equal(enu_ned.fsd_to_flu(v), v @ enu_ned.B_FSD_FLU.T)


def test_closed_form_axes() -> None:
    # North is ENU y, East is ENU x, Down is -z; starboard is -y in FLU, down is -z.
    assert np.array_equal(enu_ned.ned_to_enu(np.array([1.0, 2.0, 3.0])), [2.0, 1.0, -3.0])
    assert np.array_equal(enu_ned.fsd_to_flu(np.array([1.0, 2.0, 3.0])), [1.0, -2.0, -3.0])
    # Heading North in NED (psi = 0) is yaw +pi/2 in ENU; heading East (psi = pi/2) is yaw 0.
    assert enu_ned.yaw_ned_to_enu(0.0) == pytest.approx(np.pi / 2, abs=1e-15)
    assert enu_ned.yaw_ned_to_enu(np.pi / 2) == pytest.approx(0.0, abs=1e-15)
    assert enu_ned.yaw_ned_to_enu(np.pi) == pytest.approx(-np.pi / 2, abs=1e-15)


def test_covariance_transform_matches_matrix_form() -> None:
    a = RNG.normal(size=(6, 6))
    c = a @ a.T
    t_enu = np.kron(np.eye(2), enu_ned.A_NED_ENU)
    t_flu = np.kron(np.eye(2), enu_ned.B_FSD_FLU)
    assert np.array_equal(enu_ned.covariance_ned_to_enu(c), t_enu @ c @ t_enu.T)
    assert np.array_equal(enu_ned.covariance_fsd_to_flu(c), t_flu @ c @ t_flu.T)
    assert np.array_equal(enu_ned.covariance_enu_to_ned(enu_ned.covariance_ned_to_enu(c)), c)
    c3 = c[:3, :3]
    assert np.array_equal(enu_ned.covariance_flu_to_fsd(enu_ned.covariance_fsd_to_flu(c3)), c3)


def _fossen_r(phi: float, theta: float, psi: float) -> np.ndarray:
    # Fossen (2021) eq. (2.18), written out.
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def test_euler_quaternion_fossen_convention_and_round_trip() -> None:
    ang = np.column_stack(
        [
            RNG.uniform(-np.pi, np.pi, 200),
            RNG.uniform(-1.4, 1.4, 200),
            RNG.uniform(-np.pi, np.pi, 200),
        ]
    )
    q = enu_ned.euler_to_quaternion(ang[:, 0], ang[:, 1], ang[:, 2])
    assert np.all(q[:, 3] >= 0.0)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    for k in range(0, 200, 20):
        r = enu_ned.rotation_matrix_body_to_world(q[k])
        assert np.allclose(r, _fossen_r(*ang[k]), atol=1e-15)
    back = enu_ned.quaternion_to_euler(q)
    assert np.max(np.abs(back - ang)) < 5e-15


def test_attitude_ned_to_enu_round_trip_and_vector_consistency() -> None:
    for _ in range(20):
        q = enu_ned.euler_to_quaternion(*RNG.uniform(-1.0, 1.0, 3))
        q_enu = enu_ned.quaternion_ned_to_enu(q)
        assert np.allclose(enu_ned.quaternion_enu_to_ned(q_enu), q, atol=1e-15)
        v_fsd = RNG.normal(size=3)
        v_ned = Rotation.from_quat(q).apply(v_fsd)
        v_enu = Rotation.from_quat(q_enu).apply(enu_ned.fsd_to_flu(v_fsd))
        assert np.allclose(v_enu, enu_ned.ned_to_enu(v_ned), atol=1e-14)


def test_eta_pose_round_trip() -> None:
    eta = np.array([-0.2, 1.5, 20.0, 0.05, -0.03, 0.7])
    p, q = enu_ned.eta_ned_to_pose_enu(eta)
    assert np.array_equal(p, [1.5, -0.2, -20.0])
    assert np.allclose(enu_ned.pose_enu_to_eta_ned(p, q), eta, atol=1e-15, rtol=0)


def test_sample_time_is_the_exactly_rounded_fraction() -> None:
    """t_k = round(k * 1e9 / rate) of the exact rational value, ties to even, as
    ``round(Fraction(k) * 10**9 / Fraction(rate))`` gives it: the integer form the nodes use
    must agree with it for every rate and sample."""
    from fractions import Fraction

    rates = [15.0, 60.0, 100.0, 7.0, 1 / 3, 0.1, 49.99, 1e-3, 2e9, 4e9 / 3, 3e9]
    rates += [float(r) for r in RNG.uniform(0.01, 1000.0, size=40)]
    for rate in rates:
        ks = [0, 1, 2, 3, 14, 15, 3749, 3750, 10**6, 2**40]
        ks += [int(k) for k in RNG.integers(0, 2**45, size=50)]
        for k in ks:
            exact = round(Fraction(k) * 10**9 / Fraction(rate))
            assert stamps.sample_time_ns(k, rate) == exact, (k, rate)
    # A numpy scalar or 0-d array rate works as before.
    assert stamps.sample_time_ns(1, np.float64(15.0)) == stamps.sample_time_ns(1, np.array(15.0))
    # Ties: rate 2e9 puts every odd k exactly half-way (k / 2 ns): to even.
    assert [stamps.sample_time_ns(k, 2e9) for k in range(6)] == [0, 0, 1, 2, 2, 2]
    for bad in (0.0, -15.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="rate_hz"):
            stamps.sample_time_ns(1, bad)


def test_stamps_exact() -> None:
    assert stamps.seconds_to_ns(0.1) == 100_000_000
    assert stamps.seconds_to_ns(250.0) == 250_000_000_000
    assert stamps.ns_to_sec_nanosec(-1) == (-1, 999_999_999)
    assert stamps.sec_nanosec_to_ns(*stamps.ns_to_sec_nanosec(-1)) == -1
    # Sample k of a 15 Hz clock: computed from k, identical in every node.
    assert stamps.sample_time_ns(1, 15.0) == 66_666_667
    assert stamps.sample_time_ns(15, 15.0) == 1_000_000_000
    assert stamps.sample_time_ns(3750, 15.0) == 250_000_000_000
    ns = RNG.integers(0, 10**15, size=1000)
    for t in ns:
        t = int(t)
        assert stamps.seconds_to_ns(stamps.ns_to_seconds(t)) == t
        assert stamps.sec_nanosec_to_ns(*stamps.ns_to_sec_nanosec(t)) == t
    assert stamps.is_monotonic([1, 2, 3]) and not stamps.is_monotonic([1, 1, 2])
    assert stamps.is_monotonic([1, 1, 2], strict=False)
    assert stamps.check_stamp_order(None, 5) and not stamps.check_stamp_order(5, 5)
    with pytest.raises(ValueError, match="t_s"):
        stamps.seconds_to_ns(float("nan"))
    with pytest.raises(TypeError, match="t_ns"):
        stamps.ns_to_sec_nanosec(1.5)  # type: ignore[arg-type]


def test_topics_contract_and_namespace() -> None:
    # The 14 topics of the contract plus /sim/ground_truth/accel, /sim/status,
    # /sim/wrench_achieved, and for displays /sim/clearance and /sim/scene.
    assert len(topics.ALL_TOPICS) == 19
    assert topics.TOPIC_TYPES["/sim/clearance"] == "rov_interfaces/msg/Clearance"
    assert topics.TOPIC_TYPES["/sim/scene"] == "visualization_msgs/msg/MarkerArray"
    assert topics.TOPIC_TYPES["/sim/ground_truth/accel"] == "geometry_msgs/msg/AccelStamped"
    assert topics.TOPIC_TYPES["/sim/status"] == "std_msgs/msg/String"
    assert topics.TOPIC_TYPES["/rov/cbf/state"] == "rov_interfaces/msg/CbfState"
    assert set(topics.SIM_ONLY_TOPICS) == {
        "/sim/ground_truth",
        "/sim/ground_truth/accel",
        "/sim/status",
        "/sim/wrench_achieved",
        "/sim/clearance",
        "/sim/scene",
    } | {f"/sim/disturbance/{c}" for c in ("total", "waves", "tether", "current", "jet")}
    assert topics.namespaced("/rov/wrench", "rov1") == "/rov1/rov/wrench"
    assert topics.namespaced("/rov/wrench", "/a/b/") == "/a/b/rov/wrench"
    assert topics.namespaced("/clock", "rov1") == "/rov1/clock"
    assert topics.namespaced("/clock", "") == "/clock"
    assert topics.relative("/rov/wrench") == "rov/wrench"
    assert topics.relative("/sim/ground_truth") == "sim/ground_truth"
    assert topics.relative("/clock") == "/clock"
    assert topics.relative("/diagnostics") == "/diagnostics"
    assert topics.ros_namespace_args("") == []
    assert topics.ros_namespace_args("rov2") == ["-r", "__ns:=/rov2", "-r", "/clock:=/rov2/clock"]
    assert topics.strip_namespace("/rov1/rov/wrench", "rov1") == "/rov/wrench"
    assert topics.topic_type("/rov1/rov/imu", "rov1") == "sensor_msgs/msg/Imu"
    with pytest.raises(ValueError, match="namespace"):
        topics.namespaced("/rov/wrench", "1bad")
    with pytest.raises(KeyError, match="/rov/nope"):
        topics.topic_type("/rov/nope")
    assert frames.with_prefix(frames.BASE_LINK_FSD, "rov1") == "rov1/base_link_fsd"
    assert frames.REP103_TO_MARINE["map"] == "map_ned"


def test_qos_contract_and_rosbag2_yaml_round_trip() -> None:
    for t in topics.ALL_TOPICS:
        spec = qos.qos_for(t)
        assert spec.reliability == "reliable" and spec.durability == "volatile"
    assert qos.qos_for("/rov/odometry").depth == 10 and qos.qos_for("/rov/imu").depth == 10
    text = qos.offered_qos_profiles_yaml(qos.SENSOR)
    loaded = yaml.safe_load(text)
    assert loaded == [
        {
            "history": "keep_last",
            "depth": 10,
            "reliability": "reliable",
            "durability": "volatile",
            "deadline": {"sec": 0, "nsec": 0},
            "lifespan": {"sec": 0, "nsec": 0},
            "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 0, "nsec": 0},
            "avoid_ros_namespace_conventions": False,
        }
    ]
    spec = qos.QosSpec(depth=3, reliability="best_effort", deadline_ns=1_500_000_000)
    assert qos.parse_offered_qos_profiles(qos.offered_qos_profiles_yaml([spec, qos.SENSOR])) == [
        spec,
        qos.SENSOR,
    ]
    # Older (metadata version <= 8) integer codes parse to the same profile.
    old = dict(loaded[0], history=1, reliability=1, durability=2, liveliness=1)
    assert qos.QosSpec.from_rosbag2_dict(old) == qos.SENSOR
    with pytest.raises(ValueError, match=r"qos\.reliability"):
        qos.QosSpec(reliability="sometimes")
    with pytest.raises(ValueError, match=r"qos\.depth"):
        qos.QosSpec(depth=0)


def test_qos_rclpy_round_trip() -> None:
    spec = qos.QosSpec(depth=7, durability="transient_local", lifespan_ns=2_000_000_001)
    assert qos.from_rclpy(qos.to_rclpy(spec)) == spec


def test_playback_qos_fills_what_discovery_did_not_carry() -> None:
    """Bags store the publishers' offered QoS from discovery (history unknown, depth 0); a replay
    republishes with the recorded policies and the contract's history and depth."""
    recorded = qos.QosSpec(
        history="unknown", depth=0, durability="transient_local", deadline_ns=2**63 - 1
    )
    assert qos.playback_qos([recorded], topics.ROV_WRENCH) == qos.QosSpec(
        depth=10, durability="transient_local", deadline_ns=2**63 - 1
    )
    assert qos.playback_qos([], topics.SIM_GROUND_TRUTH) == qos.SIM_OUTPUT
    assert qos.playback_qos(
        [qos.QosSpec(reliability="unknown", history="unknown", depth=0)], "/x"
    ) == (qos.QosSpec())
    assert qos.playback_qos([qos.SENSOR.with_depth(3)], topics.ROV_ODOMETRY).depth == 3


def test_euler_round_trip_on_floats_equals_the_array_functions() -> None:
    """rov_bringup.closed_loop.as_published's conversion (what a node reads back) on floats."""
    for phi, theta, psi in RNG.uniform(-3.5, 3.5, (5000, 3)):
        want = enu_ned.quaternion_to_euler(enu_ned.euler_to_quaternion(phi, theta, psi))
        got = enu_ned.euler_round_trip(float(phi), float(theta), float(psi))
        assert np.array_equal(np.array(got), want)
    with pytest.raises(ValueError, match="finite"):
        enu_ned.euler_round_trip(math.nan, 0.0, 0.0)
