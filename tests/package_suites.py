"""Which test modules of tests/ belong to which package, for ``colcon test``.

Each package's ``test/test_package_suite.py`` runs its share of this suite through pytest, so
``colcon test`` tests every package without a second copy of any test.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SUITES: dict[str, tuple[str, ...]] = {
    "rov_msgs_py": ("test_msgs_*.py", "test_nodes_sample_sync.py", "test_architecture_layers.py"),
    "rov_sim": (
        "test_plant_*.py",
        "test_vehicle_*.py",
        "test_waves_*.py",
        "test_tether_*.py",
        "test_sensors_*.py",
        "test_actuation.py",
    ),
    "rov_control": ("test_control_*.py", "test_nodes_params.py", "test_nodes_inputs.py"),
    "rov_bringup": (
        "test_scenario_*.py",
        "test_metrics_*.py",
        "test_figures_*.py",
        "test_closed_loop_*.py",
        "test_compare_*.py",
        "test_sweep.py",
        "test_studies_*.py",
        "test_oracle.py",
        "test_stress_*.py",
        "test_graph_*.py",
        "test_nodes_graph_*.py",
        "test_workspace_*.py",
        "test_scripts_*.py",
        "test_ros_*.py",
        "test_launcher_*.py",
    ),
}


def package_modules(package: str) -> list[Path]:
    return sorted({p for pattern in SUITES[package] for p in (REPO / "tests").glob(pattern)})


def run_package_suite(package: str) -> int:
    """pytest on the package's modules, from the repository root (its conftest applies)."""
    files = [str(p) for p in package_modules(package)]
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *files]
    return subprocess.run(cmd, cwd=REPO, check=False).returncode
