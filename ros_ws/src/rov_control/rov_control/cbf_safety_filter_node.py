"""cbf_safety_filter node: adaptive HOCBF filter eq. (18)-(25) + thrust limits (docs/decisions.md,
topics, 6.9).

Inputs, paired by stamp t_k (:mod:`rov_msgs_py.sample_sync`): ``/rov/odometry`` (x1 = N position,
x2 = surge velocity u) and ``/rov/wrench_nominal`` (plus ``/rov/disturbance_estimate`` when
``control.cbf.use_disturbance_estimate`` is on). The computation is
``rov_control.control_chain.FilterStage.step``, the call the in-process runner makes; in
``control.mode`` ``nominal`` / ``observer_open_loop`` the command passes through clipped to the
thrust limits. Outputs: ``/rov/wrench`` (stamped t_k, never NaN) and ``/rov/cbf/state``
(``rov_interfaces/msg/CbfState``, built by ``rov_msgs_py.cbf_state.to_msg``, header stamp t_k).

Faults (logged, throttled):

* non-finite or out-of-order inputs never enter the computation: a non-finite message is
  rejected before it reaches the synchroniser (so its stamp moves nothing). A sample whose
  nominal wrench was rejected as non-finite waits like one whose nominal never came, and is
  flagged ``input_fault = 1`` besides ``input_stale = 1`` when it times out;
* no nominal wrench for the current odometry stamp within ``nominal_timeout_s`` (steady wall
  clock; 5 s on sim time, where the simulator is the deadline authority, 0.5 s otherwise): the
  nominal surge force is taken as 0 N, the filtered command is still published and
  ``input_stale = 1``;
* no odometry for longer than ``odometry_timeout_s`` on the node clock (sim time in lockstep):
  every ``staleness_check_period_s`` the documented safe command, a zero wrench (thrusters idle,
  which adds no energy; near the structure the jet reaction pushes the vehicle away from it), is
  published stamped with the node clock, with ``input_stale = 1`` and NaN barrier values on
  ``/rov/cbf/state``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rov_msgs_py import cbf_state, conversions, qos, stamps, topics
from rov_msgs_py.node_io import lean_publisher, synced_subscription
from rov_msgs_py.node_parameters import (
    build,
    check_period_s,
    check_positive,
    declare_sync_timeout,
    declare_tree,
    declare_value,
)
from rov_msgs_py.node_runtime import node_options, run_node
from rov_msgs_py.sample_sync import StampSynchronizer, SyncedSample, sample_time_s

from rov_control.cbf_filter import QP_NOT_SOLVED, CbfDiagnostics, CbfParams
from rov_control.cbf_sampled import SampledCbfParams
from rov_control.control_chain import FilterStage
from rov_control.controller_params import ControlParams
from rov_control.surge_model import SurgeModelParams

NODE_NAME = "cbf_safety_filter"
MAX_FAULT_STAMPS = 64  # stamps of rejected non-finite nominals remembered for input_fault


def state_values(
    t_s: float,
    diag: CbfDiagnostics | None,
    u_nom: float,
    u_safe: float,
    input_stale: bool,
    input_fault: bool,
) -> dict[str, float]:
    """The /rov/cbf/state mapping; without a filter step (pass-through, safe command) the barrier
    entries are NaN, as in the in-process runner's series."""
    values = {k: math.nan for k in cbf_state.CBF_STATE_LABELS}
    values.update(stamp_s=t_s, u_nom=u_nom, u_safe=u_safe)
    if diag is not None:
        d = {
            "B1f": diag.B1f,
            "B2f": diag.B2f,
            "B1b": diag.B1b,
            "B2b": diag.B2b,
            "gamma": diag.gamma,
            "gamma_rate": diag.gamma_rate,
            "u_nom": diag.u_nom,
            "u_min": diag.u_min,
            "u_max": diag.u_max,
            "active": float(diag.active),
            "qp_status": float(diag.qp_status),
            "solve_time_us": diag.solve_time_us,
            "bounds_crossed": float(diag.bounds_crossed),
            "saturated": float(diag.saturated),
            "cbf_infeasible": float(diag.cbf_infeasible),
            "invalid_input": float(diag.invalid_input),
        }
        values.update(d)
        input_fault = input_fault or diag.invalid_input
    values["input_stale"] = float(input_stale)
    values["input_fault"] = float(input_fault)
    return values


class CbfSafetyFilterNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        tree = declare_tree(
            self,
            {
                "control": (ControlParams, ()),
                "control.cbf": (CbfParams, ("model", "thrust_limit_n")),
                "control.sampled_cbf": (SampledCbfParams, ()),
                "control.surge_model": (SurgeModelParams, ()),
            },
        )
        rate = declare_value(
            self, "timing.sample_rate_hz", 15.0, "sensor sample rate [Hz]", check_positive
        )
        nominal_timeout = declare_sync_timeout(
            self,
            "nominal_timeout_s",
            "wall-clock wait for /rov/wrench_nominal of an odometry sample before filtering a "
            "zero nominal surge force [s]",
        )
        self.odometry_timeout_s = declare_value(
            self,
            "odometry_timeout_s",
            0.5,
            "odometry older than this on the node clock triggers the safe (zero) command [s]",
            check_positive,
        )
        check_period = declare_value(
            self,
            "staleness_check_period_s",
            0.1,
            "period of the odometry staleness check on the node clock [s]",
            check_positive,
        )
        self.control: ControlParams = build(
            "control", ControlParams.from_dict, tree.get("control", {})
        )
        self.stage = FilterStage(self.control, 1.0 / rate)
        self.uses_estimate = self.control.filter_uses_estimate
        matched = ("nominal", "estimate") if self.uses_estimate else ("nominal",)
        self.sync = StampSynchronizer(
            key="odometry", matched=matched, timeout_ns=stamps.seconds_to_ns(nominal_timeout)
        )
        self._faulted_nominal: set[int] = set()
        self._last_odometry_ns: int | None = None
        self._watch_start_ns: int | None = None
        self.stale = False
        self._wrench_pub = lean_publisher(
            self, WrenchStamped, topics.ROV_WRENCH, qos.to_rclpy(qos.qos_for(topics.ROV_WRENCH))
        )
        self._state_pub = lean_publisher(
            self,
            cbf_state.message_class(),
            topics.ROV_CBF_STATE,
            qos.to_rclpy(qos.qos_for(topics.ROV_CBF_STATE)),
        )
        self._subscribe(Odometry, topics.ROV_ODOMETRY, "odometry", conversions.odometry_from_msg)
        self._subscribe(
            WrenchStamped,
            topics.ROV_WRENCH_NOMINAL,
            "nominal",
            lambda m: conversions.wrench_from_msg(m)[1],
        )
        if self.uses_estimate:
            self._subscribe(
                WrenchStamped,
                topics.ROV_DISTURBANCE_ESTIMATE,
                "estimate",
                lambda m: conversions.wrench_from_msg(m)[1],
            )
        # Samples are processed in the callbacks; this timer only releases timed-out samples.
        self.create_timer(
            check_period_s(nominal_timeout),
            self._poll,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        self.create_timer(check_period, self._check_staleness)
        self.get_logger().info(
            f"cbf_safety_filter ready: mode {self.control.mode} (filter "
            f"{'on' if self.control.filter_enabled else 'off'}), band "
            f"[{self.control.cbf.delta_2_m}, {self.control.cbf.delta_1_m}] m, thrust limits "
            f"{self.control.thrust_limits}"
        )

    # ------------------------------------------------------------------ inputs
    def _subscribe(
        self, msg_type: type, topic: str, channel: str, convert: Callable[[Any], Any]
    ) -> None:
        synced_subscription(
            self,
            self.sync,
            msg_type,
            topic,
            channel,
            convert,
            self._on_accepted,
            on_non_finite=self._reject_non_finite,
        )

    def _on_accepted(self, channel: str, t_ns: int) -> None:
        if channel == "odometry":
            self._last_odometry_ns = t_ns
        self._poll()

    def _reject_non_finite(self, channel: str, t_ns: int) -> None:
        self.get_logger().warning(
            f"{channel}: non-finite message stamped {t_ns} ns rejected",
            throttle_duration_sec=1.0,
        )
        if channel == "nominal":
            # Remembered (bounded) so that the sample, if it then times out, says why.
            self._faulted_nominal.add(t_ns)
            while len(self._faulted_nominal) > MAX_FAULT_STAMPS:
                self._faulted_nominal.discard(min(self._faulted_nominal))

    # ------------------------------------------------------------------ processing
    def _poll(self) -> None:
        for sample in self.sync.poll(time.monotonic_ns()):
            self._process(sample)

    def _process(self, sample: SyncedSample) -> None:
        odom = sample.values["odometry"]
        nominal = sample.values["nominal"]
        stale = "nominal" in sample.missing
        fault = stale and sample.stamp_ns in self._faulted_nominal
        self._faulted_nominal = {t for t in self._faulted_nominal if t > sample.stamp_ns}
        if stale:
            self.get_logger().warning(
                f"sample {sample.stamp_ns} ns: no nominal wrench within the timeout; "
                "filtering a zero nominal surge force",
                throttle_duration_sec=1.0,
            )
            tau_nom = np.zeros(6)
        else:
            tau_nom = np.asarray(nominal, dtype=float)
        estimate = sample.values.get("estimate")
        tau_hat = 0.0 if estimate is None else float(estimate[0])
        t_s = sample_time_s(sample.stamp_ns)
        out = self.stage.step(t_s, odom.eta, odom.nu, tau_nom, tau_hat)
        tau = np.asarray(out.tau_applied, dtype=float)
        if not np.all(np.isfinite(tau)):  # defensive: nothing non-finite reaches the thrusters
            tau = np.zeros(6)
            fault = True
        self._publish(
            sample.stamp_ns,
            tau,
            state_values(t_s, out.diagnostics, float(tau_nom[0]), float(tau[0]), stale, fault),
        )

    def _publish(self, t_ns: int, tau: np.ndarray, values: dict[str, float]) -> None:
        self._wrench_pub.publish(conversions.wrench_to_msg(t_ns, tau))
        self._state_pub.publish(
            cbf_state.to_msg(values, stamp_ns=t_ns, formulation=self.control.cbf.formulation)
        )

    def _check_staleness(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self._watch_start_ns is None:
            self._watch_start_ns = now_ns
        last = (
            self._last_odometry_ns if self._last_odometry_ns is not None else self._watch_start_ns
        )
        stale = now_ns - last > stamps.seconds_to_ns(self.odometry_timeout_s)
        if stale != self.stale:
            # One call site per severity: rclpy fixes a call site's severity at its first call
            # ("Logger severity cannot be changed between calls").
            if stale:
                self.get_logger().error("odometry stale: publishing the safe command (zero wrench)")
            else:
                self.get_logger().info("odometry back: filtering resumed")
        self.stale = stale
        if stale:
            t_s = sample_time_s(now_ns)
            values = state_values(t_s, None, 0.0, 0.0, True, False)
            values["qp_status"] = float(QP_NOT_SOLVED)
            values["odometry_stale"] = 1.0
            self._publish(now_ns, np.zeros(6), values)


def main(args: Sequence[str] | None = None) -> None:
    sys.exit(run_node(CbfSafetyFilterNode, args, NODE_NAME))


if __name__ == "__main__":
    main()
