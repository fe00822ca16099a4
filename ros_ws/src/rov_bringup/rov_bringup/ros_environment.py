"""The ROS environment of a run: a private DDS domain that no traffic leaves.

Discovery stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), every run picks a
``ROS_DOMAIN_ID`` that no local participant uses, and the ament index resolves in the workspace's
colcon install (``rov_msgs_py.workspace``: AMENT_PREFIX_PATH, PYTHONPATH, LD_LIBRARY_PATH) and in
the interpreter's prefix (the venv that carries the ROS wheels).
"""

from __future__ import annotations

import os
import random
import sys
from collections.abc import Mapping

from rov_msgs_py import workspace

# DDS (RTPS) port mapping: domain d uses UDP ports 7400 + 250 d ... + 249 (RTPS 2.x spec,
# section 9.6.1.1), so domain ids above 232 overflow the port range.
RTPS_PORT_BASE = 7400
RTPS_DOMAIN_GAIN = 250
MAX_DOMAIN_ID = 232
DEFAULT_DOMAIN_RANGE = (101, 232)
ROS_DISTRO = "jazzy"  # the ROS 2 distribution of the PyPI wheels in requirements.txt


def udp_ports_in_use() -> set[int]:
    """Local UDP ports bound on this machine (from /proc/net/udp{,6}; empty where unavailable)."""
    ports: set[int] = set()
    for name in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(name, encoding="ascii") as fh:
                next(fh, None)
                for line in fh:
                    parts = line.split()
                    if len(parts) > 1 and ":" in parts[1]:
                        ports.add(int(parts[1].rsplit(":", 1)[1], 16))
        except OSError:
            continue
    return ports


def domain_in_use(domain_id: int, ports: set[int] | None = None) -> bool:
    """True when any RTPS port of ``domain_id`` is bound locally (some participant lives there)."""
    ports = udp_ports_in_use() if ports is None else ports
    lo = RTPS_PORT_BASE + RTPS_DOMAIN_GAIN * domain_id
    return any(lo <= p < lo + RTPS_DOMAIN_GAIN for p in ports)


def pick_domain_id(
    lo: int = DEFAULT_DOMAIN_RANGE[0],
    hi: int = DEFAULT_DOMAIN_RANGE[1],
    rng: random.Random | None = None,
) -> int:
    """A random ROS_DOMAIN_ID in [lo, hi] that no local DDS participant uses right now."""
    if not 0 <= lo <= hi <= MAX_DOMAIN_ID:
        raise ValueError(f"domain range = [{lo}, {hi}]: must satisfy 0 <= lo <= hi <= 232")
    rng = rng or random.SystemRandom()
    ports = udp_ports_in_use()
    candidates = [d for d in range(lo, hi + 1) if not domain_in_use(d, ports)]
    if not candidates:
        raise RuntimeError(f"every ROS_DOMAIN_ID in [{lo}, {hi}] is in use on this machine")
    return rng.choice(candidates)


def venv_prefix() -> str:
    """The prefix that carries the ROS wheels' ament index (the running interpreter's)."""
    return sys.prefix


def ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Child environment (docs/decisions.md, environment): loopback-only discovery, private
    domain, ament index."""
    if not 0 <= int(domain_id) <= MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID = {domain_id}: must be in [0, 232]")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    prefix = venv_prefix()
    existing = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if prefix not in existing:
        existing.insert(0, prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(existing)
    # The colcon install of the workspace (rov_interfaces and the project's packages) in front.
    workspace.prepend_paths(env)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    # The distribution of the wheels, as scripts/ros_env.sh and a ROS install's setup.bash set it.
    env.setdefault("ROS_DISTRO", ROS_DISTRO)
    # Fast DDS writes in the publishing thread instead of handing each sample to its async
    # writer thread: one thread hand-off less per hop (4.9x vs 4.7x lockstep here, 60 s case).
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    env["PYTHONUNBUFFERED"] = "1"
    env["MPLBACKEND"] = "Agg"
    # Log lines carry the node name and the wall time so that the per-node logs line up.
    env.setdefault("RCUTILS_CONSOLE_OUTPUT_FORMAT", "[{severity}] [{time}] [{name}]: {message}")
    return env
