"""Take every ready message of a node's subscriptions from one reused rcl wait set.

Why: a node whose callbacks need the message info (the recorder: each message's publish time
goes into the bag) cannot run on rclpy 7.1's EventsExecutor, which fails on such callbacks
(docs/executors.md, finding 3), and the SingleThreadedExecutor builds a new wait set in Python
from every entity of the node (subscriptions, parameter services, timers, guard conditions) on
every wake-up: that was most of the recorder's CPU, about 3 ms per sample for its 16 messages.
The pump keeps ONE ``rclpy`` wait set holding only the subscriptions, waits on it, and takes
every message that is ready (``take_message`` until the queue is empty) before waiting again, so
a burst of messages costs one wait. Callbacks are called as the executor calls them: ``(msg)`` or
``(msg, info)`` by the subscription's callback type, raw (bytes) or deserialised as created.

Timers, services and guard conditions stay with the node's executor: the caller runs
``executor.spin_once(timeout_sec=0)`` between pumps (``rov_msgs_py.recorder_node.main``). Both
may take from the same subscription; each message is taken once, in order, either way.

rclpy's own primitives only (``_rclpy.WaitSet``, ``Subscription.handle.take_message``, the calls
``Executor._wait_for_ready_callbacks`` and ``_take_subscription`` make); no ROS imports at module
level, so the module imports without a ROS environment.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SubscriptionPump"]


class SubscriptionPump:
    """The subscriptions of ``node`` (as they are at construction) on one reused wait set."""

    def __init__(self, node: Any) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.subscription import Subscription

        self._subs = list(node.subscriptions)
        self._with_info = [
            s._callback_type == Subscription.CallbackType.WithMessageInfo for s in self._subs
        ]
        self._context = node.context
        self._wait_set = _rclpy.WaitSet(len(self._subs), 0, 0, 0, 0, 0, self._context.handle)
        self.taken = 0  # messages delivered by the pump, for the node's diagnostics and tests

    def pump(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for a message, then deliver every ready one; returns how many.

        A callback's exception propagates, as it does from ``spin_once``.
        """
        ws = self._wait_set
        ws.clear_entities()
        for sub in self._subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(timeout_s * 1e9))
        if not self._context.ok():
            return 0
        ready = set(ws.get_ready_entities("subscription"))
        n = 0
        for sub, with_info in zip(self._subs, self._with_info, strict=True):
            if sub.handle.pointer not in ready:
                continue
            while True:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                msg, info = taken
                if with_info:
                    sub.callback(msg, info)
                else:
                    sub.callback(msg)
                n += 1
        self.taken += n
        return n
