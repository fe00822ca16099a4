"""Control nodes driven in-process through their own subscription callbacks (no DDS traffic).

Each node is built in a private rclpy Context; the test calls the callbacks rclpy would call
(``/clock`` included, so the node clock is sim time) and captures what the node publishes. This
makes the fault sequences exact and fast: stale odometry that comes back (the filter must stay
alive and filter exactly as CbfSafetyFilter does), non-finite messages with bogus future stamps
(they must not move any stamp floor), a finite far-future stamp on a matched channel.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

RATE_HZ = 15.0
FAR_FUTURE_NS = 10_000 * 1_000_000_000  # 10 000 s: a bogus stamp far beyond any run


def t_ns(k: int) -> int:
    return round(k * 1e9 / RATE_HZ)


class _Capture:
    """Stands in for a node's publisher: keeps every message published. The nodes publish
    serialised bytes (rov_msgs_py.cdr_writers); they are read back as the publisher's type, so
    what is checked is what a subscriber would receive."""

    def __init__(self, publisher: Any) -> None:
        self.msg_type = publisher.msg_type
        self.msgs: list[Any] = []

    def publish(self, msg: Any) -> None:
        from rclpy.serialization import deserialize_message

        if isinstance(msg, bytes):
            msg = deserialize_message(msg, self.msg_type)
        assert isinstance(msg, self.msg_type), type(msg)
        self.msgs.append(msg)


@pytest.fixture
def context() -> Iterator[Any]:
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    # Domain in engineer I's range; nothing is published on it (publishers are captured).
    rclpy.init(context=ctx, domain_id=197)
    yield ctx
    rclpy.shutdown(context=ctx)


def _callbacks(node: Any) -> dict[str, Any]:
    return {s.topic_name: s.callback for s in node.subscriptions}


def _odom(k_ns: int, x1: float, u: float) -> Any:
    from rov_msgs_py import conversions

    eta = np.array([x1, 0.0, 20.0, 0.0, 0.0, 0.0])
    nu = np.array([u, 0.0, 0.0, 0.0, 0.0, 0.0])
    return conversions.odometry_to_msg(k_ns, eta, nu)


def _wrench(k_ns: int, fx: float) -> Any:
    from rov_msgs_py import conversions

    tau = np.zeros(6)
    tau[0] = fx
    return conversions.wrench_to_msg(k_ns, tau)


def _filter_node(context: Any, extra: list[Any] | None = None) -> tuple[Any, _Capture, _Capture]:
    from rclpy.parameter import Parameter
    from rov_control.cbf_safety_filter_node import CbfSafetyFilterNode

    overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True), *(extra or [])]
    node = CbfSafetyFilterNode(context=context, parameter_overrides=overrides)
    wrench, state = _Capture(node._wrench_pub), _Capture(node._state_pub)
    node._wrench_pub, node._state_pub = wrench, state
    return node, wrench, state


def _set_clock(cbs: dict[str, Any], k_ns: int) -> None:
    from rov_msgs_py import conversions

    cbs["/clock"](conversions.clock_to_msg(k_ns))


def test_filter_survives_stale_odometry_and_resumes_exact_filtering(context: Any) -> None:
    from rov_control.cbf_filter import CbfSafetyFilter
    from rov_control.controller_params import ControlParams
    from rov_msgs_py import cbf_state, conversions

    node, wrench, state = _filter_node(context)
    cbs = _callbacks(node)
    reference = CbfSafetyFilter(ControlParams.from_dict({}).cbf, 1.0 / RATE_HZ)
    rng = np.random.default_rng(11)
    expected: dict[int, float] = {}

    def sample(k: int) -> None:
        x1, u, u_nom = -0.12 + 0.02 * rng.standard_normal(), 0.01 * rng.standard_normal(), 40.0
        u_nom += 30.0 * rng.standard_normal()
        _set_clock(cbs, t_ns(k))
        cbs["/rov/odometry"](_odom(t_ns(k), x1, u))
        cbs["/rov/wrench_nominal"](_wrench(t_ns(k), u_nom))
        expected[t_ns(k)] = reference.step(t_ns(k) * 1e-9, x1, u, u_nom, 0.0)[0]
        node._check_staleness()

    for k in range(10):
        sample(k)
    assert not node.stale
    # Odometry stops; sim time goes on for 1.5 s (odometry_timeout_s = 0.5 s).
    for k in range(10, 33):
        _set_clock(cbs, t_ns(k))
        node._check_staleness()
    assert node.stale
    n_stale = len(wrench.msgs) - 10
    assert n_stale >= 10
    # Odometry comes back: the node used to die here ("Logger severity cannot be changed").
    for k in range(33, 48):
        sample(k)
    assert not node.stale
    got = {
        conversions.wrench_from_msg(m)[0]: conversions.wrench_from_msg(m)[1] for m in wrench.msgs
    }
    for stamp, u_safe in expected.items():
        assert got[stamp][0] == pytest.approx(u_safe, abs=1e-12), stamp
        np.testing.assert_array_equal(got[stamp][1:], 0.0)
    # The safe command: the retreat along body -x (control.fallback: 200 N for 3 s; the
    # staleness here lasts 1 s), nothing on the other axes.
    safe = [conversions.wrench_from_msg(m) for m in wrench.msgs[10 : 10 + n_stale]]
    assert all(s not in expected for s, _ in safe)
    assert all(tau[0] == -200.0 and np.all(tau[1:] == 0.0) for _, tau in safe)
    flags = [cbf_state.from_msg(m) for m in state.msgs]
    assert [f["input_stale"] for f in flags] == [0.0] * 10 + [1.0] * n_stale + [0.0] * 15
    assert [f["fallback_active"] for f in flags] == [0.0] * 10 + [1.0] * n_stale + [0.0] * 15
    node.destroy_node()


def test_filter_rejects_non_finite_before_the_synchroniser(context: Any) -> None:
    from rclpy.parameter import Parameter
    from rov_msgs_py import cbf_state, conversions

    node, wrench, state = _filter_node(
        context, [Parameter("control.cbf.use_disturbance_estimate", Parameter.Type.BOOL, True)]
    )
    cbs = _callbacks(node)
    for k in range(20):
        _set_clock(cbs, t_ns(k))
        for bad in (math.nan, math.inf, -math.inf):
            for stamp in (t_ns(k + 3), FAR_FUTURE_NS, t_ns(k)):
                cbs["/rov/wrench_nominal"](_wrench(stamp, bad))
                cbs["/rov/disturbance_estimate"](_wrench(stamp, bad))
                cbs["/rov/odometry"](_odom(stamp, bad, 0.0))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.1, 0.0))
        cbs["/rov/disturbance_estimate"](_wrench(t_ns(k), 5.0))
        cbs["/rov/wrench_nominal"](_wrench(t_ns(k), 20.0))
    # Every genuine sample answered at once (nothing waited for a timeout), nothing else.
    stamps = [conversions.wrench_from_msg(m)[0] for m in wrench.msgs]
    assert stamps == [t_ns(k) for k in range(20)]
    assert all(np.all(np.isfinite(conversions.wrench_from_msg(m)[1])) for m in wrench.msgs)
    flags = [cbf_state.from_msg(m) for m in state.msgs]
    assert all(f["input_stale"] == 0.0 and f["input_fault"] == 0.0 for f in flags)
    assert all(f["u_nom"] == 20.0 for f in flags)
    assert node.sync.pending_count == 0
    node.destroy_node()


def test_filter_non_finite_nominal_times_out_flagged_as_fault(context: Any) -> None:
    from rclpy.parameter import Parameter
    from rov_msgs_py import cbf_state

    node, _wrench_out, state = _filter_node(
        context, [Parameter("nominal_deadline_s", Parameter.Type.DOUBLE, 1e-6)]
    )
    cbs = _callbacks(node)
    cbs["/rov/wrench_nominal"](_wrench(t_ns(0), math.nan))
    cbs["/rov/odometry"](_odom(t_ns(0), -0.1, 0.0))
    node._poll()
    cbs["/rov/odometry"](_odom(t_ns(1), -0.1, 0.0))
    node._poll()
    flags = [cbf_state.from_msg(m) for m in state.msgs]
    assert [(f["input_stale"], f["input_fault"]) for f in flags] == [(1.0, 1.0), (1.0, 0.0)]
    assert [f["u_nom"] for f in flags] == [0.0, 0.0]
    node.destroy_node()


def test_reference_rejects_non_finite_odometry_with_future_stamp(context: Any) -> None:
    from rclpy.parameter import Parameter
    from rov_control.reference import ReferenceParams, reference_at
    from rov_control.reference_source_node import ReferenceSourceNode
    from rov_msgs_py import conversions

    # On sim time, like in lockstep: the stamps are checked against the node's clock.
    sim_time = [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    node = ReferenceSourceNode(context=context, parameter_overrides=sim_time)
    out = _Capture(node._pub)
    node._pub = out
    cbs = _callbacks(node)
    for k in range(10):
        _set_clock(cbs, t_ns(k))
        cbs["/rov/odometry"](_odom(t_ns(k + 5), math.nan, 0.0))
        cbs["/rov/odometry"](_odom(FAR_FUTURE_NS, 0.0, math.inf))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.1, 0.0))
    refs = [conversions.reference_from_msg(m) for m in out.msgs]
    assert [r.t_ns for r in refs] == [t_ns(k) for k in range(10)]
    params = ReferenceParams.from_dict({})
    for r in refs:
        eta, _, _ = reference_at(params, r.t_ns * 1e-9)
        np.testing.assert_array_equal(r.eta_ref, eta)
    node.destroy_node()


def test_controller_not_blocked_by_future_reference(context: Any) -> None:
    from rclpy.parameter import Parameter
    from rov_control.nominal_controller_node import NominalControllerNode
    from rov_control.reference import ReferenceParams, reference_at
    from rov_msgs_py import conversions

    sim_time = [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    node = NominalControllerNode(context=context, parameter_overrides=sim_time)
    out = _Capture(node._pub)
    node._pub = out
    cbs = _callbacks(node)
    params = ReferenceParams.from_dict({})

    def ref_msg(stamp: int, t_s: float) -> Any:
        return conversions.reference_to_msg(stamp, *reference_at(params, t_s))

    # A finite reference with a bogus far-future stamp first: it must wait, not block.
    cbs["/rov/reference"](ref_msg(FAR_FUTURE_NS, 0.0))
    assert node.sync.rejected == {"future_stamp": 1}  # against the clock: refused at once
    for k in range(10):
        _set_clock(cbs, t_ns(k))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.1, 0.0))
        cbs["/rov/disturbance_estimate"](_wrench(t_ns(k), 0.0))
        cbs["/rov/reference"](ref_msg(t_ns(k), t_ns(k) * 1e-9))
    assert [conversions.wrench_from_msg(m)[0] for m in out.msgs] == [t_ns(k) for k in range(10)]
    node.destroy_node()


@pytest.mark.parametrize("sim_time", [True, False])
def test_chain_timeouts_long_on_sim_time_and_below_the_simulator_deadline(
    context: Any, sim_time: bool
) -> None:
    from rclpy.parameter import Parameter
    from rov_control.cbf_safety_filter_node import CbfSafetyFilterNode
    from rov_control.disturbance_observer_node import DisturbanceObserverNode
    from rov_control.nominal_controller_node import NominalControllerNode
    from rov_msgs_py import node_parameters as node_params

    overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, sim_time)]
    timeouts = []
    for cls in (DisturbanceObserverNode, NominalControllerNode, CbfSafetyFilterNode):
        node = cls(context=context, parameter_overrides=overrides)
        timeouts.append(node.sync.timeout_ns * 1e-9)
        node.destroy_node()
    assert timeouts == [5.0] * 3 if sim_time else [0.5] * 3
    # Lockstep: the simulator's deadline exceeds the four synchronising stages added up.
    assert node_params.LOCKSTEP_WRENCH_TIMEOUT_S > 4 * node_params.LOCKSTEP_SYNC_TIMEOUT_S


def test_wiring_counts_follow_the_control_configuration() -> None:
    """One wiring description: launcher wait, simulator start-up and this test agree, including
    the configurations that drop a subscription (no feed-forward, literal observer input)."""
    from rov_control.controller_params import ControlParams, wiring_options
    from rov_msgs_py import wiring
    from rov_sim.simulator_node import parse_startup_topic

    def table(control: dict) -> dict[str, tuple[int, int]]:
        entries = wiring.startup_entries(wiring_options(ControlParams.from_dict(control)))
        return {t: (p, s) for t, p, s in map(parse_startup_topic, entries)}

    full = table({})
    assert full["/rov/odometry"] == (1, 5)  # 4 control nodes + recorder
    assert full["/rov/wrench"] == (1, 3)  # simulator, observer (input applied), recorder
    assert full["/rov/disturbance_estimate"] == (1, 2)  # controller (feed-forward), recorder
    assert full["/sim/ground_truth"] == (1, 2) and full["/sim/status"] == (1, 1)
    literal = table({"observer": {"input": "nominal"}})
    assert literal["/rov/wrench"] == (1, 2) and literal["/rov/wrench_nominal"] == (1, 3)
    no_ff = table({"nominal": {"disturbance_feedforward": False}})
    assert no_ff["/rov/disturbance_estimate"] == (1, 1)  # only the recorder listens
    open_loop = table({"mode": "observer_open_loop"})
    assert open_loop["/rov/disturbance_estimate"] == (1, 1)
    aware = table({"cbf": {"use_disturbance_estimate": True}})
    assert aware["/rov/disturbance_estimate"] == (1, 3)  # controller, filter, recorder
    before_sim = wiring.endpoint_counts(wiring.WiringOptions(), without=("simulator",))
    assert before_sim["/rov/wrench"] == (1, 2) and "/sim/status" in before_sim
    assert parse_startup_topic("/x") == ("/x", 1, 1)
    with pytest.raises(ValueError, match="topic:P:S"):
        parse_startup_topic("/x:1")


def test_filter_late_nominal_is_held_then_zero_and_flagged(context: Any) -> None:
    from rclpy.parameter import Parameter
    from rov_msgs_py import cbf_state

    node, wrench, state = _filter_node(
        context, [Parameter("nominal_deadline_s", Parameter.Type.DOUBLE, 1e-6)]
    )
    cbs = _callbacks(node)
    _set_clock(cbs, t_ns(0))
    cbs["/rov/wrench_nominal"](_wrench(t_ns(0), 20.0))
    cbs["/rov/odometry"](_odom(t_ns(0), -0.1, 0.0))
    for k in (1, 2, 6):  # the nominal controller has stopped
        _set_clock(cbs, t_ns(k))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.1, 0.0))
        node._poll()
    flags = [cbf_state.from_msg(m) for m in state.msgs]
    # Held while at most nominal_hold_s = 0.2 s old (t1, t2), then zero (t6 is 0.4 s later).
    assert [f["u_nom"] for f in flags] == [20.0, 20.0, 20.0, 0.0]
    assert [f["nominal_late"] for f in flags] == [0.0, 1.0, 1.0, 1.0]
    assert [f["input_stale"] for f in flags] == [0.0, 1.0, 1.0, 1.0]
    assert all(f["odometry_stale"] == 0.0 and f["input_rejected"] == 0.0 for f in flags)
    assert len(wrench.msgs) == 4
    node.destroy_node()


def test_filter_rejects_a_future_stamped_odometry_and_flags_it(context: Any) -> None:
    from rov_msgs_py import cbf_state, conversions

    node, wrench, state = _filter_node(context)
    cbs = _callbacks(node)
    for k in range(6):
        _set_clock(cbs, t_ns(k))
        if k == 2:  # 1e6 s ahead with a false x = -0.5 m
            cbs["/rov/odometry"](_odom(t_ns(k) + 10**15, -0.5, 0.0))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.1, 0.0))
        cbs["/rov/wrench_nominal"](_wrench(t_ns(k), 20.0))
    assert [conversions.wrench_from_msg(m)[0] for m in wrench.msgs] == [t_ns(k) for k in range(6)]
    assert node.sync.rejected == {"future_stamp": 1}
    flags = [cbf_state.from_msg(m) for m in state.msgs]
    assert [f["input_rejected"] for f in flags] == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    assert all(f["B1f"] == pytest.approx(-0.1 + 0.08) for f in flags)  # x1 = -0.1 throughout
    node.destroy_node()


def test_filter_flags_a_zero_norm_quaternion(context: Any) -> None:
    """An odometry message whose orientation is the zero quaternion (no attitude) is rejected
    as invalid before the synchroniser and flagged input_rejected on /rov/cbf/state (issue 18)."""
    from rov_msgs_py import cbf_state, conversions

    node, wrench, state = _filter_node(context)
    cbs = _callbacks(node)
    for k in range(4):
        _set_clock(cbs, t_ns(k))
        msg = _odom(t_ns(k), -0.1, 0.0)
        if k == 2:
            q = msg.pose.pose.orientation
            q.x = q.y = q.z = q.w = 0.0
        cbs["/rov/odometry"](msg)
        cbs["/rov/wrench_nominal"](_wrench(t_ns(k), 20.0))
    stamps = [conversions.wrench_from_msg(m)[0] for m in wrench.msgs]
    assert t_ns(2) not in stamps and t_ns(3) in stamps
    flags = {
        round(f["stamp_s"] * RATE_HZ): f["input_rejected"]
        for f in map(cbf_state.from_msg, state.msgs)
    }
    assert flags[3] == 1.0 and flags[1] == 0.0
    assert node.health.rejected["odometry invalid"] == 1  # /diagnostics: rejected odometry invalid
    node.destroy_node()


def test_stamp_rejections_say_the_age_and_the_limit() -> None:
    from rov_msgs_py.node_io import stamp_rejection_detail
    from rov_msgs_py.sample_sync import StampSynchronizer

    sync = StampSynchronizer("odometry", future_tolerance_ns=66_666_667, max_age_ns=10**9)
    old = stamp_rejection_detail(sync, "too_old", 10**9, 6 * 10**9)
    assert old == ": 5.000 s behind the clock, limit stamp_window_s = 1 s"
    ahead = stamp_rejection_detail(sync, "future_stamp", 7 * 10**9, 6 * 10**9)
    assert ahead == ": 1.000 s ahead of the clock, limit future_stamp_tolerance_s = 0.0666667 s"
    assert stamp_rejection_detail(sync, "duplicate", 1, 2) == ""


@pytest.mark.parametrize(
    ("name", "value"),
    [("nominal_deadline_s", 0.1), ("nominal_deadline_s", -1.0), ("stamp_window_s", 0.0)],
)
def test_filter_refuses_bad_deadline_parameters(context: Any, name: str, value: float) -> None:
    from rclpy.parameter import Parameter
    from rov_control.cbf_safety_filter_node import CbfSafetyFilterNode
    from rov_msgs_py.node_parameters import ConfigError

    realtime = [Parameter(name, Parameter.Type.DOUBLE, value)]
    with pytest.raises(ConfigError, match=name):
        CbfSafetyFilterNode(context=context, parameter_overrides=realtime)


def test_reference_starts_at_the_first_odometry_stamp_on_the_wall_clock(context: Any) -> None:
    import time

    from rov_control.reference import ReferenceParams, reference_at
    from rov_control.reference_source_node import ReferenceSourceNode
    from rov_msgs_py import conversions

    # Realtime (no sim time): a driver stamps with the system clock, ~1.8e9 s. The reference
    # must start at the start reference, not 1.8e9 s into the climb (5 m, a 15 m step).
    node = ReferenceSourceNode(context=context)
    out = _Capture(node._pub)
    node._pub = out
    cbs = _callbacks(node)
    t0 = time.time_ns()
    assert t0 > 1_700_000_000 * 1_000_000_000
    cbs["/rov/odometry"](_odom(t0 + 5, math.nan, 0.0))  # rejected: must not set the origin
    for k in range(10):
        cbs["/rov/odometry"](_odom(t0 + t_ns(k), -0.1, 0.0))
    refs = [conversions.reference_from_msg(m) for m in out.msgs]
    assert [r.t_ns for r in refs] == [t0 + t_ns(k) for k in range(10)]
    assert node.reference_clock.origin_ns == t0
    params = ReferenceParams.from_dict({})
    assert refs[0].eta_ref.tolist() == [-0.1, 0.0, 20.0, 0.0, 0.0, 0.0]
    assert refs[0].eta_ref_dot[2] == -0.06
    for k, r in enumerate(refs):
        np.testing.assert_array_equal(r.eta_ref, reference_at(params, t_ns(k) * 1e-9)[0])
    assert refs[-1].eta_ref[2] == pytest.approx(20.0 - 0.06 * 9 / RATE_HZ, abs=1e-12)
    node.destroy_node()


def test_observer_takes_the_latest_imu_at_or_before_each_odometry_sample(context: Any) -> None:
    from rclpy.parameter import Parameter
    from rov_control.disturbance_observer_node import DisturbanceObserverNode
    from rov_msgs_py import conversions

    # A real driver's streams: IMU at 100 Hz on its own grid (offset 3 ms), odometry at 15 Hz;
    # every sample is answered the moment its odometry arrives (the IMU 3-13 ms older is there).
    sim_time = [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    node = DisturbanceObserverNode(context=context, parameter_overrides=sim_time)
    assert node.sync.approximate == {"imu": 50_000_000}
    out = _Capture(node._pub)
    node._pub = out
    cbs = _callbacks(node)
    imu_ns = [3_000_000 + j * 10_000_000 for j in range(100)]
    picked: list[int] = []
    i = 0
    for k in range(12):
        tk = t_ns(k) + 100_000_000
        _set_clock(cbs, tk)
        while imu_ns[i] <= tk + 5_000_000:  # an IMU stamped after t_k arrives before it, too
            imu = conversions.imu_to_msg(
                imu_ns[i], np.zeros(3), np.zeros(3), np.array([0.0, 0.0, -9.82])
            )
            cbs["/rov/imu"](imu)
            i += 1
        n_before = len(out.msgs)
        cbs["/rov/odometry"](_odom(tk, -0.1, 0.0))
        assert len(out.msgs) == n_before + 1  # released at once, no wait for an exact stamp
        picked.append(max(s for s in imu_ns[:i] if s <= tk))
        cbs["/rov/wrench"](_wrench(tk, 0.0))
    stamps = [conversions.wrench_from_msg(m)[0] for m in out.msgs]
    assert stamps == [t_ns(k) + 100_000_000 for k in range(12)]
    assert node.sync.timed_out_count == 0 and node.sync.rejected_count == 0
    # The choice, exactly: the latest IMU at or before t_k (t_k = 100 ms + k / 15 s).
    assert [tk - p for tk, p in zip(stamps, picked, strict=True)][:4] == [
        7_000_000,
        3_666_667,
        333_333,
        7_000_000,
    ]
    node.destroy_node()


def test_observer_imu_stops_samples_released_after_the_timeout(context: Any) -> None:
    import time

    from rclpy.parameter import Parameter
    from rov_control.disturbance_observer_node import DisturbanceObserverNode
    from rov_msgs_py import conversions

    overrides = [
        Parameter("use_sim_time", Parameter.Type.BOOL, True),
        Parameter("sync_timeout_s", Parameter.Type.DOUBLE, 0.05),
    ]
    node = DisturbanceObserverNode(context=context, parameter_overrides=overrides)
    out = _Capture(node._pub)
    node._pub = out
    cbs = _callbacks(node)
    g = np.array([0.0, 0.0, -9.82])
    for k in range(3):  # both streams, one IMU per sample
        _set_clock(cbs, t_ns(k))
        cbs["/rov/imu"](conversions.imu_to_msg(t_ns(k), np.zeros(3), np.zeros(3), g))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.1, 0.0))
        cbs["/rov/wrench"](_wrench(t_ns(k), 0.0))
    assert len(out.msgs) == 3
    # The IMU stops: sample 3 waits for the timeout (steady clock), then goes out, finite.
    _set_clock(cbs, t_ns(3))
    cbs["/rov/odometry"](_odom(t_ns(3), -0.1, 0.0))
    assert len(out.msgs) == 3
    time.sleep(0.06)
    node._poll()
    assert [conversions.wrench_from_msg(m)[0] for m in out.msgs] == [t_ns(k) for k in range(4)]
    assert node.sync.timed_out_count == 1
    assert all(np.isfinite(conversions.wrench_from_msg(m)[1]).all() for m in out.msgs)
    node.destroy_node()


def _filtered_samples(node: Any, cbs: dict[str, Any], n: int) -> None:
    """n ordinary samples (odometry in the band, a nominal of 100 N), the staleness checked."""
    for k in range(n):
        _set_clock(cbs, t_ns(k))
        cbs["/rov/odometry"](_odom(t_ns(k), -0.12, 0.0))
        cbs["/rov/wrench_nominal"](_wrench(t_ns(k), 100.0))
        node._check_staleness()


def test_rejected_odometry_brings_the_safe_command_sooner(context: Any) -> None:
    """After a rejected odometry sample (stamped far ahead: a sensor clock that jumped) the
    previous command must not act for the whole odometry_timeout_s (0.5 s): the safe command
    (the retreat) comes once no odometry was accepted for rejected_odometry_timeout_s (0.1 s)."""
    from rov_msgs_py import conversions

    node, wrench, _ = _filter_node(context)
    cbs = _callbacks(node)
    _filtered_samples(node, cbs, 10)
    n_filtered = len(wrench.msgs)
    assert n_filtered == 10 and not node.stale
    # From sample 10 the odometry is stamped 5 s ahead (rejected); sim time goes on.
    retreat_at = None
    for k in range(10, 20):
        _set_clock(cbs, t_ns(k))
        cbs["/rov/odometry"](_odom(t_ns(k) + 5_000_000_000, -0.12, 0.0))
        node._check_staleness()
        if node.stale and retreat_at is None:
            retreat_at = k
    assert retreat_at is not None
    # Last accepted at sample 9: stale as soon as more than 0.1 s passed (sample 11), long
    # before the 0.5 s timeout (sample 17).
    assert (retreat_at - 9) / RATE_HZ > 0.1
    assert (retreat_at - 10) / RATE_HZ <= 0.1
    safe = [conversions.wrench_from_msg(m)[1] for m in wrench.msgs[n_filtered:]]
    assert safe and all(tau[0] == -200.0 for tau in safe)


def test_without_rejections_the_timeout_is_odometry_timeout_s(context: Any) -> None:
    node, _, _ = _filter_node(context)
    cbs = _callbacks(node)
    _filtered_samples(node, cbs, 10)
    stale_at = None
    for k in range(10, 20):  # odometry simply stops
        _set_clock(cbs, t_ns(k))
        node._check_staleness()
        if node.stale and stale_at is None:
            stale_at = k
    assert stale_at is not None and (stale_at - 9) / RATE_HZ > 0.5
