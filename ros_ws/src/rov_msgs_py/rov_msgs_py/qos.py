"""QoS profiles of the graph (docs/decisions.md, topics) and their rosbag2 serialisation.

The profiles are plain frozen dataclasses so that the MCAP writer can serialise them without
importing rclpy; `to_rclpy` builds the rclpy `QoSProfile` on demand. The YAML form is what
rosbag2 (Jazzy, bag metadata version 9) stores in the MCAP channel metadata key
`offered_qos_profiles` and in metadata.yaml: a list of dicts with history, depth, reliability,
durability, deadline, lifespan, liveliness, liveliness_lease_duration and
avoid_ros_namespace_conventions, enum values as the lower-case rmw names and durations as
{sec, nsec} (rosbag2_storage/src/rosbag2_storage/qos.cpp).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import yaml

from . import topics

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

# "unknown": what discovery reports for a remote endpoint's policy it does not carry (history,
# and depth 0, of a discovered publisher); rosbag2 stores it like that.
HISTORY_VALUES: tuple[str, ...] = ("keep_last", "keep_all", "system_default", "unknown")
RELIABILITY_VALUES: tuple[str, ...] = ("reliable", "best_effort", "system_default", "unknown")
DURABILITY_VALUES: tuple[str, ...] = ("volatile", "transient_local", "system_default", "unknown")
LIVELINESS_VALUES: tuple[str, ...] = ("automatic", "manual_by_topic", "system_default", "unknown")


@dataclass(frozen=True)
class QosSpec:
    """A ROS 2 QoS profile without rclpy. Durations in integer nanoseconds, 0 = unspecified."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (
            ("history", HISTORY_VALUES),
            ("reliability", RELIABILITY_VALUES),
            ("durability", DURABILITY_VALUES),
            ("liveliness", LIVELINESS_VALUES),
        ):
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"qos.{name} = {value!r}: must be one of {allowed}")
        if not isinstance(self.depth, int) or isinstance(self.depth, bool) or self.depth < 0:
            raise ValueError(f"qos.depth = {self.depth!r}: must be an integer >= 0")
        if self.history == "keep_last" and self.depth < 1:
            raise ValueError(f"qos.depth = {self.depth}: must be >= 1 with history keep_last")
        for name in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"qos.{name} = {value!r}: must be an integer >= 0")

    def with_depth(self, depth: int) -> QosSpec:
        """Same profile with another queue depth (e.g. a deeper recorder queue)."""
        return QosSpec(**{**self.__dict__, "depth": depth})

    def to_rosbag2_dict(self) -> dict[str, Any]:
        """One entry of rosbag2's offered_qos_profiles list (metadata version 9)."""

        def dur(ns: int) -> dict[str, int]:
            return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dur(self.deadline_ns),
            "lifespan": dur(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dur(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_rosbag2_dict(cls, d: dict[str, Any]) -> QosSpec:
        """Parse one rosbag2 entry; accepts the version-9 names and the older integer codes."""
        ints = {
            "history": {0: "system_default", 1: "keep_last", 2: "keep_all"},
            "reliability": {0: "system_default", 1: "reliable", 2: "best_effort"},
            "durability": {0: "system_default", 1: "transient_local", 2: "volatile"},
            "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic"},
        }

        def enum(key: str) -> str:
            v = d[key]
            return ints[key][v] if isinstance(v, int) else str(v).lower()

        def ns(key: str) -> int:
            return int(d[key]["sec"]) * 1_000_000_000 + int(d[key]["nsec"])

        return cls(
            history=enum("history"),
            depth=int(d["depth"]),
            reliability=enum("reliability"),
            durability=enum("durability"),
            deadline_ns=ns("deadline"),
            lifespan_ns=ns("lifespan"),
            liveliness=enum("liveliness"),
            liveliness_lease_duration_ns=ns("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(d["avoid_ros_namespace_conventions"]),
        )


def offered_qos_profiles_yaml(profiles: list[QosSpec] | QosSpec) -> str:
    """The YAML string rosbag2 puts in the MCAP channel metadata `offered_qos_profiles`."""
    if isinstance(profiles, QosSpec):
        profiles = [profiles]
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_rosbag2_dict() for p in profiles], sort_keys=False).strip()


def parse_offered_qos_profiles(text: str) -> list[QosSpec]:
    """Inverse of `offered_qos_profiles_yaml`."""
    if not text.strip():
        return []
    loaded = yaml.safe_load(text)
    if not isinstance(loaded, list):
        raise ValueError("offered_qos_profiles: must be a YAML list of QoS dicts")
    return [QosSpec.from_rosbag2_dict(item) for item in loaded]


# Sensors and commands: every sample matters to the observer and the lockstep chain, so reliable
# with a short queue (docs/decisions.md, topics: reliable, depth 10).
SENSOR: QosSpec = QosSpec(depth=10)
COMMAND: QosSpec = QosSpec(depth=10)
# Simulator ground truth and disturbance breakdown go to the recorder and plots only; a deeper
# queue absorbs recorder hiccups at physics output rate.
SIM_OUTPUT: QosSpec = QosSpec(depth=100)
# Diagnostics (filter state, disturbance estimate) reliable so that recorded series have no holes.
DIAGNOSTIC: QosSpec = QosSpec(depth=10)
# Volatile on purpose: a transient_local request is incompatible with a volatile offer, and the
# reference source republishes at the sample rate anyway (docs/decisions.md, topics: 15 Hz or on
# change).
REFERENCE: QosSpec = QosSpec(depth=10)
# "default" of docs/decisions.md, topics: the rmw default profile (reliable, volatile, keep_last
# 10).
# rclpy's own time source subscribes best_effort depth 1, which is compatible with this offer.
CLOCK: QosSpec = QosSpec(depth=10)

TOPIC_QOS: dict[str, QosSpec] = {
    topics.CLOCK: CLOCK,
    topics.SIM_GROUND_TRUTH: SIM_OUTPUT,
    topics.SIM_GROUND_TRUTH_ACCEL: SIM_OUTPUT,
    **{name: SIM_OUTPUT for name in topics.SIM_DISTURBANCE.values()},
    topics.SIM_STATUS: DIAGNOSTIC,
    topics.SIM_WRENCH_ACHIEVED: SIM_OUTPUT,
    # Reliable, volatile, depth 10: what RViz's and Foxglove's marker subscriptions match.
    topics.SIM_SCENE: DIAGNOSTIC,
    topics.SIM_CLEARANCE: SIM_OUTPUT,
    topics.ROV_ODOMETRY: SENSOR,
    topics.ROV_IMU: SENSOR,
    topics.ROV_REFERENCE: REFERENCE,
    topics.ROV_DISTURBANCE_ESTIMATE: DIAGNOSTIC,
    topics.ROV_WRENCH_NOMINAL: COMMAND,
    topics.ROV_WRENCH: COMMAND,
    topics.ROV_CBF_STATE: DIAGNOSTIC,
}


def qos_for(topic: str, namespace: str = "") -> QosSpec:
    """Contract QoS of a (possibly namespaced) topic; KeyError for topics outside the contract."""
    base = topics.strip_namespace(topic, namespace)
    try:
        return TOPIC_QOS[base]
    except KeyError:
        raise KeyError(
            f"topic {topic!r} is not part of the docs/decisions.md, topics contract"
        ) from None


def to_rclpy(spec: QosSpec) -> QoSProfile:
    """The rclpy QoSProfile of a spec (imports rclpy lazily)."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    return QoSProfile(
        history=HistoryPolicy[spec.history.upper()],
        depth=spec.depth,
        reliability=ReliabilityPolicy[spec.reliability.upper()],
        durability=DurabilityPolicy[spec.durability.upper()],
        deadline=Duration(nanoseconds=spec.deadline_ns),
        lifespan=Duration(nanoseconds=spec.lifespan_ns),
        liveliness=LivelinessPolicy[spec.liveliness.upper()],
        liveliness_lease_duration=Duration(nanoseconds=spec.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=spec.avoid_ros_namespace_conventions,
    )


def from_rclpy(profile: QoSProfile) -> QosSpec:
    """Spec of an rclpy QoSProfile (e.g. of a discovered publisher)."""
    return QosSpec(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def playback_qos(profiles: list[QosSpec], topic: str) -> QosSpec:
    """The QoS to republish a recorded topic with (as `ros2 bag play` adapts offered profiles):
    the first recorded profile, with what discovery did not carry (history `unknown`, depth 0, any
    other `unknown` policy) taken from the contract QoS of the topic (default profile otherwise)."""
    base = qos_for(topic) if topic in TOPIC_QOS else QosSpec()
    if not profiles:
        return base
    p = profiles[0]
    fields = dict(p.__dict__)
    if p.history == "unknown" or (p.history == "keep_last" and p.depth < 1):
        fields["history"], fields["depth"] = base.history, base.depth
    for name in ("reliability", "durability", "liveliness"):
        if fields[name] == "unknown":
            fields[name] = getattr(base, name)
    return QosSpec(**fields)
