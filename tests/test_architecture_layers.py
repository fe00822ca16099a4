"""The package floors: each package imports only the floors below it, math modules import no ROS,
and nothing in the repository points outside it."""

from __future__ import annotations

import ast
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "ros_ws" / "src"
# Floor order, lowest first: a package may import the packages before it, never after it, and
# rov_sim and rov_control stand side by side on the same floor (neither imports the other).
ALLOWED: dict[str, set[str]] = {
    "rov_msgs_py": set(),
    "rov_sim": {"rov_msgs_py"},
    "rov_control": {"rov_msgs_py"},
    "rov_bringup": {"rov_msgs_py", "rov_sim", "rov_control"},
}
PROJECT = set(ALLOWED)
ROS_MODULES = ("rclpy", "rcl_interfaces", "rosidl_runtime_py", "ament_index_python")
ROS_MESSAGE_SUFFIXES = ("_msgs", "_interfaces")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _modules(package: str) -> list[Path]:
    return sorted((SRC / package / package).glob("*.py"))


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_packages_import_only_the_floors_below(package: str) -> None:
    bad = []
    for path in _modules(package):
        for name in _imports(path) & PROJECT - {package} - ALLOWED[package]:
            bad.append(f"{path.relative_to(REPO)} imports {name}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("package", ["rov_sim", "rov_control"])
def test_math_modules_import_no_ros(package: str) -> None:
    """Only the thin node modules (``*_node.py``) of the plant and control packages touch ROS."""
    bad = []
    for path in _modules(package):
        if path.name.endswith("_node.py"):
            continue
        for name in _imports(path):
            if name.startswith(ROS_MODULES) or name.endswith(ROS_MESSAGE_SUFFIXES):
                bad.append(f"{path.relative_to(REPO)} imports {name}")
    assert not bad, "\n".join(bad)


def test_layer_check_would_catch_an_upward_import(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("import numpy\nfrom rov_control.cbf_filter import CbfParams\nimport rclpy\n")
    assert _imports(probe) == {"numpy", "rov_control", "rclpy"}


def test_nothing_points_outside_the_repository() -> None:
    files = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    needles = ("../" + "shared", "DESIGN" + ".md")
    hits = []
    for name in files:
        path = REPO / name
        if not path.is_file() or path.suffix in (".png", ".csv", ".mcap"):
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        hits += [f"{name}: {n}" for n in needles if n in text]
    assert not hits, "\n".join(hits)


def test_parameter_docs_are_generated_from_the_sections() -> None:
    import sys

    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "gen_param_docs.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


def test_every_test_module_belongs_to_one_package_suite() -> None:
    """``colcon test`` runs tests/ per package: no module may be left out or run twice."""
    from package_suites import SUITES, package_modules

    owned = [p.name for package in SUITES for p in package_modules(package)]
    modules = sorted(p.name for p in (REPO / "tests").glob("test_*.py"))
    assert sorted(owned) == modules
