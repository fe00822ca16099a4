"""What the live view serves (docs/ros_tools.md, Foxglove live): the channels, their schemas and
the options, without ROS or the SDK. The node is ``rov_bringup.live_view_node``.

Every channel carries the raw CDR bytes of its topic (message encoding ``cdr``) with the schema
the recorder writes into a bag (``rov_msgs_py.msgdef.full_definition``: encoding ``ros2msg``, the
.msg text with every nested definition), so Foxglove decodes a live channel exactly like the same
topic of a recorded bag, and one layout serves both.
"""

from __future__ import annotations

import socket
from collections.abc import Iterable
from dataclasses import dataclass

from rov_msgs_py import msgdef, topics

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "ChannelSpec",
    "channel_specs",
    "check_host",
    "check_port",
    "default_topics",
    "port_problem",
]

DEFAULT_PORT = 8765  # Foxglove's default WebSocket port
DEFAULT_HOST = "127.0.0.1"  # loopback: nothing leaves the machine unless asked to
ROSOUT = "/rosout"
ROSOUT_TYPE = "rcl_interfaces/msg/Log"
# Beyond the contract table: the nodes' health and their log lines, for the Diagnostics and Log
# panels. Both are global names (not namespaced), like /diagnostics in the nodes.
GLOBAL_TOPICS: dict[str, str] = {topics.DIAGNOSTICS: topics.DIAGNOSTICS_TYPE, ROSOUT: ROSOUT_TYPE}


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: the ROS topic it relays, the message type, the schema text."""

    topic: str  # the full ROS name (namespaced for contract topics)
    msg_type: str  # pkg/msg/Name
    schema: str  # ros2msg text

    @property
    def contract(self) -> str:
        """The contract name of the topic ('' for a topic outside the contract)."""
        split = topics.split_namespace(self.topic)
        return split[1] if split else ""


def default_topics() -> list[str]:
    """Every topic of the graph: the contract table, /diagnostics and /rosout."""
    return [*topics.ALL_TOPICS, *GLOBAL_TOPICS]


def channel_specs(entries: Iterable[str], namespace: str = "") -> list[ChannelSpec]:
    """Channel specifications of ``entries``: contract names (namespaced with ``namespace``),
    /diagnostics, /rosout, or ``name:pkg/msg/Type`` for any other topic. ValueError names a bad
    entry; a type without an installed .msg fails here (FileNotFoundError), before serving."""
    ns = topics.validate_namespace(namespace)
    out: list[ChannelSpec] = []
    for entry in entries:
        name, _, given = entry.partition(":")
        if not name.startswith("/"):
            raise ValueError(f"live view topic {entry!r}: must be an absolute name ('/...')")
        if given:
            msg_type, full = msgdef.normalize_type(given), name
            if name in topics.TOPIC_TYPES:
                full = topics.namespaced(name, ns)
        elif name in topics.TOPIC_TYPES:
            msg_type, full = topics.TOPIC_TYPES[name], topics.namespaced(name, ns)
        elif name in GLOBAL_TOPICS:
            msg_type, full = GLOBAL_TOPICS[name], name
        else:
            raise ValueError(
                f"live view topic {entry!r}: not a graph topic; give it as 'name:pkg/msg/Type'"
            )
        out.append(ChannelSpec(full, msg_type, msgdef.full_definition(msg_type)))
    if len({c.topic for c in out}) != len(out):
        raise ValueError("live view topics: contain duplicates")
    return out


def check_port(value: object) -> int:
    """A TCP port 1..65535, or 0 for any free one."""
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= 65535:
        raise ValueError("must be an integer in 0..65535 (0 = any free port)")
    return value


def check_host(value: object) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError("must be a host name or address to bind to (e.g. 127.0.0.1)")
    return value.strip()


def port_problem(host: str, port: int) -> str | None:
    """Why the live view could not serve on host:port (bind test), or None. Checked before a
    run starts, so a port in use is a user error and not a node dying mid-run."""
    if port == 0:
        return None
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as exc:
        return f"cannot resolve host {host!r}: {exc.strerror or exc}"
    family, _type, _proto, _name, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as exc:
            return f"cannot listen on {host}:{port}: {exc.strerror or exc}"
    return None
