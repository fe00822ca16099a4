"""Launcher pieces without a graph: params files, child environment, domain choice, processes."""

from __future__ import annotations

import random
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml
from rov_bringup import graph_run, params_files, processes, ros_environment
from rov_msgs_py import wiring, workspace

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"


def test_params_document_is_rcl_form_with_homogeneous_lists() -> None:
    doc = params_files.params_document(
        {"control": {"thrust_limits": [500, 500.0], "mode": "cbf"}, "x": [1, 2]}
    )
    params = doc["/**"]["ros__parameters"]
    assert params["control"]["thrust_limits"] == [500.0, 500.0]
    assert all(isinstance(v, float) for v in params["control"]["thrust_limits"])
    assert params["x"] == [1, 2] and all(isinstance(v, int) for v in params["x"])


def test_vehicle_mode_locks_the_envelope_of_every_node(tmp_path: Path) -> None:
    """run_scenario.py --vehicle-mode: lock_envelope on every node's params file (every node
    declares it through RuntimeParameters, so it is an unknown parameter nowhere:
    test_graph_introspection dumps and reloads each node's parameters)."""
    scenario, path = params_files.prepare_scenario(PAPER, tmp_path, duration_s=3.0)
    p = params_files.node_parameters(scenario, path, "lockstep", tmp_path / "bag")
    assert not any("lock_envelope" in v for v in p.values())
    params_files.lock_envelope(p)
    assert set(p) == set(wiring.GRAPH_NODES)
    assert all(v["lock_envelope"] is True for v in p.values())


def test_node_parameters_carry_the_scenario_sections(tmp_path: Path) -> None:
    scenario, path = params_files.prepare_scenario(PAPER, tmp_path, seed=7, duration_s=3.0)
    raw = scenario.raw
    assert scenario.seed == 7 and scenario.duration_s == 3.0
    reread = yaml.safe_load(path.read_text())
    assert reread["seed"] == 7 and reread["control"]["cbf"]["t1_s"] == 0.01
    p = params_files.node_parameters(scenario, path, "lockstep", tmp_path / "bag")
    assert set(p) == set(wiring.GRAPH_NODES)
    assert all(v["use_sim_time"] is True for n, v in p.items() if n != "simulator")
    assert "use_sim_time" not in p["simulator"]  # the clock source runs on its own clock
    assert p["cbf_safety_filter"]["control"]["cbf"] == raw["control"]["cbf"]
    assert p["cbf_safety_filter"]["timing"] == {"sample_rate_hz": 15.0}
    assert p["disturbance_observer"]["environment"] == {"gravity_m_s2": 9.82}
    assert p["nominal_controller"]["control"]["nominal"] == {"kp": 10.0, "kd": 3.17}
    assert p["reference_source"]["reference"]["heave_speed_m_s"] == 0.06
    assert p["simulator"]["scenario_file"] == str(path)
    assert p["recorder"]["bag_name"] == "bag"
    rt = params_files.node_parameters(
        scenario, path, "realtime", tmp_path / "bag", {"cbf_safety_filter": {"x": 1}}
    )
    assert "use_sim_time" not in rt["cbf_safety_filter"] and rt["cbf_safety_filter"]["x"] == 1
    with pytest.raises(ValueError, match="unknown node"):
        params_files.node_parameters(scenario, path, "lockstep", tmp_path / "bag", {"nobody": {}})
    with pytest.raises(ValueError, match="mode"):
        params_files.node_parameters(scenario, path, "fast", tmp_path / "bag")


def test_prepare_scenario_rejects_bad_override(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="duration_s"):
        params_files.prepare_scenario(PAPER, tmp_path, duration_s=-1.0)


def test_ros_env_confines_dds() -> None:
    env = ros_environment.ros_env(
        171, {"AMENT_PREFIX_PATH": "/opt/x", "ROS_STATIC_PEERS": "10.0.0.1"}
    )
    assert env["ROS_DOMAIN_ID"] == "171"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_STATIC_PEERS" not in env
    # The workspace's colcon install first, then the venv with the ROS wheels, then the caller's.
    install = workspace.install_prefix()
    assert env["AMENT_PREFIX_PATH"].split(":") == [str(install), sys.prefix, "/opt/x"]
    assert env["PYTHONPATH"].split(":")[0] == str(workspace.python_site())
    assert env["LD_LIBRARY_PATH"].split(":")[0] == str(install / "lib")
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        ros_environment.ros_env(233)


def test_domain_port_mapping_and_pick() -> None:
    # RTPS: domain d owns UDP ports [7400 + 250 d, 7400 + 250 d + 250).
    assert ros_environment.domain_in_use(3, {7400 + 750 + 11})
    assert not ros_environment.domain_in_use(3, {7400 + 750 + 250})
    d = ros_environment.pick_domain_id(160, 179, random.Random(1))
    assert 160 <= d <= 179
    with pytest.raises(ValueError):
        ros_environment.pick_domain_id(200, 240)


def test_process_group_reaps_cpu_and_escalates(tmp_path: Path) -> None:
    # A child that burns 0.3 s of CPU, then ignores SIGINT: stop() must escalate to SIGTERM,
    # and the reaped rusage must show the CPU it used.
    (tmp_path / "burn.py").write_text(
        "import signal, time\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
        "t = time.process_time()\n"
        "while time.process_time() - t < 0.3:\n"
        "    pass\n"
        "print('burned', flush=True)\n"
        "time.sleep(60)\n"
    )
    env = ros_environment.ros_env(165)
    env["PYTHONPATH"] = str(tmp_path)
    group = processes.ProcessGroup(tmp_path / "logs", env)
    proc = group.start("burn", "burn")
    for _ in range(200):
        if "burned" in proc.log_path.read_text():
            break
        group.wait([], 0.0)
        time.sleep(0.02)
    group.stop(["burn"], sigint_timeout_s=0.3, sigterm_timeout_s=5.0)
    assert not proc.alive
    assert proc.returncode == -signal.SIGTERM
    assert proc.cpu_s >= 0.25
    assert group.cpu_report()["burn"]["total_s"] == pytest.approx(proc.cpu_s)
    # A killed node (fault injection) is reaped with SIGKILL's status.
    other = group.start("sleeper", "burn")
    group.kill("sleeper")
    assert other.returncode == -signal.SIGKILL


def test_format_progress() -> None:
    line = graph_run.format_progress(5.0, 10.0, 2.0, width=10)
    assert line.startswith("[#####.....]") and "x 2.50" in line
