"""sensors node: rov_sim.sensors.SensorModel between simulator and controllers (docs/decisions.md,
topics).

Lockstep (default): one sample per ground-truth message; ``/sim/ground_truth`` and
``/sim/ground_truth/accel`` are paired by identical stamp (:mod:`rov_msgs_py.sample_sync`) and
``SensorModel.sample`` turns them into ``/rov/odometry`` (pose covariance diag(eta_sigma^2) with
the Euler-angle variances in the rotation block, twist covariance diag(nu_sigma^2)) and
``/rov/imu`` (specific force, angular rate, orientation, covariances), both stamped with the
truth stamp. Realtime (``rov_sim.realtime_timing``): a sample is taken on the truth stream's own
``sensors.rate_hz`` grid, stamped with the truth stamp (the instant of the state), and published
``realtime_publish_lead_s`` before its latency ``actuation.measurement_delay_s`` is over: the
simulator applies the answering command at the end of that latency, so the chain has the lead as
its compute budget and the loop's latency is the modelled one (docs/running.md, realtime timing).

The noise is seeded like the in-process runner (``rov_sim.sensors.sensor_seed``): the same
scenario seed gives the same noise stream, sample for sample.

Parameters: ``scenario_file`` (its ``sensors``, ``environment`` and ``seed``), ``seed`` override
(-1 = the scenario's), ``time_mode`` (lockstep | realtime), ``sync_timeout_s``, and for fault
injection ``clock_fault.offset_s`` / ``clock_fault.freeze`` (``rov_sim.sensor_clock``: a wrong,
stepped or stuck driver clock; settable at run time, from the next measurement) and
``dropout.odometry`` / ``dropout.imu`` (``rov_sim.sensor_clock.SensorDropout``: that stream is
not published while true; the fault campaign's sensor dropouts).

In realtime the truth stamps come from the simulator's steady-clock schedule (system time at its
start plus steady time since), so a step of the system clock (an NTP correction) neither stalls nor
bursts the 15 Hz measurements; the stamps are the system clock at the measurement, as the driver
contract says (docs/interface.md).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rov_msgs_py import conversions, qos, stamps, topics
from rov_msgs_py.diagnostics import WARN, Condition, NodeHealth
from rov_msgs_py.node_health import NodeDiagnostics
from rov_msgs_py.node_io import contract_publisher, lean_subscription
from rov_msgs_py.node_parameters import (
    LOCKSTEP_SYNC_TIMEOUT_S,
    REALTIME_SYNC_TIMEOUT_S,
    build,
    check_non_negative,
    check_positive,
    declare_tree,
    declare_value,
)
from rov_msgs_py.node_runtime import node_main, node_options
from rov_msgs_py.runtime_params import RuntimeParameters
from rov_msgs_py.sample_sync import StampSynchronizer, SyncedSample, sample_time_s
from sensor_msgs.msg import Imu

from rov_sim.realtime_timing import MeasurementSchedule
from rov_sim.sensor_clock import SensorClock, SensorClockFault, SensorDropout
from rov_sim.sensors import Measurement, SensorModel, sensor_seed
from rov_sim.simulator_node import (
    accel_from_msg,
    declare_scenario_source,
    load_scenario_with_seed,
)

NODE_NAME = "sensors"
# Three physics steps: the truth reaches the sensors up to a late tick after its stamp and the
# chain then answers within 20-25 ms on this 2-core machine (docs/running.md, realtime timing),
# so the command is there before the latency is over.
REALTIME_PUBLISH_LEAD_S = 0.05
HEALTH_CONDITIONS: dict[str, Condition] = {
    "accel_late": Condition(WARN, "last truth sample without its accel: latest used"),
}


def odometry_cdr(t_ns: int, m: Measurement) -> bytes:
    """/rov/odometry of one measurement, serialised (published as it is, rov_msgs_py.cdr_writers);
    covariance sigma^2 on the diagonal (decisions D15)."""
    return conversions.odometry_to_cdr(
        t_ns, m.eta, m.nu, pose_covariance=m.eta_sigma**2, twist_covariance=m.nu_sigma**2
    )


def imu_cdr(t_ns: int, m: Measurement) -> bytes:
    """/rov/imu of one measurement, serialised: AHRS attitude (measured Euler angles), gyro,
    accelerometer."""
    att_sigma = m.eta_sigma[3:]
    return conversions.imu_to_cdr(
        t_ns,
        m.eta[3:],
        m.angular_rate_body,
        m.specific_force_body,
        orientation_covariance=att_sigma**2,
        angular_velocity_covariance=m.angular_rate_sigma**2,
        linear_acceleration_covariance=m.specific_force_sigma**2,
    )


class SensorsNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        path, self.time_mode, seed = declare_scenario_source(self)
        default_timeout = (
            LOCKSTEP_SYNC_TIMEOUT_S if self.time_mode == "lockstep" else REALTIME_SYNC_TIMEOUT_S
        )
        timeout = declare_value(
            self,
            "sync_timeout_s",
            default_timeout,
            "wall-clock wait for the accel matching a ground-truth stamp [s] (lockstep 5, "
            "realtime 0.5 by default)",
            check_positive,
        )
        scenario = build("scenario_file", load_scenario_with_seed, path, seed)
        delay_s = scenario.actuation.measurement_delay_s
        lead_s = declare_value(
            self,
            "realtime_publish_lead_s",
            REALTIME_PUBLISH_LEAD_S,
            "realtime: a measurement is published this long before its latency "
            "(actuation.measurement_delay_s) is over: the chain's compute budget [s]",
            check_non_negative,
        )
        realtime = self.time_mode == "realtime"
        self.model = SensorModel(
            scenario.sensors,
            scenario.environment.gravity_m_s2,
            sensor_seed(scenario.seed),
            # Realtime delays by the schedule below instead of whole samples of the model.
            delay_s=0.0 if realtime else delay_s,
        )
        half_step_ns = stamps.seconds_to_ns(0.5 * scenario.timing.physics_step_s)
        self.schedule: MeasurementSchedule[tuple[int, Measurement]] = MeasurementSchedule(
            stamps.seconds_to_ns(1.0 / scenario.sensors.rate_hz),
            stamps.seconds_to_ns(max(0.0, delay_s - lead_s)),
            half_step_ns,
        )
        self.sync = StampSynchronizer(
            key="truth", matched=("accel",), timeout_ns=stamps.seconds_to_ns(timeout)
        )
        self._latest_accel: np.ndarray | None = None
        self._last_out: tuple[int, bytes, bytes] | None = None
        self._odom_pub = contract_publisher(self, Odometry, topics.ROV_ODOMETRY)
        self._imu_pub = contract_publisher(self, Imu, topics.ROV_IMU)
        self.health = NodeHealth(HEALTH_CONDITIONS)
        self.diagnostics = NodeDiagnostics(self, "sensor models", self.health)
        fault_tree = declare_tree(
            self, {"clock_fault": (SensorClockFault, ()), "dropout": (SensorDropout, ())}
        )
        self.clock_fault = SensorClock(
            build("clock_fault", SensorClockFault.from_dict, fault_tree.get("clock_fault"))
        )
        self.dropout = build("dropout", SensorDropout.from_dict, fault_tree.get("dropout"))
        self.runtime = RuntimeParameters(
            self,
            lambda t: (
                SensorClockFault.from_dict(t.get("clock_fault")),
                SensorDropout.from_dict(t.get("dropout")),
            ),
            fault_tree,
        )
        sim_qos = qos.to_rclpy(qos.qos_for(topics.SIM_GROUND_TRUTH))
        lean_subscription(self, Odometry, topics.SIM_GROUND_TRUTH, self._on_truth, sim_qos)
        lean_subscription(
            self, AccelStamped, topics.SIM_GROUND_TRUTH_ACCEL, self._on_accel, sim_qos
        )
        self.get_logger().info(
            f"sensors ready: {self.time_mode}, seed {scenario.seed} "
            f"(noise stream {sensor_seed(scenario.seed)}), {scenario.sensors}"
        )

    def _add(self, channel: str, t_ns: int, value: Any) -> None:
        result = self.sync.add(channel, t_ns, value, time.monotonic_ns())
        if channel == "truth" and result.reason == "duplicate" and self._last_out is not None:
            if self._last_out[0] == t_ns:
                # The simulator resends a sample nobody answered: resend the same measurement
                # (no new noise draw) so that a message lost downstream is recovered too.
                self._send(self._last_out[1], self._last_out[2])
            return
        if not result.accepted:
            self.get_logger().warning(
                f"{channel}: stamp {t_ns} ns rejected ({result.reason})", throttle_duration_sec=1.0
            )
            self.health.reject(channel, result.reason)
            return
        self.health.seen(channel, time.monotonic())
        for sample in self.sync.poll(time.monotonic_ns()):
            self._process(sample)

    def _on_truth(self, msg: Odometry) -> None:
        if not conversions.is_finite_message(msg):
            self.get_logger().warning("ground truth: non-finite", throttle_duration_sec=1.0)
            self.health.reject("truth", "non-finite")
            return
        odom = conversions.odometry_from_msg(msg)
        if self.time_mode == "lockstep":
            self._add("truth", odom.t_ns, odom)
        else:
            self._on_realtime_truth(odom.t_ns, odom)

    def _on_accel(self, msg: AccelStamped) -> None:
        if not conversions.is_finite_message(msg):
            self.get_logger().warning("accel: non-finite", throttle_duration_sec=1.0)
            self.health.reject("accel", "non-finite")
            return
        try:
            t_ns, nu_dot = accel_from_msg(msg)
        except ValueError as exc:
            self.get_logger().warning(f"accel: {exc}", throttle_duration_sec=1.0)
            return
        self._latest_accel = nu_dot
        if self.time_mode == "lockstep":
            self._add("accel", t_ns, nu_dot)

    def _process(self, sample: SyncedSample) -> None:
        self.diagnostics.set("accel_late", bool(sample.missing))
        if sample.missing:
            self.get_logger().warning(
                f"truth {sample.stamp_ns} ns: no matching accel, using the latest",
                throttle_duration_sec=1.0,
            )
        odom = sample.values["truth"]
        nu_dot = sample.values["accel"]
        self._publish(sample.stamp_ns, odom, np.zeros(6) if nu_dot is None else nu_dot)

    def _publish(self, t_ns: int, truth: Any, nu_dot: np.ndarray) -> None:
        m = self.model.sample(sample_time_s(t_ns), truth.eta, truth.nu, nu_dot)
        if m is None:  # measurement latency: nothing has arrived yet (docs/model_actuation.md)
            return
        # A delayed sample keeps the stamp of the instant it was taken (t_ns * 1e-9 round trip
        # is exact below 2^53 ns: sim time).
        self._publish_measurement(round(m.t_s * 1e9), m)

    def _publish_measurement(self, taken_ns: int, m: Measurement) -> None:
        """Publish the measurement taken at taken_ns (its stamp, through the clock fault)."""
        self._take_faults()
        t_ns = self._stamp(taken_ns)
        # Serialised bytes, published as they are (rov_msgs_py.cdr_writers).
        odom, imu = odometry_cdr(t_ns, m), imu_cdr(t_ns, m)
        self._last_out = (t_ns, odom, imu)
        self._send(odom, imu)

    def _send(self, odom: bytes, imu: bytes) -> None:
        """Publish, except a stream the simulated dropout holds back (none by default)."""
        if not self.dropout.odometry:
            self._odom_pub.publish(odom)
        if not self.dropout.imu:
            self._imu_pub.publish(imu)

    def _take_faults(self) -> None:
        """Apply a run-time change of the simulated faults at a sample's start, so one
        measurement is stamped and sent under one consistent set of faults."""
        changed = self.runtime.take()
        if changed is None:
            return
        clock, dropout = changed
        if clock != self.clock_fault.fault:
            self.clock_fault.fault = clock
            self.get_logger().warning(
                f"simulated sensor clock fault (fault injection): offset "
                f"{clock.offset_s:+.3f} s, freeze {clock.freeze}"
            )
        if dropout != self.dropout:
            self.dropout = dropout
            self.get_logger().warning(
                f"simulated sensor dropout (fault injection): odometry {dropout.odometry}, "
                f"imu {dropout.imu}"
            )

    def _stamp(self, t_ns: int) -> int:
        """The measurement's stamp through the simulated clock fault (none by default)."""
        return self.clock_fault.stamp(t_ns)  # t_ns itself without a fault

    def _on_realtime_truth(self, t_ns: int, truth: Any) -> None:
        """Realtime: take a sample on the sensors' grid, publish those whose time has come."""
        if self.schedule.is_sample(t_ns):
            nu_dot = self._latest_accel if self._latest_accel is not None else np.zeros(6)
            m = self.model.sample(sample_time_s(t_ns), truth.eta, truth.nu, nu_dot)
            assert m is not None  # the model has no delay line in realtime
            # The truth's own stamp: system-clock nanoseconds do not survive a float round trip.
            self.schedule.push(t_ns, (t_ns, m))
        for taken_ns, m in self.schedule.due(t_ns):
            self._publish_measurement(taken_ns, m)


def main(args: Sequence[str] | None = None) -> None:
    node_main(SensorsNode, args, NODE_NAME)


if __name__ == "__main__":
    main()
