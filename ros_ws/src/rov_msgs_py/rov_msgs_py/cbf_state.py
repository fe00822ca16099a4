"""/rov/cbf/state: the typed message rov_interfaces/msg/CbfState <-> a flat mapping of floats.

The message (``ros_ws/src/rov_interfaces/msg/CbfState.msg``, docs/interface.md) has a header whose
stamp is the sensor sample t_k the filter step was computed from, named float fields for the
barrier values, gamma, bounds and commands, named bool flags, ``qp_status`` (int32, the OSQP
status value), ``solve_time_us`` and ``formulation``. The Python side (series, metrics, the
in-process runner) keeps the flat mapping label -> float of :data:`CBF_STATE_LABELS`:
``stamp_s`` is the header stamp in seconds (``t_ns * 1e-9``, as the in-process runner computes
it), flags are 0.0 / 1.0, ``qp_status`` an exact float. ROS field names are lower case, so the
barrier labels ``B1f B2f B1b B2b`` map to the fields ``b1f b2f b1b b2b``.

Field meaning (paper eq. (18)-(25), docs/decisions.md D9, D10, D16):
  stamp_s        sample time t_k [s] (header.stamp)
  B1f, B2f       forward HOCBF values, eq. (18)-(19) [m], [m/s]
  B1b, B2b       backward HOCBF values, eq. (22)-(23) with docs/decisions.md D4 corrections
  gamma          penalty term, eq. (21); gamma_rate its rate Gamma(x, gamma)
  u_nom, u_safe  nominal and filtered surge force [N], eq. (17), (25)
  u_min, u_max   lower (U_b) and upper (U_f) bound of the QP after thrust limits [N]
  active         |u_safe - u_nom| > 1e-6 N (docs/metrics.md, the paper's C)
  qp_status      OSQP status value (OSQP_UNSOLVED = 11, osqp 1.x, when no QP was solved)
  solve_time_us  QP solve time [us]
  bounds_crossed U_f and U_b do not intersect (forward constraint wins)
  saturated      a thrust limit binds
  cbf_infeasible the constraint interval lies outside the thrust limits
  invalid_input  the filter math was handed a non-finite input and used its fallback
  input_stale    the filter ran on a sample without a current nominal / odometry
  input_fault    an input was non-finite / rejected and a fallback was used
  nominal_late   the nominal of the sample missed the filter's deadline (held / zero used)
  estimate_stale the disturbance estimate missed it (held / worst-case bound used)
  odometry_stale the safe command published because no odometry arrived for the timeout
  input_rejected input messages were rejected since the previous publication (non-finite,
                 stamp implausible against the filter's clock, out of order)
  clearance_m, forward_edge_m, error_bound_n, operability_margin_m, operability_alarm
                 the sampled-data filter's margins (docs/model_cbf_sampled.md, sections 4,
                 5, 8); NaN / false from the paper's filter
  gate_rejected, gate_reason, gate_jump, gate_rejections
                 the odometry plausibility gate's verdict on the sample (docs/nodes.md)
  fallback_active the retreat / hold is commanded (untrusted or stale odometry)

A mapping handed to :func:`to_msg` must hold every label of :data:`REQUIRED_LABELS`; the others
default (:data:`OPTIONAL_DEFAULTS`). A NaN flag (a step without a filter computation) is sent as
false, a NaN ``qp_status`` as OSQP_UNSOLVED.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from rov_interfaces.msg import CbfState

MSG_TYPE: str = "rov_interfaces/msg/CbfState"
# osqp.SolverStatus.OSQP_UNSOLVED (rov_control.cbf_filter.QP_NOT_SOLVED; a test checks it).
QP_STATUS_UNSOLVED: int = 11

FLOAT_LABELS: tuple[str, ...] = (
    "B1f",
    "B2f",
    "B1b",
    "B2b",
    "gamma",
    "gamma_rate",
    "u_min",
    "u_max",
    "u_nom",
    "u_safe",
    "solve_time_us",
)
FLAG_LABELS: tuple[str, ...] = (
    "active",
    "bounds_crossed",
    "saturated",
    "cbf_infeasible",
    "invalid_input",
    "input_stale",
    "input_fault",
    "nominal_late",
    "estimate_stale",
    "odometry_stale",
    "input_rejected",
)
# The sampled-data filter's margins, after formulation in the message (docs/interface.md).
SAFETY_FLOAT_LABELS: tuple[str, ...] = (
    "clearance_m",
    "forward_edge_m",
    "error_bound_n",
    "operability_margin_m",
    "gate_jump",
    "gate_rejections",
    "gate_reason",
)
SAFETY_FLAG_LABELS: tuple[str, ...] = ("operability_alarm", "gate_rejected", "fallback_active")
CBF_STATE_LABELS: tuple[str, ...] = (
    "stamp_s", *FLOAT_LABELS, *FLAG_LABELS, "qp_status", *SAFETY_FLOAT_LABELS,
    *SAFETY_FLAG_LABELS,
)  # fmt: skip
CBF_STATE_INDEX: dict[str, int] = {k: i for i, k in enumerate(CBF_STATE_LABELS)}
OPTIONAL_DEFAULTS: dict[str, float] = {
    "gamma_rate": math.nan,
    "cbf_infeasible": 0.0,
    "invalid_input": 0.0,
    "nominal_late": 0.0,
    "estimate_stale": 0.0,
    "odometry_stale": 0.0,
    "input_rejected": 0.0,
    **dict.fromkeys(SAFETY_FLOAT_LABELS, math.nan),
    **dict.fromkeys(SAFETY_FLAG_LABELS, 0.0),
}
REQUIRED_LABELS: tuple[str, ...] = tuple(k for k in CBF_STATE_LABELS if k not in OPTIONAL_DEFAULTS)
# Flat label -> message field (ROS field names are lower case).
FIELD_OF_LABEL: dict[str, str] = {k: k.lower() for k in CBF_STATE_LABELS if k not in ("stamp_s",)}


def complete(values: Mapping[str, float]) -> dict[str, float]:
    """Every label of a mapping, optional ones defaulted; unknown or missing labels are an error."""
    unknown = sorted(set(values) - set(CBF_STATE_LABELS))
    if unknown:
        raise ValueError(f"cbf state: unknown label {unknown[0]!r}; allowed: {CBF_STATE_LABELS}")
    missing = [k for k in REQUIRED_LABELS if k not in values]
    if missing:
        raise ValueError(f"cbf state: missing label {missing[0]!r}")
    return {k: float(values[k]) if k in values else OPTIONAL_DEFAULTS[k] for k in CBF_STATE_LABELS}


def values_from_dict(values: Mapping[str, float]) -> np.ndarray:
    """Ordered float64 vector (CBF_STATE_LABELS order) of a mapping."""
    d = complete(values)
    return np.array([d[k] for k in CBF_STATE_LABELS], dtype=np.float64)


def dict_from_values(data: np.ndarray) -> dict[str, float]:
    """Mapping label -> value of an ordered vector."""
    a = np.asarray(data, dtype=np.float64)
    if a.shape != (len(CBF_STATE_LABELS),):
        raise ValueError(
            f"cbf state: data has {a.size} elements, layout has {len(CBF_STATE_LABELS)}"
        )
    return {k: float(a[i]) for i, k in enumerate(CBF_STATE_LABELS)}


def message_class() -> type:
    """rov_interfaces.msg.CbfState (loads the built interface package on demand)."""
    from .workspace import try_load_interfaces

    try_load_interfaces()
    from rov_interfaces.msg import CbfState

    return CbfState


class _Fields:
    """What a CbfState carries, computed once for both writers (:func:`to_msg`, :func:`to_cdr`)."""

    def __init__(self, values: Mapping[str, float], stamp_ns: int | None) -> None:
        from .stamps import seconds_to_ns

        d = complete(values)
        self.t_ns = seconds_to_ns(d["stamp_s"]) if stamp_ns is None else int(stamp_ns)
        self.floats = [d[k] for k in FLOAT_LABELS]
        self.flags = tuple(bool(d[k]) if math.isfinite(d[k]) else False for k in FLAG_LABELS)
        status = d["qp_status"]
        if not math.isfinite(status):
            status = QP_STATUS_UNSOLVED
        if status != int(status) or not -(2**31) <= status < 2**31:
            raise ValueError(f"cbf state: qp_status = {status!r}: must be an int32 integer")
        self.qp_status = int(status)
        self.safety_floats = [d[k] for k in SAFETY_FLOAT_LABELS]
        self.safety_flags = tuple(
            bool(d[k]) if math.isfinite(d[k]) else False for k in SAFETY_FLAG_LABELS
        )


def to_msg(
    values: Mapping[str, float],
    *,
    stamp_ns: int | None = None,
    frame_id: str = "base_link_fsd",
    formulation: str = "",
) -> CbfState:
    """The typed message of a mapping. ``stamp_ns`` (exact) wins over ``values['stamp_s']``."""
    from .conversions import ns_to_time

    f = _Fields(values, stamp_ns)
    msg = message_class()()
    msg.header.stamp = ns_to_time(f.t_ns)
    msg.header.frame_id = frame_id
    for k, v in zip(FLOAT_LABELS, f.floats, strict=True):
        setattr(msg, FIELD_OF_LABEL[k], v)
    for k, v in zip(FLAG_LABELS, f.flags, strict=True):
        setattr(msg, FIELD_OF_LABEL[k], v)
    msg.qp_status = f.qp_status
    msg.formulation = formulation
    for k, v in zip(SAFETY_FLOAT_LABELS, f.safety_floats, strict=True):
        setattr(msg, FIELD_OF_LABEL[k], v)
    for k, v in zip(SAFETY_FLAG_LABELS, f.safety_flags, strict=True):
        setattr(msg, FIELD_OF_LABEL[k], v)
    return msg


def to_cdr(
    values: Mapping[str, float],
    *,
    stamp_ns: int | None = None,
    frame_id: str = "base_link_fsd",
    formulation: str = "",
) -> bytes:
    """The serialised bytes of :func:`to_msg`'s message (``Publisher.publish`` takes them as
    they are; rov_msgs_py.cdr_writers): the filter node publishes one a sample."""
    from . import cdr_writers

    f = _Fields(values, stamp_ns)
    # Message order: the ten floats before the flags, solve_time_us after qp_status.
    return cdr_writers.cbf_state(
        f.t_ns, frame_id, np.array(f.floats[:-1]), f.flags, f.qp_status, f.floats[-1],
        formulation, np.array(f.safety_floats), f.safety_flags,
    )  # fmt: skip


def msg_stamp_ns(msg: Any) -> int:
    """Integer-ns header stamp of a CbfState."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def from_msg(msg: Any) -> dict[str, float]:
    """Mapping label -> float of a CbfState (flags 0.0 / 1.0, stamp_s = t_ns * 1e-9)."""
    out: dict[str, float] = {"stamp_s": msg_stamp_ns(msg) * 1e-9}
    for k in FLOAT_LABELS:
        out[k] = float(getattr(msg, FIELD_OF_LABEL[k]))
    for k in FLAG_LABELS:
        out[k] = 1.0 if getattr(msg, FIELD_OF_LABEL[k]) else 0.0
    out["qp_status"] = float(msg.qp_status)
    for k in SAFETY_FLOAT_LABELS:
        out[k] = float(getattr(msg, FIELD_OF_LABEL[k]))
    for k in SAFETY_FLAG_LABELS:
        out[k] = 1.0 if getattr(msg, FIELD_OF_LABEL[k]) else 0.0
    return {k: out[k] for k in CBF_STATE_LABELS}


def stamp_ns(values: Mapping[str, float]) -> int:
    """Integer-nanosecond stamp of a cbf state mapping (stamp_s rounded to the nearest ns)."""
    from .stamps import seconds_to_ns

    return seconds_to_ns(values["stamp_s"])
