"""Labeled layout of /rov/cbf/state (std_msgs/Float64MultiArray, docs/decisions.md, topics).

The message has no header, so the stamp of the sensor sample the filter step was computed from
travels as the first element `stamp_s`. The layout has one MultiArrayDimension per element
(label = field name, size = 1, stride = 1) so that any generic tool shows the names; a reader
checks every label in order and rejects a mismatch naming the offending label. Flags are 0.0 /
1.0, `qp_status` is the OSQP status value (osqp.SolverStatus), float64 keeps integers exact.

Field meaning (paper eq. (18)-(25), docs/decisions.md D9, D10, D16):
  stamp_s        sample time t_k [s] (exactly representable to well below 1 ns for t < 1e6 s)
  B1f, B2f       forward HOCBF values, eq. (18)-(19) [m], [m/s]
  B1b, B2b       backward HOCBF values, eq. (22)-(23) with docs/decisions.md D4 corrections
  gamma          penalty term, eq. (21)
  u_nom, u_safe  nominal and filtered surge force [N], eq. (17), (25)
  u_min, u_max   lower (U_b) and upper (U_f) bound of the QP after thrust limits [N]
  active         1 when |u_safe - u_nom| > 1e-6 N (docs/metrics.md, the paper's C)
  qp_status      OSQP status value
  solve_time_us  QP solve time [us]
  bounds_crossed 1 when U_f and U_b do not intersect (forward constraint wins)
  saturated      1 when a thrust limit binds
  input_stale    1 when the filter ran on a sample older than one period
  input_fault    1 when an input was non-finite / rejected and a fallback was used
  nominal_late   1 when the nominal of the sample missed the filter's deadline (held / zero used)
  estimate_stale 1 when the disturbance estimate missed it (held / worst-case bound used)
  odometry_stale 1 on the safe command published because no odometry arrived for the timeout
  input_rejected 1 when input messages were rejected since the previous publication
                 (non-finite, stamp implausible against the filter's clock, out of order)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from std_msgs.msg import Float64MultiArray

CBF_STATE_LABELS: tuple[str, ...] = (
    "stamp_s",
    "B1f",
    "B2f",
    "B1b",
    "B2b",
    "gamma",
    "u_nom",
    "u_safe",
    "u_min",
    "u_max",
    "active",
    "qp_status",
    "solve_time_us",
    "bounds_crossed",
    "saturated",
    "input_stale",
    "input_fault",
    "nominal_late",
    "estimate_stale",
    "odometry_stale",
    "input_rejected",
)
CBF_STATE_INDEX: dict[str, int] = {k: i for i, k in enumerate(CBF_STATE_LABELS)}
FLAG_LABELS: tuple[str, ...] = (
    "active",
    "bounds_crossed",
    "saturated",
    "input_stale",
    "input_fault",
    "nominal_late",
    "estimate_stale",
    "odometry_stale",
    "input_rejected",
)


def values_from_dict(values: Mapping[str, float]) -> np.ndarray:
    """Ordered float64 vector of a complete mapping; missing or unknown keys are an error."""
    unknown = sorted(set(values) - set(CBF_STATE_LABELS))
    if unknown:
        raise ValueError(f"cbf state: unknown label {unknown[0]!r}; allowed: {CBF_STATE_LABELS}")
    missing = [k for k in CBF_STATE_LABELS if k not in values]
    if missing:
        raise ValueError(f"cbf state: missing label {missing[0]!r}")
    out = np.empty(len(CBF_STATE_LABELS))
    for i, k in enumerate(CBF_STATE_LABELS):
        v = values[k]
        out[i] = float(v)  # bool -> 0.0/1.0, int status -> exact float
    return out


def dict_from_values(data: np.ndarray) -> dict[str, float]:
    """Mapping label -> value of an ordered vector."""
    a = np.asarray(data, dtype=np.float64)
    if a.shape != (len(CBF_STATE_LABELS),):
        raise ValueError(
            f"cbf state: data has {a.size} elements, layout has {len(CBF_STATE_LABELS)}"
        )
    return {k: float(a[i]) for i, k in enumerate(CBF_STATE_LABELS)}


def check_labels(labels: list[str] | tuple[str, ...]) -> None:
    """Raise ValueError naming the first label that differs from the layout."""
    for i, expected in enumerate(CBF_STATE_LABELS):
        if i >= len(labels):
            raise ValueError(f"cbf state layout: label {expected!r} missing at index {i}")
        if labels[i] != expected:
            raise ValueError(
                f"cbf state layout: label {labels[i]!r} at index {i}, expected {expected!r}"
            )
    if len(labels) > len(CBF_STATE_LABELS):
        raise ValueError(
            f"cbf state layout: unexpected label {labels[len(CBF_STATE_LABELS)]!r} "
            f"at index {len(CBF_STATE_LABELS)}"
        )


def to_msg(values: Mapping[str, float]) -> Float64MultiArray:
    """std_msgs/Float64MultiArray with the labeled layout (imports std_msgs lazily)."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

    data = values_from_dict(values)
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=k, size=1, stride=1) for k in CBF_STATE_LABELS],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=data)


def from_msg(msg: Float64MultiArray) -> dict[str, float]:
    """Mapping label -> value; raises ValueError naming the label on a layout mismatch."""
    check_labels([d.label for d in msg.layout.dim])
    for d in msg.layout.dim:
        if d.size != 1 or d.stride != 1:
            raise ValueError(
                f"cbf state layout: label {d.label!r} has size {d.size}, stride {d.stride}; "
                "must be 1, 1"
            )
    if msg.layout.data_offset != 0:
        raise ValueError(f"cbf state layout: data_offset = {msg.layout.data_offset}: must be 0")
    return dict_from_values(np.asarray(msg.data, dtype=np.float64))


def stamp_ns(values: Mapping[str, float]) -> int:
    """Integer-nanosecond stamp of a cbf state (stamp_s rounded to the nearest ns)."""
    from .stamps import seconds_to_ns

    return seconds_to_ns(values["stamp_s"])
