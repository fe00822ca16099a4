"""Missed deadlines per node, with their cause, from a recorded bag (docs/running.md).

Realtime only (in lockstep a stamp is sim time and nothing can be late but the simulator's wait,
which ``/sim/status`` counts):

- ``simulator``: from ``/sim/status`` ``deadlines`` (ticks published more than one physics step
  after their due time) and, as measured by the simulator, ``/rov/wrench`` older than one sample
  period on arrival (the filter's entry);
- ``sensors``: /rov/odometry samples missing from the 15 Hz grid (stamp gap > 1.5 periods: the
  sensor timer ran late or skipped);
- ``cbf_safety_filter``: ``missed`` = the simulator's count of late wrenches on arrival (else
  the bag's ``commands_late``), plus samples flagged ``nominal_late`` in ``/rov/cbf/state`` (the
  nominal wrench missed the filter's ``nominal_deadline_s``; the held one or zero acted), and
  ``/rov/wrench`` published (source timestamp) more than one sample period after the
  measurement stamp it answers.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rov_msgs_py import conversions, mcap_io, topic_series, topics


def _stamps_and_publish_times(bag: str | Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    stamps, pub = [], []
    name = topics.namespaced(topic, topic_series.bag_namespace(bag))
    for m in mcap_io.read_bag(bag, [name]):
        try:
            stamps.append(conversions.stamp_ns(m.msg))
        except (TypeError, AttributeError):
            continue
        pub.append(m.publish_time_ns)
    return np.asarray(stamps, dtype=np.int64), np.asarray(pub, dtype=np.int64)


def deadline_report(
    bag: str | Path,
    sample_period_s: float,
    status: Mapping[str, Any] | None,
    nominal_late: np.ndarray | None = None,
) -> dict[str, dict[str, Any]]:
    """node -> {"missed": int, "cause": str, ...} (see the module doc); {} without a status."""
    status = dict(status or {})
    out: dict[str, dict[str, Any]] = {
        node: dict(entry) for node, entry in (status.get("deadlines") or {}).items()
    }
    if status.get("time_mode") != "realtime":
        return out
    period_ns = sample_period_s * 1e9
    stamps, _ = _stamps_and_publish_times(bag, topics.ROV_ODOMETRY)
    if stamps.size > 1:
        gaps = np.diff(np.unique(stamps))
        missing = np.maximum(np.round(gaps / period_ns) - 1, 0)[gaps > 1.5 * period_ns]
        out["sensors"] = {
            "missed": int(missing.sum()),
            "cause": "/rov/odometry sample missing (stamp gap > 1.5 sample periods)",
            "max_gap_s": float(gaps.max() * 1e-9),
        }
    filt: dict[str, Any] = {}
    if nominal_late is not None:
        late = np.asarray(nominal_late, dtype=float)
        filt["nominal_late"] = int(np.nansum(late > 0.5))
        filt["nominal_late_cause"] = (
            "nominal wrench not there within nominal_deadline_s of the odometry sample"
            " (/rov/cbf/state nominal_late: the held nominal or zero acted)"
        )
    w_stamp, w_pub = _stamps_and_publish_times(bag, topics.ROV_WRENCH)
    if w_stamp.size:
        latency = (w_pub - w_stamp) * 1e-9
        filt["commands_late"] = int(np.sum(latency > sample_period_s))
        filt["commands_late_cause"] = (
            f"/rov/wrench published > 1 sample period ({sample_period_s * 1e3:.1f} ms) after"
            " the measurement stamp it answers"
        )
        filt["commands"] = int(w_stamp.size)
        filt["latency_p50_s"] = float(np.median(latency))
        filt["latency_p99_s"] = float(np.percentile(latency, 99))
        filt["latency_max_s"] = float(latency.max())
    if filt:
        entry = out.setdefault("cbf_safety_filter", {})
        if "missed" not in entry:  # no simulator measurement: the bag's publication latency
            entry["missed"] = filt.get("commands_late", filt.get("nominal_late", 0))
            entry["cause"] = filt.get("commands_late_cause", filt.get("nominal_late_cause"))
        entry.update(filt)
    return out
