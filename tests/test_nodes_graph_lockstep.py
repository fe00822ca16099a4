"""The six nodes in lockstep reproduce rov_sim.closed_loop sample for sample (docs/decisions.md,
time).

Every node runs as its own OS process with a params file, exactly as a launcher starts them; the
test process records /sim/ground_truth, /rov/wrench and /rov/cbf/state and compares them with the
in-process runner on the same (shortened) paper scenario.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
DURATION_S = 2.0
NODES = (
    "rov_sim.sensors_node",
    "rov_control.reference_source_node",
    "rov_control.disturbance_observer_node",
    "rov_control.nominal_controller_node",
    "rov_control.cbf_safety_filter_node",
)


def _write_inputs(tmp_path: Path) -> tuple[Path, Path]:
    scenario = yaml.safe_load((REPO / "scenarios" / "paper.yaml").read_text())
    scenario["duration_s"] = DURATION_S
    scenario["tether"]["youngs_modulus_pa"] = float(scenario["tether"]["youngs_modulus_pa"])
    scenario_file = tmp_path / "short.yaml"
    scenario_file.write_text(yaml.safe_dump(scenario))
    params = {
        "/**": {"ros__parameters": {"use_sim_time": True}},
        "simulator": {
            "ros__parameters": {"scenario_file": str(scenario_file), "use_sim_time": False}
        },
        "sensors": {"ros__parameters": {"scenario_file": str(scenario_file)}},
    }
    params_file = tmp_path / "params.yaml"
    params_file.write_text(yaml.safe_dump(params))
    return scenario_file, params_file


def test_lockstep_graph_matches_in_process_runner(tmp_path: Path, ros_domain_id) -> None:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rov_bringup.closed_loop import run_closed_loop
    from rov_bringup.scenario import load_scenario
    from rov_msgs_py import cbf_state, conversions, qos, topics
    from std_msgs.msg import String

    scenario_file, params_file = _write_inputs(tmp_path)
    env = ros_domain_id.env
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id.domain_id)
    node = Node("lockstep_probe", context=ctx)
    truth: dict[int, np.ndarray] = {}
    wrench: dict[int, np.ndarray] = {}
    state: dict[int, dict[str, float]] = {}
    deep = qos.to_rclpy(qos.COMMAND.with_depth(1000))

    def on_truth(msg: Odometry) -> None:
        s = conversions.odometry_from_msg(msg)
        truth[s.t_ns] = s.eta

    def on_wrench(msg: WrenchStamped) -> None:
        t_ns, tau = conversions.wrench_from_msg(msg)
        wrench[t_ns] = tau

    def on_state(msg: object) -> None:
        d = cbf_state.from_msg(msg)
        state[cbf_state.msg_stamp_ns(msg)] = d

    status: list[dict] = []
    node.create_subscription(
        String, "/sim/status", lambda m: status.append(json.loads(m.data)), deep
    )
    node.create_subscription(Odometry, topics.SIM_GROUND_TRUTH, on_truth, deep)
    node.create_subscription(WrenchStamped, topics.ROV_WRENCH, on_wrench, deep)
    node.create_subscription(cbf_state.message_class(), topics.ROV_CBF_STATE, on_state, deep)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)

    procs: list[subprocess.Popen] = []
    try:
        args = ["--ros-args", "--params-file", str(params_file)]
        for module in NODES:
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-m", module, *args],
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                )
            )
        sim = subprocess.Popen(
            [sys.executable, "-m", "rov_sim.simulator_node", *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        procs.append(sim)
        deadline = time.monotonic() + 90.0
        while sim.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):  # drain what is still queued
            executor.spin_once(timeout_sec=0.02)
        assert sim.poll() == 0, sim.stdout.read() if sim.stdout else ""
        assert status, "no /sim/status"
        assert status[-1]["missed_deadlines"] == 0, status
        assert status[-1]["samples"] == round(DURATION_S * 15)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)

    ref = run_closed_loop(load_scenario(scenario_file)).series
    stamps = sorted(wrench)
    k_count = len(ref["t_s"])
    assert len(stamps) == k_count == round(DURATION_S * 15)
    assert sorted(truth) == stamps  # one applied wrench per ground-truth sample, same stamps
    np.testing.assert_array_equal(np.array(stamps) * 1e-9, ref["t_s"])
    flagged = {
        t: (state[t]["input_stale"], state[t]["input_fault"])
        for t in stamps
        if state[t]["input_stale"] != 0.0 or state[t]["input_fault"] != 0.0
    }
    assert not flagged, f"stale/fault flags (stamp_ns: (stale, fault)): {flagged}"
    eta_graph = np.array([truth[t] for t in stamps])
    tau_graph = np.array([wrench[t] for t in stamps])
    # Sample 0 only depends on the initial state and the first noise draw: equal to rounding.
    np.testing.assert_allclose(tau_graph[0], ref["tau_applied"][0], rtol=0, atol=1e-6)
    # Same seed, same inputs: the graph reproduces the in-process runner (docs/decisions.md, time).
    np.testing.assert_allclose(eta_graph, ref["eta_true"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(tau_graph, ref["tau_applied"], rtol=0, atol=1e-6)
    gamma = np.array([state[t]["gamma"] for t in stamps])
    np.testing.assert_allclose(gamma, ref["gamma"], rtol=0, atol=1e-9)
