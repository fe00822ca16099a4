"""Full ROS 2 message definitions (schema encoding `ros2msg`) from the installed .msg files.

Reproduces what rosbag2 stores as an MCAP schema (rosbag2_cpp LocalMessageDefinitionSource): the
top-level .msg text, then every nested type once, depth first in sorted order, each after a line
of 80 '=' and `MSG: pkg/Name`. The .msg files come from share/<pkg>/msg/ found with
ament_index_python. The RIHS01 type hash comes from the rosidl-generated share/<pkg>/msg/*.json.
No rclpy import.
"""

from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

SEPARATOR: str = "=" * 80
PRIMITIVE_TYPES: frozenset[str] = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg)/)?([A-Za-z][A-Za-z0-9_]*)$")


def split_type(type_name: str) -> tuple[str, str]:
    """('pkg', 'Name') of 'pkg/msg/Name' or 'pkg/Name'; ValueError otherwise."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise ValueError(f"message type = {type_name!r}: must be 'pkg/msg/Name' or 'pkg/Name'")
    return m.group(1), m.group(3)


def normalize_type(type_name: str) -> str:
    """Canonical 'pkg/msg/Name' form (what rosbag2 and rclpy use as the type name)."""
    pkg, name = split_type(type_name)
    return f"{pkg}/msg/{name}"


def msg_file(type_name: str) -> Path:
    """Path of the installed .msg file of a type."""
    pkg, name = split_type(type_name)
    path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
    if not path.is_file():
        raise FileNotFoundError(f"no .msg definition for {type_name!r} at {path}")
    return path


@cache
def msg_text(type_name: str) -> str:
    """Text of the installed .msg file."""
    return msg_file(type_name).read_text(encoding="utf-8")


def dependencies(text: str, package: str) -> list[str]:
    """Nested message types ('pkg/Name') used by the fields of a .msg text, sorted."""
    deps: set[str] = set()
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = re.sub(r"\[.*\]$", "", field_type)  # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)  # bounded strings: string<=10
        if base in PRIMITIVE_TYPES:
            continue
        if "/" not in base:
            base = f"{package}/{base}"
        pkg, name = split_type(base)
        deps.add(f"{pkg}/{name}")
    return sorted(deps)


@cache
def full_definition(type_name: str) -> str:
    """The rosbag2 `ros2msg` schema text of a type, nested definitions included."""
    seen: set[str] = set()

    def append(t: str) -> str:
        pkg, _ = split_type(t)
        text = msg_text(t)
        out = text
        for dep in dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            out += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep)
        return out

    return append(type_name)


@cache
def type_hash(type_name: str) -> str:
    """RIHS01 type description hash of a type ('' when the .json is not installed)."""
    pkg, name = split_type(type_name)
    path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.json"
    if not path.is_file():
        return ""
    data = json.loads(path.read_text(encoding="utf-8"))
    full = f"{pkg}/msg/{name}"
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
