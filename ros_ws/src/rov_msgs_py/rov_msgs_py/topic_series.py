"""Load a recorded bag into numpy series per topic (for plots, metrics and summaries).

Each topic maps to a dict of arrays with one row per message in log-time order. Every topic has
`log_time_ns` (the recorder's clock at receipt) and `publish_time_ns` (the DDS source timestamp:
the publisher's system clock when it wrote the message, whatever its header says); stamped types
add `t_ns` (header stamp, int64) and `t_s` (float):
  nav_msgs/Odometry            eta (K, 6), nu (K, 6)  [map_ned / base_link_fsd]
  sensor_msgs/Imu              euler (K, 3), angular_rate_body (K, 3), specific_force_body (K, 3)
  geometry_msgs/WrenchStamped  tau (K, 6)  [base_link_fsd]
  rosgraph_msgs/Clock          t_ns, t_s
  MultiDOFJointTrajectory      eta_ref, eta_ref_dot, eta_ref_ddot (K, 6)
  rov_interfaces/CbfState      t_ns (header), one (K,) float array per label of
                               `cbf_state.CBF_STATE_LABELS`, formulation (K,) str
Other types are skipped. Uses rclpy deserialisation (through `mcap_io.read_bag`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from . import cbf_state, mcap_io
from . import conversions as cv
from . import topics as _topics

# The sample readers of conversions and the fields of their samples a series keeps (after t_ns).
_SAMPLES: dict[str, tuple[Callable[[Any], Any], tuple[str, ...]]] = {
    "nav_msgs/msg/Odometry": (cv.odometry_from_msg, ("eta", "nu")),
    "sensor_msgs/msg/Imu": (
        cv.imu_from_msg,
        ("euler", "angular_rate_body", "specific_force_body"),
    ),
    "trajectory_msgs/msg/MultiDOFJointTrajectory": (
        cv.reference_from_msg,
        ("eta_ref", "eta_ref_dot", "eta_ref_ddot"),
    ),
}


def _rows(msg_type: str, msg: Any) -> dict[str, Any] | None:
    sample = _SAMPLES.get(msg_type)
    if sample is not None:
        read, names = sample
        s = read(msg)
        return {"t_ns": s.t_ns, **{name: getattr(s, name) for name in names}}
    if msg_type == "geometry_msgs/msg/WrenchStamped":
        t, tau = cv.wrench_from_msg(msg)
        return {"t_ns": t, "tau": tau}
    if msg_type == "rosgraph_msgs/msg/Clock":
        return {"t_ns": cv.clock_from_msg(msg)}
    if msg_type == cbf_state.MSG_TYPE:
        row: dict[str, Any] = {"t_ns": cbf_state.msg_stamp_ns(msg)}
        row.update(cbf_state.from_msg(msg))
        row["formulation"] = msg.formulation
        return row
    return None


def bag_namespace(path: str | Path) -> str:
    """The graph namespace a bag was recorded under ('' for the default), from its channels."""
    for topic in mcap_io.bag_info(path).topics:
        split = _topics.split_namespace(topic)
        if split is not None and split[1] != _topics.CLOCK:
            return split[0]
    return ""


def load_series(
    path: str | Path,
    topics: Iterable[str] | None = None,
    *,
    on_corrupt: str = "raise",
    stats: mcap_io.ReadStats | None = None,
    invalid: dict[str, int] | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """Per-topic numpy series of a bag directory (or .mcap file).

    A damaged bag raises `mcap_io.BagCorruptError` (one line) before any value is used;
    on_corrupt='skip' drops CRC-failing chunks instead and counts them in `stats`.
    A message that decodes but is not valid for its topic (an unknown frame_id, a malformed
    /rov/cbf/state) is skipped and counted per topic in ``invalid`` (when given), never fatal:
    one bad recorded message must not cost the rest of the run.
    """
    rows: dict[str, list[dict[str, Any]]] = {}
    # A bag recorded under a graph namespace names the contract topics with it
    # (docs/interface.md, namespaces): the series are keyed by the contract names.
    if topics is not None:
        ns = bag_namespace(path)
        topics = [_topics.namespaced(t, ns) if t in _topics.TOPIC_TYPES else t for t in topics]
    for m in mcap_io.read_bag(path, topics, on_corrupt=on_corrupt, stats=stats):
        try:
            r = _rows(m.msg_type, m.msg)
        except (ValueError, IndexError, KeyError, AttributeError):
            if invalid is not None:
                invalid[m.topic] = invalid.get(m.topic, 0) + 1
            continue
        if r is None:
            continue
        r["log_time_ns"] = m.log_time_ns
        r["publish_time_ns"] = m.publish_time_ns
        split = _topics.split_namespace(m.topic)
        rows.setdefault(m.topic if split is None else split[1], []).append(r)
    out: dict[str, dict[str, np.ndarray]] = {}
    for topic, rs in rows.items():
        series = {k: np.array([r[k] for r in rs]) for k in rs[0]}
        for k in ("t_ns", "log_time_ns", "publish_time_ns"):
            if k in series:
                series[k] = series[k].astype(np.int64)
        if "t_ns" in series:
            series["t_s"] = series["t_ns"] / 1e9
        out[topic] = series
    return out
