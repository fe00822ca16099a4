"""The last hop before the thrusters (issue 18, item 1): what the simulator applies when the
command stream stops or goes stale, and the safety filter's refusal to publish for a sample too
old to act on.

The simulator runs as its own process (private ROS_DOMAIN_ID, LOCALHOST discovery: conftest)
with no control chain: this test process is its only /rov/wrench writer and reads what acted on
the plant from ``/sim/wrench_achieved`` (ideal actuation in the paper's case: the applied
wrench). The assertions are on which wrench acted in which sample, never on wall-clock times.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rov_msgs_py import conversions, qos, topics  # noqa: E402
from rov_msgs_py.command_watchdog import CommandWatchdogParams  # noqa: E402
from std_msgs.msg import String  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
RATE_HZ = 15.0
DEFAULTS = CommandWatchdogParams()


def _scenario(tmp: Path, duration_s: float) -> Path:
    raw = yaml.safe_load(PAPER.read_text())
    raw["duration_s"] = duration_s
    path = tmp / "scenario.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _params(tmp: Path, **values: Any) -> Path:
    path = tmp / "simulator.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return path


class Client:
    """A node in this process on the test's domain, spun in a background thread."""

    def __init__(self, domain_id: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node("last_hop_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def qos(self, topic: str) -> Any:
        return qos.to_rclpy(qos.qos_for(topic))

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def client(ros_domain_id: Any) -> Iterator[Client]:
    c = Client(ros_domain_id.domain_id)
    try:
        yield c
    finally:
        c.close()


def wait_for(cond: Callable[[], bool], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


def _start_simulator(env: dict[str, str], params: Path, log: Path) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "rov_sim.simulator_node", "--ros-args", "--params-file"]
    with open(log, "wb") as fh:
        return subprocess.Popen([*cmd, str(params)], env=env, stdout=fh, stderr=subprocess.STDOUT)


def _surge(tau: np.ndarray) -> float:
    return float(tau[0])


def test_simulator_retreats_then_holds_when_the_commands_stop(
    client: Client, ros_domain_id: Any, tmp_path: Path
) -> None:
    """Lockstep, the filter gone after 1 s: the last command (+50 N, toward the pile) acts for
    command_watchdog.timeout_s more of sim time (the zero-order hold over missed samples), then
    the retreat (-200 N along body -x, away from the structure, nothing on the other axes) for
    retreat_duration_s, then the hold (zero)."""
    answered = 15  # samples 0..14 answered with +50 N, then silence
    achieved: dict[int, np.ndarray] = {}
    status: list[dict[str, Any]] = []
    pub = client.node.create_publisher(
        WrenchStamped, topics.ROV_WRENCH, client.qos(topics.ROV_WRENCH)
    )
    command = np.array([50.0, 0.0, 0.0, 0.0, 0.0, 0.0])

    def on_truth(msg: Odometry) -> None:
        t_ns = conversions.stamp_ns(msg)
        k = round(t_ns * RATE_HZ * 1e-9)
        if k < answered:
            pub.publish(conversions.wrench_to_msg(t_ns, command))

    def on_achieved(msg: WrenchStamped) -> None:
        t_ns, tau = conversions.wrench_from_msg(msg)
        achieved[round(t_ns * RATE_HZ * 1e-9)] = tau

    import json

    client.node.create_subscription(
        Odometry, topics.SIM_GROUND_TRUTH, on_truth, client.qos(topics.SIM_GROUND_TRUTH)
    )
    client.node.create_subscription(
        WrenchStamped,
        topics.SIM_WRENCH_ACHIEVED,
        on_achieved,
        client.qos(topics.SIM_WRENCH_ACHIEVED),
    )
    client.node.create_subscription(
        String, topics.SIM_STATUS, lambda m: status.append(json.loads(m.data)), 10
    )
    duration_s = 6.0
    params = _params(
        tmp_path,
        scenario_file=str(_scenario(tmp_path, duration_s)),
        time_mode="lockstep",
        wrench_source_node="",
        wrench_timeout_s=0.05,
        resend_period_s=0.02,
        startup_topics=[f"{topics.ROV_WRENCH}:1:1", f"{topics.SIM_WRENCH_ACHIEVED}:1:1"],
        startup_settle_s=1.0,
    )
    sim = _start_simulator(ros_domain_id.env, params, tmp_path / "simulator.log")
    try:
        assert wait_for(lambda: bool(status), 120.0), (tmp_path / "simulator.log").read_text()
        sim.wait(timeout=30)
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    log = (tmp_path / "simulator.log").read_text()
    assert sim.returncode == 0, log
    # The wrench that acted over [t_{k-1}, t_k) is published with sample k.
    acted = {k - 1: tau for k, tau in achieved.items() if k >= 1}
    n = round(duration_s * RATE_HZ) - 1
    assert sorted(acted) == list(range(n)), sorted(acted)
    last = answered - 1

    def t_ns(k: int) -> int:  # the simulator's sample instants (integer ns, sim time)
        return round(k * 1e9 / RATE_HZ)

    timeout_ns = round(DEFAULTS.timeout_s * 1e9)
    retreat_ns = round(DEFAULTS.retreat_duration_s * 1e9)
    start_ns = t_ns(last) + timeout_ns  # the retreat starts when the last command is that old
    first_retreat = None
    for k in range(n):
        tau = acted[k]
        if t_ns(k) - t_ns(last) <= timeout_ns:
            expected = command  # fresh, then held while at most timeout_s old
        elif t_ns(k) - start_ns < retreat_ns:
            expected = np.array([-DEFAULTS.retreat_force_n, 0, 0, 0, 0, 0])
            first_retreat = k if first_retreat is None else first_retreat
        else:
            expected = np.array([-DEFAULTS.hold_force_n, 0, 0, 0, 0, 0])
        np.testing.assert_array_equal(tau, expected, err_msg=f"sample {k}")
    assert first_retreat is not None and _surge(acted[first_retreat]) < 0.0  # away (-x body)
    final = status[-1]
    assert final["command_retreats"] == 1 and final["command_mode"] == "hold"
    assert "retreat, 200 N along body -x" in log and "hold, 0 N along body -x" in log


def test_simulator_drops_stale_and_replayed_commands(
    client: Client, ros_domain_id: Any, tmp_path: Path
) -> None:
    """Realtime: a command stamped more than max_command_age_s before the clock, and one
    stamped at or before the last applied one, are dropped (never applied late); a fresh one is
    applied; when the commands stop the vehicle gets the retreat, never zero at once."""
    seen: list[float] = []
    status: list[dict[str, Any]] = []
    pub = client.node.create_publisher(
        WrenchStamped, topics.ROV_WRENCH, client.qos(topics.ROV_WRENCH)
    )

    def on_achieved(msg: WrenchStamped) -> None:
        seen.append(float(conversions.wrench_from_msg(msg)[1][0]))

    import json

    client.node.create_subscription(
        WrenchStamped,
        topics.SIM_WRENCH_ACHIEVED,
        on_achieved,
        client.qos(topics.SIM_WRENCH_ACHIEVED),
    )
    client.node.create_subscription(
        String, topics.SIM_STATUS, lambda m: status.append(json.loads(m.data)), 10
    )
    params = _params(
        tmp_path,
        scenario_file=str(_scenario(tmp_path, 12.0)),
        time_mode="realtime",
        wrench_source_node="",
        startup_topics=[f"{topics.ROV_WRENCH}:1:1", f"{topics.SIM_WRENCH_ACHIEVED}:1:1"],
        startup_settle_s=1.0,
    )
    sim = _start_simulator(ros_domain_id.env, params, tmp_path / "simulator.log")

    def send(stamp_ns: int, surge_n: float) -> None:
        tau = np.zeros(6)
        tau[0] = surge_n
        pub.publish(conversions.wrench_to_msg(stamp_ns, tau))

    def shows(value: float) -> bool:
        return value in seen[-20:]

    try:
        assert wait_for(lambda: len(seen) > 5, 60.0), (tmp_path / "simulator.log").read_text()
        # Keep the stream fresh (the watchdog's timeout is 0.5 s) between the probes.
        first = time.time_ns()
        send(first, 30.0)
        assert wait_for(lambda: shows(30.0), 5.0)
        send(time.time_ns() - 2_000_000_000, 77.0)  # 2 s old: stale
        send(first, 88.0)  # the stamp already applied: a replay
        send(first - 1_000_000, 88.0)  # older than the applied one: a backlog
        fresh_deadline = time.monotonic() + 0.3
        while time.monotonic() < fresh_deadline:
            time.sleep(0.02)
        send(time.time_ns(), 40.0)
        assert wait_for(lambda: shows(40.0), 5.0)
        assert wait_for(lambda: shows(-DEFAULTS.retreat_force_n), 10.0)  # the stream stopped
        assert wait_for(lambda: bool(status), 60.0)
        sim.wait(timeout=30)
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    assert 77.0 not in seen and 88.0 not in seen
    after_40 = seen[seen.index(40.0) :]
    first_other = next(v for v in after_40 if v != 40.0)
    assert first_other == -DEFAULTS.retreat_force_n  # from the last command straight to retreat
    final = status[-1]
    assert final["commands_dropped"] == {"replayed": 2, "stale": 1}, final
    assert final["command_retreats"] >= 1
    log = (tmp_path / "simulator.log").read_text()
    assert "dropped (stale: age +2.0" in log and "limit max_command_age_s = 0.5 s" in log


def test_filter_drops_a_sample_too_old_to_act_on(client: Client) -> None:
    """A sample whose stamp is plausible for the synchroniser (within stamp_window_s) but older
    than max_sample_age_s when the filter would act on it gets no command (a backlog released
    after a stall is never published); a fresh one does."""
    from rclpy.parameter import Parameter
    from rov_control.cbf_safety_filter_node import CbfSafetyFilterNode

    node = CbfSafetyFilterNode(
        context=client.context,
        parameter_overrides=[
            Parameter("control.mode", value="nominal"),
            Parameter("nominal_deadline_s", value=0.05),
        ],
    )
    client.executor.add_node(node)
    try:
        stamps: list[int] = []
        client.node.create_subscription(
            WrenchStamped,
            topics.ROV_WRENCH,
            lambda m: stamps.append(conversions.stamp_ns(m)),
            client.qos(topics.ROV_WRENCH),
        )
        odom = client.node.create_publisher(
            Odometry, topics.ROV_ODOMETRY, client.qos(topics.ROV_ODOMETRY)
        )
        nominal = client.node.create_publisher(
            WrenchStamped, topics.ROV_WRENCH_NOMINAL, client.qos(topics.ROV_WRENCH_NOMINAL)
        )
        assert wait_for(
            lambda: odom.get_subscription_count() > 0 and nominal.get_subscription_count() > 0,
            10.0,
        )
        assert wait_for(lambda: len(stamps) > 0, 10.0)  # its safe command: matched both ways

        def sample(t_ns: int) -> None:
            nominal.publish(conversions.wrench_to_msg(t_ns, np.zeros(6)))
            odom.publish(conversions.odometry_to_msg(t_ns, np.zeros(6), np.zeros(6)))

        old = time.time_ns() - 500_000_000  # 0.5 s: inside stamp_window_s, past 0.2 s
        sample(old)
        fresh = time.time_ns()
        sample(fresh)
        assert wait_for(lambda: fresh in stamps, 10.0), "no command for the fresh sample"
        assert old not in stamps
        assert node.stale_samples_dropped == 1
    finally:
        client.executor.remove_node(node)
        node.destroy_node()


def test_example_driver_applies_the_same_watchdog(client: Client) -> None:
    """scripts/example_vehicle_driver.py: a stale command is dropped, a fresh one applied, and
    with no fresh command for command_watchdog.timeout_s the thrusters get the retreat along -x."""
    import importlib.util

    from rclpy.parameter import Parameter

    spec = importlib.util.spec_from_file_location(
        "example_vehicle_driver", REPO / "scripts" / "example_vehicle_driver.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    driver = module.ExampleVehicleDriver(
        context=client.context,
        parameter_overrides=[Parameter("command_watchdog.timeout_s", value=0.2)],
    )
    try:
        tau = np.array([60.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        driver._on_wrench(conversions.wrench_to_msg(time.time_ns() - 2_000_000_000, tau * 2))
        driver._on_wrench(conversions.wrench_to_msg(time.time_ns(), tau))
        driver._thruster_update()
        np.testing.assert_array_equal(driver.applied, tau)
        assert driver.dropped == 1 and driver.wrench_count == 1
        assert wait_for(lambda: driver.watchdog.command_age_s(time.monotonic_ns()) > 0.25, 5.0)
        driver._thruster_update()
        np.testing.assert_array_equal(driver.applied, [-200.0, 0, 0, 0, 0, 0])
    finally:
        driver.close()
        driver.destroy_node()
