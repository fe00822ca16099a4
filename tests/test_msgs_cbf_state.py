"""/rov/cbf/state as rov_interfaces/msg/CbfState: round trips, defaults, errors, definition."""

from __future__ import annotations

import math

import numpy as np
import osqp
import pytest
from rov_msgs_py import cbf_state, msgdef, topics


def _values() -> dict[str, float]:
    rng = np.random.default_rng(7)
    v = {
        k: float(x)
        for k, x in zip(
            cbf_state.CBF_STATE_LABELS,
            rng.normal(size=len(cbf_state.CBF_STATE_LABELS)),
            strict=True,
        )
    }
    v.update({k: 0.0 for k in cbf_state.FLAG_LABELS + cbf_state.SAFETY_FLAG_LABELS})
    v.update(stamp_s=1234.066666667, active=1.0, input_fault=1.0, odometry_stale=1.0, qp_status=1)
    return v


def test_labels_and_message_fields() -> None:
    labels = cbf_state.CBF_STATE_LABELS
    assert labels[0] == "stamp_s" and len(labels) == 34 and len(set(labels)) == 34
    cls = cbf_state.message_class()
    assert topics.TOPIC_TYPES[topics.ROV_CBF_STATE] == cbf_state.MSG_TYPE
    assert cls.__module__.startswith("rov_interfaces.msg")
    fields = cls.get_fields_and_field_types()
    assert list(fields) == [
        "header",
        "b1f",
        "b2f",
        "b1b",
        "b2b",
        "gamma",
        "gamma_rate",
        "u_min",
        "u_max",
        "u_nom",
        "u_safe",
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
        "qp_status",
        "solve_time_us",
        "formulation",
        "clearance_m",
        "forward_edge_m",
        "error_bound_n",
        "operability_margin_m",
        "gate_jump",
        "gate_rejections",
        "gate_reason",
        "operability_alarm",
        "gate_rejected",
        "fallback_active",
    ]
    assert fields["header"] == "std_msgs/Header"
    assert all(fields[cbf_state.FIELD_OF_LABEL[k]] == "boolean" for k in cbf_state.FLAG_LABELS)
    assert fields["qp_status"] == "int32" and fields["formulation"] == "string"
    assert all(fields[cbf_state.FIELD_OF_LABEL[k]] == "double" for k in cbf_state.FLOAT_LABELS)
    assert all(
        fields[cbf_state.FIELD_OF_LABEL[k]] == "double" for k in cbf_state.SAFETY_FLOAT_LABELS
    )
    assert all(
        fields[cbf_state.FIELD_OF_LABEL[k]] == "boolean" for k in cbf_state.SAFETY_FLAG_LABELS
    )


def test_round_trip_bit_exact_through_cdr() -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    v = _values()
    msg = cbf_state.to_msg(v, formulation="sampled")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1234, 66_666_667)
    assert msg.header.frame_id == "base_link_fsd" and msg.b1f == v["B1f"]
    assert msg.active and msg.input_fault and msg.odometry_stale and not msg.saturated
    back_msg = deserialize_message(serialize_message(msg), cbf_state.message_class())
    assert back_msg.formulation == "sampled" and back_msg.qp_status == 1
    back = cbf_state.from_msg(back_msg)
    assert back == {**{k: float(x) for k, x in v.items()}, "stamp_s": 1234_066_666_667 * 1e-9}
    assert cbf_state.stamp_ns(back) == 1_234_066_666_667 == cbf_state.msg_stamp_ns(back_msg)
    # An exact integer stamp wins over stamp_s.
    assert cbf_state.msg_stamp_ns(cbf_state.to_msg(v, stamp_ns=5)) == 5


def test_optional_labels_default_and_nan_flags_are_false() -> None:
    v = {k: _values()[k] for k in cbf_state.REQUIRED_LABELS}
    assert set(cbf_state.CBF_STATE_LABELS) - set(v) == set(cbf_state.OPTIONAL_DEFAULTS)
    back = cbf_state.from_msg(cbf_state.to_msg(v))
    assert math.isnan(back["gamma_rate"])
    assert [back[k] for k in ("cbf_infeasible", "invalid_input", "nominal_late")] == [0.0] * 3
    # A step without a filter computation: NaN barriers stay NaN, NaN flags are false, a NaN
    # qp_status is OSQP_UNSOLVED.
    nan = {k: math.nan for k in cbf_state.CBF_STATE_LABELS}
    nan.update(stamp_s=2.0, u_nom=1.0, u_safe=1.0, input_stale=1.0)
    msg = cbf_state.to_msg(nan)
    assert math.isnan(msg.b1f) and not msg.active and msg.input_stale
    assert msg.qp_status == cbf_state.QP_STATUS_UNSOLVED == int(osqp.SolverStatus.OSQP_UNSOLVED)


def test_missing_unknown_and_bad_values_are_named() -> None:
    v = _values()
    v.pop("gamma")
    with pytest.raises(ValueError, match="missing label 'gamma'"):
        cbf_state.to_msg(v)
    with pytest.raises(ValueError, match="unknown label 'gama'"):
        cbf_state.to_msg({**_values(), "gama": 1.0})
    with pytest.raises(ValueError, match=r"qp_status = 1\.5"):
        cbf_state.to_msg({**_values(), "qp_status": 1.5})
    with pytest.raises(ValueError, match="34"):
        cbf_state.dict_from_values(np.zeros(17))
    assert cbf_state.dict_from_values(cbf_state.values_from_dict(_values())) == _values()


def test_embedded_definition_is_the_installed_msg() -> None:
    """The bag schema text of CbfState: the installed .msg of the workspace, then Header, Time."""
    path = msgdef.msg_file(cbf_state.MSG_TYPE)
    assert path.parts[-4:] == ("share", "rov_interfaces", "msg", "CbfState.msg")
    text = msgdef.full_definition(cbf_state.MSG_TYPE)
    assert text.startswith(path.read_text(encoding="utf-8"))
    sep = "=" * 80
    assert [line for line in text.splitlines() if line.startswith("MSG: ")] == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    assert f"\n{sep}\nMSG: std_msgs/Header\n" in text
    assert msgdef.type_hash(cbf_state.MSG_TYPE).startswith("RIHS01_")
