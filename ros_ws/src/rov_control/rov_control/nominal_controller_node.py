"""nominal_controller node: surge law eq. (15)/(17) + 5-DOF sliding mode (docs/decisions.md,
topics, 6.3).

Inputs, paired by stamp t_k (:mod:`rov_msgs_py.sample_sync`): ``/rov/odometry``,
``/rov/reference`` and ``/rov/disturbance_estimate`` (the latter only when the disturbance is fed
forward: not in ``control.mode: observer_open_loop`` unless
``control.nominal.disturbance_feedforward`` says so). The computation is
``rov_control.control_chain.NominalStage.compute``, the same call the in-process runner makes.
Output: ``/rov/wrench_nominal`` (WrenchStamped, body) stamped t_k.

If a sample's inputs are incomplete after ``sync_timeout_s`` (steady wall clock) the latest
reference / estimate are used and a warning is logged; without any reference yet the sample is
skipped (the safety filter then runs on a zero nominal surge force, see cbf_filter_node).

Parameters: ``control.mode``, ``control.thrust_limits``, ``control.nominal.*``,
``control.surge_model.*``, ``control.sliding_mode.*`` (as in the scenario), ``sync_timeout_s``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rov_msgs_py import conversions, stamps, topics
from rov_msgs_py.diagnostics import INPUTS_LATE, WARN, Condition, NodeHealth
from rov_msgs_py.node_health import NodeDiagnostics
from rov_msgs_py.node_io import ReceiverClock, contract_publisher, synced_subscriber
from rov_msgs_py.node_parameters import (
    build,
    check_period_s,
    declare_sample_sync,
    declare_stamp_checks,
    declare_tree,
)
from rov_msgs_py.node_runtime import node_main, node_options
from rov_msgs_py.runtime_params import RuntimeParameters
from rov_msgs_py.sample_sync import StampSynchronizer, SyncedSample, sample_time_s
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rov_control.control_chain import NominalStage
from rov_control.controller_params import ControlParams
from rov_control.input_gate import InputGateParams, report_rejection
from rov_control.nominal_controller import NominalParams
from rov_control.sliding_mode import SlidingModeParams
from rov_control.surge_model import SurgeModelParams

NODE_NAME = "nominal_controller"
HEALTH_CONDITIONS: dict[str, Condition] = {
    "inputs_late": INPUTS_LATE,
    "no_reference": Condition(WARN, "no reference yet: no nominal command"),
}


class NominalControllerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        tree = declare_tree(
            self,
            {
                "control": (ControlParams, ()),
                "control.nominal": (NominalParams, ("model",)),
                "control.surge_model": (SurgeModelParams, ()),
                "control.sliding_mode": (SlidingModeParams, ("thrust_limits",)),
                "control.input_gate": (InputGateParams, ()),
            },
        )
        rate, timeout = declare_sample_sync(self)
        future_tol_ns, window_ns = declare_stamp_checks(self)
        self.clock = ReceiverClock(self)
        self.control: ControlParams = build(
            "control", ControlParams.from_dict, tree.get("control", {})
        )
        self.stage = NominalStage(self.control, 1.0 / rate)
        self.feedforward = self.control.nominal.disturbance_feedforward
        matched = ("reference", "estimate") if self.feedforward else ("reference",)
        self.sync = StampSynchronizer(
            key="odometry",
            matched=matched,
            timeout_ns=stamps.seconds_to_ns(timeout),
            future_tolerance_ns=future_tol_ns,
            max_age_ns=window_ns,
        )
        self._pub = contract_publisher(self, WrenchStamped, topics.ROV_WRENCH_NOMINAL)
        self.health = NodeHealth(HEALTH_CONDITIONS)
        self.diagnostics = NodeDiagnostics(self, "nominal controller", self.health)
        subscribe = synced_subscriber(
            self,
            self.sync,
            self._on_accepted,
            clock=self.clock.stamp_ns,
            on_rejected=lambda c, _t, reason: self.health.reject(c, reason),
            on_non_finite=self._on_non_finite,
        )
        subscribe(Odometry, topics.ROV_ODOMETRY, "odometry", conversions.odometry_from_msg)
        reference = conversions.reference_from_msg
        subscribe(MultiDOFJointTrajectory, topics.ROV_REFERENCE, "reference", reference)
        if self.feedforward:
            subscribe(
                WrenchStamped,
                topics.ROV_DISTURBANCE_ESTIMATE,
                "estimate",
                lambda m: conversions.wrench_from_msg(m)[1],
            )
        # Samples are processed in the callbacks; this timer only releases timed-out samples.
        self.create_timer(
            check_period_s(timeout), self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.runtime = RuntimeParameters(
            self, lambda t: ControlParams.from_dict(t.get("control", {})), tree
        )
        self.get_logger().info(
            f"nominal_controller ready: mode {self.control.mode}, kp = {self.control.nominal.kp}, "
            f"kd = {self.control.nominal.kd}, disturbance feed-forward {self.feedforward}"
        )

    def _on_accepted(self, channel: str, _t_ns: int) -> None:
        self.health.seen(channel, time.monotonic())
        self._poll()

    def _on_non_finite(self, channel: str, _t_ns: int) -> None:
        self.get_logger().warning(
            f"{channel}: non-finite message rejected", throttle_duration_sec=1.0
        )
        self.health.reject(channel, "non-finite")

    def _poll(self) -> None:
        for sample in self.sync.poll(time.monotonic_ns()):
            self._process(sample)

    def _process(self, sample: SyncedSample) -> None:
        changed = self.runtime.take()  # parameters set at run time: from this sample on
        if changed is not None:
            self.control = changed
            self.stage.update_params(changed)
        self.diagnostics.set("inputs_late", bool(sample.missing))
        if sample.missing:
            self.get_logger().warning(
                f"sample {sample.stamp_ns} ns: no {', '.join(sample.missing)} within the timeout;"
                " using the latest",
                throttle_duration_sec=1.0,
            )
        odom = sample.values["odometry"]
        ref = sample.values["reference"]
        self.diagnostics.set("no_reference", ref is None)
        if ref is None:
            self.get_logger().warning(
                f"sample {sample.stamp_ns} ns: no reference yet, no nominal command",
                throttle_duration_sec=1.0,
            )
            return
        estimate = sample.values.get("estimate")
        tau_hat = 0.0 if estimate is None else float(estimate[0])
        tau_nom = self.stage.compute(
            odom.eta, odom.nu, ref.eta_ref, ref.eta_ref_dot, ref.eta_ref_ddot, tau_hat,
            sample_time_s(sample.stamp_ns),
        )  # fmt: skip
        report_rejection(
            self.get_logger(), self.health, sample.stamp_ns, self.stage.last_gate,
            "the last accepted sample's command is given again",
        )  # fmt: skip
        self._pub.publish(conversions.wrench_to_cdr(sample.stamp_ns, tau_nom))
        self.health.values["samples"] = self.health.values.get("samples", 0) + 1


def main(args: Sequence[str] | None = None) -> None:
    node_main(NominalControllerNode, args, NODE_NAME)


if __name__ == "__main__":
    main()
