#!/usr/bin/env python3
"""Example vehicle driver: the template a vehicle integrator copies (docs/interface.md, vehicle
driver contract).

    example_vehicle_driver.py [--ros-args -p odometry_rate_hz:=15.0 -p imu_rate_hz:=100.0
                               -p jitter_s:=0.01 -p seed:=1 ...]

It stands where the simulator and its sensors node stand in a simulated run: it publishes

- ``/rov/odometry`` (nav_msgs/Odometry) at ``odometry_rate_hz``: the navigation solution (a
  DVL/EKF on a real vehicle). This is the control rate: every odometry message is one control
  sample t_k, and ``timing.sample_rate_hz`` of the control nodes must equal this rate;
- ``/rov/imu`` (sensor_msgs/Imu) at ``imu_rate_hz`` (up to 1000 Hz, at least the odometry
  rate), independent of the odometry: its own ticks, its own stamps. The observer takes, for
  sample t_k, the latest IMU stamped in (t_{k-1}, t_k] and not before t_k - imu_tolerance_s;

both stamped with the system clock at the instant of the measurement, and both published a
random delay in [0, ``jitter_s``] after it (seeded with ``seed``), the way a real driver's
processing and transport delay its messages. It subscribes to ``/rov/wrench`` (the filtered
command, body frame, N and N m, stamped with the odometry stamp it answers) and passes every
command through the last hop's command watchdog (``rov_msgs_py.command_watchdog``, the same one
the simulator runs; parameters ``command_watchdog.*``): a command stamped more than
``max_command_age_s`` before the system clock, or not after the last applied one, is dropped,
never applied late; with no fresh command for ``timeout_s`` the thrusters get the retreat
(``retreat_force_n`` along body -x, away from the structure, for ``retreat_duration_s``), then the
hold. Every ``thruster_period_s`` the wrench to apply (``applied``) is taken from the watchdog;
here it is only logged, a real driver hands it to the thruster allocation.

The vehicle "motion" is a deterministic hold at ``position_m`` (level, heading 0, at rest): the
IMU then reads the specific force [0, 0, -g] of a vehicle at rest in body FSD (REP-145, gravity
included). A real driver fills the same messages from its sensors instead; everything else
(frames, covariances, stamps, QoS) is what the control nodes expect and should be kept.

Parameters (ROS parameters, validated at start; a bad value or an unknown name exits with
status 2 and one line naming the parameter): ``odometry_rate_hz`` (15, in (0, 1000]),
``imu_rate_hz`` (100, in (0, 1000]), ``jitter_s`` (0, in [0, 0.1]), ``seed`` (1, integer >= 0),
``position_m`` ([-0.1, 0.0, 20.0]: N, E, D in map_ned, the paper's surge reference and start
depth), ``gravity_m_s2`` (9.82), ``thruster_period_s`` (0.02), ``command_watchdog.*``
(docs/interface.md, vehicle driver contract).
"""

from __future__ import annotations

import heapq
import math
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rov_msgs_py import conversions, frames, qos, topics
from rov_msgs_py.command_watchdog import (
    MODE_COMMAND,
    CommandWatchdog,
    CommandWatchdogParams,
    ModeTransitions,
)
from rov_msgs_py.node_parameters import (
    EXIT_CONFIG_ERROR,
    build,
    check_int_at_least,
    check_no_unknown_parameters,
    check_non_negative,
    check_positive,
    declare_dataclass,
    declare_value,
)
from rov_msgs_py.node_runtime import close_nodes, node_options
from sensor_msgs.msg import Imu

NODE_NAME = "example_vehicle_driver"
MAX_RATE_HZ = 1000.0
MAX_JITTER_S = 0.1

# Covariances (diagonal variances) of the navigation solution and the IMU. Put your sensors'
# figures here; the control nodes do not weight by them, the recorder and plots show them.
POSE_VARIANCE = np.array([1e-4, 1e-4, 1e-4, 3e-5, 3e-5, 3e-5])  # m^2 (x, y, z), rad^2 (r, p, y)
TWIST_VARIANCE = np.array([1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5])  # (m/s)^2, (rad/s)^2
ORIENTATION_VARIANCE = np.full(3, 3e-5)  # rad^2
ANGULAR_RATE_VARIANCE = np.full(3, 1e-5)  # (rad/s)^2
SPECIFIC_FORCE_VARIANCE = np.full(3, 1e-3)  # (m/s^2)^2


def check_rate_hz(value: Any) -> float:
    """A rate in (0, MAX_RATE_HZ]."""
    try:
        v = check_positive(value)
    except ValueError:
        v = math.nan
    if not 0.0 < v <= MAX_RATE_HZ:
        raise ValueError(f"must be a number > 0 and <= {MAX_RATE_HZ:g}")
    return v


def check_jitter_s(value: Any) -> float:
    """A publish jitter in [0, MAX_JITTER_S]."""
    try:
        v = check_non_negative(value)
    except ValueError:
        v = math.nan
    if not 0.0 <= v <= MAX_JITTER_S:
        raise ValueError(f"must be a number >= 0 and <= {MAX_JITTER_S:g}")
    return v


def check_position_m(value: Any) -> np.ndarray:
    """Three finite numbers (N, E, D)."""
    items = list(value) if isinstance(value, list | tuple) else []
    ok = len(items) == 3 and all(
        isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in items
    )
    if not ok:
        raise ValueError("must be three finite numbers [N, E, D] in m")
    return np.array(items, dtype=np.float64)


class ExampleVehicleDriver(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        odom_rate = declare_value(
            self, "odometry_rate_hz", 15.0, "odometry (control sample) rate [Hz]", check_rate_hz
        )
        imu_rate = declare_value(self, "imu_rate_hz", 100.0, "IMU rate [Hz]", check_rate_hz)
        self.jitter_s = declare_value(
            self, "jitter_s", 0.0, "random publish delay after each measurement [s]", check_jitter_s
        )
        seed = declare_value(self, "seed", 1, "seed of the publish jitter", check_int_at_least(0))
        self.position_m = declare_value(
            self,
            "position_m",
            [-0.1, 0.0, 20.0],
            "held position N, E, D in map_ned [m]",
            check_position_m,
        )
        self.gravity_m_s2 = declare_value(
            self,
            "gravity_m_s2",
            9.82,
            "gravity for the IMU's specific force [m/s^2]",
            check_positive,
        )
        thruster_period_s = declare_value(
            self,
            "thruster_period_s",
            0.02,
            "period of the thruster update: the wrench to apply, from the command watchdog [s]",
            check_positive,
        )
        watchdog_params = build(
            "command_watchdog",
            CommandWatchdogParams.from_dict,
            declare_dataclass(self, "command_watchdog", CommandWatchdogParams),
        )
        check_no_unknown_parameters(self)  # a typo in a params file is an error, not a default
        # The last hop's watchdog: armed now, so a command stream that never starts counts as
        # one that stopped.
        self.watchdog = CommandWatchdog(watchdog_params)
        self.watchdog.start(time.monotonic_ns())
        self.applied = np.zeros(6)  # what the thrusters get (here: logged only)
        self._transitions = ModeTransitions(MODE_COMMAND)
        self.rng = np.random.default_rng(seed)
        self.periods_ns = {"odometry": round(1e9 / odom_rate), "imu": round(1e9 / imu_rate)}
        self.odom_pub = self.create_publisher(
            Odometry, topics.ROV_ODOMETRY, qos.to_rclpy(qos.qos_for(topics.ROV_ODOMETRY))
        )
        self.imu_pub = self.create_publisher(
            Imu, topics.ROV_IMU, qos.to_rclpy(qos.qos_for(topics.ROV_IMU))
        )
        self.create_subscription(
            WrenchStamped,
            topics.ROV_WRENCH,
            self._on_wrench,
            qos.to_rclpy(qos.qos_for(topics.ROV_WRENCH)),
        )
        self.wrench_count = 0
        self.dropped = 0
        self.counts = {"odometry": 0, "imu": 0}
        self.create_timer(
            thruster_period_s, self._thruster_update, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        # Publishing runs on its own thread (rclpy publishers may be used from any thread), so
        # that the IMU's 1 ms ticks do not wait behind the executor's callbacks.
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="driver_publish", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"example_vehicle_driver ready: odometry {odom_rate:g} Hz, imu {imu_rate:g} Hz, "
            f"jitter up to {self.jitter_s:g} s (seed {seed}), holding {self.position_m.tolist()}"
        )

    # ------------------------------------------------------------------ measurements
    def _now_ns(self) -> int:
        # The system clock: the control nodes judge stamps against their own system clock in
        # realtime (future / too-old stamps are rejected), so the driver must use it too.
        return int(self.get_clock().now().nanoseconds)

    def _odometry(self, stamp_ns: int) -> Odometry:
        eta = np.array([*self.position_m, 0.0, 0.0, 0.0])  # level, heading 0 (facing the pile)
        nu = np.zeros(6)  # body-frame velocities of a vehicle at rest
        return conversions.odometry_to_msg(
            stamp_ns,
            eta,
            nu,
            pose_covariance=POSE_VARIANCE,
            twist_covariance=TWIST_VARIANCE,
            frame_id=frames.MAP_NED,
            child_frame_id=frames.BASE_LINK_FSD,
        )

    def _imu(self, stamp_ns: int) -> Imu:
        # At rest and level the accelerometer reads the reaction to gravity: -g along body z
        # (FSD, z down).
        return conversions.imu_to_msg(
            stamp_ns,
            np.zeros(3),
            np.zeros(3),
            np.array([0.0, 0.0, -self.gravity_m_s2]),
            orientation_covariance=ORIENTATION_VARIANCE,
            angular_velocity_covariance=ANGULAR_RATE_VARIANCE,
            linear_acceleration_covariance=SPECIFIC_FORCE_VARIANCE,
            frame_id=frames.BASE_LINK_FSD,
        )

    # ------------------------------------------------------------------ publishing thread
    def _run(self) -> None:
        """Measure each stream on its own steady-clock ticks; publish each message a random
        delay later, in measurement order per stream (a driver never reorders its own output)."""
        start = time.monotonic_ns()
        # (due on the steady clock, tie-break, what, stream, stamp)
        events: list[tuple[int, int, str, str, int]] = []
        seq = 0
        for stream in self.periods_ns:
            heapq.heappush(events, (start, seq, "measure", stream, 0))
            seq += 1
        last_publish = {stream: start for stream in self.periods_ns}
        while not self._stop.is_set():
            due, _s, what, stream, stamp_ns = heapq.heappop(events)
            wait_s = (due - time.monotonic_ns()) * 1e-9
            if wait_s > 0 and self._stop.wait(wait_s):
                return
            if what == "measure":
                stamp_ns = self._now_ns()  # the stamp is the measurement instant
                delay_ns = round(float(self.rng.uniform(0.0, self.jitter_s)) * 1e9)
                publish_at = max(due + delay_ns, last_publish[stream])
                last_publish[stream] = publish_at
                heapq.heappush(events, (publish_at, seq, "publish", stream, stamp_ns))
                heapq.heappush(
                    events, (due + self.periods_ns[stream], seq + 1, "measure", stream, 0)
                )
                seq += 2
            else:
                self._publish(stream, stamp_ns)

    def _publish(self, stream: str, stamp_ns: int) -> None:
        try:
            if stream == "odometry":
                self.odom_pub.publish(self._odometry(stamp_ns))
            else:
                self.imu_pub.publish(self._imu(stamp_ns))
        except Exception as exc:  # the context is shutting down under the thread
            if not self._stop.is_set():
                self.get_logger().warning(f"{stream}: publish failed: {exc}")
            return
        self.counts[stream] += 1

    # ------------------------------------------------------------------ the command
    def _on_wrench(self, msg: WrenchStamped) -> None:
        # Every command goes through the watchdog: its age against the system clock (the
        # stamp is the sample time t_k it answers), never applied twice or out of order.
        if not conversions.is_finite_message(msg):
            self.get_logger().warning(
                "wrench: non-finite message ignored", throttle_duration_sec=1.0
            )
            return
        try:
            stamp_ns, tau = conversions.wrench_from_msg(msg)
        except ValueError as exc:  # a wrong frame: never apply a command in an unknown frame
            self.get_logger().warning(f"wrench: {exc}", throttle_duration_sec=1.0)
            return
        reason = self.watchdog.offer(stamp_ns, tau, time.monotonic_ns(), self._now_ns())
        if reason is not None:
            self.dropped += 1
            self.get_logger().warning(
                f"wrench stamped {stamp_ns} ns dropped ({reason}): never applied late",
                throttle_duration_sec=1.0,
            )
            return
        self.wrench_count += 1
        self.get_logger().info(
            f"wrench stamped {stamp_ns} ns: surge {tau[0]:.2f} N, heave {tau[2]:.2f} N "
            f"({self.wrench_count} commands; published {self.counts['odometry']} odometry, "
            f"{self.counts['imu']} imu)",
            throttle_duration_sec=1.0,
        )

    def _thruster_update(self) -> None:
        """The wrench for the thruster allocation now: the last fresh command, or the retreat
        and then the hold once the commands stopped (one log line per transition)."""
        self.applied = self.watchdog.wrench(time.monotonic_ns())
        mode = self.watchdog.mode
        if self._transitions.to(mode):
            if mode == MODE_COMMAND:
                self.get_logger().info("fresh /rov/wrench again: commands applied")
            else:
                self.get_logger().warning(
                    f"no fresh /rov/wrench: {mode}, surge {self.applied[0]:.0f} N (away from "
                    "the structure)"
                )

    def close(self) -> None:
        """Stop the publishing thread before the node is destroyed."""
        self._stop.set()
        self._thread.join(timeout=2.0)


def main(args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the driver, spin until Ctrl-C / SIGTERM; exit 2 on a bad parameter."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=list(args) if args is not None else sys.argv)
    node = None
    try:
        try:
            node = ExampleVehicleDriver()
        except ValueError as exc:  # a parameter out of range: one line, status 2
            print(f"{NODE_NAME}: invalid parameter: {exc}", file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        close_nodes([] if node is None else [node])
    return 0


if __name__ == "__main__":
    sys.exit(main())
