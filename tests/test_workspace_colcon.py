"""The workspace builds with colcon (the interface package rov_interfaces with ament_cmake and
rosidl from the PyPI wheels, the four ament_python packages) and lands where `ros2 run` looks;
every package's manifest lists what its code imports.

`ros2 run <pkg> <exe>` finds executables in <prefix>/lib/<pkg>/ and packages through the ament
index (<prefix>/share/ament_index/resource_index/packages/<pkg>), so both are checked in a
temporary install tree built from the real sources.
"""

from __future__ import annotations

import configparser
import os
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "ros_ws" / "src"
EXECUTABLES = {
    "rov_sim": {"simulator", "sensors"},
    "rov_control": {
        "disturbance_observer",
        "nominal_controller",
        "cbf_safety_filter",
        "reference_source",
    },
    "rov_msgs_py": {"recorder"},
}


@pytest.mark.parametrize("pkg", sorted(EXECUTABLES))
def test_package_manifest_is_format_3_ament_python(pkg: str) -> None:
    manifest = parse_package(str(SRC / pkg / "package.xml"))
    assert manifest.package_format == 3
    assert manifest.name == pkg
    assert manifest.get_build_type() == "ament_python"
    deps = {d.name for d in manifest.exec_depends}
    assert "rclpy" in deps
    assert "python3-numpy" in deps
    if pkg == "rov_control":
        # Real vehicles replace the simulator: the controller must not depend on it.
        assert "rov_sim" not in deps
    cfg = configparser.ConfigParser()
    cfg.read(SRC / pkg / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{pkg}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"
    assert (SRC / pkg / "resource" / pkg).is_file()


def test_colcon_build_installs_executables_and_ament_index(tmp_path: Path) -> None:
    colcon = Path(sys.executable).with_name("colcon")
    assert colcon.is_file(), "colcon is pinned in requirements.txt and must be in the venv"
    # Only the venv's ROS wheels: the workspace's own install (conftest) must not leak in.
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_LIBRARY_PATH")}
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    proc = subprocess.run(
        [
            str(colcon),
            "--log-base",
            str(tmp_path / "log"),
            "build",
            "--base-paths",
            str(SRC),
            "--build-base",
            str(tmp_path / "build"),
            "--install-base",
            str(tmp_path / "install"),
            "--cmake-args",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert "5 packages finished" in proc.stdout
    install = tmp_path / "install"
    share = install / "rov_interfaces" / "share" / "rov_interfaces" / "msg"
    assert sorted(p.name for p in share.iterdir()) == [
        "CbfState.idl",
        "CbfState.json",
        "CbfState.msg",
        "Clearance.idl",
        "Clearance.json",
        "Clearance.msg",
    ]
    assert (share / "CbfState.msg").read_text() == (
        SRC / "rov_interfaces" / "msg" / "CbfState.msg"
    ).read_text()
    for pkg, exes in EXECUTABLES.items():
        lib = install / pkg / "lib" / pkg
        found = {p.name for p in lib.iterdir() if os.access(p, os.X_OK)}
        assert exes <= found, f"{pkg}: missing executables {exes - found} in {lib}"
        marker = install / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg
        assert marker.is_file()
        assert (install / pkg / "share" / pkg / "package.xml").is_file()
        # Each console script imports its node module's main().
        for exe in exes:
            text = (lib / exe).read_text()
            assert "import" in text and "main" in text, text


# Third-party Python modules -> their rosdep keys; ROS packages import under their own name.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "mcap": "python3-mcap-pip",
    "osqp": "python3-osqp-pip",
    "moordyn": "python3-moordyn-pip",
    "cmoordyn": "python3-moordyn-pip",
    "numba": "python3-numba",
    "llvmlite": "python3-llvmlite",
    "dask": "python3-dask",
    "distributed": "python3-distributed",
    "foxglove": "python3-foxglove-sdk-pip",
}
ROS_PACKAGES = {
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "std_msgs",
    "geometry_msgs",
    "nav_msgs",
    "sensor_msgs",
    "rosgraph_msgs",
    "diagnostic_msgs",
    "trajectory_msgs",
    "visualization_msgs",
    "ament_index_python",
    "rov_interfaces",
    "rov_msgs_py",
    "rov_sim",
    "rov_control",
}


def _imported_modules(pkg: str) -> set[str]:
    import ast

    names: set[str] = set()
    for path in (SRC / pkg / pkg).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"__future__", pkg}


@pytest.mark.parametrize("pkg", ["rov_msgs_py", "rov_sim", "rov_control", "rov_bringup"])
def test_manifest_lists_every_imported_dependency(pkg: str) -> None:
    """Every module a package's code imports (at module level or lazily) is an exec_depend."""
    imported = _imported_modules(pkg)
    unknown = imported - set(ROSDEP_KEYS) - ROS_PACKAGES
    assert not unknown, f"{pkg}: map {sorted(unknown)} to a rosdep key in this test"
    needed = {ROSDEP_KEYS.get(m, m) for m in imported}
    declared = {d.name for d in parse_package(str(SRC / pkg / "package.xml")).exec_depends}
    assert needed <= declared, f"{pkg}/package.xml misses exec_depend {sorted(needed - declared)}"


def test_interface_package_manifest() -> None:
    manifest = parse_package(str(SRC / "rov_interfaces" / "package.xml"))
    assert manifest.package_format == 3 and manifest.get_build_type() == "ament_cmake"
    assert {d.name for d in manifest.buildtool_depends} == {
        "ament_cmake",
        "rosidl_default_generators",
    }
    assert {d.name for d in manifest.build_depends} == {"std_msgs", "builtin_interfaces"}
    assert {d.name for d in manifest.exec_depends} == {
        "std_msgs",
        "builtin_interfaces",
        "rosidl_default_runtime",
    }
    assert [g.name for g in manifest.member_of_groups] == ["rosidl_interface_packages"]


def test_setup_names_missing_build_tools_in_one_line(tmp_path: Path) -> None:
    """Without cmake and compilers the set-up stops before touching anything: exit 2, one line."""
    import shutil

    (tmp_path / "bin").mkdir()
    (tmp_path / "bin" / "dirname").symlink_to(shutil.which("dirname"))
    res = subprocess.run(
        [shutil.which("bash"), str(REPO / "scripts" / "setup_env.sh")],
        env={"PATH": str(tmp_path / "bin"), "HOME": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2
    assert res.stdout == ""
    assert res.stderr == (
        "[setup] missing: cmake, a C compiler (cc/gcc), a C++ compiler (c++/g++) "
        "(Debian/Ubuntu: apt-get install cmake g++)\n"
    )
