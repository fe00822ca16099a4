"""After the set-up, every project package and executable is in the ament index the project's
environment points at (ros_ws/install, scripts/ros_env.sh and rov_bringup.ros_environment), so
`ros2 run <pkg> <exe>` and `ros2 interface show rov_interfaces/msg/CbfState` need no further step.

`ros2 run` resolves a package through the ament index (`ament_index_python.get_package_prefix`)
and runs `<prefix>/lib/<pkg>/<exe>`; both are checked here with rclpy-free ament_index_python in
a child process started with the project's environment.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rov_bringup import ros_environment
from rov_msgs_py import workspace

REPO = Path(__file__).resolve().parents[1]
INSTALL = workspace.install_prefix()
PACKAGES = {"rov_interfaces", "rov_msgs_py", "rov_sim", "rov_control", "rov_bringup"}
EXECUTABLES = {
    "rov_interfaces": set(),
    "rov_msgs_py": {"recorder", "recover_bag"},
    "rov_sim": {"simulator", "sensors"},
    "rov_control": {
        "cbf_safety_filter",
        "disturbance_observer",
        "nominal_controller",
        "reference_source",
    },
    "rov_bringup": {"run_scenario", "live_view"},
}
PROBE = r"""
import json, os
from ament_index_python.packages import get_packages_with_prefixes, get_package_prefix
from ament_index_python.resources import get_resource
pkgs = get_packages_with_prefixes()
out = {"prefixes": {p: pkgs.get(p) for p in %(packages)r}, "executables": {}}
for p in %(packages)r:
    lib = os.path.join(get_package_prefix(p), "lib", p)
    out["executables"][p] = sorted(
        n for n in (os.listdir(lib) if os.path.isdir(lib) else [])
        if os.access(os.path.join(lib, n), os.X_OK) and not os.path.isdir(os.path.join(lib, n))
    )
out["interfaces"] = get_resource("rosidl_interfaces", "rov_interfaces")[0].split()
print(json.dumps(out))
"""


def _probe(cmd_prefix: list[str], env: dict[str, str]) -> dict:
    code = PROBE % {"packages": sorted(PACKAGES)}
    res = subprocess.run(
        [*cmd_prefix, sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def _check(found: dict) -> None:
    assert found["prefixes"] == {p: str(INSTALL) for p in sorted(PACKAGES)}
    assert found["executables"] == {p: sorted(e) for p, e in EXECUTABLES.items()}
    assert found["interfaces"] == [
        "msg/CbfState.idl",
        "msg/CbfState.msg",
        "msg/Clearance.idl",
        "msg/Clearance.msg",
    ]


@pytest.fixture
def clean_env() -> dict[str, str]:
    """The test process's environment without what conftest added for the workspace."""
    env = dict(os.environ)
    for key in ("AMENT_PREFIX_PATH", "PYTHONPATH", "LD_LIBRARY_PATH"):
        parts = [p for p in env.get(key, "").split(os.pathsep) if p and str(INSTALL) not in p]
        env[key] = os.pathsep.join(parts)
    return env


def test_ament_index_lists_every_package_and_executable_via_ros_env(clean_env) -> None:
    _check(_probe([], ros_environment.ros_env(171, clean_env)))


def test_ament_index_lists_every_package_and_executable_via_ros_env_sh(clean_env) -> None:
    env = {**clean_env, "ROS_ENV_VENV": sys.prefix, "ROS_DOMAIN_ID": "171"}
    _check(_probe(["bash", str(REPO / "scripts" / "ros_env.sh"), "--"], env))


def test_installed_executable_runs_like_ros2_run(tmp_path: Path, clean_env) -> None:
    """What `ros2 run rov_msgs_py recorder --ros-args ...` executes, in the project's
    environment: the installed script starts the node, which rejects the bad parameter by name."""
    exe = INSTALL / "lib" / "rov_msgs_py" / "recorder"
    res = subprocess.run(
        [str(exe), "--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "qos_depth:=0"],
        env=ros_environment.ros_env(171, clean_env),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2, res.stderr[-2000:]
    assert "recorder: recorder.qos_depth = 0: must be >= 1" in res.stderr
