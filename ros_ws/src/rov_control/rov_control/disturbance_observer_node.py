"""disturbance_observer node: eq. (7) on the sensor samples (docs/decisions.md, topics, 6.6-6.8).

Inputs (:mod:`rov_msgs_py.sample_sync`): ``/rov/odometry`` stamped t_k defines the sample; the
IMU is an independent stream at its own rate (a real driver: 100-1000 Hz, its own stamps): the
latest ``/rov/imu`` stamped in (t_{k-1}, t_k] and not before t_k - ``imu_tolerance_s`` (never one
stamped after t_k, never the one of the previous sample);
and the surge command that acted over (t_{k-1}, t_k], i.e. the wrench stamped
t_{k-1} (zero at the first sample): ``/rov/wrench`` (input ``applied``, default, docs/decisions.md
D6) or
``/rov/wrench_nominal`` (input ``nominal``, the paper's literal eq. 7). A sample whose inputs do
not all arrive within ``sync_timeout_s`` (steady wall clock) is processed with the latest values
and logged (an IMU that stopped: the last IMU, its age in the log line; the safety filter
meanwhile acts on every sample within its own deadline, docs/interface.md, vehicle driver
contract). ``imu_tolerance_s`` must stay below one sample period. With the simulator's sensors
(IMU stamped exactly like the odometry) every sample waits for its own IMU, so lockstep stays
deterministic.
Output: ``/rov/disturbance_estimate`` (WrenchStamped, body; surge force = tau_hat, other entries
0) stamped t_k.

Parameters: ``control.observer.*``, ``control.surge_model.*``, ``environment.gravity_m_s2``,
``timing.sample_rate_hz`` (as in the scenario), ``sync_timeout_s`` and ``imu_tolerance_s``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rov_msgs_py import conversions, stamps, topics
from rov_msgs_py.diagnostics import INPUTS_LATE, WARN, Condition, NodeHealth
from rov_msgs_py.node_health import NodeDiagnostics
from rov_msgs_py.node_io import (
    ReceiverClock,
    contract_publisher,
    contract_subscription,
    stamp_rejection_detail,
)
from rov_msgs_py.node_parameters import (
    build,
    check_non_negative,
    check_period_s,
    check_positive,
    declare_sample_sync,
    declare_stamp_checks,
    declare_tree,
    declare_value,
)
from rov_msgs_py.node_runtime import node_main, node_options
from rov_msgs_py.runtime_params import RuntimeParameters
from rov_msgs_py.sample_sync import StampSynchronizer, SyncedSample, sample_time_s
from sensor_msgs.msg import Imu

from rov_control.control_chain import ObserverStage
from rov_control.controller_params import ControlParams
from rov_control.input_gate import InputGateParams, report_rejection
from rov_control.observer import ObserverParams
from rov_control.surge_model import SurgeModelParams

NODE_NAME = "disturbance_observer"
HEALTH_CONDITIONS: dict[str, Condition] = {
    "inputs_late": INPUTS_LATE,
    "observer_degraded": Condition(WARN, "observer status not ok: estimate held"),
}

# The oldest IMU a sample may use: above a 100 Hz IMU's period plus a few ms of stamp/transport
# jitter, below one 15 Hz sample period. The window never reaches before the previous sample
# anyway; the tolerance bounds the IMU's age after a gap in the odometry.
IMU_TOLERANCE_S = 0.05


def check_below_period(value: Any, period_s: float) -> float:
    """imu_tolerance_s: a finite number in [0, period_s)."""
    v = check_non_negative(value)
    if v >= period_s:
        raise ValueError(f"must be >= 0 and < one sample period ({period_s:.6g} s)")
    return v


class DisturbanceObserverNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        tree = declare_tree(
            self,
            {
                "control.observer": (ObserverParams, ("gravity_m_s2", "model")),
                "control.surge_model": (SurgeModelParams, ()),
                "control.input_gate": (InputGateParams, ()),
            },
        )
        g = declare_value(
            self, "environment.gravity_m_s2", 9.82, "gravity [m/s^2] (Tab. III)", check_positive
        )
        rate, timeout = declare_sample_sync(self)
        period_s = 1.0 / rate
        imu_tolerance = declare_value(
            self,
            "imu_tolerance_s",
            IMU_TOLERANCE_S if IMU_TOLERANCE_S < period_s else 0.5 * period_s,
            "the IMU of sample t_k is the latest stamped in [t_k - this, t_k] [s] (default "
            f"{IMU_TOLERANCE_S} s; allowed: >= 0 and below one sample period)",
            lambda v: check_below_period(v, period_s),
        )
        future_tol_ns, window_ns = declare_stamp_checks(self, rate)
        self.clock = ReceiverClock(self)
        control = build("control", ControlParams.from_dict, tree.get("control", {}), g)
        self.control: ControlParams = control
        self.params: ObserverParams = control.observer
        self.stage = ObserverStage(control, 1.0 / rate)
        self._input_topic = (
            topics.ROV_WRENCH_NOMINAL if self.params.input == "nominal" else topics.ROV_WRENCH
        )
        self.sync = StampSynchronizer(
            key="odometry",
            approximate={"imu": stamps.seconds_to_ns(imu_tolerance)},
            lagged=("wrench",),
            lagged_initial={"wrench": np.zeros(6)},
            timeout_ns=stamps.seconds_to_ns(timeout),
            future_tolerance_ns=future_tol_ns,
            max_age_ns=window_ns,
        )
        self._pub = contract_publisher(self, WrenchStamped, topics.ROV_DISTURBANCE_ESTIMATE)
        self.health = NodeHealth(HEALTH_CONDITIONS)
        self.diagnostics = NodeDiagnostics(self, "disturbance observer", self.health)
        contract_subscription(self, Odometry, topics.ROV_ODOMETRY, self._on_odometry)
        contract_subscription(self, Imu, topics.ROV_IMU, self._on_imu)
        contract_subscription(self, WrenchStamped, self._input_topic, self._on_wrench)
        # Samples are processed in the callbacks; this timer only releases timed-out samples.
        self.create_timer(
            check_period_s(timeout), self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.runtime = RuntimeParameters(
            self, lambda t: ControlParams.from_dict(t.get("control", {}), g), tree
        )
        self.get_logger().info(
            f"disturbance_observer ready: input {self.params.input} from {self._input_topic}, "
            f"acceleration {self.params.acceleration_source}, a = {self.params.a_per_s} 1/s, "
            f"b = {self.params.b_per_s} 1/s"
        )

    # ------------------------------------------------------------------ inputs
    def _offer(self, channel: str, msg: object, convert: object) -> None:
        if not conversions.is_finite_message(msg):
            self.get_logger().warning(
                f"{channel}: non-finite message rejected", throttle_duration_sec=1.0
            )
            self.health.reject(channel, "non-finite")
            return
        try:
            t_ns, value = convert(msg)  # type: ignore[operator]
        except ValueError as exc:
            self.get_logger().warning(f"{channel}: {exc}", throttle_duration_sec=1.0)
            self.health.reject(channel, "unconvertible")
            return
        clock_ns = self.clock.stamp_ns()
        result = self.sync.add(channel, t_ns, value, time.monotonic_ns(), clock_ns)
        if not result.accepted and channel == "imu" and result.reason == "late":
            # An independent IMU stream: a message measured before a sample that was already
            # processed (transport jitter) is normal, not a fault; counted in sync.rejected.
            return
        if not result.accepted:
            detail = stamp_rejection_detail(self.sync, result.reason, t_ns, clock_ns)
            self.get_logger().warning(
                f"{channel}: stamp {t_ns} ns rejected ({result.reason}{detail})",
                throttle_duration_sec=1.0,
            )
            self.health.reject(channel, result.reason)
            return
        self.health.seen(channel, time.monotonic())
        self._poll()

    def _on_odometry(self, msg: Odometry) -> None:
        self._offer(
            "odometry", msg, lambda m: (conversions.stamp_ns(m), conversions.odometry_from_msg(m))
        )

    def _on_imu(self, msg: Imu) -> None:
        self._offer("imu", msg, lambda m: (conversions.stamp_ns(m), conversions.imu_from_msg(m)))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self._offer("wrench", msg, conversions.wrench_from_msg)

    # ------------------------------------------------------------------ processing
    def _poll(self) -> None:
        for sample in self.sync.poll(time.monotonic_ns()):
            self._process(sample)

    def _process(self, sample: SyncedSample) -> None:
        changed = self.runtime.take()  # parameters set at run time: from this sample on
        if changed is not None:
            self.control = changed
            self.params = changed.observer
            self.stage.update_params(changed)
        self.diagnostics.set("inputs_late", bool(sample.missing))
        if sample.missing:
            imu_stamp = sample.stamps.get("imu")
            age = (
                f" (latest imu {(sample.stamp_ns - imu_stamp) * 1e-9:.3f} s older)"
                if "imu" in sample.missing and imu_stamp is not None
                else ""
            )
            self.get_logger().warning(
                f"sample {sample.stamp_ns} ns: no {', '.join(sample.missing)} within the timeout;"
                f" using the latest{age}",
                throttle_duration_sec=1.0,
            )
        odom = sample.values["odometry"]
        imu = sample.values["imu"]
        wrench = sample.values["wrench"]
        # The command of sample k-1 on the observer's input topic (applied or nominal; the stage
        # reads the one its input option names).
        tau_prev_surge = 0.0 if wrench is None else float(wrench[0])
        nan3 = np.full(3, np.nan)  # no IMU sample at all: the observer holds its estimate
        tau_hat = self.stage.update(
            sample_time_s(sample.stamp_ns),
            odom.eta,
            odom.nu,
            nan3 if imu is None else imu.specific_force_body,
            nan3 if imu is None else imu.angular_rate_body,
            tau_prev_surge,
            tau_prev_surge,
        )
        report_rejection(
            self.get_logger(), self.health, sample.stamp_ns, self.stage.last_gate,
            "the estimate is held",
        )  # fmt: skip
        status = self.stage.observer.status
        self.diagnostics.set("observer_degraded", status not in ("ok", "warming_up"))
        self.health.values["observer status"] = status
        self.health.values["tau_hat [N]"] = tau_hat
        if status not in ("ok", "warming_up"):
            self.get_logger().warning(
                f"sample {sample.stamp_ns} ns: observer status {status}",
                throttle_duration_sec=1.0,
            )
        tau = np.zeros(6)
        tau[0] = tau_hat
        self._pub.publish(conversions.wrench_to_cdr(sample.stamp_ns, tau))


def main(args: Sequence[str] | None = None) -> None:
    node_main(DisturbanceObserverNode, args, NODE_NAME)


if __name__ == "__main__":
    main()
