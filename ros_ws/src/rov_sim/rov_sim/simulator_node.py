"""simulator node: the plant (rov_sim.plant) behind the graph contract (docs/decisions.md, topics,
5).

Outputs at every sample t_k = round(k 1e9 / rate) ns (``rov_msgs_py.stamps.sample_time_ns``):
``/clock`` (lockstep only), ``/sim/ground_truth`` (Odometry: pose in map_ned, twist in
base_link_fsd), ``/sim/ground_truth/accel`` (AccelStamped, body nu_dot under the thrust held over
the interval ending at t_k; the sensor node needs it for the IMU), and
``/sim/disturbance/{total,waves,tether,current,jet}`` (WrenchStamped, body), and
``/sim/clearance`` (rov_interfaces/Clearance: true x1, band, clearance). ``/sim/scene``
(visualization_msgs/MarkerArray) every 1 / ``scene_rate_hz`` of simulated time, ``/sim/status``
(std_msgs/String, JSON: state, samples, missed deadlines, faults flagged, in band so far, min
clearance, ...) every ``status_period_s`` of wall time and a last time at the end with
``final: true`` and a log line (``rov_sim.sim_monitor_node``).

Lockstep (default): publish sample k, wait for ``/rov/wrench`` stamped exactly t_k, hold it over
[t_k, t_{k+1}) with ``Plant.step`` (interval (t_{k+1} - t_k) 1e-9 s), repeat, the same sequence
as ``rov_bringup.closed_loop.run_closed_loop``. A wrench that has not arrived within
``wrench_timeout_s`` of wall time counts as a missed deadline and the previous wrench is held;
every ``resend_period_s`` before that the sample is published again with the same stamp (a
message lost while DDS was still matching is recovered; nodes reject duplicates).
Before sample 0 the node waits (at most ``startup_timeout_s``) until the graph is there: every
entry ``topic:P:S`` of ``startup_topics`` has at least P publishers and S subscribers in the
graph as this node sees it (its own endpoints included). The default is the control chain the
graph's wiring
(``rov_msgs_py.wiring``) with the default control configuration; the launcher passes the full
graph including the recorder. Then ``startup_settle_s`` more for the DDS matches between the
other nodes (discovery of an endpoint by this node does not prove that the other nodes have
matched each other). After ``duration_s`` it publishes the status and exits 0.

The lockstep deadline rule (docs/nodes.md): the simulator is the deadline authority; its
``wrench_timeout_s`` (30 s by default in lockstep) exceeds the sum of the chain's
synchronisation timeouts (4 stages x 5 s on sim time), so a slow hop under load delays a sample
but never changes it.

Realtime: the plant is integrated against the wall clock in steps of 1 / ``realtime_rate_hz``;
stamps are the system clock. A ``/rov/wrench`` acts from the first step at or after its stamp
plus ``actuation.measurement_delay_s`` (``rov_sim.realtime_timing``: the modelled latency, as in
lockstep, not the chain's wall time) and is held until the next one acts. A step published more
than one step after its due time (the timer ran late, e.g. a CPU-starved process) is a missed
deadline of the simulator ("tick late by > 1 physics step"); a ``/rov/wrench`` that arrives
after its due step (with no latency modelled: more than one control sample period after its
stamp) is a late command of the chain, counted for the filter (the wrench's source); it acts
from the next step. ``/sim/status`` carries both in ``deadlines`` (node -> missed, cause, worst
lateness) besides the simulator's own ``missed_deadlines`` (docs/running.md, missed deadlines).

Command integrity (docs/running.md, securing the graph): ``/rov/wrench`` is applied only while
every writer matched to the simulator's subscription belongs to the node ``wrench_source_node``
(the safety filter). rclpy 7.1 (Jazzy) gives no publisher GID in a message's MessageInfo; while
any other writer is matched (DDS match count above the configured node's publishers in the graph,
or a publisher of another node in the graph), realtime refuses every message (the command
watchdog then retreats and holds: fail-safe) and lockstep applies only the command stamped for
the awaited sample, with one error line naming the foreign node(s) (``rov_sim.wrench_source``).
Every accepted wrench is clipped to ``wrench_limits``.

Command watchdog (the last hop's fallback, ``rov_sim.command_gate`` over
``rov_msgs_py.command_watchdog``, parameters ``command_watchdog.*``): a command is applied once,
in stamp order, and only while fresh: in realtime one stamped more than
``command_watchdog.max_command_age_s`` before the system clock (or more than
``future_tolerance_s`` after it) or not after the last applied one is dropped, never applied
late; in lockstep only the command stamped for the awaited sample is taken. No fresh command for
``command_watchdog.timeout_s`` (steady clock in realtime, sim time in lockstep: missed
deadlines) starts the retreat, ``retreat_force_n`` along body -x (away from the structure) for
``retreat_duration_s``, then the hold, ``hold_force_n`` along -x, until a fresh command arrives.
A normal lockstep run never misses a deadline, so it never gets here (bit-identical to the
in-process runner). A plant integration
error (a MoorDyn failure, a non-finite or diverged state) ends the run: error log, a
``/sim/status`` with ``ok: false`` and ``error``, exit code 1.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from rov_msgs_py import cdr_views, cdr_writers, conversions, frames, qos, stamps, topics
from rov_msgs_py.command_watchdog import MODE_COMMAND, CommandWatchdogParams
from rov_msgs_py.diagnostics import ERROR, OK, WARN, Condition, NodeHealth
from rov_msgs_py.node_health import NodeDiagnostics
from rov_msgs_py.node_io import (
    contract_publisher,
    contract_subscription,
    graph_topic,
    lean_publisher,
)
from rov_msgs_py.node_parameters import (
    LOCKSTEP_WRENCH_TIMEOUT_S,
    ConfigError,
    build,
    check_choice,
    check_int_at_least,
    check_non_negative,
    check_positive,
    check_string,
    declare_dataclass,
    declare_value,
)
from rov_msgs_py.node_runtime import node_main, node_options
from rov_msgs_py.runtime_params import RuntimeParameters
from rov_msgs_py.stamps import sample_count, sample_time_ns
from rov_msgs_py.wiring import WiringOptions, startup_entries
from std_msgs.msg import String

from rov_sim.command_gate import CommandGate
from rov_sim.plant import DISTURBANCE_KEYS, Plant, PlantOutput
from rov_sim.plant_config import PlantConfig, load_plant_config
from rov_sim.realtime_timing import CommandSchedule
from rov_sim.sim_monitor_node import SimMonitor
from rov_sim.wrench_source import foreign_writer_line

NODE_NAME = "simulator"
# docs/decisions.md D16 (scenario control.thrust_limits): N, N, N, N m, N m, N m.
DEFAULT_WRENCH_LIMITS = (500.0, 500.0, 500.0, 100.0, 100.0, 100.0)
# A vehicle position farther than this from the origin is a diverged integration.
MAX_POSITION_M = 1.0e4
TIME_MODES = ("lockstep", "realtime")
# Lockstep: samples advance in the /rov/wrench callback; this timer only drives the start-up
# wait, the resend and the deadline, so it can be coarse.
TIMER_PERIOD_S = 0.05
# A missed deadline keeps /diagnostics at WARN for this long (steady clock).
MISSED_DEADLINE_WARN_S = 5.0
HEALTH_CONDITIONS: dict[str, Condition] = {
    "waiting_for_graph": Condition(OK, "waiting for the graph before sample 0"),
    "finished": Condition(OK, "simulation finished"),
    "deadline_missed": Condition(WARN, "deadline(s) missed in the last few seconds"),
    "wrench_refused": Condition(ERROR, "foreign /rov/wrench publisher(s): commands refused"),
    "plant_failed": Condition(ERROR, "plant integration failed: run stopped"),
    "command_fallback": Condition(
        ERROR, "no fresh /rov/wrench: retreat / hold away from the structure"
    ),
}


def parse_startup_topic(entry: str) -> tuple[str, int, int]:
    """``topic`` (= ``topic:1:1``) or ``topic:P:S`` -> (topic, publishers, subscribers)."""
    parts = entry.split(":")
    if len(parts) == 1:
        return entry, 1, 1
    if len(parts) != 3 or not parts[0]:
        raise ValueError(f"startup_topics entry {entry!r}: must be 'topic' or 'topic:P:S'")
    try:
        pubs, subs = int(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"startup_topics entry {entry!r}: P and S must be integers") from None
    if pubs < 0 or subs < 0:
        raise ValueError(f"startup_topics entry {entry!r}: P and S must be >= 0")
    return parts[0], pubs, subs


def accel_to_msg(t_ns: int, nu_dot: np.ndarray) -> AccelStamped:
    """AccelStamped of the body acceleration nu_dot = [u_dot, v_dot, w_dot, p_dot, q_dot, r_dot]
    in base_link_fsd (the body-fixed derivative, not the inertial acceleration)."""
    a = np.asarray(nu_dot, dtype=float).reshape(6)
    msg = AccelStamped()
    conversions.fill_header(msg.header, t_ns, frames.BASE_LINK_FSD)
    msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = (float(v) for v in a[:3])
    msg.accel.angular.x, msg.accel.angular.y, msg.accel.angular.z = (float(v) for v in a[3:])
    return msg


def accel_to_cdr(t_ns: int, nu_dot: np.ndarray) -> bytes:
    """The serialised bytes of :func:`accel_to_msg`'s message (AccelStamped has WrenchStamped's
    layout: a header and six float64; rov_msgs_py.cdr_writers)."""
    a = np.asarray(nu_dot, dtype=float).reshape(6)
    return cdr_writers.stamped_doubles(conversions.check_ns(t_ns), frames.BASE_LINK_FSD, a)


def accel_from_msg(msg: AccelStamped | cdr_views.WrenchCdr) -> tuple[int, np.ndarray]:
    """(t_ns, nu_dot (6,)) of :func:`accel_to_msg` output; only base_link_fsd is accepted.
    ``msg`` is the message or its CDR view (``cdr_views.DECODERS``: the wrench layout, values
    = [linear, angular] in wire order)."""
    if msg.header.frame_id != frames.BASE_LINK_FSD:
        raise ValueError(f"accel header.frame_id = {msg.header.frame_id!r}: must be base_link_fsd")
    if isinstance(msg, cdr_views.WrenchCdr):
        return conversions.stamp_ns(msg), np.array(msg.values, dtype=float)
    lin, ang = msg.accel.linear, msg.accel.angular
    return conversions.stamp_ns(msg), np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])


def load_scenario_with_seed(path: str, seed: int) -> PlantConfig:
    """The scenario file, with its seed replaced unless seed is -1 (the scenario's own)."""
    scenario = load_plant_config(path)
    if seed >= 0:
        scenario = dataclasses.replace(scenario, seed=int(seed))
    return scenario


def declare_scenario_source(node: Any) -> tuple[str, str, int]:
    """(``scenario_file``, ``time_mode``, ``seed``), the parameters the simulator and the sensors
    node run a scenario by; ConfigError without a scenario file."""
    path = declare_value(
        node, "scenario_file", "", "scenario YAML (scenarios/*.yaml)", check_string
    )
    if not path:
        raise ConfigError("parameter scenario_file = '': must name a scenario YAML file")
    time_mode = declare_value(
        node, "time_mode", "lockstep", "lockstep | realtime", check_choice(TIME_MODES)
    )
    seed = declare_value(
        node, "seed", -1, "scenario seed override (-1 = the scenario's)", check_int_at_least(-1)
    )
    return path, time_mode, seed


class SimulatorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_options(**kwargs))
        if self.get_parameter("use_sim_time").value:
            # The simulator is the clock; on sim time it would wait on its own /clock.
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
            self.get_logger().info("use_sim_time ignored: the simulator publishes /clock")
        path, self.time_mode, seed = declare_scenario_source(self)
        self.wrench_timeout_s = declare_value(
            self,
            "wrench_timeout_s",
            LOCKSTEP_WRENCH_TIMEOUT_S,
            "lockstep: wall-clock wait for /rov/wrench stamped t_k before a missed deadline [s];"
            " must exceed the control chain's synchronisation timeouts added up",
            check_positive,
        )
        self.startup_timeout_s = declare_value(
            self,
            "startup_timeout_s",
            30.0,
            "lockstep: longest wall-clock wait for the graph before sample 0 [s]",
            check_positive,
        )
        self.resend_period_s = declare_value(
            self,
            "resend_period_s",
            0.25,
            "lockstep: republish sample k (same stamp) when no wrench came within this [s]",
            check_positive,
        )
        self.startup_settle_s = declare_value(
            self,
            "startup_settle_s",
            2.0,
            "lockstep: extra wall-clock wait after discovery for the DDS matches [s]",
            lambda v: v if isinstance(v, float) and v >= 0 else _raise("must be a number >= 0"),
        )
        self.wrench_source_node = declare_value(
            self,
            "wrench_source_node",
            "cbf_safety_filter",
            "the only node whose /rov/wrench is applied ('' = any publisher)",
            lambda v: v if isinstance(v, str) else _raise("must be a node name or ''"),
        )
        self.wrench_limits = np.array(
            declare_value(
                self,
                "wrench_limits",
                list(DEFAULT_WRENCH_LIMITS),
                "|tau_i| bound of an applied /rov/wrench [N, N m], 6 values",
                _check_limits,
            )
        )
        self.command_gate = self._declare_command_gate()
        self.scenario = build("scenario_file", load_scenario_with_seed, path, seed)
        # The live monitor (rov_sim.sim_monitor_node): scene rate in simulated time, status
        # period on the wall clock; the band comes from the scenario's control.cbf through the
        # launcher (rov_sim never imports rov_control; the default is CbfParams' band, a test
        # checks it).
        scene_rate_hz = declare_value(
            self,
            "scene_rate_hz",
            2.0,
            "/sim/scene markers per second of simulated time [Hz] (0 = no scene)",
            check_non_negative,
        )
        status_period_s = declare_value(
            self,
            "status_period_s",
            1.0,
            "wall-clock period of the running /sim/status [s]",
            check_positive,
        )
        band_m = declare_value(
            self,
            "band_m",
            list(DEFAULT_BAND_M),
            "safe band [delta_2, delta_1] of x1 for /sim/status and /sim/clearance [m]",
            _check_band,
        )
        self.startup_topics = declare_value(
            self,
            "startup_topics",
            startup_entries(WiringOptions()),
            "lockstep: 'topic:P:S' entries (at least P publishers, S subscribers) before sample 0",
            _check_topics,
        )
        self._startup_expect = [parse_startup_topic(e) for e in self.startup_topics]
        rate = self.scenario.timing.sample_rate_hz
        # Realtime default: every physics step, so that a command arriving a few ms after its
        # sample acts from the next 1/60 s step instead of being held back a whole 1/15 s sample
        # (a sample of delay destabilises the paper's T1 = 0.01 s CBF loop: docs/nodes.md).
        self.realtime_rate_hz = declare_value(
            self,
            "realtime_rate_hz",
            1.0 / self.scenario.timing.physics_step_s,
            "realtime: physics publication rate [Hz] (a divisor of 1/timing.physics_step_s)",
            check_positive,
        )
        self.rate_hz = rate if self.time_mode == "lockstep" else self.realtime_rate_hz
        self.n_samples = sample_count(self.scenario.duration_s, self.rate_hz)
        self.plant = Plant(self.scenario)
        self._last_output: PlantOutput | None = None  # of the last plant.step
        # Measurement latency of n samples: the wrench answering sample k carries the stamp of the
        # measurement it was computed from, t_{k-n}; for k < n no measurement has arrived yet and
        # the thrusters stay at zero (the in-process runner does the same).
        self.delay_n = self.scenario.actuation.measurement_delay_samples(
            self.scenario.timing.sample_period_s
        )

        # Realtime: a command acts from stamp + the measurement latency, as in lockstep, not on
        # arrival (rov_sim.realtime_timing; the sensors publish early enough for it).
        self.command_schedule = CommandSchedule(
            stamps.seconds_to_ns(self.scenario.actuation.measurement_delay_s),
            stamps.seconds_to_ns(0.5 * self.scenario.timing.physics_step_s),
        )
        self.k = 0
        self.missed_deadlines = 0
        self.max_tick_late_ns = 0
        self.late_commands = 0
        self.max_command_age_ns = 0
        self.commands_received = 0
        self.tau = np.zeros(6)
        self.done = False
        self.done_future = Future()
        self.exit_code = 0
        self._waiting = False
        self._deadline_ns = 0
        self._started = False
        self._startup_t0 = time.monotonic()
        self._discovered_at: float | None = None
        self._wall_t0: float | None = None
        self._finish_at: float | None = None
        self._rt_start_ns = 0
        self._resend_ns = 0
        self.error: str | None = None
        self.wrench_refused = 0
        self.wrench_clipped = 0
        self.wrench_stale = 0
        self.foreign_publishers: list[str] = []
        self._warned_foreign: set[str] = set()
        self._sources_checked_ns = -1
        self._sources_matched = -1
        self._sources_ok = True
        self._unknown_since_ns: int | None = None

        sim_qos = qos.to_rclpy(qos.qos_for(topics.SIM_GROUND_TRUTH))
        self._clock_pub = contract_publisher(self, ClockMsg, topics.CLOCK)
        self._truth_pub = lean_publisher(self, Odometry, topics.SIM_GROUND_TRUTH, sim_qos)
        self._accel_pub = lean_publisher(self, AccelStamped, topics.SIM_GROUND_TRUTH_ACCEL, sim_qos)
        self._dist_pubs = {
            key: lean_publisher(self, WrenchStamped, topics.SIM_DISTURBANCE[key], sim_qos)
            for key in DISTURBANCE_KEYS
        }
        self._achieved_pub = lean_publisher(
            self, WrenchStamped, topics.SIM_WRENCH_ACHIEVED, sim_qos
        )
        self._status_pub = lean_publisher(
            self, String, topics.SIM_STATUS, qos.to_rclpy(qos.DIAGNOSTIC)
        )
        self.monitor = SimMonitor(
            self,
            self.scenario,
            (band_m[0], band_m[1]),
            scene_rate_hz,
            status_period_s,
            self._status_pub,
            self.status,
            self.plant.tether_node_positions_ned,
        )
        self._wrench_sub = contract_subscription(
            self, WrenchStamped, topics.ROV_WRENCH, self._on_wrench
        )
        self.health = NodeHealth(HEALTH_CONDITIONS)
        self._missed_seen = (0, -math.inf)  # (missed deadlines, steady time of the last increase)
        self.diagnostics = NodeDiagnostics(self, "plant", self.health, self._refresh_health)
        self.runtime = RuntimeParameters(self)  # no runtime parameters; refuses use_sim_time
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = TIMER_PERIOD_S if self.time_mode == "lockstep" else 1.0 / self.realtime_rate_hz
        self.create_timer(period, self._on_timer, clock=steady)
        self.get_logger().info(
            f"simulator ready: scenario {self.scenario.name!r}, seed {self.scenario.seed}, "
            f"{self.time_mode}, {self.n_samples} samples at {self.rate_hz} Hz"
        )

    # ------------------------------------------------------------------ command watchdog
    def _declare_command_gate(self) -> CommandGate:
        """The ``command_watchdog.*`` parameters (rov_msgs_py.command_watchdog) and the gate."""
        values = declare_dataclass(self, "command_watchdog", CommandWatchdogParams)
        params = build("command_watchdog", CommandWatchdogParams.from_dict, values)
        log = self.get_logger()
        return CommandGate(
            params,
            lambda text: log.warning(text),
            lambda text: log.info(text),
            lambda text: log.warning(text, throttle_duration_sec=1.0),
        )

    def _gate_arrival_ns(self) -> int:
        """The watchdog's arrival clock: sim time of the sample in lockstep (missed deadlines
        advance it), the steady clock in realtime."""
        if self.time_mode == "lockstep":
            return sample_time_ns(self.k, self.rate_hz)
        return time.monotonic_ns()

    def _take_command(self, t_ns: int, tau: np.ndarray) -> bool:
        """Offer an accepted, clipped command to the watchdog; False if it was dropped."""
        clock_ns = self.get_clock().now().nanoseconds if self.time_mode == "realtime" else None
        if self.command_gate.offer(t_ns, tau, self._gate_arrival_ns(), clock_ns) is not None:
            self.wrench_stale += 1
            return False
        self.tau = tau
        return True

    def _refresh_health(self, now_s: float) -> None:
        """/diagnostics conditions and values from the run's counters (steady time now_s)."""
        h = self.health
        missed, since = self._missed_seen
        if self.missed_deadlines > missed:
            missed, since = self.missed_deadlines, now_s
            self._missed_seen = (missed, since)
        h.set("waiting_for_graph", not self._started)
        h.set("finished", self._finish_at is not None and self.error is None)
        h.set("deadline_missed", now_s - since < MISSED_DEADLINE_WARN_S)
        h.set("wrench_refused", bool(self.foreign_publishers))
        h.set("plant_failed", self.error is not None)
        h.set("command_fallback", self._started and self.command_gate.mode != "command")
        h.values.update(
            {
                "time mode": self.time_mode,
                "sample": self.k,
                "samples": self.n_samples,
                "sim time [s]": float(self.plant.t_s),
                "missed deadlines": self.missed_deadlines,
                "late commands": self.late_commands,
                "wrench refused": self.wrench_refused,
                "wrench clipped": self.wrench_clipped,
                "wrench stale": self.wrench_stale,
                "command mode": self.command_gate.mode,
                "foreign publishers": ", ".join(self.foreign_publishers),
            }
        )

    # ------------------------------------------------------------------ outputs
    def _publish_sample(self, t_ns: int) -> None:
        # The output of the step just taken is the plant at this instant; computed again only at
        # sample 0 (no step yet).
        out = self._last_output
        if out is None or out.t_s != self.plant.t_s:
            out = self.plant.output()
        if self.time_mode == "lockstep":
            self._clock_pub.publish(conversions.clock_to_cdr(t_ns))
        # The sensor chain's inputs first: the disturbance records are off the critical path and
        # go out while the other processes already work on the sample.
        # Serialised bytes, published as they are (rov_msgs_py.cdr_writers): building nine rclpy
        # messages a sample cost this node about 0.2 ms (docs/executors.md).
        self._truth_pub.publish(conversions.odometry_to_cdr(t_ns, out.eta, out.nu))
        self._accel_pub.publish(accel_to_cdr(t_ns, out.nu_dot))
        for key, pub in self._dist_pubs.items():
            pub.publish(conversions.wrench_to_cdr(t_ns, out.disturbance[key]))
        # The wrench that acted over the interval ending at t_k (achieved by the thrusters).
        self._achieved_pub.publish(conversions.wrench_to_cdr(t_ns, out.tau_thrust))
        self.monitor.on_sample(t_ns, out.eta)

    def _step_plant(self, k: int) -> bool:
        """One ZOH interval; False (and the run ends with an error status) if the plant failed."""
        dt_s = (sample_time_ns(k + 1, self.rate_hz) - sample_time_ns(k, self.rate_hz)) * 1e-9
        t_s = sample_time_ns(k, self.rate_hz) * 1e-9
        try:
            out = self.plant.step(self.tau, dt_s)
            self._last_output = out
        except (RuntimeError, FloatingPointError, ValueError) as exc:
            self._fail(f"plant integration failed at t = {t_s:.4f} s: {exc}")
            return False
        eta = np.asarray(out.eta) if out is not None else np.zeros(6)
        if not np.all(np.isfinite(eta)) or np.max(np.abs(eta[:3])) > MAX_POSITION_M:
            self._fail(f"plant state diverged at t = {t_s:.4f} s: eta[:3] = {eta[:3].tolist()}")
            return False
        return True

    # ------------------------------------------------------------------ command integrity
    def _wrench_sources_ok(self) -> bool:
        """True while every writer matched to /rov/wrench belongs to ``wrench_source_node``."""
        if not self.wrench_source_node:
            return True
        matched = self._wrench_sub.get_publisher_count()
        now = time.monotonic_ns()
        if matched == self._sources_matched and now - self._sources_checked_ns < 500_000_000:
            return self._sources_ok
        self._sources_matched, self._sources_checked_ns = matched, now
        infos = self.get_publishers_info_by_topic(graph_topic(self, topics.ROV_WRENCH))
        # The source is the named node of this graph's namespace (a same-named node of another
        # graph remapped onto our topic is foreign).
        ns = self.get_namespace()

        def is_source(i: Any) -> bool:
            return i.node_name == self.wrench_source_node and i.node_namespace == ns

        own = sum(1 for i in infos if is_source(i))
        # A writer whose node name discovery has not delivered yet (rmw's graph cache lags the
        # DDS match) is refused too, but named only if it stays unidentified for 2 s.
        named = {
            f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in infos
            if not is_source(i) and "_UNKNOWN_" not in i.node_name
        }
        unknown = max(matched - own - len(named), 0)
        if unknown:
            if self._unknown_since_ns is None:
                self._unknown_since_ns = now
        else:
            self._unknown_since_ns = None
        foreign = sorted(named)
        if unknown and now - (self._unknown_since_ns or now) > 2_000_000_000:
            foreign.append(f"{unknown} unidentified writer(s)")
        self.foreign_publishers = sorted(set(self.foreign_publishers) | set(foreign))
        new = [f for f in foreign if f not in self._warned_foreign]
        if new:
            self._warned_foreign.update(new)
            self.get_logger().error(
                foreign_writer_line(
                    graph_topic(self, topics.ROV_WRENCH),
                    new,
                    self.wrench_source_node,
                    realtime=self.time_mode == "realtime",
                )
            )
        self._sources_ok = not named and not unknown
        return self._sources_ok

    def _clip(self, tau: np.ndarray) -> np.ndarray:
        clipped = np.clip(tau, -self.wrench_limits, self.wrench_limits)
        if np.any(clipped != tau):
            self.wrench_clipped += 1
            self.get_logger().warning(
                f"/rov/wrench {tau.tolist()} clipped to the limits {self.wrench_limits.tolist()}",
                throttle_duration_sec=1.0,
            )
        return clipped

    # ------------------------------------------------------------------ lockstep
    def _graph_ready(self) -> bool:
        return not self._graph_missing()

    def _graph_missing(self) -> list[str]:
        missing = []
        for topic, pubs, subs in self._startup_expect:
            name = graph_topic(self, topic)
            have_p, have_s = self.count_publishers(name), self.count_subscribers(name)
            if have_p < pubs or have_s < subs:
                missing.append(f"{topic} {have_p}/{pubs} publishers {have_s}/{subs} subscribers")
        return missing

    def _start(self) -> None:
        self._started = True
        self._wall_t0 = time.monotonic()
        self._rt_start_ns = self.get_clock().now().nanoseconds
        self.command_gate.start(self._gate_arrival_ns())
        if self.time_mode == "lockstep":
            self._emit(0)

    def _expected_stamp_ns(self) -> int:
        return sample_time_ns(self.k - self.delay_n, self.rate_hz)

    def _emit(self, k: int) -> None:
        self.k = k
        self._publish_sample(sample_time_ns(k, self.rate_hz))
        if k < self.delay_n:  # no measurement has reached the controller yet: zero thrust
            self.tau = np.zeros(6)
            self._advance()
            return
        self._waiting = True
        now = time.monotonic_ns()
        self._deadline_ns = now + int(self.wrench_timeout_s * 1e9)
        self._resend_ns = now + int(self.resend_period_s * 1e9)

    def _advance(self) -> None:
        self._waiting = False
        if not self._step_plant(self.k):
            return
        if self.k + 1 >= self.n_samples:
            self._finish()
        else:
            self._emit(self.k + 1)

    def _command_may_act(self, trusted_writers: bool) -> bool:
        """Whether a /rov/wrench may act: always while only the configured node writes; while a
        foreign writer is matched, in lockstep (the awaited-stamp check follows, which a writer
        stamping with its own clock never passes), never in realtime (no writer id tells the
        writers apart; the watchdog's retreat takes over: rov_sim.wrench_source)."""
        return trusted_writers or self.time_mode == "lockstep"

    def _on_wrench(self, msg: WrenchStamped, info: Any) -> None:
        # ``info`` (the message info) is no longer read: the foreign-writer rule does not follow
        # writer sequence numbers any more (rov_sim.wrench_source); the signature stays so the
        # executor set-up measured in docs/executors.md is unchanged.
        try:
            t_ns, tau = conversions.wrench_from_msg(msg)
        except ValueError as exc:
            self.get_logger().warning(f"/rov/wrench: {exc}", throttle_duration_sec=1.0)
            return
        if not np.all(np.isfinite(tau)):
            self.get_logger().warning(
                "/rov/wrench: non-finite wrench rejected", throttle_duration_sec=1.0
            )
            return
        if self.done or self._finish_at is not None:
            return
        trusted = self._command_may_act(self._wrench_sources_ok())
        if not trusted:
            self.wrench_refused += 1
            return  # a foreign writer's message: ignored, the filter's stream keeps acting
        tau = self._clip(tau)
        if self.time_mode == "realtime":
            age_ns = self.get_clock().now().nanoseconds - t_ns
            self.commands_received += 1
            self.max_command_age_ns = max(self.max_command_age_ns, age_ns)
            # Stale or replayed: dropped (counted, logged); else queued for its due step.
            if self._take_command(t_ns, tau):
                late = self.command_schedule.offer(t_ns, tau)
                if self.command_schedule.delay_ns == 0:
                    # No latency modelled: no command can act at its own stamp in realtime.
                    late = age_ns > self.scenario.timing.sample_period_s * 1e9
                self.late_commands += int(late)
            return
        if not self._waiting or t_ns != self._expected_stamp_ns():
            # A late answer to a sample already advanced past, or a stray stamp: the sample
            # index is the command's age in lockstep, so it is never applied.
            if self._started and t_ns < self._expected_stamp_ns():
                self.wrench_stale += 1
            return
        if self._take_command(t_ns, tau):
            self._advance()

    def _on_timer(self) -> None:
        if self.done:
            return
        if self._finish_at is not None:
            if time.monotonic() >= self._finish_at:
                self.done = True
                self.done_future.set_result(True)
            return
        self.monitor.tick(time.monotonic())
        if not self._started:
            now = time.monotonic()
            # Both modes wait for the graph: in realtime the wall clock starts only once the
            # consumers are matched, so no simulated second passes unobserved.
            if self._discovered_at is None:
                if self._graph_ready():
                    self._discovered_at = now
                elif now - self._startup_t0 > self.startup_timeout_s:
                    self.get_logger().warning(
                        "graph not discovered in time, starting anyway; missing: "
                        + "; ".join(self._graph_missing())
                    )
                    self._discovered_at = now - self.startup_settle_s
            if (
                self._discovered_at is not None
                and now - self._discovered_at >= self.startup_settle_s
            ):
                self._start()
            return
        if self.time_mode == "lockstep":
            now_ns = time.monotonic_ns()
            if self._waiting and now_ns >= self._resend_ns and now_ns < self._deadline_ns:
                # A sample lost before the DDS matches completed: publish it again. Nodes that
                # already have this stamp reject the duplicate, so nothing is computed twice.
                self._publish_sample(sample_time_ns(self.k, self.rate_hz))
                self._resend_ns = now_ns + int(self.resend_period_s * 1e9)
            if self._waiting and now_ns >= self._deadline_ns:
                self.missed_deadlines += 1
                self.get_logger().warning(
                    f"missed deadline at t = {sample_time_ns(self.k, self.rate_hz) * 1e-9:.4f} s:"
                    " the previous wrench until command_watchdog.timeout_s, then the retreat",
                    throttle_duration_sec=1.0,
                )
                self.tau = self.command_gate.wrench(self._gate_arrival_ns())
                self._advance()
            return
        self._realtime_tick()

    # ------------------------------------------------------------------ realtime
    def _realtime_tick(self) -> None:
        assert self._wall_t0 is not None
        elapsed_ns = int((time.monotonic() - self._wall_t0) * 1e9)
        start_ns = self._rt_start_ns
        steps = 0
        # The retreat / hold once fresh commands stopped, else the scheduled command per step.
        fallback = self.command_gate.wrench(self._gate_arrival_ns())
        commanding = self.command_gate.mode == MODE_COMMAND
        step_ns = sample_time_ns(1, self.rate_hz)
        while self.k < self.n_samples and sample_time_ns(self.k, self.rate_hz) <= elapsed_ns:
            due_ns = sample_time_ns(self.k, self.rate_hz)
            late_ns = elapsed_ns - due_ns
            if late_ns > step_ns:
                # Published more than one step after its due time: the tick ran late.
                self.missed_deadlines += 1
            self.max_tick_late_ns = max(self.max_tick_late_ns, late_ns)
            scheduled = self.command_schedule.take(start_ns + due_ns)
            self.tau = scheduled if commanding else fallback
            self._publish_sample(start_ns + due_ns)
            if not self._step_plant(self.k):
                return
            self.k += 1
            steps += 1
        if self.k >= self.n_samples:
            self._finish()

    # ------------------------------------------------------------------ end
    def deadlines(self) -> dict[str, dict[str, Any]]:
        """Missed deadlines per node as the simulator measures them (docs/running.md)."""
        if self.time_mode == "lockstep":
            return {
                NODE_NAME: {
                    "missed": self.missed_deadlines,
                    "cause": f"no /rov/wrench for the sample within wrench_timeout_s ="
                    f" {self.wrench_timeout_s:g} s (previous wrench held)",
                }
            }
        step_ms = 1e3 / self.rate_hz
        period_ms = self.scenario.timing.sample_period_s * 1e3
        delay_ms = self.command_schedule.delay_ns * 1e-6
        late_cause = (
            f"/rov/wrench arrived after its due step (stamp + {delay_ms:.1f} ms of measurement"
            " latency): it acted late"
            if self.command_schedule.delay_ns
            else f"/rov/wrench older than 1 sample period ({period_ms:.1f} ms) on arrival"
            " at the simulator"
        )
        return {
            NODE_NAME: {
                "missed": self.missed_deadlines,
                "cause": f"tick late by > 1 physics step ({step_ms:.1f} ms)",
                "max_late_s": self.max_tick_late_ns * 1e-9,
            },
            self.wrench_source_node or "wrench_source": {
                "missed": self.late_commands,
                "cause": late_cause,
                "received": self.commands_received,
                "max_age_s": self.max_command_age_ns * 1e-9,
            },
        }

    def status(self) -> dict[str, Any]:
        wall = 0.0 if self._wall_t0 is None else time.monotonic() - self._wall_t0
        sim = self.plant.t_s
        if self.error is not None:
            state = "failed"
        elif self._finish_at is not None or self.done:
            state = "finished"
        else:
            state = "running" if self._started else "waiting_for_graph"
        faults = {
            "missed_deadlines": self.missed_deadlines,
            "wrench_refused": self.wrench_refused,
            "wrench_clipped": self.wrench_clipped,
            "wrench_stale": self.wrench_stale,
            "plant_failed": int(self.error is not None),
        }
        return {
            "state": state,
            "faults_flagged": {k: v for k, v in faults.items() if v},
            "time_mode": self.time_mode,
            "scenario": self.scenario.name,
            "seed": self.scenario.seed,
            "samples": self.n_samples,
            "sim_time_s": sim,
            "wall_time_s": wall,
            "missed_deadlines": self.missed_deadlines,
            "deadlines": self.deadlines(),
            # None while waiting for the graph (no wall time yet): JSON has no Infinity.
            "realtime_factor": sim / wall if wall > 0 else (math.inf if self._started else None),
            "ok": self.error is None,
            "error": self.error,
            "wrench_refused": self.wrench_refused,
            "wrench_clipped": self.wrench_clipped,
            "wrench_stale": self.wrench_stale,
            "foreign_wrench_publishers": list(self.foreign_publishers),
            **self.command_gate.status(),
        }

    def _fail(self, text: str) -> None:
        """End the run on a plant failure: error log, ``/sim/status`` saying so, exit code 1."""
        self.error = text
        self.exit_code = 1
        self.get_logger().error(text + "; stopping the simulation")
        self._finish()

    def _finish(self) -> None:
        self._waiting = False
        self._finish_at = time.monotonic() + 0.5  # let the last messages and the status go out
        status = self.monitor.publish_status(final=True)
        self.get_logger().info(
            f"simulation finished: {status['sim_time_s']:.3f} s simulated in "
            f"{status['wall_time_s']:.3f} s wall (realtime factor {status['realtime_factor']:.2f}),"
            f" {status['missed_deadlines']} missed deadlines"
        )

    def close(self) -> None:
        self.plant.close()


def _check_topics(value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(t, str) and t for t in value):
        raise ValueError("must be a list of 'topic' or 'topic:P:S' entries")
    for entry in value:
        parse_startup_topic(entry)
    return list(value)


def _check_limits(value: Any) -> list[float]:
    try:
        limits = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ValueError("must be 6 numbers > 0") from None
    if len(limits) != 6 or not all(math.isfinite(v) and v > 0 for v in limits):
        raise ValueError("must be 6 numbers > 0")
    return limits


# The paper's band (Tab. V; rov_control.cbf_filter.CbfParams' defaults, which the launcher passes
# from the scenario): [delta_2, delta_1] [m].
DEFAULT_BAND_M = (-0.15, -0.08)


def _check_band(value: Any) -> list[float]:
    try:
        band = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ValueError("must be [delta_2, delta_1], two numbers") from None
    if len(band) != 2 or not all(math.isfinite(v) for v in band) or not band[0] < band[1]:
        raise ValueError("must be [delta_2, delta_1], finite, with delta_2 < delta_1")
    return band


def _raise(text: str) -> Any:
    raise ValueError(text)


def main(args: Sequence[str] | None = None) -> None:
    node_main(SimulatorNode, args, NODE_NAME)


if __name__ == "__main__":
    main()
