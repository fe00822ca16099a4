"""cbf_safety_filter node: adaptive HOCBF filter eq. (18)-(25) + thrust limits (docs/decisions.md,
topics, 6.9).

Inputs, paired by stamp t_k (:mod:`rov_msgs_py.sample_sync`): ``/rov/odometry`` (x1 = N position,
x2 = surge velocity u) and ``/rov/wrench_nominal`` (plus ``/rov/disturbance_estimate`` when
``control.cbf.use_disturbance_estimate`` is on). The computation is
``rov_control.control_chain.FilterStage.step``, the call the in-process runner makes; in
``control.mode`` ``nominal`` / ``observer_open_loop`` the command passes through clipped to the
thrust limits. Outputs: ``/rov/wrench`` (stamped t_k, never NaN) and ``/rov/cbf/state``
(``rov_interfaces/msg/CbfState``, built by ``rov_msgs_py.cbf_state.to_msg``, header stamp t_k).

Faults and degraded modes (docs/nodes.md, "The safety filter as the last line of defence"):

* every odometry sample is acted on within ``nominal_deadline_s`` of its arrival (steady clock;
  0.02 s in realtime, 5 s on sim time so that lockstep stays deterministic): a late nominal is
  replaced by the last one (at most ``nominal_hold_s`` old) or zero, flag ``nominal_late``; a
  late estimate by the last one (``estimate_hold_s``) or the worst-case bound
  ``control.surge_disturbance_bound_n`` toward the structure, flag ``estimate_stale``;
* non-finite inputs and stamps implausible against the node's clock (more than
  ``future_stamp_tolerance_s`` ahead, ``stamp_window_s`` behind) never reach the synchroniser
  and set ``input_rejected``; a sample whose nominal was rejected as non-finite and then missed
  the deadline is flagged ``input_fault = 1`` as well;
* no odometry accepted for ``odometry_timeout_s`` (from its arrival: steady clock in realtime,
  sim time in lockstep): every ``staleness_check_period_s`` the documented safe command, the
  retreat along body -x (away from the structure) and then the hold of ``control.fallback``
  (zero thrust is not safe near the structure: before the jet the environment pushes toward
  it), is published stamped with the node clock, with ``odometry_stale = 1``,
  ``input_stale = 1``, ``fallback_active = 1`` and NaN barrier values on ``/rov/cbf/state``;
  after an odometry sample was rejected (a stamp out of range, a non-finite value) the same
  happens once no odometry was accepted for ``rejected_odometry_timeout_s`` (0.1 s, 1.5 sample
  periods): the previous command, which may push toward the structure, must not act for the
  whole ``odometry_timeout_s`` (measured: a sensor clock 5 s ahead held +500 N for 0.6 s and the
  bow crossed the face);
* an odometry sample the plausibility gate does not believe (rov_control.input_gate: a jump
  against the filter's prediction, a stamp that does not advance) is not filtered: the retreat
  is commanded for it, gamma and the filter's state do not move, ``gate_rejected``,
  ``gate_reason`` and ``gate_jump`` say why, with a log line (throttled) and /diagnostics.

Each degraded mode logs one line per transition, not per sample.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rov_msgs_py import cbf_state, conversions, stamps, topics
from rov_msgs_py.command_watchdog import ModeTransitions
from rov_msgs_py.diagnostics import ERROR, WARN, Condition, NodeHealth
from rov_msgs_py.node_health import NodeDiagnostics
from rov_msgs_py.node_io import ReceiverClock, contract_publisher, synced_subscriber
from rov_msgs_py.node_parameters import (
    LOCKSTEP_SYNC_TIMEOUT_S,
    REALTIME_MAX_SAMPLE_AGE_S,
    REALTIME_NOMINAL_DEADLINE_S,
    REALTIME_SYNC_TIMEOUT_S,
    ConfigError,
    build,
    check_non_negative,
    check_positive,
    declare_sample_rate,
    declare_stamp_checks,
    declare_tree,
    declare_value,
)
from rov_msgs_py.node_runtime import node_main, node_options
from rov_msgs_py.runtime_params import RuntimeParameters
from rov_msgs_py.sample_sync import (
    REJECT_DUPLICATE,
    REJECT_LATE,
    StampSynchronizer,
    SyncedSample,
    sample_time_s,
)

from rov_control.cbf_filter import QP_NOT_SOLVED, QP_SOLVED, CbfDiagnostics, CbfParams
from rov_control.cbf_sampled import SampledCbfParams
from rov_control.control_chain import FilterStage
from rov_control.controller_params import ControlParams, FallbackParams
from rov_control.input_gate import ACCEPTED, REASONS, GateResult, InputGateParams
from rov_control.observer import ObserverParams
from rov_control.surge_model import SurgeModelParams

NODE_NAME = "cbf_safety_filter"
MAX_FAULT_STAMPS = 64  # stamps of rejected non-finite nominals remembered for input_fault
# Degraded modes: each one a flag of /rov/cbf/state and a log line per transition.
DEGRADED_MODES: dict[str, str] = {
    "nominal_late": "no nominal wrench within nominal_deadline_s; acting on the last nominal "
    "(at most nominal_hold_s old) or zero",
    "estimate_stale": "no disturbance estimate within nominal_deadline_s; using the last one "
    "(at most estimate_hold_s old) or the worst-case bound control.surge_disturbance_bound_n",
    "odometry_stale": "no odometry accepted for odometry_timeout_s; publishing the safe command "
    "(zero wrench)",
    "input_rejected": "input messages rejected (non-finite, implausible stamp, out of order)",
}
# /diagnostics conditions (rov_msgs_py.diagnostics): the degraded modes plus the QP's health;
# input_rejected is reported by the rejection counts themselves.
HEALTH_CONDITIONS: dict[str, Condition] = {
    "odometry_stale": Condition(ERROR, "odometry stale: publishing the safe command"),
    "nominal_late": Condition(WARN, "nominal wrench late: acting on the last one or zero"),
    "estimate_stale": Condition(WARN, "disturbance estimate stale: last one or worst case"),
    "qp_not_solved": Condition(WARN, "last QP not solved: closed-form clip used"),
    "cbf_infeasible": Condition(WARN, "CBF constraints infeasible within the thrust limits"),
    "input_fault": Condition(WARN, "last sample had a faulty (non-finite) input"),
    "fallback": Condition(ERROR, "untrusted odometry: the retreat / hold is commanded"),
    "operability_alarm": Condition(
        WARN,
        "operability alarm: the band cannot be held with the measured disturbance; the "
        "vehicle holds off the structure",
    ),
}


def _stamped_wrench(msg: Any) -> tuple[int, np.ndarray]:
    return conversions.wrench_from_msg(msg)


def state_values(
    t_s: float,
    diag: CbfDiagnostics | None,
    u_nom: float,
    u_safe: float,
    input_stale: bool,
    input_fault: bool,
    gate: GateResult | None = None,
    fallback: str | None = None,
) -> dict[str, float]:
    """The /rov/cbf/state mapping; without a filter step (pass-through, safe command, an
    untrusted sample) the barrier entries are NaN, as in the in-process runner's series. A
    diagnostics field of the filter fills the label of the same name (the node's own u_safe, the
    one published, wins)."""
    values = {k: math.nan for k in cbf_state.CBF_STATE_LABELS}
    values.update(stamp_s=t_s, u_nom=u_nom, u_safe=u_safe)
    if diag is not None:
        for label, value in zip(diag.labels(), diag.to_array(), strict=True):
            if label in values and label not in ("stamp_s", "u_safe"):
                values[label] = float(value)
        input_fault = input_fault or diag.invalid_input
    if gate is not None:
        values["gate_rejected"] = float(not gate.accepted)
        values["gate_jump"] = gate.size if gate.reason != ACCEPTED else 0.0
        values["gate_reason"] = (
            0.0 if gate.reason == ACCEPTED else float(1 + REASONS.index(gate.reason))
        )
        input_fault = input_fault or not gate.accepted
    values["fallback_active"] = float(fallback is not None)
    values["input_stale"] = float(input_stale)
    values["input_fault"] = float(input_fault)
    for name in DEGRADED_MODES:
        values[name] = 0.0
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
                # The observer's thrust model: the sampled filter's per-variant estimate.
                "control.observer": (ObserverParams, ("model", "gravity_m_s2")),
                "control.surge_model": (SurgeModelParams, ()),
                "control.input_gate": (InputGateParams, ()),
                "control.fallback": (FallbackParams, ()),
            },
        )
        rate = declare_sample_rate(self)
        self.clock = ReceiverClock(self)
        deadline_default = (
            LOCKSTEP_SYNC_TIMEOUT_S if self.clock.sim_time else REALTIME_NOMINAL_DEADLINE_S
        )
        self.nominal_deadline_s = declare_value(
            self,
            "nominal_deadline_s",
            deadline_default,
            "steady-clock wait, from the odometry's arrival, for the nominal wrench (and "
            "estimate) of that sample before the filter acts on the last nominal (or zero) [s]; "
            f"default {REALTIME_NOMINAL_DEADLINE_S} s in realtime, {LOCKSTEP_SYNC_TIMEOUT_S} s "
            "on sim time (lockstep: deterministic results)",
            check_positive,
        )
        period_s = 1.0 / rate
        if not self.clock.sim_time and self.nominal_deadline_s >= period_s:
            raise ConfigError(
                f"parameter nominal_deadline_s = {self.nominal_deadline_s!r}: must be < one "
                f"sample period (1 / timing.sample_rate_hz = {period_s:.4f} s) in realtime"
            )
        self.nominal_hold_s = declare_value(
            self,
            "nominal_hold_s",
            0.2,
            "a late nominal is replaced by the last one received if that is at most this much "
            "older than the sample, else by zero [s]",
            check_non_negative,
        )
        self.estimate_hold_s = declare_value(
            self,
            "estimate_hold_s",
            0.5,
            "a late disturbance estimate is replaced by the last one if at most this much older "
            "than the sample, else by the worst-case bound [s]",
            check_non_negative,
        )
        self.odometry_timeout_s = declare_value(
            self,
            "odometry_timeout_s",
            0.5,
            "no odometry accepted for this long (from its arrival: steady clock in realtime, sim "
            "time in lockstep) triggers the safe command (the retreat, then the hold) [s]",
            check_positive,
        )
        self.rejected_odometry_timeout_s = declare_value(
            self,
            "rejected_odometry_timeout_s",
            0.1,
            "after a rejected odometry sample, no odometry accepted for this long triggers the "
            "safe command (the previous command may push toward the structure) [s]; the smaller "
            "of it and odometry_timeout_s holds",
            check_positive,
        )
        check_period = declare_value(
            self,
            "staleness_check_period_s",
            0.1,
            "period of the odometry staleness check (steady clock; sim time in lockstep) [s]",
            check_positive,
        )
        future_tol_ns, window_ns = declare_stamp_checks(self, rate)
        self.max_sample_age_ns = self._declare_max_sample_age()
        self.control: ControlParams = build(
            "control", ControlParams.from_dict, tree.get("control", {})
        )
        self.stage = FilterStage(self.control, period_s)
        self.uses_estimate = self.control.filter_uses_estimate
        matched = ("nominal", "estimate") if self.uses_estimate else ("nominal",)
        self.sync = StampSynchronizer(
            key="odometry",
            matched=matched,
            timeout_ns=stamps.seconds_to_ns(self.nominal_deadline_s),
            future_tolerance_ns=future_tol_ns,
            max_age_ns=window_ns,
            # A nominal can reach the filter before its own odometry (the writer stalled on
            # another reader): it waits for it longer than the deadline.
            expiry_ns=stamps.seconds_to_ns(max(self.nominal_deadline_s, REALTIME_SYNC_TIMEOUT_S)),
        )
        self._faulted_nominal: set[int] = set()
        self._last_odometry_arrival_ns: int | None = None
        self._watch_start_ns: int | None = None
        self._rejected_since_publish: list[str] = []
        # An odometry sample rejected since the last accepted one: the shorter timeout holds.
        self._odometry_rejected = False
        self.stale_samples_dropped = 0
        self._dropping_old = False
        # Degraded-mode flags as last published (a log line per transition, not per sample).
        self.modes: dict[str, bool] = {k: False for k in DEGRADED_MODES}
        self.stale = False
        self._stale_since_ns: int | None = None
        self._fallback = ModeTransitions(None)
        self._wrench_pub = contract_publisher(self, WrenchStamped, topics.ROV_WRENCH)
        self.health = NodeHealth(HEALTH_CONDITIONS)
        self.diagnostics = NodeDiagnostics(self, "safety filter", self.health)
        self._state_pub = contract_publisher(self, cbf_state.message_class(), topics.ROV_CBF_STATE)
        subscribe = synced_subscriber(
            self,
            self.sync,
            self._on_accepted,
            on_non_finite=self._reject_non_finite,
            clock=self.clock.stamp_ns,
            on_rejected=self._on_rejected,
        )
        subscribe(Odometry, topics.ROV_ODOMETRY, "odometry", conversions.odometry_from_msg)
        subscribe(WrenchStamped, topics.ROV_WRENCH_NOMINAL, "nominal", _stamped_wrench)
        if self.uses_estimate:
            subscribe(WrenchStamped, topics.ROV_DISTURBANCE_ESTIMATE, "estimate", _stamped_wrench)
        # Samples are processed in the callbacks; this one-shot steady timer, armed by each
        # odometry sample, acts on the sample when its nominal misses the deadline.
        self._deadline_timer = self.create_timer(
            self.nominal_deadline_s,
            self._on_deadline,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        self._deadline_timer.cancel()
        # Steady timer, so that it fires with use_sim_time and no /clock too; staleness is still
        # measured on the arrival clock (sim time in lockstep).
        self.create_timer(
            check_period, self._check_staleness, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.runtime = RuntimeParameters(
            self, lambda t: ControlParams.from_dict(t.get("control", {})), tree
        )
        self.get_logger().info(
            f"cbf_safety_filter ready: mode {self.control.mode} (filter "
            f"{'on' if self.control.filter_enabled else 'off'}), band "
            f"[{self.control.cbf.delta_2_m}, {self.control.cbf.delta_1_m}] m, thrust limits "
            f"{self.control.thrust_limits}, nominal deadline {self.nominal_deadline_s} s"
        )

    # ------------------------------------------------------------------ inputs
    def _on_accepted(self, channel: str, t_ns: int) -> None:
        self.health.seen(channel, time.monotonic())
        if channel == "odometry":
            self._last_odometry_arrival_ns = self.clock.arrival_ns()
            self._odometry_rejected = False
            # Arm the deadline for a sample that is now the oldest pending one.
            if self.sync.pending_count == 1 or self._deadline_timer.is_canceled():
                self._deadline_timer.reset()
        self._poll()

    def _on_rejected(self, channel: str, t_ns: int, reason: str) -> None:
        # A resent duplicate (lockstep) and a nominal that came after its sample was acted on
        # (nominal_late says that) are not faults of the input.
        if reason not in (REJECT_DUPLICATE, REJECT_LATE):
            self._rejected_since_publish.append(f"{channel} {reason}")
            self.health.reject(channel, reason)
            self._odometry_rejected |= channel == "odometry"

    def _reject_non_finite(self, channel: str, t_ns: int) -> None:
        self.get_logger().warning(
            f"{channel}: non-finite message stamped {t_ns} ns rejected",
            throttle_duration_sec=1.0,
        )
        self._rejected_since_publish.append(f"{channel} non-finite")
        self.health.reject(channel, "non-finite")
        self._odometry_rejected |= channel == "odometry"
        if channel == "nominal":
            # Remembered (bounded) so that the sample, if it then times out, says why.
            self._faulted_nominal.add(t_ns)
            while len(self._faulted_nominal) > MAX_FAULT_STAMPS:
                self._faulted_nominal.discard(min(self._faulted_nominal))

    # ------------------------------------------------------------------ processing
    def _on_deadline(self) -> None:
        self._poll()
        if self.sync.pending_count == 0:
            self._deadline_timer.cancel()

    def _poll(self) -> None:
        for sample in self.sync.poll(time.monotonic_ns()):
            self._process(sample)

    def _held(self, entry: Any, sample_ns: int, hold_s: float) -> Any:
        """The value of a (stamp, value) fallback entry if it is at most hold_s old, else None."""
        if entry is None or sample_ns - entry[0] > stamps.seconds_to_ns(hold_s):
            return None
        return entry[1]

    # ------------------------------------------------------------------ stale samples
    def _declare_max_sample_age(self) -> int:
        """``max_sample_age_s`` [ns]: a sample older than this when it would be acted on is
        dropped (issue 18: after a 3 s stall the filter released the 13-16 samples its DDS
        reader queues and its synchroniser held, and published a burst of commands for them)."""
        default = LOCKSTEP_SYNC_TIMEOUT_S if self.clock.sim_time else REALTIME_MAX_SAMPLE_AGE_S
        return stamps.seconds_to_ns(
            declare_value(
                self,
                "max_sample_age_s",
                default,
                "a sample stamped more than this before the filter's clock (sim time in lockstep,"
                " the system clock in realtime) when it is acted on is dropped, no command is "
                f"published for it [s]; default {REALTIME_MAX_SAMPLE_AGE_S} s in realtime, "
                f"{LOCKSTEP_SYNC_TIMEOUT_S} s on sim time (never reached in lockstep)",
                check_positive,
            )
        )

    def _too_old(self, stamp_ns: int) -> bool:
        """True (and counted, logged once per episode) if the sample is too old to act on: a
        command for it would be stale at the thrusters, and the last hop drops stale commands
        anyway (rov_msgs_py.command_watchdog)."""
        age_ns = self.clock.stamp_ns() - stamp_ns
        old = age_ns > self.max_sample_age_ns
        if old:
            self.health.reject("odometry", "too_old_to_act")
            self.stale_samples_dropped += 1
            if not self._dropping_old:
                self.get_logger().warning(
                    f"sample {stamp_ns} ns dropped: {age_ns * 1e-9:.3f} s old when acted on, "
                    f"limit max_sample_age_s = {self.max_sample_age_ns * 1e-9:g} s (no command "
                    "published for it)"
                )
        elif self._dropping_old:
            self.get_logger().info(
                f"samples fresh again at {stamp_ns} ns "
                f"({self.stale_samples_dropped} dropped so far)"
            )
        self._dropping_old = old
        return old

    def _process(self, sample: SyncedSample) -> None:
        if self._too_old(sample.stamp_ns):
            return
        changed = self.runtime.take()  # parameters set at run time: from this sample on
        if changed is not None:
            self.control = changed
            self.stage.update_params(changed)
        odom = sample.values["odometry"]
        nominal_late = "nominal" in sample.missing
        fault = nominal_late and sample.stamp_ns in self._faulted_nominal
        self._faulted_nominal = {t for t in self._faulted_nominal if t > sample.stamp_ns}
        entry = sample.values["nominal"]  # (stamp, wrench), or the latest older one if late
        if nominal_late:
            nominal = self._held(entry, sample.stamp_ns, self.nominal_hold_s)
        else:
            nominal = entry[1]
        tau_nom = np.zeros(6) if nominal is None else np.asarray(nominal, dtype=float)
        estimate_stale = False
        tau_hat = 0.0
        if self.uses_estimate:
            estimate = sample.values.get("estimate")
            if "estimate" in sample.missing:
                estimate_stale = True
                held = self._held(estimate, sample.stamp_ns, self.estimate_hold_s)
                # Stale: the documented worst case, a disturbance pushing toward the structure.
                tau_hat = self.control.surge_disturbance_bound_n if held is None else float(held[0])
            else:
                tau_hat = float(estimate[1][0])
        t_s = sample_time_s(sample.stamp_ns)
        out = self.stage.step(t_s, odom.eta, odom.nu, tau_nom, tau_hat)
        tau = np.asarray(out.tau_applied, dtype=float)
        if not np.all(np.isfinite(tau)):  # defensive: nothing non-finite reaches the thrusters
            tau = np.zeros(6)
            fault = True
        modes = {
            "nominal_late": nominal_late,
            "estimate_stale": estimate_stale,
            "odometry_stale": False,
            "input_rejected": bool(self._rejected_since_publish),
        }
        values = state_values(
            t_s,
            out.diagnostics,
            float(tau_nom[0]),
            float(tau[0]),
            nominal_late or estimate_stale,
            fault,
            out.gate,
            out.fallback,
        )
        values["gate_rejections"] = float(self.stage.gate.rejected_total)
        self._report_gate(out.gate, out.fallback, sample.stamp_ns)
        self._publish(sample.stamp_ns, tau, values, modes)

    def _report_gate(self, gate: GateResult, fallback: str | None, t_ns: int) -> None:
        """A line per rejected sample (throttled), one per fallback transition; /diagnostics."""
        if not gate.accepted or gate.reason != ACCEPTED:
            self.get_logger().warning(
                f"odometry sample {t_ns} ns {'rejected' if not gate.accepted else 'taken'}: "
                f"{gate.reason} ({gate.size:.3g}); "
                + (f"fallback {fallback}" if fallback else "re-acquired"),
                throttle_duration_sec=1.0,
            )
            self.health.reject("odometry", f"implausible {gate.reason}")
        if self._fallback.to(fallback):
            if fallback is not None:
                self.get_logger().warning(
                    f"fallback {fallback}: surge {self.stage.fallback_surge_n(0.0)[0]:.0f} N "
                    "along body x (away from the structure) until a sample is trusted again"
                )
            else:
                self.get_logger().info("fallback ended: a trusted sample, filtering resumed")
        self.health.set("fallback", fallback is not None)

    def _publish(
        self, t_ns: int, tau: np.ndarray, values: dict[str, float], modes: dict[str, bool]
    ) -> None:
        self._report_transitions(modes, t_ns)
        for name, on in modes.items():
            values[name] = float(on)
        self._wrench_pub.publish(conversions.wrench_to_cdr(t_ns, tau))
        self._state_pub.publish(
            cbf_state.to_cdr(values, stamp_ns=t_ns, formulation=self.control.cbf.formulation)
        )
        self._update_health(values, modes)

    def _update_health(self, values: dict[str, float], modes: dict[str, bool]) -> None:
        """/diagnostics from the published state (after publishing: never delays a command)."""
        h = self.health
        for name in ("odometry_stale", "nominal_late", "estimate_stale"):
            h.set(name, modes[name])
        status = values["qp_status"]
        filtered = self.control.filter_enabled and not modes["odometry_stale"]
        h.set("qp_not_solved", filtered and math.isfinite(status) and status != QP_SOLVED)
        h.set("cbf_infeasible", values["cbf_infeasible"] == 1.0)
        h.set("input_fault", values["input_fault"] == 1.0)
        h.set("operability_alarm", values["operability_alarm"] == 1.0)
        v = h.values
        v["samples"] = v.get("samples", 0) + 1
        v["filter active samples"] = v.get("filter active samples", 0) + int(
            values["active"] == 1.0
        )
        v["active constraints"] = "yes" if values["active"] == 1.0 else "no"
        v["last QP status"] = "n/a" if math.isnan(status) else int(status)
        v["last solve time [us]"] = values["solve_time_us"]
        v["u_nom [N]"] = values["u_nom"]
        v["u_safe [N]"] = values["u_safe"]
        v["gamma [m/s^2]"] = values["gamma"]
        self.diagnostics.update()

    def _report_transitions(self, modes: dict[str, bool], t_ns: int) -> None:
        """One log line per degraded-mode transition (not per sample)."""
        rejected = self._rejected_since_publish
        self._rejected_since_publish = []
        for name, on in modes.items():
            if on == self.modes[name]:
                continue
            self.modes[name] = on
            if name == "odometry_stale":  # logged by _check_staleness ("odometry stale")
                continue
            if on:
                why = ", ".join(sorted(set(rejected)))
                detail = f" ({why})" if name == "input_rejected" else ""
                self.get_logger().warning(
                    f"degraded mode {name} entered at sample {t_ns} ns: {DEGRADED_MODES[name]}"
                    f"{detail}"
                )
            else:
                self.get_logger().info(f"degraded mode {name} left at sample {t_ns} ns")

    def _check_staleness(self) -> None:
        now_ns = self.clock.arrival_ns()
        if self._watch_start_ns is None:
            self._watch_start_ns = now_ns
        last = self._last_odometry_arrival_ns
        last = self._watch_start_ns if last is None else last
        timeout_s = (
            min(self.rejected_odometry_timeout_s, self.odometry_timeout_s)
            if self._odometry_rejected
            else self.odometry_timeout_s
        )
        stale = now_ns - last > stamps.seconds_to_ns(timeout_s)
        if stale != self.stale:
            # One call site per severity: rclpy fixes a call site's severity at its first call
            # ("Logger severity cannot be changed between calls").
            if stale:
                self.get_logger().error(
                    "odometry stale: publishing the safe command (the retreat along body -x, "
                    "then the hold: control.fallback)"
                )
                self._stale_since_ns = now_ns
            else:
                self.get_logger().info("odometry back: filtering resumed")
        self.stale = stale
        if stale:
            stamp_ns = self.clock.stamp_ns()
            since = 0 if self._stale_since_ns is None else now_ns - self._stale_since_ns
            force, mode = self.stage.fallback_surge_n(since * 1e-9 + timeout_s)
            tau = np.zeros(6)
            tau[0] = force
            values = state_values(
                sample_time_s(stamp_ns), None, 0.0, force, True, False, fallback=mode
            )
            values["qp_status"] = float(QP_NOT_SOLVED)
            modes = {
                "nominal_late": False,
                "estimate_stale": False,
                "odometry_stale": True,
                "input_rejected": bool(self._rejected_since_publish),
            }
            self.stage.record_issued(force, stamp_ns * 1e-9)
            self._publish(stamp_ns, tau, values, modes)


def main(args: Sequence[str] | None = None) -> None:
    node_main(CbfSafetyFilterNode, args, NODE_NAME)


if __name__ == "__main__":
    main()
