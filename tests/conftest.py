"""Test-session environment for every test of the project.

At import time (before any test module imports rclpy) it confines DDS to this machine and to a
private domain, points ament_index at the workspace install (ros_ws/install) and the venv, and
makes matplotlib headless. Values already
set in the environment win (CI or a developer can pin ROS_DOMAIN_ID).
"""

from __future__ import annotations

import os
import random
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
DOMAIN_RANGE = (101, 200)


def _venv_prefix() -> str:
    # Prefer the interpreter that runs the tests when it carries the ROS wheels' share/ tree.
    for candidate in (Path(sys.prefix), REPO_ROOT / ".venv"):
        if (candidate / "share" / "ament_index").is_dir():
            return str(candidate)
    return str(REPO_ROOT / ".venv")


def _configure_environment() -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    prefix = _venv_prefix()
    existing = os.environ.get("AMENT_PREFIX_PATH", "")
    if prefix not in existing.split(os.pathsep):
        os.environ["AMENT_PREFIX_PATH"] = prefix + (os.pathsep + existing if existing else "")
    # The workspace's colcon install (scripts/setup_env.sh): rov_interfaces and the project's
    # packages in the ament index, for this process and its children (rov_msgs_py.workspace).
    install = Path(os.environ.get("ROV_WS_INSTALL", REPO_ROOT / "ros_ws" / "install"))
    site = install / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    for key, value in (
        ("AMENT_PREFIX_PATH", install),
        ("PYTHONPATH", site),
        ("LD_LIBRARY_PATH", install / "lib"),
    ):
        parts = [p for p in os.environ.get(key, "").split(os.pathsep) if p and p != str(value)]
        os.environ[key] = os.pathsep.join([str(value), *parts])
    if str(site) not in sys.path:
        sys.path.insert(0, str(site))
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ["MPLBACKEND"] = "Agg"
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(*DOMAIN_RANGE)))


_configure_environment()
try:
    # In-process: the type supports of rov_interfaces load without a startup LD_LIBRARY_PATH.
    from rov_msgs_py.workspace import try_load_interfaces

    try_load_interfaces()
except ImportError:  # rov_msgs_py itself not importable: its tests fail on their own
    pass
_used_domains: set[int] = {int(os.environ["ROS_DOMAIN_ID"])}


# Test modules that start ROS processes (nodes, graphs, colcon) or run long simulations; every
# other test module is the fast unit tier.
GRAPH_MODULES = {
    "test_graph_e2e",
    "test_graph_compose",
    "test_graph_faults",
    "test_graph_faults_realtime",
    "test_graph_realtime",
    "test_graph_realtime_load",
    "test_graph_scenarios",
    "test_graph_launch",
    "test_nodes_graph_lockstep",
    "test_nodes_params",
    "test_nodes_inputs",
    "test_msgs_recorder",
    "test_workspace_colcon",
    "test_scripts_user_errors",
    "test_workspace_ament_index",
    "test_graph_attach",
    "test_graph_node_shutdown",
    "test_graph_namespaces",
    "test_graph_introspection",
    "test_graph_vehicle_driver",
    "test_graph_last_hop",
    "test_graph_time_faults",
    "test_graph_fault_campaign",
    "test_graph_live_view",
}
SLOW_MODULES = {
    "test_closed_loop_paper",
    "test_closed_loop_identity",
    "test_closed_loop_sampled_step",
    "test_closed_loop_model_error",
    "test_compare_filters",
    "test_sweep",
    "test_studies_cluster",
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Tier markers by module: ``graph``, ``slow`` or ``unit``."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        if module in GRAPH_MODULES:
            item.add_marker(pytest.mark.graph)
        elif module in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
        else:
            item.add_marker(pytest.mark.unit)


class RosDomain(NamedTuple):
    """A fresh DDS domain for one multi-process test and the environment to run children in."""

    domain_id: int
    env: dict[str, str]


@pytest.fixture
def ros_domain_id() -> Iterator[RosDomain]:
    """Fresh ROS_DOMAIN_ID (not used before in this session) plus a matching env dict.

    Use `env` for subprocesses and `rclpy.init(domain_id=domain_id)` (or a Context) in the test
    process, so parallel tests and parallel sessions do not see each other's traffic.
    """
    rng = random.SystemRandom()
    free = [d for d in range(DOMAIN_RANGE[0], DOMAIN_RANGE[1] + 1) if d not in _used_domains]
    if not free:
        _used_domains.clear()
        free = list(range(DOMAIN_RANGE[0], DOMAIN_RANGE[1] + 1))
    domain = rng.choice(free)
    _used_domains.add(domain)
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["PYTHONUNBUFFERED"] = "1"
    yield RosDomain(domain, env)
