"""Labeled /rov/cbf/state layout round trips and mismatch errors."""

from __future__ import annotations

import numpy as np
import pytest
from rov_msgs_py import cbf_state
from std_msgs.msg import Float64MultiArray, MultiArrayDimension


def _values() -> dict[str, float]:
    rng = np.random.default_rng(7)
    labels = cbf_state.CBF_STATE_LABELS
    v = {k: float(x) for k, x in zip(labels, rng.normal(size=len(labels)), strict=True)}
    v.update(stamp_s=1234.0666666667, active=True, qp_status=1, saturated=False)
    return v


def test_layout_starts_with_stamp_and_has_design_fields() -> None:
    labels = cbf_state.CBF_STATE_LABELS
    assert labels[0] == "stamp_s"
    for k in ("B1f", "B2f", "B1b", "B2b", "gamma", "u_nom", "u_safe", "u_min", "u_max"):
        assert k in labels
    assert len(set(labels)) == len(labels)


def test_round_trip_bit_exact() -> None:
    v = _values()
    msg = cbf_state.to_msg(v)
    assert [d.label for d in msg.layout.dim] == list(cbf_state.CBF_STATE_LABELS)
    back = cbf_state.from_msg(msg)
    assert back == {k: float(x) for k, x in v.items()}
    assert back["active"] == 1.0 and back["saturated"] == 0.0 and back["qp_status"] == 1.0
    assert cbf_state.stamp_ns(back) == 1_234_066_666_667


def test_missing_unknown_and_mismatched_labels_are_named() -> None:
    v = _values()
    v.pop("gamma")
    with pytest.raises(ValueError, match="gamma"):
        cbf_state.to_msg(v)
    with pytest.raises(ValueError, match="gama"):
        cbf_state.to_msg({**_values(), "gama": 1.0})
    msg = cbf_state.to_msg(_values())
    msg.layout.dim[5].label = "penalty"
    with pytest.raises(ValueError, match="penalty"):
        cbf_state.from_msg(msg)
    msg = cbf_state.to_msg(_values())
    msg.layout.dim.append(MultiArrayDimension(label="extra", size=1, stride=1))
    with pytest.raises(ValueError, match="extra"):
        cbf_state.from_msg(msg)
    short = Float64MultiArray()
    short.layout.dim = list(cbf_state.to_msg(_values()).layout.dim)[:3]
    with pytest.raises(ValueError, match="B1b"):
        cbf_state.from_msg(short)
