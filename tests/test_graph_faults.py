"""Faults at the graph's interface: corrupt inputs, a dead controller, a dead sensor driver.

G's node tests cover each node alone; here the whole graph runs (lockstep, one process per node,
own ROS_DOMAIN_ID in 190-199) and the assertions are on the recorded bag and the ground truth.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rov_bringup import graph_run, monitor, processes, ros_environment
from rov_msgs_py import conversions, frames, topic_series, topics, wiring

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DELTA_1_M = -0.08
_domains = itertools.cycle(range(199, 189, -1))


def _domain() -> int:
    for _ in range(20):
        d = next(_domains)
        if not ros_environment.domain_in_use(d):
            return d
    return ros_environment.pick_domain_id(190, 199)


def _x1_after_entry(per: dict[str, Any]) -> np.ndarray:
    x1 = per[topics.SIM_GROUND_TRUTH]["eta"][:, 0]
    inside = np.nonzero((x1 >= -0.15) & (x1 <= DELTA_1_M))[0]
    assert inside.size > 0, "the vehicle never entered the band"
    return x1[inside[0] :]


class _Injector:
    """Publishes non-finite and out-of-order messages on the control nodes' inputs from the
    launcher's monitor node while the graph runs (sim time window [t0, t1))."""

    def __init__(self, t0_s: float, t1_s: float) -> None:
        self.t0_ns, self.t1_ns = int(t0_s * 1e9), int(t1_s * 1e9)
        self.pubs: dict[str, Any] | None = None
        self.sent = 0

    def __call__(self, group: processes.ProcessGroup, monitor: monitor.GraphMonitor) -> None:
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rov_msgs_py import qos
        from sensor_msgs.msg import Imu

        if self.pubs is None:
            self.pubs = {
                t: monitor.node.create_publisher(m, t, qos.to_rclpy(qos.qos_for(t)))
                for t, m in (
                    (topics.ROV_ODOMETRY, Odometry),
                    (topics.ROV_IMU, Imu),
                    (topics.ROV_DISTURBANCE_ESTIMATE, WrenchStamped),
                    (topics.ROV_WRENCH_NOMINAL, WrenchStamped),
                )
            }
        now = monitor.snapshot().clock_ns
        if not self.t0_ns <= now < self.t1_ns:
            return
        bad = (math.nan, math.inf, -math.inf)[self.sent % 3]
        self.inject(now, bad)
        self.sent += 1

    @staticmethod
    def bad_imu(stamp_ns: int, bad: float) -> Any:
        from sensor_msgs.msg import Imu

        imu = Imu()
        imu.header = conversions.header(stamp_ns, frames.BASE_LINK_FSD)
        imu.orientation.w = 1.0
        imu.linear_acceleration.x = bad
        return imu

    def inject(self, now: int, bad: float) -> None:
        odom = conversions.odometry_to_msg(now, np.zeros(6), np.zeros(6))
        odom.pose.pose.position.x = bad
        self.pubs[topics.ROV_ODOMETRY].publish(odom)
        old = conversions.odometry_to_msg(now - 1_000_000_000, np.full(6, 0.01), np.zeros(6))
        self.pubs[topics.ROV_ODOMETRY].publish(old)  # finite, out of order
        self.pubs[topics.ROV_IMU].publish(self.bad_imu(now, bad))
        for t in (topics.ROV_DISTURBANCE_ESTIMATE, topics.ROV_WRENCH_NOMINAL):
            w = np.zeros(6)
            w[0] = bad
            self.pubs[t].publish(conversions.wrench_to_msg(now, w))
            self.pubs[t].publish(conversions.wrench_to_msg(now - 1_000_000_000, np.ones(6)))


def test_corrupt_inputs_never_reach_the_wrench(tmp_path: Path) -> None:
    inject = _Injector(3.0, 8.0)
    result = graph_run.run_graph(
        PAPER,
        tmp_path / "run",
        duration_s=10.0,
        domain_id=_domain(),
        hooks=graph_run.RunHooks(while_running=inject),
    )
    assert result.ok, result.failures
    assert inject.sent >= 10
    per = topic_series.load_series(result.bag_dir)
    odom_ns = per[topics.ROV_ODOMETRY]["t_ns"]
    wrench = per[topics.ROV_WRENCH]
    assert np.all(np.isfinite(wrench["tau"]))
    # One command per genuine sensor sample, nothing answering an injected stamp.
    n = math.floor(10.0 * 15.0 + 1e-9)
    assert odom_ns.size >= n
    genuine = np.array([round(k * 1e9 / 15.0) for k in range(n)])
    np.testing.assert_array_equal(wrench["t_ns"], genuine)
    # (The bag also holds the injected messages themselves on the estimate / nominal topics.)
    assert np.all(np.isfinite(per[topics.ROV_CBF_STATE]["u_safe"]))
    assert np.all(_x1_after_entry(per) <= DELTA_1_M)
    for node in ("disturbance_observer", "nominal_controller", "cbf_safety_filter"):
        log = (result.out_dir / "logs" / f"{node}.log").read_text()
        assert "rejected" in log, node


class _FutureInjector(_Injector):
    """NaN / Inf messages stamped in the future (on the sample grid, 1-5 samples ahead, and far
    beyond the run) on every control-node input: rejected before any synchroniser, they must
    change nothing at all."""

    def inject(self, now: int, bad: float) -> None:
        k = round(now * 15.0 / 1e9)
        ahead = 1 + self.sent % 5
        for stamp in (round((k + ahead) * 1e9 / 15.0), 10_000 * 1_000_000_000):
            odom = conversions.odometry_to_msg(stamp, np.zeros(6), np.zeros(6))
            odom.pose.pose.position.x = bad
            self.pubs[topics.ROV_ODOMETRY].publish(odom)
            self.pubs[topics.ROV_IMU].publish(self.bad_imu(stamp, bad))
            w = np.zeros(6)
            w[0] = bad
            for t in (topics.ROV_DISTURBANCE_ESTIMATE, topics.ROV_WRENCH_NOMINAL):
                self.pubs[t].publish(conversions.wrench_to_msg(stamp, w))


def test_non_finite_future_stamps_change_nothing(tmp_path: Path) -> None:
    duration_s = 6.0
    inject = _FutureInjector(1.0, 5.0)
    runs = {}
    for name, hooks in (("clean", None), ("injected", graph_run.RunHooks(while_running=inject))):
        runs[name] = graph_run.run_graph(
            PAPER, tmp_path / name, duration_s=duration_s, domain_id=_domain(), hooks=hooks
        )
        assert runs[name].ok, runs[name].failures
    result = runs["injected"]
    assert inject.sent >= 10
    assert result.sim_status is not None and result.sim_status["missed_deadlines"] == 0
    per = topic_series.load_series(result.bag_dir)
    n = math.floor(duration_s * 15.0 + 1e-9)
    genuine = [round(k * 1e9 / 15.0) for k in range(n)]
    wrench = per[topics.ROV_WRENCH]
    # Exactly one command per genuine sample: nothing stalled, nothing answered a bogus stamp.
    np.testing.assert_array_equal(wrench["t_ns"], genuine)
    state = per[topics.ROV_CBF_STATE]
    np.testing.assert_array_equal(state["input_stale"], 0.0)
    np.testing.assert_array_equal(state["input_fault"], 0.0)
    # And the run is the clean run, bit for bit (lockstep determinism, docs/decisions.md, time).
    clean = topic_series.load_series(runs["clean"].bag_dir)
    np.testing.assert_array_equal(wrench["tau"], clean[topics.ROV_WRENCH]["tau"])
    np.testing.assert_array_equal(
        per[topics.SIM_GROUND_TRUTH]["eta"], clean[topics.SIM_GROUND_TRUTH]["eta"]
    )
    for node in (
        "reference_source",
        "disturbance_observer",
        "nominal_controller",
        "cbf_safety_filter",
    ):
        log = (result.out_dir / "logs" / f"{node}.log").read_text()
        assert "non-finite" in log, node


def test_filter_keeps_vehicle_safe_without_nominal_controller(tmp_path: Path) -> None:
    kill_at_s = 5.0
    result = graph_run.run_graph(
        PAPER,
        tmp_path / "run",
        duration_s=12.0,
        domain_id=_domain(),
        overrides={"cbf_safety_filter": {"nominal_deadline_s": 0.05}},
        hooks=graph_run.RunHooks(
            at_sim_time=[(kill_at_s, lambda g, m: g.kill("nominal_controller"))]
        ),
        allowed_exits=["nominal_controller"],
    )
    assert result.ok, result.failures
    assert result.exit_codes["nominal_controller"] == -9
    assert result.exit_codes["cbf_safety_filter"] == 0
    per = topic_series.load_series(result.bag_dir)
    n = math.floor(12.0 * 15.0 + 1e-9)
    wrench = per[topics.ROV_WRENCH]
    np.testing.assert_array_equal(wrench["t_ns"], [round(k * 1e9 / 15.0) for k in range(n)])
    assert np.all(np.isfinite(wrench["tau"]))
    state = per[topics.ROV_CBF_STATE]
    late = state["stamp_s"] > kill_at_s + 0.5
    assert late.sum() > 80
    assert np.all(state["input_stale"][late] == 1.0)
    assert np.all(state["u_nom"][late] == 0.0)
    assert np.all(_x1_after_entry(per) <= DELTA_1_M)


def test_stale_odometry_gives_safe_command_and_flag(tmp_path: Path) -> None:
    kill_at_s = 4.0
    result = graph_run.run_graph(
        PAPER,
        tmp_path / "run",
        duration_s=7.0,
        domain_id=_domain(),
        overrides={"simulator": {"wrench_timeout_s": 0.2}},
        hooks=graph_run.RunHooks(at_sim_time=[(kill_at_s, lambda g, m: g.kill("sensors"))]),
        allowed_exits=["sensors"],
    )
    assert result.ok, result.failures
    assert result.exit_codes["cbf_safety_filter"] == 0
    per = topic_series.load_series(result.bag_dir)
    last_odom_s = per[topics.ROV_ODOMETRY]["t_ns"].max() * 1e-9
    assert last_odom_s < 6.0
    state = per[topics.ROV_CBF_STATE]
    stale = state["stamp_s"] > last_odom_s + 0.5 + 0.2
    assert stale.sum() >= 5
    assert np.all(state["input_stale"][stale] == 1.0)
    # The safe command is the retreat along body -x (control.fallback: 200 N for 3 s).
    assert np.all(state["u_safe"][stale] == -200.0)
    assert np.all(state["fallback_active"][stale] == 1.0)
    wrench = per[topics.ROV_WRENCH]
    # A sample in flight when the sensors process is SIGKILLed can reach the filter but not the
    # recorder, so the filter may answer one odometry stamp later than the bag's last one.
    after = wrench["t_ns"] * 1e-9 > last_odom_s + 1.5 / 15.0
    assert after.sum() >= 5
    np.testing.assert_array_equal(wrench["tau"][after][:, 0], -200.0)
    np.testing.assert_array_equal(wrench["tau"][after][:, 1:], 0.0)
    log = (result.out_dir / "logs" / "cbf_safety_filter.log").read_text()
    assert "odometry stale" in log


@pytest.mark.parametrize("mode", ["lockstep"])
def test_run_scenario_cli_writes_outputs_from_the_bag(tmp_path: Path, mode: str) -> None:
    import json
    import subprocess
    import sys

    out = tmp_path / "cli"
    cmd = [sys.executable, str(REPO / "scripts" / "run_scenario.py"), str(PAPER)]
    cmd += ["--out", str(out), "--duration-s", "6", "--mode", mode, "--quiet"]
    cmd += ["--domain-id", str(_domain())]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runner"] == "graph_lockstep" and summary["graph_ok"] is True
    assert summary["bag_message_counts"][topics.ROV_WRENCH] == 90
    assert summary["missed_deadlines"] == 0 and summary["realtime_factor"] > 0
    for name in ("fig2_observer.png", "fig3_surge.png", "fig4_input.png", "timeseries.npz"):
        assert (out / name).stat().st_size > 0
    for node in wiring.GRAPH_NODES:
        assert (out / "logs" / f"{node}.log").is_file()
        assert (out / "params" / f"{node}.yaml").is_file()


class _WrenchAttacker:
    """A second /rov/wrench writer (the launcher's monitor node) sending 1e9 N in [t0, t1) s
    after the simulator's sample 0, then destroyed."""

    def __init__(self, t0_s: float, t1_s: float, per_call: int = 1) -> None:
        self.t0, self.t1 = t0_s, t1_s
        self.per_call = per_call
        self.pub: Any = None
        self.sent = 0
        self.closed = False

    def __call__(self, group: processes.ProcessGroup, mon: monitor.GraphMonitor) -> None:
        import time

        from geometry_msgs.msg import WrenchStamped
        from rov_msgs_py import qos

        t = mon.realtime_elapsed_s()
        if self.closed or t < self.t0:
            return
        if self.pub is None:
            q = qos.to_rclpy(qos.qos_for(topics.ROV_WRENCH))
            self.pub = mon.node.create_publisher(WrenchStamped, topics.ROV_WRENCH, q)
        if t >= self.t1:
            mon.node.destroy_publisher(self.pub)
            self.closed = True
            return
        w = np.array([1e9, 0.0, 0.0, 0.0, 0.0, 0.0])
        for _ in range(self.per_call):
            self.pub.publish(conversions.wrench_to_msg(time.time_ns(), w))
            self.sent += 1


def test_second_wrench_publisher_is_refused(tmp_path: Path) -> None:
    """Command integrity (docs/running.md): only the safety filter's /rov/wrench stream is
    applied while a second writer publishes 1e9 N."""
    # Early (the filter's writer has published some 30 commands) and fast (about 100 a second):
    # a rule that follows the filter's sequence numbers was hijacked once the attacker's caught
    # up (the fault campaign: +500 N toward the pile applied, the bow through the face).
    attack = _WrenchAttacker(2.0, 5.0, per_call=2)
    result = graph_run.run_graph(
        PAPER,
        tmp_path / "run",
        mode="realtime",
        duration_s=9.0,
        domain_id=_domain(),
        hooks=graph_run.RunHooks(while_running=attack),
    )
    assert attack.sent > 20
    assert result.exit_codes["simulator"] == 0, result.failures
    status = result.sim_status
    assert status is not None and status["ok"] is True
    assert status["wrench_refused"] > 0
    assert any("graph_launcher" in f for f in status["foreign_wrench_publishers"])
    per = topic_series.load_series(result.bag_dir)
    achieved = per[topics.SIM_WRENCH_ACHIEVED]["tau"]
    assert np.max(np.abs(achieved[:, :3])) <= 500.0 + 1e-9  # never the 1e9 N
    # In realtime every message is refused while the foreign writer is matched (no writer id
    # tells them apart) and the watchdog retreats: the vehicle (in the band by ~3 s) never
    # reaches the structure side of the band during or after the attack.
    truth = per[topics.SIM_GROUND_TRUTH]
    t_s = (truth["t_ns"] - truth["t_ns"][0]) * 1e-9
    assert np.max(truth["eta"][t_s > 3.0, 0]) <= -0.08
    # The attacker's messages refused (some are lost in the reader's queue, and the filter's are
    # refused too while the attacker is matched), and the watchdog's retreat ran.
    assert status["wrench_refused"] >= 0.8 * attack.sent
    assert status["command_retreats"] >= 1
    log = (result.out_dir / "logs" / "simulator.log").read_text()
    assert "graph_launcher" in log and "refused" in log
    # ... and says what happens.
    assert "foreign publisher(s) /graph_launcher" in log
    assert "every message is refused" in log and "retreats away from the structure" in log
