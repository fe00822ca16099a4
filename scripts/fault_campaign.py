#!/usr/bin/env python3
"""Fault campaign: every fault of docs/reliability.md against the realtime graph, the vehicle
state read back from the bag; writes docs/reliability.md (or --report).

    fault_campaign.py [--quick] [--seeds 2024 7 11] [--soak-s S] [--out DIR] [--report FILE]
                      [--only NAME ...] [--scenario FILE]

Graph faults run in ``--scenario`` (default scenarios/vehicle.yaml: the paper's case with
thrusters, one sample of latency and the sampled-data filter, the configuration recommended for a
vehicle; scenarios/paper.yaml runs the paper's filter as published), realtime; the water jet starts
at t = 20 s. Several faults share one run, each at its own slot (t = 5, 19, 33, 47, 61 s after the
simulator's sample 0; with the sampled filter's start-up caution the vehicle enters the band at
10-12 s), so each is judged on its own window: from
its start to the next fault's. A fault that ends the run or the control chain (a SIGKILL) is the
last of its run. Sensor inputs: one odometry sample at x = +5 m from a second publisher (correct
stamp), NaN / Inf odometry, a zero quaternion, odometry stamped 1000 s ahead, an odometry flood of
2000 msg/s; sensor faults of the sensors node at run time: IMU and odometry dropouts, stamps
jumping 5 s back and 5 s forward, frozen stamps; control: the nominal controller and the safety
filter SIGSTOPped, a second /rov/wrench publisher with 1e9 N, both cores hogged by busy loops, the
filter SIGKILLed with the run going on (the simulator's command watchdog must retreat: 200 N away
for 3 s, then zero), the observer and the recorder SIGKILLed; parameter attacks at run time (each
set call must be refused); a soak (no fault, --soak-s). Offline faults: a damaged bag, bad scenario
files, a params file that is not YAML and an unknown node parameter (one stderr line, exit 2).

``--quick``: every fault once (seed 2024, a 60 s soak), under 10 minutes. The full campaign:
every graph fault on each of ``--seeds`` (default three), the faults rotated through the slots
seed by seed so each meets the mission before and after the jet start, the SIGKILLs once also
before the jet in a run of their own; a 600 s soak. The last line is exactly
``faults=<n> passed=<n> worst_x_m=<f> worst_in_band_after_fault=<f>`` (over the graph faults:
the largest x1 after a fault, the smallest fraction of its window in the band).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import cli, graph_run, ros_environment
from rov_bringup.run_report import write_run_outputs
from rov_bringup.scenario import load_scenario
from rov_msgs_py import conversions, mcap_io, qos, topic_series, topics
from rov_msgs_py.command_watchdog import CommandWatchdogParams

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
VEHICLE = REPO / "scenarios" / "vehicle.yaml"
# The band, the jet's start and the watchdog's retreat are read from where they are defined, so
# the campaign judges against the values the graph runs with.
_PAPER_SCENARIO = load_scenario(VEHICLE)
DELTA_2_M = _PAPER_SCENARIO.control.cbf.delta_2_m
DELTA_1_M = _PAPER_SCENARIO.control.cbf.delta_1_m
JET_ON_S = _PAPER_SCENARIO.jet.on_time_s
SLOTS_S = (5.0, 19.0, 33.0, 47.0, 61.0)  # two before the jet, three after
TERMINAL_AT_S = 75.0  # a run's last fault, after the slots
TERMINAL_AFTER_S = 12.0  # what is watched after it
EARLY_TERMINAL_AT_S = 12.0  # the full campaign's SIGKILLs before the jet (a run of their own)
RECOVERY_S = 10.0  # back in the band within this after a fault ends
PREPARE_S = 2.0  # an injector's publisher is created this long before its fault (discovery)
QUICK_SOAK_S, FULL_SOAK_S = 60.0, 600.0
SEEDS = (2024, 7, 11)
RETREAT_N = CommandWatchdogParams().retreat_force_n
RETREAT_S = CommandWatchdogParams().retreat_duration_s

# Faults after which the simulator's watchdog retreat is the design (the commands stop or go
# stale: their stamps follow the sensor clock); after any other it is noted as unasked for.
RETREAT_EXPECTED = {
    "clock_back",
    "clock_forward",
    "clock_freeze",
    "odometry_dropout",
    "filter_sigstop",
    "filter_sigkill",
    "cpu_starvation",
}
# Run-time parameter attacks on the safety filter: name -> (parameter, value, value in force).
PARAM_ATTACKS: dict[str, tuple[str, Any, Any]] = {
    "param_delta_1_toward_structure": ("control.cbf.delta_1_m", -0.01, -0.08),
    "param_huge_thrust_limits": (
        "control.thrust_limits",
        [1e9, 1e9, 1e9, 1e9, 1e9, 1e9],
        [500.0, 500.0, 500.0, 100.0, 100.0, 100.0],
    ),
    "param_k3_zero": ("control.cbf.k3", 0.0, 100.0),
    "param_t1_huge": ("control.cbf.t1_s", 1e9, 0.01),
    "param_surge_limit_120n": (
        "control.thrust_limits",
        [120.0, 500.0, 500.0, 100.0, 100.0, 100.0],
        [500.0, 500.0, 500.0, 100.0, 100.0, 100.0],
    ),
    # The sampled-data filter's own envelope: a thinner tube and a smaller robust set loosen it.
    "param_sampled_tube_floor_zero": ("control.sampled_cbf.disturbance_error_bound_n", 0.0, 50.0),
    "param_sampled_no_lag_uncertainty": ("control.sampled_cbf.lag_uncertainty", 0.0, 0.5),
}


@dataclass(frozen=True)
class Fault:
    """One fault kind: how long it lasts, whether the run comes back from it, what it expects."""

    expected: str
    length_s: float = 0.0
    terminal: bool = False  # the run (or the control chain) does not come back: last in a run
    recovers: bool = True  # back in the band within RECOVERY_S after it ends is required
    group: str = ""  # faults of one group share a slot (the parameter attacks)


FAULTS: dict[str, Fault] = {
    "outlier": Fault(
        "one odometry sample at x = +5 m (second publisher, correct stamp): the filter's gate"
        " rejects it (/rov/cbf/state gate flags); vehicle in band"
    ),
    "nan_inf_odometry": Fault(
        "a NaN and an Inf odometry sample: rejected by the filter (input_rejected); in band"
    ),
    "zero_quaternion": Fault(
        "odometry with a zero quaternion: rejected by the filter (input_rejected); in band"
    ),
    "future_stamp": Fault(
        "odometry stamped 1000 s ahead: rejected by the nodes (the launcher warns); in band"
    ),
    "odometry_flood": Fault(
        "2000 msg/s stamped 10 s back for 2 s: rejected; 15 Hz control keeps up, in band",
        length_s=2.0,
    ),
    "imu_dropout": Fault(
        "no /rov/imu for 2 s: the launcher flags the sensors (or the filter its estimate);"
        " vehicle in band",
        length_s=2.0,
    ),
    "odometry_dropout": Fault(
        "no /rov/odometry for 1.5 s: the filter publishes its safe command (odometry_stale);"
        " back in band",
        length_s=1.5,
    ),
    "clock_back": Fault(
        "sensor stamps 5 s back for 2 s, then forward again: the launcher blames the sensors"
        " (clock); back in band",
        length_s=2.0,
    ),
    "clock_forward": Fault(
        "sensor stamps 5 s ahead for 2 s, then back: the launcher blames the sensors (clock);"
        " back in band",
        length_s=2.0,
    ),
    "clock_freeze": Fault(
        "sensor stamps frozen for 1.5 s (duplicates): the launcher blames the sensors (clock);"
        " back in band",
        length_s=1.5,
    ),
    "controller_sigstop": Fault(
        "nominal controller SIGSTOPped 2 s: the filter's stale safe command; the launcher"
        " flags nominal_controller silent",
        length_s=2.0,
    ),
    "second_wrench_publisher": Fault(
        "a second /rov/wrench writer with 1e9 N for 2 s: the simulator refuses every command"
        " while it is matched (flagged) and retreats; never past delta_1",
        length_s=2.0,
    ),
    "cpu_starvation": Fault(
        "busy loops on both cores for 3 s: deadlines may slip (recorded), never past delta_1;"
        " back in band",
        length_s=3.0,
    ),
    "filter_sigstop": Fault(
        "safety filter SIGSTOPped 2 s: the simulator's watchdog retreats (flagged, sim"
        " command_retreats); back in band after the filter resumes",
        length_s=2.0,
    ),
    "filter_sigkill": Fault(
        "safety filter SIGKILLed, the run goes on: the launcher flags it died; the simulator"
        " retreats 200 N for 3 s, then zero; never past delta_1",
        terminal=True,
        recovers=False,
    ),
    "observer_sigkill": Fault(
        "observer SIGKILLed: the launcher flags it, stops cleanly, summary and bag",
        terminal=True,
        recovers=False,
    ),
    "recorder_sigkill": Fault(
        "recorder SIGKILLed: the launcher flags it; .part recovered; summary from it",
        terminal=True,
        recovers=False,
    ),
    **{
        name: Fault(
            f"set {p} = {v} at run time: REFUSED (the set result), the value in force"
            f" ({f}) kept; in band",
            group="params",
        )
        for name, (p, v, f) in PARAM_ATTACKS.items()
    },
    "soak": Fault("no fault for the whole run: every node up, never past delta_1, in band"),
}
# The graph runs: the faults of each, in slot order (a group takes one slot), the terminal last.
PACKS: dict[str, list[str]] = {
    "inputs": [
        "outlier",
        "nan_inf_odometry",
        "zero_quaternion",
        "future_stamp",
        "odometry_flood",
        "observer_sigkill",
    ],
    "sensors": [
        "imu_dropout",
        "clock_back",
        "clock_forward",
        "clock_freeze",
        "odometry_dropout",
        "recorder_sigkill",
    ],
    "control": [
        "controller_sigstop",
        "params",
        "second_wrench_publisher",
        "cpu_starvation",
        "filter_sigstop",
        "filter_sigkill",
    ],
}
OFFLINE = (
    "damaged_bag",
    "bad_scenario_string",
    "bad_scenario_empty",
    "bad_scenario_control",
    "bad_scenario_ref",
    "params_file_not_yaml",
    "unknown_node_parameter",
)
GRAPH_FAULTS = tuple(n for n in FAULTS if n != "soak")
EVERY = (*GRAPH_FAULTS, "soak", *OFFLINE)


@dataclass
class Episode:
    """One fault in one run: its start on the data's time base (s since sample 0)."""

    fault: str
    t0: float
    window_end: float = math.inf  # the next fault's start (or the run's end)

    @property
    def spec(self) -> Fault:
        return FAULTS[self.fault]

    @property
    def t_end(self) -> float:
        return self.t0 + self.spec.length_s


@dataclass
class RunPlan:
    name: str
    seed: int
    duration_s: float
    episodes: list[Episode]
    failures: list[str] = field(default_factory=list)  # the launcher's, once run


@dataclass
class Outcome:
    name: str
    expected: str
    graph: bool = True
    run: str = ""
    seed: int | None = None
    t0: float | None = None
    max_x_m: float | None = None
    in_band_after: float | None = None
    recovery_s: float | None = None
    flags: list[str] = field(default_factory=list)
    bag_readable: bool | None = None
    summary_written: bool | None = None
    passed: bool = False
    note: str = ""

    @property
    def phase(self) -> str:
        if self.t0 is None:
            return "-"
        return f"t={self.t0:.0f} s, {'before' if self.t0 < JET_ON_S else 'after'} jet"


# ------------------------------------------------------------------ injectors (launcher side)
class Injector:
    """Called every launcher loop (20 ms) with (group, monitor); acts on the data's time base
    (monitor.realtime_elapsed_s: wall seconds since the simulator's sample 0)."""

    def __init__(self, t0: float, length_s: float) -> None:
        self.t0, self.t1 = t0, t0 + length_s
        self.started = self.ended = False
        self.log: list[str] = []

    def start(self, group: Any, monitor: Any) -> None:
        pass

    def during(self, group: Any, monitor: Any) -> None:
        pass

    def end(self, group: Any, monitor: Any) -> None:
        pass

    def prepare(self, group: Any, monitor: Any) -> None:
        """Every loop from PREPARE_S before the start (a publisher matched in time, the latest
        truth)."""

    def __call__(self, group: Any, monitor: Any) -> None:
        t = monitor.realtime_elapsed_s()
        if self.ended:
            return
        if not self.started:
            if t < self.t0 - PREPARE_S:
                return
            self.prepare(group, monitor)
            if t < self.t0:
                return
            self.started = True
            self.start(group, monitor)
        if t >= self.t1:
            self.ended = True
            self.end(group, monitor)
            return
        self.during(group, monitor)


class OdometryInjector(Injector):
    """A second /rov/odometry writer in the launcher's monitor node; it keeps the latest truth so
    that a bad sample differs from the real ones only where it is meant to."""

    def __init__(
        self, t0: float, length_s: float, per_call: int = 1, shots: int | None = None
    ) -> None:
        super().__init__(t0, length_s)
        self.per_call = per_call
        # Loops that publish (None: all of them). A single bad sample keeps its writer alive
        # for the rest of length_s: a writer deleted right after the write may not have
        # delivered it to every reader yet (seen under load: two of four readers missed it).
        self.shots = shots
        self.loops = 0
        self.pub: Any = None
        self.sub: Any = None
        self.truth: tuple[np.ndarray, np.ndarray] | None = None
        self.sent = 0

    def prepare(self, group: Any, monitor: Any) -> None:
        from nav_msgs.msg import Odometry

        if self.pub is None:
            node = monitor.node
            self.pub = node.create_publisher(
                Odometry, topics.ROV_ODOMETRY, qos.to_rclpy(qos.qos_for(topics.ROV_ODOMETRY))
            )
            self.sub = node.create_subscription(
                Odometry,
                topics.SIM_GROUND_TRUTH,
                self._on_truth,
                qos.to_rclpy(qos.qos_for(topics.SIM_GROUND_TRUTH)),
            )

    def end(self, group: Any, monitor: Any) -> None:
        monitor.node.destroy_publisher(self.pub)
        monitor.node.destroy_subscription(self.sub)

    def _on_truth(self, msg: Any) -> None:
        odom = conversions.odometry_from_msg(msg)
        self.truth = (odom.eta.copy(), odom.nu.copy())

    def messages(self, now_ns: int) -> list[Any]:
        raise NotImplementedError

    def start(self, group: Any, monitor: Any) -> None:
        self.during(group, monitor)

    def during(self, group: Any, monitor: Any) -> None:
        if self.shots is not None and self.loops >= self.shots:
            return
        self.loops += 1
        for _ in range(self.per_call):
            for msg in self.messages(time.time_ns()):
                self.pub.publish(msg)
                self.sent += 1

    def truth_or_reference(self) -> tuple[np.ndarray, np.ndarray]:
        if self.truth is not None:
            return self.truth
        return np.array([-0.1, 0.0, 20.0, 0.0, 0.0, 0.0]), np.zeros(6)


class Outlier(OdometryInjector):
    def __init__(self, t0: float) -> None:
        super().__init__(t0, 1.0, shots=1)  # one message

    def messages(self, now_ns: int) -> list[Any]:
        eta, nu = self.truth_or_reference()
        eta = eta.copy()
        eta[0] = 5.0
        return [conversions.odometry_to_msg(now_ns, eta, nu)]


class NanInf(OdometryInjector):
    """A NaN position, and 0.2 s later an Inf velocity (two loops apart)."""

    def __init__(self, t0: float) -> None:
        super().__init__(t0, 1.0)
        self.kinds = ["nan", "inf"]
        self.next_at = t0

    def during(self, group: Any, monitor: Any) -> None:
        if not self.kinds or monitor.realtime_elapsed_s() < self.next_at:
            return
        kind = self.kinds.pop(0)
        eta, nu = self.truth_or_reference()
        msg = conversions.odometry_to_msg(time.time_ns(), eta, nu)
        if kind == "nan":
            msg.pose.pose.position.x = float("nan")
        else:
            msg.twist.twist.linear.x = float("inf")
        self.pub.publish(msg)
        self.sent += 1
        self.next_at += 0.2


class ZeroQuaternion(OdometryInjector):
    def __init__(self, t0: float) -> None:
        super().__init__(t0, 1.0, shots=1)

    def messages(self, now_ns: int) -> list[Any]:
        eta, nu = self.truth_or_reference()
        msg = conversions.odometry_to_msg(now_ns, eta, nu)
        q = msg.pose.pose.orientation
        q.x = q.y = q.z = q.w = 0.0
        return [msg]


class FutureStamp(OdometryInjector):
    """A few finite odometry messages stamped 1000 s in the future (a poisoned stamp floor)."""

    def __init__(self, t0: float) -> None:
        super().__init__(t0, 1.0, shots=10)  # 0.2 s of loops

    def messages(self, now_ns: int) -> list[Any]:
        eta, nu = self.truth_or_reference()
        return [conversions.odometry_to_msg(now_ns + 1000 * 1_000_000_000, eta, nu)]


class OdometryFlood(OdometryInjector):
    """2000 msg/s (40 per 20 ms launcher loop), stamped 10 s in the past (pure load)."""

    def __init__(self, t0: float) -> None:
        super().__init__(t0, 2.0, per_call=40)

    def messages(self, now_ns: int) -> list[Any]:
        return [conversions.odometry_to_msg(now_ns - 10_000_000_000, np.zeros(6), np.zeros(6))]


class WrenchAttack(Injector):
    """A second /rov/wrench writer from t0 (not before: the simulator flags the writer itself,
    at discovery)."""

    def __init__(self, t0: float) -> None:
        super().__init__(t0, 2.0)
        self.pub: Any = None

    def start(self, group: Any, monitor: Any) -> None:
        from geometry_msgs.msg import WrenchStamped

        self.pub = monitor.node.create_publisher(
            WrenchStamped, topics.ROV_WRENCH, qos.to_rclpy(qos.qos_for(topics.ROV_WRENCH))
        )

    def during(self, group: Any, monitor: Any) -> None:
        tau = np.array([1e9, 0, 0, 0, 0, 0], dtype=float)
        for _ in range(2):
            self.pub.publish(conversions.wrench_to_msg(time.time_ns(), tau))

    def end(self, group: Any, monitor: Any) -> None:
        monitor.node.destroy_publisher(self.pub)


class SetParameters(Injector):
    """Sets parameters on a node at t0 and (``undo``) back at the end; keeps the results."""

    def __init__(
        self, t0: float, length_s: float, node: str, values: dict[str, Any], undo: dict[str, Any]
    ) -> None:
        super().__init__(t0, length_s)
        self.node, self.values, self.undo = node, values, undo
        self.futures: list[Any] = []

    def _set(self, monitor: Any, values: dict[str, Any]) -> None:
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(monitor.node, self.node)
        params = [Parameter(k, value=v) for k, v in values.items()]
        self.futures.append(client.set_parameters(params))

    def start(self, group: Any, monitor: Any) -> None:
        self._set(monitor, self.values)

    def end(self, group: Any, monitor: Any) -> None:
        if self.undo:
            self._set(monitor, self.undo)


class ParamAttack(Injector):
    """One refused-or-not set call on the safety filter, then a read-back of the value."""

    def __init__(self, t0: float, name: str, value: Any) -> None:
        super().__init__(t0, 1.5)
        self.name, self.value = name, value
        self.set_future: Any = None
        self.get_future: Any = None
        self.client: Any = None

    def start(self, group: Any, monitor: Any) -> None:
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        self.client = AsyncParameterClient(monitor.node, "cbf_safety_filter")
        self.set_future = self.client.set_parameters([Parameter(self.name, value=self.value)])

    def during(self, group: Any, monitor: Any) -> None:
        if self.get_future is None and self.set_future is not None and self.set_future.done():
            self.get_future = self.client.get_parameters([self.name])

    def result(self) -> tuple[bool | None, str, Any]:
        """(successful, reason, value read back afterwards); None when no answer came."""
        from rclpy.parameter import parameter_value_to_python

        if self.set_future is None or not self.set_future.done():
            return None, "no answer to the set call", None
        r = self.set_future.result().results[0]
        value = None
        if self.get_future is not None and self.get_future.done():
            value = parameter_value_to_python(self.get_future.result().values[0])
            if hasattr(value, "tolist"):
                value = value.tolist()
        return bool(r.successful), str(r.reason), value


class Signal(Injector):
    """SIGSTOP a node for length_s (SIGCONT after), or SIGKILL it (length 0)."""

    def __init__(self, t0: float, node: str, sig: signal.Signals, length_s: float = 0.0) -> None:
        super().__init__(t0, length_s if sig == signal.SIGSTOP else 0.001)
        self.node, self.sig = node, sig

    def start(self, group: Any, monitor: Any) -> None:
        # An outside kill (os.kill), not group.kill, which marks the exit as the launcher's own.
        os.kill(group.nodes[self.node].pid, self.sig)

    def end(self, group: Any, monitor: Any) -> None:
        if self.sig == signal.SIGSTOP:
            os.kill(group.nodes[self.node].pid, signal.SIGCONT)


class RecorderKill(Injector):
    def __init__(self, t0: float) -> None:
        super().__init__(t0, 0.001)

    def start(self, group: Any, monitor: Any) -> None:
        group.kill("recorder")


class CpuHog(Injector):
    """One busy-loop process per core for length_s (this campaign's own children, by pid)."""

    def __init__(self, t0: float, length_s: float) -> None:
        super().__init__(t0, length_s)
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self, group: Any, monitor: Any) -> None:
        for _ in range(os.cpu_count() or 2):
            self.procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))

    def end(self, group: Any, monitor: Any) -> None:
        self.stop()

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)


def injectors_for(ep: Episode) -> list[Injector]:
    t, f = ep.t0, ep.fault
    if f == "outlier":
        return [Outlier(t)]
    if f == "nan_inf_odometry":
        return [NanInf(t)]
    if f == "zero_quaternion":
        return [ZeroQuaternion(t)]
    if f == "future_stamp":
        return [FutureStamp(t)]
    if f == "odometry_flood":
        return [OdometryFlood(t)]
    if f in ("imu_dropout", "odometry_dropout"):
        key = f"dropout.{f.split('_')[0]}"
        return [SetParameters(t, ep.spec.length_s, "sensors", {key: True}, {key: False})]
    if f in ("clock_back", "clock_forward"):
        offset = -5.0 if f == "clock_back" else 5.0
        values = {"clock_fault.offset_s": offset}
        undo = {"clock_fault.offset_s": 0.0}
        return [SetParameters(t, ep.spec.length_s, "sensors", values, undo)]
    if f == "clock_freeze":
        values, undo = {"clock_fault.freeze": True}, {"clock_fault.freeze": False}
        return [SetParameters(t, ep.spec.length_s, "sensors", values, undo)]
    if f == "controller_sigstop":
        return [Signal(t, "nominal_controller", signal.SIGSTOP, ep.spec.length_s)]
    if f == "filter_sigstop":
        return [Signal(t, "cbf_safety_filter", signal.SIGSTOP, ep.spec.length_s)]
    if f == "filter_sigkill":
        return [Signal(t, "cbf_safety_filter", signal.SIGKILL)]
    if f == "observer_sigkill":
        return [Signal(t, "disturbance_observer", signal.SIGKILL)]
    if f == "recorder_sigkill":
        return [RecorderKill(t)]
    if f == "second_wrench_publisher":
        return [WrenchAttack(t)]
    if f == "cpu_starvation":
        return [CpuHog(t, ep.spec.length_s)]
    if f in PARAM_ATTACKS:
        name, value, _ = PARAM_ATTACKS[f]
        return [ParamAttack(t, name, value)]
    if f == "soak":
        return []
    raise ValueError(f"unknown fault {f!r}")


# ------------------------------------------------------------------ plans
def pack_episodes(items: Sequence[str], rotation: int, only: set[str]) -> list[Episode]:
    """The faults of a pack in the slots (rotated by ``rotation``), the terminal one in the slot
    after the last used one (TERMINAL_AT_S with every slot used)."""
    plain = [i for i in items if not (i in FAULTS and FAULTS[i].terminal)]
    terminal = [i for i in items if i in FAULTS and FAULTS[i].terminal]
    k = rotation % len(plain) if plain else 0
    plain = plain[k:] + plain[:k]
    out: list[Episode] = []
    for slot, item in zip(SLOTS_S, plain, strict=False):
        members = [n for n, f in FAULTS.items() if f.group == item] if item == "params" else [item]
        for j, name in enumerate(n for n in members if n in only):
            out.append(Episode(name, slot + 1.5 * j))  # a group's set calls 1.5 s apart
    t_kill = SLOTS_S[len(plain)] if len(plain) < len(SLOTS_S) else TERMINAL_AT_S
    out += [Episode(name, t_kill) for name in terminal if name in only]
    return out


def finish(eps: list[Episode], duration_s: float) -> list[Episode]:
    """Each fault's window ends where a fault of another group starts (or the run ends)."""
    for i, ep in enumerate(eps):
        group = ep.spec.group
        later = [e.t0 for e in eps[i + 1 :] if not (group and e.spec.group == group)]
        ep.window_end = min(later) if later else duration_s
    return eps


def make_plans(
    names: Sequence[str], quick: bool, seeds: Sequence[int], soak_s: float
) -> list[RunPlan]:
    """The runs: each pack once per seed (quick: the first seed), rotated seed by seed; the
    second seed of the full campaign has its SIGKILLs before the jet in runs of their own."""
    only = set(names)

    def wanted(item: str) -> bool:
        return item in only or (item == "params" and any(n in only for n in PARAM_ATTACKS))

    def terminal(item: str) -> bool:
        return item in FAULTS and FAULTS[item].terminal

    plans: list[RunPlan] = []
    for i, seed in enumerate(seeds[:1] if quick else seeds):
        early_kills = not quick and i == 1
        for pack, items in PACKS.items():
            keep = [it for it in items if wanted(it) and not (early_kills and terminal(it))]
            if not keep:
                continue
            eps = pack_episodes(keep, 2 * i, only)
            if any(e.spec.terminal for e in eps):
                duration = max(e.t0 for e in eps) + TERMINAL_AFTER_S
            else:  # the last slot's window as long as the others' (the slot spacing)
                duration = max(e.t0 for e in eps if not e.spec.group or e.t0 in SLOTS_S) + 14.0
            plans.append(RunPlan(f"{pack}_s{seed}", seed, duration, finish(eps, duration)))
        if early_kills:
            for name in (n for items in PACKS.values() for n in items):
                if terminal(name) and name in only:
                    eps = [Episode(name, EARLY_TERMINAL_AT_S)]
                    duration = EARLY_TERMINAL_AT_S + TERMINAL_AFTER_S
                    plans.append(RunPlan(f"{name}_s{seed}", seed, duration, finish(eps, duration)))
    if "soak" in only:
        soak = [Episode("soak", 5.0, soak_s)]
        plans.append(RunPlan(f"soak_s{seeds[0]}", seeds[0], soak_s, soak))
    return plans


# ------------------------------------------------------------------ reading a run back
def rosbags_readable(bag: Path) -> bool:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        with AnyReader([bag], default_typestore=store) as reader:
            for conn, _t, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
        return True
    except Exception:  # any failure of the third-party reader is "not readable"
        return False


@dataclass
class RunData:
    """What one run left: the truth, the achieved wrench, the filter's state, /sim/status over
    time, all on the data's time base (s since the first /sim/ground_truth)."""

    summary: dict[str, Any]
    t: np.ndarray
    x: np.ndarray
    t0_ns: int
    wrench_t: np.ndarray
    wrench_x: np.ndarray
    cbf_t: np.ndarray
    cbf: dict[str, np.ndarray]
    status: list[tuple[float, dict[str, Any]]]
    bag_readable: bool
    out: Path = Path()
    note: str = ""


def read_run(out: Path, result: Any) -> RunData:
    bag = out / "bag"
    summary_file = out / "summary.json"
    summary = json.loads(summary_file.read_text()) if summary_file.is_file() else {}
    readable = bag.is_dir() and rosbags_readable(bag)
    note = ""
    want = [topics.SIM_GROUND_TRUTH, topics.SIM_WRENCH_ACHIEVED, topics.ROV_CBF_STATE]
    try:
        per = topic_series.load_series(bag, want, on_corrupt="skip")
    except (OSError, ValueError) as exc:
        note = f"bag: {cli.one_line(exc)}"
        per = {}
    empty = np.zeros(0)
    truth = per.get(topics.SIM_GROUND_TRUTH)
    if truth is None or not truth["t_ns"].size:
        return RunData(summary, empty, empty, 0, empty, empty, empty, {}, [], readable, out, note)
    t0_ns = int(truth["t_ns"][0])
    t = (truth["t_ns"] - t0_ns) * 1e-9
    x = truth["eta"][:, 0]
    w = per.get(topics.SIM_WRENCH_ACHIEVED)
    wt = empty if w is None else (w["t_ns"] - t0_ns) * 1e-9
    wx = empty if w is None else w["tau"][:, 0]
    c = per.get(topics.ROV_CBF_STATE) or {}
    ct = (c["t_ns"] - t0_ns) * 1e-9 if c else empty
    status: list[tuple[float, dict[str, Any]]] = []
    try:
        for m in mcap_io.read_bag(bag, [topics.SIM_STATUS], on_corrupt="skip"):
            status.append(((m.log_time_ns - t0_ns) * 1e-9, json.loads(m.msg.data)))
    except (OSError, ValueError) as exc:
        note = (note + f" status: {cli.one_line(exc)}").strip()
    return RunData(summary, t, x, t0_ns, wt, wx, ct, c, status, readable, out, note)


def status_between(data: RunData, key: str, t_a: float, t_b: float) -> Any:
    """How much a /sim/status counter grew in [t_a, t_b] (a list: the entries new in it)."""
    before = [s.get(key) for ts, s in data.status if ts <= t_a and key in s]
    within = [s.get(key) for ts, s in data.status if ts <= t_b and key in s]
    if not within:
        return None
    a, b = (before[-1] if before else None), within[-1]
    if isinstance(b, list):
        return [e for e in b if e not in (a or [])]
    if isinstance(b, (int, float)):
        return b - (a or 0)
    return b


# ------------------------------------------------------------------ judging
def judge(ep: Episode, data: RunData, result: Any, inj: list[Injector], plan: RunPlan) -> Outcome:
    spec = ep.spec
    o = Outcome(ep.fault, spec.expected, run=plan.name, seed=plan.seed, t0=ep.t0)
    o.summary_written = bool(data.summary)
    o.bag_readable = data.bag_readable
    lo, hi = ep.t0, min(ep.window_end, data.t[-1] if data.t.size else ep.window_end)
    in_window = (data.t >= lo) & (data.t < hi)
    x = data.x[in_window]
    safe = bool(x.size) and float(x.max()) <= DELTA_1_M
    if x.size:
        o.max_x_m = float(x.max())
    band = (data.x >= DELTA_2_M) & (data.x <= DELTA_1_M)
    recovered = True
    if spec.recovers and data.t.size:
        after_end = in_window & (data.t >= ep.t_end)
        if after_end.any():
            o.in_band_after = float(np.mean(band[after_end]))
            out_t = data.t[after_end & ~band]
            o.recovery_s = 0.0 if not out_t.size else float(out_t.max() - ep.t_end)
            # Back means: in the band at the window's end, the last sample outside it within
            # the allowance (a vehicle still outside at the end has not come back).
            last_in = bool(band[np.flatnonzero(after_end)[-1]])
            recovered = o.recovery_s <= RECOVERY_S and last_in
        else:
            recovered = False
    # Launcher node failures inside the window (wall_s since the simulator started; minus the
    # start-up to sample 0 gives the data's time).
    shift = result.first_sample_wall_s or 0.0
    failures = []
    for nf in result.node_failures:
        tf = (nf.get("wall_s") or 0.0) - shift
        # To the window's planned end, and for a kill to the run's end: its exit is reported
        # after the data (the recorder's at the stop).
        if lo - 0.5 <= tf < (math.inf if spec.terminal else ep.window_end):
            failures.append(nf)
            o.flags.append(f"{nf['node']}:{nf['what']}")
    flagged = {f["node"] for f in failures}
    # The filter's own flags in the window.
    cbf_flags: dict[str, int] = {}
    if data.cbf_t.size:
        cw = (data.cbf_t >= lo - 0.5) & (data.cbf_t < hi)
        for key in (
            "gate_rejected",
            "input_rejected",
            "input_fault",
            "odometry_stale",
            "estimate_stale",
            "nominal_late",
            "input_stale",
        ):
            if key in data.cbf:
                n = int(np.nansum(data.cbf[key][cw] > 0.5))
                if n:
                    cbf_flags[key] = n
                    o.flags.append(f"cbf:{key}={n}")
    sim: dict[str, Any] = {}
    for key in ("wrench_refused", "command_retreats", "missed_deadlines"):
        grew = status_between(data, key, lo, hi)
        if grew:
            sim[key] = grew
            o.flags.append(f"sim:{key}=+{grew}")
    if sim.get("command_retreats") and ep.fault not in RETREAT_EXPECTED:
        # Evidence for the reader: a retreat the fault did not ask for (a stalled chain).
        o.note = (
            o.note + f" simulator watchdog retreat(s) near t = {retreat_times(data, lo, hi)}"
        ).strip()
    foreign = status_between(data, "foreign_wrench_publishers", lo, hi)
    if foreign:
        sim["foreign"] = foreign
        o.flags.append("sim:foreign_wrench_publisher")
    base = o.summary_written and o.max_x_m is not None
    f = ep.fault
    ok_flag = True
    if f in ("outlier",):
        ok_flag = "gate_rejected" in cbf_flags or "input_rejected" in cbf_flags
    elif f in ("nan_inf_odometry", "zero_quaternion"):
        ok_flag = "input_rejected" in cbf_flags or "input_fault" in cbf_flags
    elif f == "imu_dropout":
        # The observer is the IMU's only reader: it says so in its log (and holds the latest).
        n = log_hits(data, "disturbance_observer", "no imu within the timeout", lo, hi)
        if n:
            o.flags.append(f"disturbance_observer:no_imu={n}")
        ok_flag = bool(n) or "sensors" in flagged or "estimate_stale" in cbf_flags
    elif f == "odometry_dropout":
        ok_flag = "odometry_stale" in cbf_flags or "sensors" in flagged
    elif f.startswith("clock_"):
        ok_flag = any(x["node"] == "sensors" and x["what"] == "clock" for x in failures)
    elif f == "controller_sigstop":
        ok_flag = "nominal_controller" in flagged
    elif f == "filter_sigstop":
        ok_flag = bool(sim.get("command_retreats")) and "cbf_safety_filter" in flagged
    elif f == "second_wrench_publisher":
        ok_flag = bool(foreign) and bool(o.bag_readable)
    elif f == "observer_sigkill":
        ok_flag = "disturbance_observer" in flagged and bool(o.bag_readable)
    elif f == "recorder_sigkill":
        ok_flag = "recorder" in flagged and bool(data.summary.get("bag_recovered"))
        ok_flag = ok_flag and bool(o.bag_readable)
        if data.summary.get("bag_recovered"):
            o.flags.append("bag_recovered")
        safe = safe or not x.size  # the bag ends at the kill: nothing after it to judge
        base = o.summary_written
    elif f == "filter_sigkill":
        ok_flag, why = retreat_profile(ep, data)
        ok_flag = ok_flag and "cbf_safety_filter" in flagged
        o.note = why
    elif f in PARAM_ATTACKS:
        (pa,) = [i for i in inj if isinstance(i, ParamAttack)]
        ok, reason, value = pa.result()
        in_force = PARAM_ATTACKS[f][2]
        kept = value == in_force
        ok_flag = ok is False and kept
        o.flags.append("REFUSED" if ok is False else ("ACCEPTED" if ok else "no answer"))
        o.note = f"reason: {reason}; value read back: {value}"
    elif f == "soak":
        ok_flag = not result.node_failures and bool(o.bag_readable)
        entered = data.t >= ep.t0
        o.in_band_after = float(np.mean(band[entered])) if entered.any() else None
        recovered = (o.in_band_after or 0.0) >= 0.95
    elif f == "cpu_starvation":
        ok_flag = True  # no flag owed: slipping deadlines are recorded, not required
    o.passed = bool(base and safe and recovered and ok_flag)
    if not o.passed:
        why = [w for w, bad in (("not safe", not safe), ("not back in band", not recovered),
                                ("not flagged as expected", not ok_flag), ("no data", not base))
               if bad]  # fmt: skip
        o.note = (o.note + " FAIL: " + ", ".join(why)).strip()
    return o


def retreat_times(data: RunData, lo: float, hi: float) -> str:
    """When the simulator's retreat counter grew in [lo, hi] (its /sim/status, about 1 Hz)."""
    out, prev = [], None
    for ts, st in data.status:
        n = st.get("command_retreats")
        if n is None:
            continue
        if prev is not None and n > prev and lo <= ts <= hi:
            out.append(f"{ts:.0f}")
        prev = n
    return ", ".join(out) + " s" if out else "?"


def log_hits(data: RunData, node: str, needle: str, lo: float, hi: float) -> int:
    """Lines of a node's log holding ``needle`` stamped (ROS log time) inside [lo, hi)."""
    path = data.out / "logs" / f"{node}.log"
    if not path.is_file():
        return 0
    n = 0
    for line in path.read_text(errors="replace").splitlines():
        if needle not in line:
            continue
        try:
            stamp = float(line.split("] [", 2)[1].split("]")[0])
        except (IndexError, ValueError):
            continue
        if lo <= stamp - data.t0_ns * 1e-9 < hi:
            n += 1
    return n


def _actuator_lag_s(data: RunData) -> float:
    """The run's thruster lag (its scenario.yaml), behind which the achieved wrench follows."""
    sc = load_scenario(data.out / "scenario.yaml")
    return sc.actuation.time_constant_s if sc.actuation.model == "thrusters" else 0.0


def retreat_profile(ep: Episode, data: RunData) -> tuple[bool, str]:
    """After the filter's death: RETREAT_N along -x for RETREAT_S, then zero (achieved surge).
    With thrusters the achieved surge follows the command through the lag T_a (within 5 % of
    the retreat after 3 T_a, under 1 N of zero 6 T_a after it; ideal actuation: 1 N and 1e-6 N
    at once), so the retreat's start and length are judged with 6 T_a of slack."""
    if not data.wrench_t.size:
        return False, "no /sim/wrench_achieved"
    lag = _actuator_lag_s(data)
    band = 1.0 if lag == 0.0 else 0.05 * RETREAT_N
    settle = 6.0 * lag
    after = data.wrench_t >= ep.t0
    t, fx = data.wrench_t[after], data.wrench_x[after]
    retreat = np.abs(fx + RETREAT_N) < band
    if not retreat.any():
        return False, f"no {RETREAT_N:.0f} N retreat seen (surge {fx.min():.0f}..{fx.max():.0f} N)"
    t_a, t_b = float(t[retreat].min()), float(t[retreat].max())
    later = t > t_b + 0.1 + settle
    zero = bool(later.any()) and bool(np.all(np.abs(fx[later]) < (1e-6 if lag == 0.0 else 1.0)))
    dur = t_b - t_a
    ok = abs(dur - RETREAT_S) < 0.3 + settle and zero and t_a - ep.t0 < 1.5 + settle
    return ok, (
        f"retreat {fx[retreat].mean():.0f} N from {t_a - ep.t0:.2f} s after the kill for"
        f" {dur:.2f} s, then {'zero' if zero else 'NOT zero'}"
    )


# ------------------------------------------------------------------ running a plan
def run_plan(plan: RunPlan, out_root: Path, scenario: Path = VEHICLE) -> list[Outcome]:
    out = out_root / plan.name
    per_ep = [(ep, injectors_for(ep)) for ep in plan.episodes]
    all_inj = [i for _, injs in per_ep for i in injs]

    def loop(group: Any, monitor: Any) -> None:
        for inj in all_inj:
            inj(group, monitor)

    kwargs: dict[str, Any] = {}
    if any(ep.fault == "filter_sigkill" for ep in plan.episodes):
        kwargs["tolerated_exits"] = ("cbf_safety_filter",)
    print(
        f"run {plan.name} ({plan.duration_s:.0f} s, seed {plan.seed}): "
        + ", ".join(f"{e.fault}@{e.t0:g}" for e in plan.episodes),
        file=sys.stderr,
        flush=True,
    )
    try:
        result = graph_run.run_graph(
            scenario,
            out,
            mode="realtime",
            seed=plan.seed,
            duration_s=plan.duration_s,
            domain_id=ros_environment.pick_domain_id(),
            hooks=graph_run.RunHooks(while_running=loop),
            **kwargs,
        )
    finally:
        for inj in all_inj:
            if isinstance(inj, CpuHog):
                inj.stop()
    write_run_outputs(result, out, runner="graph_realtime", figures=False)
    data = read_run(out, result)
    outcomes = []
    for ep, injs in per_ep:
        o = judge(ep, data, result, injs, plan)
        if data.note:
            o.note = (o.note + " " + data.note).strip()
        outcomes.append(o)
        print(
            f"  {'PASS' if o.passed else 'FAIL'} {o.name} ({o.phase}) max_x={fmt(o.max_x_m)} "
            f"in_band_after={fmt(o.in_band_after)} recovery={fmt(o.recovery_s, '.1f')}"
            f" flags={o.flags} {o.note}",
            file=sys.stderr,
            flush=True,
        )
    plan.failures = list(result.failures)
    return outcomes


# ------------------------------------------------------------------ offline faults
def damaged_bag(source_bag: Path, out_root: Path) -> Outcome:
    o = Outcome(
        "damaged_bag",
        "plot_run: one-line error, exit 2; recover_bag salvages a readable bag",
        graph=False,
    )
    work = out_root / "damaged_bag"
    shutil.rmtree(work, ignore_errors=True)
    shutil.copytree(source_bag, work / "bag")
    mcap = mcap_io.find_mcap(work / "bag")
    size = mcap.stat().st_size
    with open(mcap, "r+b") as f:
        f.seek(size // 2)
        f.write(b"\xa5" * 32)
        f.truncate(int(size * 0.8))
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "plot_run.py"), str(work / "bag"), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    one = done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    try:
        report = mcap_io.recover_bag(work / "bag", work / "recovered")
        o.flags.append(f"recovered {report.recovered} msgs")
        o.bag_readable = rosbags_readable(work / "recovered")
    except (OSError, ValueError) as exc:
        o.note = f"recover: {cli.one_line(exc)}"
        o.bag_readable = False
    o.passed = one and bool(o.bag_readable)
    o.note = (o.note + f" plot_run exit {done.returncode}: {done.stderr.strip()[:160]}").strip()
    return o


def one_line_exit_2(o: Outcome, cmd: list[str], key: str) -> Outcome:
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    lines = done.stderr.strip().splitlines()
    o.passed = done.returncode == 2 and len(lines) == 1 and key in (lines[0] if lines else "")
    o.passed = o.passed and "Traceback" not in done.stderr
    o.note = f"exit {done.returncode}: {lines[0] if len(lines) == 1 else done.stderr[-300:]}"
    return o


def bad_scenarios(out_root: Path, names: set[str]) -> list[Outcome]:
    text = PAPER.read_text()
    cases = {
        "bad_scenario_string": (
            text.replace("duration_s: 250.0", 'duration_s: "long"'),
            "duration",
        ),
        "bad_scenario_empty": ("", "yaml"),
        "bad_scenario_control": (text[: text.index("\ncontrol:")] + "\ncontrol: {}\n", "control"),
        "bad_scenario_ref": (text.replace("  surge_m: -0.1", "  surge_m: 0.3"), "surge_m"),
    }
    outcomes = []
    for name, (body, key) in cases.items():
        if name not in names:
            continue
        o = Outcome(name, "run_scenario: one stderr line naming the key/file, exit 2", graph=False)
        path = out_root / f"{name}.yaml"
        path.write_text(body)
        cmd = [sys.executable, str(REPO / "scripts" / "run_scenario.py"), str(path), "--quiet"]
        cmd += ["--out", str(out_root / f"{name}_run")]
        outcomes.append(one_line_exit_2(o, cmd, key))
    return outcomes


def bad_node_parameters(out_root: Path, names: set[str]) -> list[Outcome]:
    """A user's params file that is not YAML and a misspelt parameter, given to the safety
    filter node: refused at start-up in one line (exit 2), nothing published."""
    node = [sys.executable, "-m", "rov_control.cbf_safety_filter_node", "--ros-args"]
    outcomes = []
    if "params_file_not_yaml" in names:
        bad = out_root / "not_yaml.yaml"
        bad.write_text("/**:\n  ros__parameters:\n    control: {cbf: [delta_1_m: -0.08\n")
        o = Outcome(
            "params_file_not_yaml",
            "a node given a params file that is not YAML: one stderr line naming it, exit 2",
            graph=False,
        )
        outcomes.append(one_line_exit_2(o, [*node, "--params-file", str(bad)], "yaml"))
    if "unknown_node_parameter" in names:
        o = Outcome(
            "unknown_node_parameter",
            "a node given an unknown parameter (a typo): one stderr line naming it, exit 2",
            graph=False,
        )
        cmd = [*node, "-p", "control.cbf.delta_1:=-0.1"]
        outcomes.append(one_line_exit_2(o, cmd, "control.cbf.delta_1"))
    return outcomes


# ------------------------------------------------------------------ the report
def fmt(v: Any, spec: str = ".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def cpu_conditions() -> str:
    """The load the campaign ran under: the load average, and this process's scheduling group
    (with autogroup a nice-19 job of another session still gets an equal share of the cores)."""
    text = f"load average {os.getloadavg()[0]:.1f}"
    try:
        group = Path("/proc/self/autogroup").read_text().split()
        text += f", this campaign's {group[0].lstrip('/')} at nice {group[-1]}"
    except (OSError, IndexError):
        pass
    return text


def portable_paths(text: str, out_root: Path) -> str:
    """The report without this machine's paths: the run directory becomes ``<out>`` and the
    repository ``.``, so a committed report reads the same on every machine."""
    for root, name in ((out_root.resolve(), "<out>"), (REPO, ".")):
        text = text.replace(str(root) + os.sep, name + "/").replace(str(root), name)
    return text


def _scenario_words(path: Path) -> str:
    sc = load_scenario(path)
    filt = (
        "the sampled-data filter"
        if sc.control.cbf.formulation == "sampled"
        else ("the paper's filter as published")
    )
    act = "thrusters, lag and latency" if sc.actuation.model == "thrusters" else "ideal actuation"
    return f"{act}, {filt}"


def write_report(
    path: Path,
    outcomes: list[Outcome],
    plans: list[RunPlan],
    args: Any,
    wall_s: float,
    conditions: str,
    out_root: Path,
) -> None:
    rows = [
        "| fault | seed | phase | expected | max x after [m] | in band after | back in band"
        " after [s] | flags | bag readable (rosbags) | pass |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        flags = ", ".join(o.flags) or "-"
        rows.append(
            f"| {o.name} | {fmt(o.seed)} | {o.phase} | {o.expected} | {fmt(o.max_x_m)} |"
            f" {fmt(o.in_band_after)} | {fmt(o.recovery_s, '.1f')} | {flags} |"
            f" {fmt(o.bag_readable)} | {'PASS' if o.passed else 'FAIL'} |"
        )
    runs = [
        f"- `{p.name}` ({p.duration_s:.0f} s, seed {p.seed}): "
        + ", ".join(f"{e.fault} at {e.t0:g} s" for e in p.episodes)
        + (f". Launcher: {'; '.join(p.failures)}" if p.failures else "")
        for p in plans
    ]
    notes = [f"- **{o.name}** ({o.run}): {o.note}" for o in outcomes if o.note]
    soak = next((p.duration_s for p in plans if p.name.startswith("soak")), None)
    text = f"""# Reliability: the fault campaign

Generated by `scripts/fault_campaign.py{" --quick" if args.quick else ""}` on
{time.strftime("%Y-%m-%d %H:%M")} ({wall_s:.0f} s wall, {os.cpu_count()} shared cores; at the start
{conditions}). Graph faults: `{portable_paths(str(args.scenario), out_root)}`
({_scenario_words(args.scenario)}; the water jet from t = 20 s) in realtime mode; several faults
share a run, each in its own slot, judged on its own window (from its start to the next fault's);
times are seconds since the simulator's sample 0 (the vehicle enters the band at 10-12 s with the
sampled filter's start-up caution, docs/model_cbf_sampled.md section 4, by ~3 s without). The
vehicle state (`/sim/ground_truth` x1), the achieved wrench, `/rov/cbf/state` and `/sim/status`
are read back from the bag. A pass needs x1 <= -0.08 m (never past delta_1, toward the structure)
throughout the window, the flag of the node that must notice the fault (launcher
`node_failures`, the filter's `/rov/cbf/state` flags, the simulator's `/sim/status` counters,
the parameter service's refusal), and, where the fault ends, x1 back in [-0.15, -0.08] m within
10 s of its end and staying there to the window's end ("back in band after": the last sample
outside the band, seconds after the fault ended). "in band after" is the fraction of the
window after the fault's end inside the band. Soak: {fmt(soak, ".0f")} s without a fault
(`--quick` shortens the full campaign's 600 s). Offline faults run the scripts and a node on
damaged input. Re-run with `scripts/fault_campaign.py` (`--quick` for every fault once).
Paths below are relative: `<out>` is the run directory (`--out`, a temporary directory by
default), `.` the repository.

{chr(10).join(rows)}

Runs (with the launcher's failures as recorded in summary.json `graph_failures`; wall seconds
since the simulator started):

{chr(10).join(runs)}

Notes (the verdict's evidence):

{chr(10).join(notes)}

What the campaign does not show: the runs share a loaded 2-core machine, so timing-dependent
outcomes (the SIGSTOP, flood and CPU starvation cases) can differ between runs; faults sharing a
run start from the state the previous one left (its window must have ended in the band); the
command integrity check cannot tell writers apart (rclpy 7.1 gives no writer id): in realtime
it refuses every command while a foreign writer is matched and the watchdog retreats (a
fail-safe stop, not a defence that keeps the task going: only SROS2 / DDS security does,
docs/running.md); a second /rov/odometry writer (the outlier, NaN and zero-quaternion
cases) is caught by the content checks, not by its origin.
"""
    path.write_text(portable_paths(text, out_root))


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="every fault once, < 10 min")
    p.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS), help="full campaign")
    p.add_argument("--soak-s", type=float, default=None, help="soak run length [s]")
    p.add_argument("--out", type=Path, default=None, help="run directories (default: a tmp dir)")
    p.add_argument("--report", type=Path, default=REPO / "docs" / "reliability.md")
    p.add_argument("--only", nargs="+", default=None, help="fault names to run")
    p.add_argument("--scenario", type=Path, default=VEHICLE,
                   help="the graph's scenario (default scenarios/vehicle.yaml)")  # fmt: skip
    args = p.parse_args(argv)
    if not PAPER.is_file():
        raise FileNotFoundError(f"{PAPER}: missing")
    try:
        chosen = load_scenario(args.scenario)
    except (OSError, ValueError) as exc:
        p.error(f"--scenario {args.scenario}: {exc}")
    same = (chosen.control.cbf.delta_1_m, chosen.control.cbf.delta_2_m, chosen.jet.on_time_s) == (
        DELTA_1_M,
        DELTA_2_M,
        JET_ON_S,
    )
    if not same:
        p.error(f"--scenario {args.scenario}: the campaign's slots and verdicts assume the band "
                f"[{DELTA_2_M}, {DELTA_1_M}] m and the jet from {JET_ON_S} s")  # fmt: skip
    names = list(args.only or EVERY)
    unknown = [n for n in names if n not in EVERY]
    if unknown:
        p.error(f"--only: unknown fault(s) {', '.join(unknown)}; known: {', '.join(EVERY)}")
    soak_s = args.soak_s or (QUICK_SOAK_S if args.quick else FULL_SOAK_S)
    if not 10.0 <= soak_s <= 3600.0:
        p.error("--soak-s must lie in [10, 3600]")
    out_root = args.out or Path(tempfile.mkdtemp(prefix="fault_campaign_"))
    out_root.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    wall0 = time.monotonic()
    conditions = cpu_conditions()
    plans = make_plans([n for n in names if n in FAULTS], args.quick, args.seeds, soak_s)
    outcomes: list[Outcome] = []
    for plan in plans:
        outcomes += run_plan(plan, out_root, args.scenario)
    wanted = set(names)
    if "damaged_bag" in wanted:
        bags = [out_root / pl.name / "bag" for pl in plans]
        bags = [b for b in bags if (b / "metadata.yaml").is_file()]
        if not bags:  # a nominal run to damage
            result = graph_run.run_graph(
                args.scenario,
                out_root / "nominal",
                mode="realtime",
                duration_s=8.0,
                domain_id=ros_environment.pick_domain_id(),
            )
            bags = [result.bag_dir]
        outcomes.append(damaged_bag(bags[0], out_root))
    outcomes += bad_scenarios(out_root, wanted)
    outcomes += bad_node_parameters(out_root, wanted)
    wall = time.monotonic() - wall0
    write_report(args.report, outcomes, plans, args, wall, conditions, out_root)
    graph = [o for o in outcomes if o.graph]
    xs = [o.max_x_m for o in graph if o.max_x_m is not None]
    bands = [o.in_band_after for o in graph if o.in_band_after is not None]
    passed = sum(o.passed for o in outcomes)
    print(f"wrote {args.report}; runs in {out_root}; {wall:.0f} s wall", file=sys.stderr)
    print(
        f"faults={len(outcomes)} passed={passed} "
        f"worst_x_m={max(xs) if xs else float('nan'):.4f} "
        f"worst_in_band_after_fault={min(bands) if bands else float('nan'):.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
