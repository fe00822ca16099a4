"""The launcher announces its ROS_DOMAIN_ID before the graph starts, and `scripts/ros_env.sh
RUN_DIR` attaches a shell (or a command) to the running graph."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from rov_bringup import graph_run, ros_environment

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
ROS_ENV_SH = REPO / "scripts" / "ros_env.sh"
# Lists the nodes of the domain this process is in, once the whole graph (8 nodes) is seen.
LIST_NODES = r"""
import os, sys, time
import rclpy
from rclpy.node import Node
rclpy.init()
node = Node("attach_probe")
deadline = time.monotonic() + 20.0
names = set()
while time.monotonic() < deadline:
    names = {n for n, _ in node.get_node_names_and_namespaces()}
    if len(names - {"attach_probe"}) >= 8:
        break
    time.sleep(0.2)
print(os.environ["ROS_DOMAIN_ID"], " ".join(sorted(names - {"attach_probe"})))
node.destroy_node()
rclpy.shutdown()
"""


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_ENV_VENV=sys.prefix, **extra)
    return env


def test_ros_env_sh_reads_the_run_directory(tmp_path: Path) -> None:
    (tmp_path / "ros_domain_id").write_text("177\n")
    sourced = subprocess.run(
        ["bash", "-c", f'. "{ROS_ENV_SH}" "{tmp_path}" && echo "$ROS_DOMAIN_ID"'],
        env=_env(ROS_DOMAIN_ID="3"),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert sourced.returncode == 0, sourced.stderr
    assert sourced.stdout == "177\n"
    assert f"attached to the graph of {tmp_path} (ROS_DOMAIN_ID=177)" in sourced.stderr
    executed = subprocess.run(
        ["bash", str(ROS_ENV_SH), str(tmp_path), "--", "sh", "-c", "echo $ROS_DOMAIN_ID"],
        env=_env(ROS_DOMAIN_ID="3"),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert (executed.returncode, executed.stdout) == (0, "177\n"), executed.stderr
    missing = subprocess.run(
        ["bash", str(ROS_ENV_SH), str(tmp_path / "nope"), "--", "true"],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert missing.returncode == 2
    assert "nope/ros_domain_id not found" in missing.stderr


def test_launcher_announces_domain_and_a_shell_attaches(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    domain = ros_environment.pick_domain_id(190, 199)
    out = tmp_path / "run"
    seen: dict[str, object] = {}

    def attach(group, monitor) -> None:
        seen["file"] = (out / "ros_domain_id").read_text()
        seen["stderr_so_far"] = capfd.readouterr().err
        # A shell that was in another domain joins the run's graph through the run directory.
        res = subprocess.run(
            ["bash", str(ROS_ENV_SH), str(out), "--", sys.executable, "-c", LIST_NODES],
            env=_env(ROS_DOMAIN_ID=str(domain - 50)),
            capture_output=True,
            text=True,
            timeout=60,
        )
        seen["probe"] = (res.returncode, res.stdout.strip(), res.stderr[-2000:])

    # 150 s of simulated time: about 11 s of wall time at the graph's 13-14x, so the simulator
    # is still running while the probe starts (1-3 s for Python, rclpy and discovery) and lists
    # the graph. 30 s (about 2 s of wall time since the graph got faster) let the simulator end
    # first in one CI run.
    hooks = graph_run.RunHooks(at_sim_time=[(0.5, attach)])
    result = graph_run.run_graph(PAPER, out, duration_s=150.0, domain_id=domain, hooks=hooks)
    assert result.ok, result.failures
    assert result.domain_id == domain
    assert seen["file"] == f"{domain}\n"
    assert (out / "ros_domain_id").read_text() == f"{domain}\n"
    # Printed at start: already on stderr while the graph runs, before any node's first line.
    line = f"ROS_DOMAIN_ID={domain} (attach a shell: . scripts/ros_env.sh {out})"
    assert line in str(seen["stderr_so_far"]).splitlines()
    code, stdout, err = seen["probe"]
    assert code == 0, err
    got_domain, *nodes = stdout.split()
    assert got_domain == str(domain)
    # The whole graph of the run (the seven nodes and the launcher's monitor), nothing else.
    assert nodes == sorted(
        [
            "cbf_safety_filter",
            "disturbance_observer",
            "graph_launcher",
            "nominal_controller",
            "recorder",
            "reference_source",
            "sensors",
            "simulator",
        ]
    )
