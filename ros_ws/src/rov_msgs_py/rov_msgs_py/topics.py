"""Topic names and message types of the graph contract (docs/decisions.md, topics).

Names are absolute so that one table is the single source of truth. A graph may run under a
namespace (docs/interface.md, namespaces): every node then lives in that node namespace and
creates its endpoints with :func:`relative` names, so the namespace prefixes each contract name
(`/rov/odometry` -> `/rov2/rov/odometry`); with the default namespace `/` the names are exactly
the table's. `/clock` is the one absolute name (ROS 2 time sources subscribe to `/clock`
whatever the node namespace); a namespaced graph remaps it to `<namespace>/clock` for all its
nodes (:func:`ros_namespace_args`) so that two lockstep graphs keep two simulation clocks.
"""

from __future__ import annotations

import re

CLOCK: str = "/clock"
SIM_GROUND_TRUTH: str = "/sim/ground_truth"
# Additions to the docs/decisions.md, topics table (names may be added, never removed): the body
# acceleration
# the sensors node needs for the IMU, and the simulator's end-of-run status (JSON).
SIM_GROUND_TRUTH_ACCEL: str = "/sim/ground_truth/accel"
SIM_STATUS: str = "/sim/status"
# The body wrench the thrusters actually produce (allocation, saturation, lag, command delay)
# beside the commanded /rov/wrench; equal to it with ideal actuation.
SIM_WRENCH_ACHIEVED: str = "/sim/wrench_achieved"
# For displays and the record (issue 21): the scene as markers (monopile, hull, band, tether) at
# the simulator's scene_rate_hz, and the true x1 / band / clearance with every sample.
SIM_SCENE: str = "/sim/scene"
SIM_CLEARANCE: str = "/sim/clearance"
SIM_DISTURBANCE_PREFIX: str = "/sim/disturbance"
DISTURBANCE_COMPONENTS: tuple[str, ...] = ("total", "waves", "tether", "current", "jet")
SIM_DISTURBANCE: dict[str, str] = {
    c: f"{SIM_DISTURBANCE_PREFIX}/{c}" for c in DISTURBANCE_COMPONENTS
}
SIM_DISTURBANCE_TOTAL: str = SIM_DISTURBANCE["total"]
SIM_DISTURBANCE_WAVES: str = SIM_DISTURBANCE["waves"]
SIM_DISTURBANCE_TETHER: str = SIM_DISTURBANCE["tether"]
SIM_DISTURBANCE_CURRENT: str = SIM_DISTURBANCE["current"]
SIM_DISTURBANCE_JET: str = SIM_DISTURBANCE["jet"]
ROV_ODOMETRY: str = "/rov/odometry"
ROV_IMU: str = "/rov/imu"
ROV_REFERENCE: str = "/rov/reference"
ROV_DISTURBANCE_ESTIMATE: str = "/rov/disturbance_estimate"
ROV_WRENCH_NOMINAL: str = "/rov/wrench_nominal"
ROV_WRENCH: str = "/rov/wrench"
ROV_CBF_STATE: str = "/rov/cbf/state"

# Node health (rov_msgs_py.node_health): the ROS-wide diagnostics topic, global like /clock
# because the ROS tools (rqt_robot_monitor, diagnostic_aggregator) look for it at the root. Not a
# data path of the graph: neither in TOPIC_TYPES nor recorded by default (docs/nodes.md).
DIAGNOSTICS: str = "/diagnostics"
DIAGNOSTICS_TYPE: str = "diagnostic_msgs/msg/DiagnosticArray"
ODOMETRY_TYPE: str = "nav_msgs/msg/Odometry"
IMU_TYPE: str = "sensor_msgs/msg/Imu"
WRENCH_TYPE: str = "geometry_msgs/msg/WrenchStamped"
CLOCK_TYPE: str = "rosgraph_msgs/msg/Clock"
# A trajectory point carries pose, velocity and acceleration in one common_interfaces message;
# see docs/interface.md for the field mapping.
REFERENCE_TYPE: str = "trajectory_msgs/msg/MultiDOFJointTrajectory"
# The typed filter state of the project's interface package (ros_ws/src/rov_interfaces).
CBF_STATE_TYPE: str = "rov_interfaces/msg/CbfState"
ACCEL_TYPE: str = "geometry_msgs/msg/AccelStamped"
STATUS_TYPE: str = "std_msgs/msg/String"
MARKER_ARRAY_TYPE: str = "visualization_msgs/msg/MarkerArray"
CLEARANCE_TYPE: str = "rov_interfaces/msg/Clearance"

# Every topic of the graph (docs/decisions.md, topics plus the two additions above) with its ROS
# type
# name ("pkg/msg/Name"), in table order.
TOPIC_TYPES: dict[str, str] = {
    CLOCK: CLOCK_TYPE,
    SIM_GROUND_TRUTH: ODOMETRY_TYPE,
    SIM_GROUND_TRUTH_ACCEL: ACCEL_TYPE,
    **{name: WRENCH_TYPE for name in SIM_DISTURBANCE.values()},
    SIM_STATUS: STATUS_TYPE,
    SIM_WRENCH_ACHIEVED: WRENCH_TYPE,
    SIM_SCENE: MARKER_ARRAY_TYPE,
    SIM_CLEARANCE: CLEARANCE_TYPE,
    ROV_ODOMETRY: ODOMETRY_TYPE,
    ROV_IMU: IMU_TYPE,
    ROV_REFERENCE: REFERENCE_TYPE,
    ROV_DISTURBANCE_ESTIMATE: WRENCH_TYPE,
    ROV_WRENCH_NOMINAL: WRENCH_TYPE,
    ROV_WRENCH: WRENCH_TYPE,
    ROV_CBF_STATE: CBF_STATE_TYPE,
}
ALL_TOPICS: tuple[str, ...] = tuple(TOPIC_TYPES)

# Topics a real vehicle driver replaces the simulator on; nothing in rov_control may use others
# from /sim (docs/decisions.md, topics).
SIM_ONLY_TOPICS: tuple[str, ...] = tuple(t for t in ALL_TOPICS if t.startswith("/sim/"))

_NAME_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def validate_namespace(namespace: str) -> str:
    """Return the namespace in canonical form ('' or '/a/b'); raise ValueError when malformed."""
    if namespace in ("", "/"):
        return ""
    tokens = namespace.strip("/").split("/")
    if not all(_NAME_TOKEN.match(t) for t in tokens):
        raise ValueError(
            f"namespace = {namespace!r}: must be '/'-separated tokens of [A-Za-z][A-Za-z0-9_]*"
        )
    return "/" + "/".join(tokens)


def namespaced(topic: str, namespace: str) -> str:
    """Put `topic` (absolute) under `namespace`: the name the graph's nodes resolve it to
    (`/clock` included, through the remap of :func:`ros_namespace_args`)."""
    if not topic.startswith("/"):
        raise ValueError(f"topic = {topic!r}: must be absolute (start with '/')")
    ns = validate_namespace(namespace)
    if not ns:
        return topic
    return ns + topic


def relative(topic: str) -> str:
    """The name a node creates an endpoint with: the contract name relative to the node's
    namespace (`/rov/odometry` -> `rov/odometry`), except `/clock` (see the module note) and
    `/diagnostics`, which stays at the root for the ROS tools (its statuses carry the node's
    namespace in their names instead)."""
    if not topic.startswith("/"):
        raise ValueError(f"topic = {topic!r}: must be absolute (start with '/')")
    return topic if topic in (CLOCK, DIAGNOSTICS) else topic[1:]


def ros_namespace_args(namespace: str) -> list[str]:
    """The ``--ros-args`` rules that put a node into the graph's namespace: the node namespace
    and, under a namespace, `/clock` -> `<namespace>/clock`. Empty for the default namespace."""
    ns = validate_namespace(namespace)
    if not ns:
        return []
    return ["-r", f"__ns:={ns}", "-r", f"{CLOCK}:={ns}{CLOCK}"]


def strip_namespace(topic: str, namespace: str) -> str:
    """Inverse of `namespaced`: the contract name of a namespaced topic."""
    ns = validate_namespace(namespace)
    if ns and topic.startswith(ns + "/"):
        return topic[len(ns) :]
    return topic


def split_namespace(topic: str) -> tuple[str, str] | None:
    """(namespace, contract name) of a possibly namespaced contract topic, as a bag recorded
    under a namespace names it (`/rov2/rov/odometry` -> ('/rov2', '/rov/odometry')); None for
    a topic outside the contract."""
    if topic in TOPIC_TYPES:
        return "", topic
    cut = topic.find("/", 1)
    while cut > 0:
        if topic[cut:] in TOPIC_TYPES:
            return topic[:cut], topic[cut:]
        cut = topic.find("/", cut + 1)
    return None


def topic_type(topic: str, namespace: str = "") -> str:
    """ROS type name of a (possibly namespaced) contract topic; KeyError names unknown topics."""
    base = strip_namespace(topic, namespace)
    try:
        return TOPIC_TYPES[base]
    except KeyError:
        raise KeyError(
            f"topic {topic!r} is not part of the docs/decisions.md, topics contract"
        ) from None
