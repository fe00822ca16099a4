"""Publishers and subscriptions of the graph's nodes: contract QoS, no default event handlers,
and the validated, synchroniser-fed subscription of the control nodes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from . import qos, topics


def lean_publisher(node: Any, msg_type: Any, topic: str, qos_profile: Any) -> Any:
    """A publisher without rclpy's default QoS event handlers (incompatible QoS / type); the
    graph's QoS comes from one table (rov_msgs_py.qos), and each handler is one more waitable
    the executor walks through in Python on every wake-up. ``topic`` is the contract name; the
    endpoint is created relative to the node's namespace (rov_msgs_py.topics.relative)."""
    from rclpy.event_handler import PublisherEventCallbacks

    return node.create_publisher(
        msg_type,
        topics.relative(topic),
        qos_profile,
        event_callbacks=PublisherEventCallbacks(use_default_callbacks=False),
    )


def lean_subscription(
    node: Any, msg_type: Any, topic: str, callback: Callable[..., None], qos_profile: Any
) -> Any:
    """A subscription without the default QoS event handlers (see :func:`lean_publisher`).

    An Odometry, WrenchStamped, Imu or MultiDOFJointTrajectory subscription takes the
    serialised message (``raw=True``) and hands ``callback`` its CDR view
    (``rov_msgs_py.cdr_views``: ``conversions.stamp_ns``, ``is_finite_message`` and the
    ``*_from_msg`` readers accept it like the message), decoded without building rclpy's
    message objects; a message the view does not
    decode (another encoding, a malformed buffer) is deserialised by rclpy and passed on as the
    message, so it meets the same checks as before; bytes rclpy cannot deserialise either are
    dropped with a throttled warning, as a typed subscription drops them. A callback taking
    ``(msg, info)`` still gets the message info.
    """
    from rclpy.event_handler import SubscriptionEventCallbacks

    from .cdr_views import DECODERS

    decode = DECODERS.get(_type_name(msg_type))
    deliver = callback
    if decode is not None:
        from rclpy.serialization import deserialize_message

        def view(data: Any) -> Any:
            if not isinstance(data, bytes):  # a message object (a test calling the callback)
                return data
            decoded = decode(data)
            if decoded is not None:
                return decoded
            try:
                return deserialize_message(data, msg_type)
            except Exception as exc:  # rclpy raises its RMWError for bad CDR
                # What a typed subscription does with bytes the middleware cannot read: the
                # sample is dropped (with a log line here), the node goes on.
                node.get_logger().warning(
                    f"{topic}: undecodable message dropped ({type(exc).__name__}: {exc})",
                    throttle_duration_sec=1.0,
                )
                return None

        if _takes_info(callback):

            def deliver(data: Any, info: Any) -> None:
                msg = view(data)
                if msg is not None:
                    callback(msg, info)

        else:

            def deliver(data: Any) -> None:
                msg = view(data)
                if msg is not None:
                    callback(msg)

    return node.create_subscription(
        msg_type,
        topics.relative(topic),
        deliver,
        qos_profile,
        raw=decode is not None,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
    )


def contract_publisher(node: Any, msg_type: Any, topic: str) -> Any:
    """:func:`lean_publisher` with the topic's contract QoS (rov_msgs_py.qos)."""
    return lean_publisher(node, msg_type, topic, qos.to_rclpy(qos.qos_for(topic)))


def contract_subscription(
    node: Any, msg_type: Any, topic: str, callback: Callable[..., None]
) -> Any:
    """:func:`lean_subscription` with the topic's contract QoS (rov_msgs_py.qos)."""
    return lean_subscription(node, msg_type, topic, callback, qos.to_rclpy(qos.qos_for(topic)))


def _type_name(msg_type: Any) -> str:
    """rosidl's "pkg/msg/Name" of a message class (module ``pkg.msg._name``)."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def _takes_info(callback: Callable[..., None]) -> bool:
    """Whether rclpy would call ``callback`` with (msg, info): the test of rclpy's
    ``Subscription.callback`` (callable with one argument: the message only)."""
    import inspect

    try:
        inspect.signature(callback).bind(object())
        return False
    except TypeError:
        return True


def graph_topic(node: Any, topic: str) -> str:
    """The fully qualified name ``node`` resolves a contract topic to (its namespace and remaps
    applied): what graph queries (publisher / subscriber counts and infos) need."""
    return str(node.resolve_topic_name(topics.relative(topic)))


class ReceiverClock:
    """The two clocks a receiving node judges its inputs by (docs/nodes.md, time and staleness).

    - ``stamp_ns()``: the clock message stamps are compared with (future / too-old stamps): the
      node's ROS clock, i.e. sim time in lockstep (``use_sim_time``) and the system clock, which
      the sensor drivers stamp with, in realtime;
    - ``arrival_ns()``: the clock staleness is measured on, from the ARRIVAL of the last accepted
      input, never from its stamp: sim time in lockstep (it stands still while the simulator
      waits, so a slow hop is not staleness) and the steady clock in realtime.
    """

    def __init__(self, node: Any) -> None:
        self.node = node
        self.sim_time = bool(node.get_parameter("use_sim_time").value)

    def stamp_ns(self) -> int:
        return int(self.node.get_clock().now().nanoseconds)

    def arrival_ns(self) -> int:
        import time

        return self.stamp_ns() if self.sim_time else time.monotonic_ns()

    def arrival_clock(self) -> Any:
        """The rclpy clock to run staleness timers on (the node's clock or a steady one)."""
        from rclpy.clock import Clock, ClockType

        return self.node.get_clock() if self.sim_time else Clock(clock_type=ClockType.STEADY_TIME)


# A message whose content the contract refuses (conversions raised): sample_sync's other
# reasons are about stamps.
REJECT_INVALID = "invalid"


def stamp_rejection_detail(sync: Any, reason: str, t_ns: int, clock_ns: int | None) -> str:
    """``": 5.000 s behind the clock, limit stamp_window_s = 1 s"`` for a ``too_old`` stamp (the
    same for ``future_stamp`` with ``future_stamp_tolerance_s``), else ""."""
    from .sample_sync import REJECT_FUTURE, REJECT_TOO_OLD

    if clock_ns is None or t_ns < 0:
        return ""
    age_s = (clock_ns - t_ns) * 1e-9
    if reason == REJECT_TOO_OLD and sync.max_age_ns is not None:
        return (
            f": {age_s:.3f} s behind the clock, limit stamp_window_s = {sync.max_age_ns * 1e-9:g} s"
        )
    if reason == REJECT_FUTURE and sync.future_tolerance_ns is not None:
        limit = sync.future_tolerance_ns * 1e-9
        return f": {-age_s:.3f} s ahead of the clock, limit future_stamp_tolerance_s = {limit:g} s"
    return ""


def synced_subscription(
    node: Any,
    sync: Any,
    msg_type: Any,
    topic: str,
    channel: str,
    convert: Callable[[Any], Any],
    on_accepted: Callable[[str, int], None],
    on_non_finite: Callable[[str, int], None] | None = None,
    clock: Callable[[], int] | None = None,
    on_rejected: Callable[[str, int, str], None] | None = None,
) -> Any:
    """A contract-QoS subscription that feeds one channel of a stamp synchroniser
    (``rov_msgs_py.sample_sync.StampSynchronizer``).

    A non-finite message is rejected before the synchroniser sees its stamp (a NaN with a bogus
    far-future stamp must not move any stamp floor) and reported to ``on_non_finite`` (default:
    a throttled warning); an unconvertible message (reason ``invalid``: a zero-norm quaternion,
    an unknown frame) or a stamp the synchroniser refuses (duplicate, out of order, late,
    stamped too far ahead of / behind ``clock()``, the receiver's clock: the log line says by how
    much and the limit) is logged (throttled), reported to ``on_rejected(channel, t_ns, reason)``
    and dropped; an accepted one calls ``on_accepted(channel, t_ns)``.
    """
    import time

    from rov_msgs_py import conversions

    def callback(msg: Any) -> None:
        t_ns = -1
        try:
            t_ns = conversions.stamp_ns(msg)
            if not conversions.is_finite_message(msg):
                if on_non_finite is not None:
                    on_non_finite(channel, t_ns)
                else:
                    node.get_logger().warning(
                        f"{channel}: non-finite message rejected", throttle_duration_sec=1.0
                    )
                return
            value = convert(msg)
        except ValueError as exc:
            # A message whose content the contract refuses (a zero-norm quaternion, an unknown
            # frame): rejected and reported like a bad stamp, so the node flags it
            # (/rov/cbf/state input_rejected, /diagnostics), never only logged.
            node.get_logger().warning(
                f"{channel}: message stamped {t_ns} ns rejected ({REJECT_INVALID}: {exc})",
                throttle_duration_sec=1.0,
            )
            if on_rejected is not None:
                on_rejected(channel, t_ns, REJECT_INVALID)
            return
        clock_ns = None if clock is None else clock()
        result = sync.add(channel, t_ns, value, time.monotonic_ns(), clock_ns)
        if not result.accepted:
            detail = stamp_rejection_detail(sync, result.reason, t_ns, clock_ns)
            node.get_logger().warning(
                f"{channel}: stamp {t_ns} ns rejected ({result.reason}{detail})",
                throttle_duration_sec=1.0,
            )
            if on_rejected is not None:
                on_rejected(channel, t_ns, result.reason)
            return
        on_accepted(channel, t_ns)

    return contract_subscription(node, msg_type, topic, callback)


def synced_subscriber(
    node: Any,
    sync: Any,
    on_accepted: Callable[[str, int], None],
    on_non_finite: Callable[[str, int], None] | None = None,
    clock: Callable[[], int] | None = None,
    on_rejected: Callable[[str, int, str], None] | None = None,
) -> Callable[[Any, str, str, Callable[[Any], Any]], Any]:
    """``subscribe(msg_type, topic, channel, convert)``: a :func:`synced_subscription` of one
    synchroniser with these handlers, which every input of a node shares."""

    def subscribe(msg_type: Any, topic: str, channel: str, convert: Callable[[Any], Any]) -> Any:
        return synced_subscription(
            node, sync, msg_type, topic, channel, convert, on_accepted,
            on_non_finite=on_non_finite, clock=clock, on_rejected=on_rejected,
        )  # fmt: skip

    return subscribe
