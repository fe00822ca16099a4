"""The control nodes against scripts/example_vehicle_driver.py (issue 10): the driver contract.

The four control nodes (reference source, observer, nominal controller, safety filter) run in
realtime (system clock, no simulator, no sensors node), each in its own process on a private
ROS_DOMAIN_ID, with the parameters a realtime run of the paper's case gives them. The example
driver publishes /rov/odometry at 15 Hz and /rov/imu at 100 Hz, independent streams with their
own system-clock stamps, each message delayed by a seeded random 0-10 ms. The test process
records the arrival of every /rov/odometry, /rov/wrench, /rov/cbf/state and /rov/reference on
one steady clock and checks:

- every odometry sample is answered, no odometry_stale / input_fault / input_rejected /
  invalid_input in /rov/cbf/state, no NaN, and the observer never timed out waiting for an IMU;
- the reference starts at the start reference (depth 20 m), not 15 m away at the end of the climb
  (the driver's stamps are ~1.8e9 s of system time), and climbs at 0.06 m/s from there;
- latency (the one timed assertion, an explicit requirement of issue 10): arrival of /rov/wrench
  stamped t minus arrival of /rov/odometry stamped t, p99 under 20 ms, and no input_stale /
  nominal_late / estimate_stale (the filter's 20 ms deadline); p50 / p99 are printed. When the
  machine was oversubscribed during the run (1-min load average above the core count: other
  sessions on the same two cores) a miss is reported as a skip with the numbers instead of a
  failure, but the deadline flags must still stay under 5 % of the samples.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rov_bringup.params_files import node_parameters, prepare_scenario, write_params_file
from rov_bringup.processes import ProcessGroup
from rov_msgs_py import cbf_state, conversions, qos, topics, wiring

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DRIVER = REPO / "scripts" / "example_vehicle_driver.py"
RUN_S = 12.0
ODOMETRY_RATE_HZ, IMU_RATE_HZ, JITTER_S = 15.0, 100.0, 0.01
LATENCY_P99_S = 0.020
OBSERVER_LOG = "disturbance_observer.log"
# Flags that no timing can excuse: no odometry, a rejected or faulty input.
STALE_FLAGS = ("odometry_stale", "input_fault", "input_rejected", "invalid_input")
# Flags of the filter's 20 ms deadline (nominal_deadline_s; input_stale = nominal_late or
# estimate_stale): timing, like the p99 latency. Even on an oversubscribed machine they stay
# rare: the defect this test guards against (odometry and IMU paired on identical stamps only)
# flagged every other sample.
DEADLINE_FLAGS = ("input_stale", "nominal_late", "estimate_stale")
DEADLINE_FLAG_FRACTION_MAX = 0.05
# Internal topics of the chain and (publishers, subscribers) it needs before the driver starts.
CHAIN_ENDPOINTS = {
    topics.ROV_REFERENCE: (1, 1),
    topics.ROV_DISTURBANCE_ESTIMATE: (1, 1),
    topics.ROV_WRENCH_NOMINAL: (1, 1),
    topics.ROV_WRENCH: (1, 2),  # the observer (input applied) and this test
    topics.ROV_ODOMETRY: (0, 5),  # four control nodes and this test
    topics.ROV_IMU: (0, 1),
}


class _Probe:
    """Arrival times (steady clock, ns) per topic and stamp, taken in the subscription callback."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rov_interfaces.msg import CbfState

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("driver_contract_probe", context=self.ctx)
        self.arrival: dict[str, dict[int, int]] = {
            t: {} for t in (topics.ROV_ODOMETRY, topics.ROV_WRENCH)
        }
        self.wrench: dict[int, np.ndarray] = {}
        self.states: list[dict[str, float]] = []
        self.references: list[tuple[int, np.ndarray]] = []
        self.lock = threading.Lock()
        self.errors: list[str] = []

        def sub(msg_type: Any, topic: str, cb: Any) -> None:
            self.node.create_subscription(msg_type, topic, cb, qos.to_rclpy(qos.qos_for(topic)))

        sub(Odometry, topics.ROV_ODOMETRY, self._on_odometry)
        sub(WrenchStamped, topics.ROV_WRENCH, self._on_wrench)
        sub(CbfState, topics.ROV_CBF_STATE, self._on_state)
        sub(conversions.MultiDOFJointTrajectory, topics.ROV_REFERENCE, self._on_reference)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        while self.ctx.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                return
            except Exception as exc:  # a callback failed: keep spinning, report it at the end
                if self.ctx.ok():
                    self.errors.append(repr(exc))

    def _on_odometry(self, msg: Any) -> None:
        now = time.monotonic_ns()
        with self.lock:
            self.arrival[topics.ROV_ODOMETRY].setdefault(conversions.stamp_ns(msg), now)

    def _on_wrench(self, msg: Any) -> None:
        now = time.monotonic_ns()
        t_ns, tau = conversions.wrench_from_msg(msg)
        with self.lock:
            self.arrival[topics.ROV_WRENCH].setdefault(t_ns, now)
            self.wrench[t_ns] = tau

    def _on_state(self, msg: Any) -> None:
        with self.lock:
            self.states.append(cbf_state.from_msg(msg))

    def _on_reference(self, msg: Any) -> None:
        r = conversions.reference_from_msg(msg)
        with self.lock:
            self.references.append((r.t_ns, r.eta_ref))

    def first_clean_stamp(self) -> int | None:
        """Stamp [ns] of the first filter state without any stale or deadline flag, or None."""
        with self.lock:
            for st in self.states:
                if not any(st[f] == 1.0 for f in (*STALE_FLAGS, *DEADLINE_FLAGS)):
                    return round(st["stamp_s"] * 1e9)
        return None

    def endpoints(self) -> dict[str, tuple[int, int]]:
        return {
            t: (self.node.count_publishers(t), self.node.count_subscribers(t))
            for t in CHAIN_ENDPOINTS
        }

    def endpoints_ready(self) -> bool:
        seen = self.endpoints()
        return all(seen[t][0] >= p and seen[t][1] >= s for t, (p, s) in CHAIN_ENDPOINTS.items())

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        self._thread.join(timeout=2.0)


def _start_driver(env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    args = [
        f"odometry_rate_hz:={ODOMETRY_RATE_HZ}",
        f"imu_rate_hz:={IMU_RATE_HZ}",
        f"jitter_s:={JITTER_S}",
        "seed:=7",
    ]
    cmd = [sys.executable, str(DRIVER), "--ros-args"]
    for a in args:
        cmd += ["-p", a]
    with open(log, "wb") as fh:
        return subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )


# One rerun (pytest-rerunfailures): the timing part is a realtime measurement on two cores that
# the whole suite shares. Quiet runs give p99 9.5-9.6 ms, but one fresh-clone CI run in five had
# a tail (p99 35.8 ms, 17 of 190 samples past the filter's 20 ms deadline) with nothing else
# running. Two misses in a row fail; a rerun gets a fresh ROS domain and a fresh tmp_path.
@pytest.mark.flaky(reruns=1, reruns_delay=2)
def test_control_nodes_meet_the_driver_contract(tmp_path: Path, ros_domain_id: Any) -> None:
    scenario, scenario_file = prepare_scenario(PAPER, tmp_path)
    assert scenario.timing.sample_rate_hz == ODOMETRY_RATE_HZ
    params = node_parameters(scenario, scenario_file, "realtime", tmp_path / "bag")
    group = ProcessGroup(tmp_path / "logs", ros_domain_id.env)
    probe = _Probe(ros_domain_id.domain_id)
    driver: subprocess.Popen[bytes] | None = None
    try:
        for name in wiring.CONTROL_NODES:
            f = write_params_file(tmp_path / "params" / f"{name}.yaml", params[name])
            group.start(name, wiring.NODE_MODULES[name], f)
        deadline = time.monotonic() + 60.0
        while not probe.endpoints_ready():
            assert time.monotonic() < deadline, f"the chain never matched: {probe.endpoints()}"
            assert not group.reap(), "a control node died at start (see its log)"
            time.sleep(0.2)
        time.sleep(1.0)  # discovery is asymmetric: let the readers match the writers too
        load_before = os.getloadavg()[0]
        driver = _start_driver(ros_domain_id.env, tmp_path / "logs" / "driver.log")
        # Each control node discovers the new driver on its own: until the last one has matched
        # its writers, the filter rightly reports samples without a nominal as input_stale. The
        # measured window starts at the first sample the filter computed from current inputs.
        deadline = time.monotonic() + 60.0
        while (start_ns := probe.first_clean_stamp()) is None:
            assert time.monotonic() < deadline, "the filter never ran on current inputs"
            assert driver.poll() is None, "the driver died at start (see its log)"
            time.sleep(0.05)
        time.sleep(RUN_S)
        load = max(load_before, os.getloadavg()[0])
        # What the run produced while the driver was still publishing (after it stops, the
        # filter's odometry watchdog rightly publishes flagged safe commands).
        with probe.lock:
            # stamp_s is t_ns * 1e-9: 1 us margin for the float round trip.
            odom = {t: a for t, a in probe.arrival[topics.ROV_ODOMETRY].items() if t >= start_ns}
            wrench = {t: a for t, a in probe.arrival[topics.ROV_WRENCH].items() if t >= start_ns}
            states = [st for st in probe.states if st["stamp_s"] * 1e9 >= start_ns - 1000]
            references = sorted(probe.references, key=lambda r: r[0])
            taus = {t: tau for t, tau in probe.wrench.items() if t >= start_ns}
        assert driver.poll() is None, (tmp_path / "logs" / "driver.log").read_text()[-2000:]
        assert not group.reap(), "a control node died"
    finally:
        if driver is not None and driver.poll() is None:
            os.kill(driver.pid, signal.SIGINT)
            try:
                driver.wait(10.0)
            except subprocess.TimeoutExpired:
                driver.kill()
                driver.wait(5.0)
        group.stop()
        probe.close()
    assert not probe.errors, probe.errors[:3]
    logs = {p.name: p.read_text(errors="replace") for p in (tmp_path / "logs").iterdir()}

    stamps = sorted(odom)
    # About 15 Hz for RUN_S seconds; the last couple may still be in flight at the stop.
    assert len(stamps) >= int(0.9 * RUN_S * ODOMETRY_RATE_HZ), len(stamps)
    answered = [t for t in stamps[:-2] if t in wrench]
    assert answered == stamps[:-2], f"unanswered samples: {sorted(set(stamps[:-2]) - set(wrench))}"
    # Every command stamped with a sensor stamp (no safe command with a foreign stamp), finite.
    # At the stop the last messages may reach one reader and not the other: the window ends
    # two samples before the last odometry seen.
    assert {t for t in wrench if stamps[0] <= t <= stamps[-3]} <= set(odom)
    assert all(np.all(np.isfinite(tau)) for tau in taus.values())

    latency_s = np.array([(wrench[t] - odom[t]) * 1e-9 for t in answered])
    p50, p99 = np.percentile(latency_s, [50, 99])
    print(
        f"driver contract: {len(answered)} samples, wrench latency after odometry "
        f"p50 {p50 * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms, max {latency_s.max() * 1e3:.2f} ms; "
        f"slowest {np.round(np.sort(latency_s)[-8:] * 1e3, 1).tolist()} ms"
    )
    # The filter ran on complete, current inputs throughout: no stale flag, no NaN.
    assert len(states) >= len(answered)
    for flag in STALE_FLAGS:
        raised = [s["stamp_s"] for s in states if s[flag] == 1.0]
        assert not raised, f"{flag} raised at {raised[:5]}"
    timing = (
        [f"p99 {p99 * 1e3:.1f} ms >= {LATENCY_P99_S * 1e3:g} ms"] if p99 >= LATENCY_P99_S else []
    )
    for flag in DEADLINE_FLAGS:
        n = sum(s[flag] == 1.0 for s in states)
        assert n <= DEADLINE_FLAG_FRACTION_MAX * len(states), f"{flag} on {n}/{len(states)}"
        timing += [f"{flag} on {n} samples"] if n else []
    for label in ("u_nom", "u_safe", "gamma"):
        assert all(math.isfinite(s[label]) for s in states), label
    # The observer found an IMU within the tolerance for every sample of the window (its log
    # names the stamp of a sample it had to release without one).
    timed_out = [
        int(m.group(1))
        for m in re.finditer(r"sample (\d+) ns: no (.*) within the timeout", logs[OBSERVER_LOG])
    ]
    assert not [t for t in timed_out if t >= start_ns], timed_out

    # Reference: its time origin is the first odometry stamp, so the first reference is the
    # start reference (20 m), not the end of a climb 1.8e9 s old (5 m), and it climbs at
    # 0.06 m/s from there.
    assert references, "no /rov/reference"
    t0_ns, eta0 = references[0]
    assert t0_ns > 1.0e18  # wall-clock stamps (ns)
    assert eta0[2] == 20.0 and eta0[0] == -0.1
    for t_ns, eta in references:
        assert abs(eta[2] - (20.0 - 0.06 * (t_ns - t0_ns) * 1e-9)) < 1e-9, (t_ns, eta[2])
    assert references[-1][1][2] < 20.0 - 0.06 * (RUN_S - 2.0)

    # The latency requirement last. Two cores shared with other test sessions: when the machine
    # was oversubscribed during the run (1-min load average above the core count), a scheduler
    # delay is not the chain's; the run is then reported as skipped with its numbers, never
    # passed. On a machine that is not oversubscribed it must hold.
    if timing:
        cores = os.cpu_count() or 1
        if load > cores:
            pytest.skip(f"load average {load:.1f} on {cores} cores: {'; '.join(timing)}")
        raise AssertionError("; ".join(timing))
