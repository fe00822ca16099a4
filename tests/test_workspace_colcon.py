"""The three ament_python packages build with colcon and land where `ros2 run` looks.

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
    env = dict(os.environ)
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
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert "4 packages finished" in proc.stdout
    install = tmp_path / "install"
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
