"""Where the project's colcon workspace is installed, and loading its interface package in-process.

`scripts/setup_env.sh` builds every package of ``ros_ws/src`` with ``colcon build
--symlink-install --merge-install`` into ``ros_ws/install`` (one prefix: ``share/ament_index``,
``lib/<pkg>/<exe>``, ``lib/python3.X/site-packages``, ``lib/lib*.so``). The project's environment
(``scripts/ros_env.sh``, ``rov_bringup.ros_environment.ros_env``, ``tests/conftest.py``) puts
that prefix on ``AMENT_PREFIX_PATH``, ``PYTHONPATH`` and ``LD_LIBRARY_PATH``. ``ROV_WS_INSTALL``
overrides the location.

The rosidl type-support libraries of ``rov_interfaces`` are opened by the ROS C libraries with a
bare ``dlopen("lib<pkg>__rosidl_typesupport_<x>.so")``, which only searches the LD_LIBRARY_PATH
the process started with. A process that started without it (a plain ``python`` that set its
environment afterwards, e.g. pytest through conftest) calls :func:`load_interfaces` first: it
adds the install's site-packages to ``sys.path`` and opens those libraries by full path, after
which the bare dlopen finds them already loaded. No rclpy import.
"""

from __future__ import annotations

import ctypes
import os
import sys
from functools import cache
from pathlib import Path

INTERFACE_PACKAGE: str = "rov_interfaces"
# ros_ws/src/rov_msgs_py/rov_msgs_py/workspace.py -> ros_ws
_WS_FROM_SOURCE = Path(__file__).resolve().parents[3]


def install_prefix() -> Path:
    """The merged colcon install prefix of the project's workspace (may not exist yet)."""
    env = os.environ.get("ROV_WS_INSTALL")
    return Path(env) if env else _WS_FROM_SOURCE / "install"


def python_site(prefix: Path | None = None) -> Path:
    """``lib/python3.X/site-packages`` of an install prefix (for this interpreter's 3.X)."""
    p = install_prefix() if prefix is None else prefix
    return p / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"


def env_paths(prefix: Path | None = None) -> dict[str, str]:
    """The entries the install prefix adds: AMENT_PREFIX_PATH, PYTHONPATH, LD_LIBRARY_PATH."""
    p = install_prefix() if prefix is None else prefix
    return {
        "AMENT_PREFIX_PATH": str(p),
        "PYTHONPATH": str(python_site(p)),
        "LD_LIBRARY_PATH": str(p / "lib"),
    }


def prepend_paths(env: dict[str, str], prefix: Path | None = None) -> dict[str, str]:
    """``env`` with the install prefix's entries in front of each path variable (in place)."""
    for key, value in env_paths(prefix).items():
        parts = [x for x in env.get(key, "").split(os.pathsep) if x and x != value]
        env[key] = os.pathsep.join([value, *parts])
    return env


@cache
def load_interfaces() -> Path:
    """Make ``rov_interfaces`` importable and its type supports loadable in this process.

    Returns the install prefix; FileNotFoundError (naming the set-up command) when the package
    was not built.
    """
    prefix = install_prefix()
    libs = sorted((prefix / "lib").glob(f"lib{INTERFACE_PACKAGE}__*.so"))
    site = python_site(prefix)
    if not libs or not (site / INTERFACE_PACKAGE).is_dir():
        raise FileNotFoundError(
            f"{INTERFACE_PACKAGE} is not built in {prefix}: run `bash scripts/setup_env.sh`"
        )
    if str(site) not in sys.path:
        sys.path.insert(0, str(site))
    # generator_c first: the others link against it (RUNPATH $ORIGIN finds it either way).
    libs.sort(key=lambda p: "rosidl_generator_c" not in p.name)
    for lib in libs:
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
    return prefix


def try_load_interfaces() -> Path | None:
    """:func:`load_interfaces` when the workspace is built, else None (then ``rov_interfaces``
    may still come from another sourced workspace; importing it decides)."""
    try:
        return load_interfaces()
    except FileNotFoundError:
        return None
