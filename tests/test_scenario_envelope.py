"""The safety envelope in the one parameter layer (rov_msgs_py.param_schema): which fields are
envelope, in which direction a run-time change tightens, and the cross-field rules the scenario
loader and the nodes share."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
from rov_bringup.scenario import scenario_from_dict
from rov_control.cbf_filter import CbfParams
from rov_control.controller_params import ControlParams
from rov_control.observer import ObserverParams
from rov_msgs_py.param_schema import (
    ENVELOPE_FROZEN,
    TIGHTEN_LOWER,
    TIGHTEN_RAISE,
    ParamSpec,
    check_tightening,
    param,
    spec_of,
)
from rov_msgs_py.scenario_file import read_scenario_dict

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"


def _spec(cls: type, name: str) -> ParamSpec:
    import dataclasses

    return spec_of({f.name: f for f in dataclasses.fields(cls)}[name])


def test_tightening_directions() -> None:
    lower = ParamSpec(envelope=TIGHTEN_LOWER, runtime=True)
    check_tightening("x", lower, -0.08, -0.09)
    check_tightening("x", lower, -0.08, -0.08)  # unchanged is not looser
    with pytest.raises(ValueError, match=r"x = -0.01: a run-time change may only tighten"):
        check_tightening("x", lower, -0.08, -0.01)
    raise_ = ParamSpec(envelope=TIGHTEN_RAISE, runtime=True, unset_as=-math.inf)
    check_tightening("g", raise_, None, -2.0)  # a lower clamp where none was: tighter
    with pytest.raises(ValueError, match=r"must be >= -2\.0"):
        check_tightening("g", raise_, -2.0, None)
    vector = ParamSpec(envelope=TIGHTEN_LOWER, runtime=True)
    check_tightening("v", vector, (500.0, 100.0), (400.0, 100.0))
    with pytest.raises(ValueError, match="element 1 must be <= 100"):
        check_tightening("v", vector, (500.0, 100.0), (400.0, 101.0))
    with pytest.raises(ValueError, match="frozen at run time"):
        check_tightening("t", ParamSpec(envelope=ENVELOPE_FROZEN), 0.01, 0.02)
    check_tightening("free", ParamSpec(runtime=True), 1.0, 2.0)  # not envelope: any way


def test_param_declares_the_envelope_consistently() -> None:
    assert spec_of_field(param(1.0, "d", envelope=TIGHTEN_LOWER)).runtime  # implied
    with pytest.raises(ValueError, match="frozen at run time cannot be runtime"):
        param(1.0, "d", envelope=ENVELOPE_FROZEN, runtime=True)
    with pytest.raises(ValueError, match="envelope = 'sideways'"):
        param(1.0, "d", envelope="sideways")


def spec_of_field(f: object) -> ParamSpec:
    return f.metadata["spec"]  # type: ignore[attr-defined]


def test_the_fields_of_the_envelope() -> None:
    assert _spec(CbfParams, "delta_1_m").envelope == TIGHTEN_LOWER
    assert _spec(CbfParams, "delta_2_m").envelope == TIGHTEN_RAISE
    for name in ("t1_s", "t2_s", "t3_s", "t4_s", "k1", "k2", "k3", "gamma0"):
        spec = _spec(CbfParams, name)
        assert spec.envelope == ENVELOPE_FROZEN and not spec.runtime, name
    assert _spec(CbfParams, "gamma_min").unset_as == -math.inf
    assert _spec(CbfParams, "gamma_max").unset_as == math.inf
    assert _spec(ControlParams, "thrust_limits").envelope == TIGHTEN_LOWER
    assert _spec(ControlParams, "surge_disturbance_bound_n").envelope == ENVELOPE_FROZEN
    for name in ("a_per_s", "b_per_s"):
        assert _spec(ObserverParams, name).envelope == ENVELOPE_FROZEN


def _loaded(change: dict[str, object]) -> object:
    raw = copy.deepcopy(read_scenario_dict(PAPER))
    for dotted, value in change.items():
        *parents, key = dotted.split(".")
        leaf = raw
        for part in parents:
            leaf = leaf.setdefault(part, {})
        leaf[key] = value
    return scenario_from_dict(raw)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"control.cbf.delta_1_m": 1.0}, r"control.cbf.delta_1_m = 1.0: must be a finite number"),
        ({"control.cbf.delta_1_m": 0.0}, r"control.cbf.delta_1_m = 0.0: must be"),
        (
            {"control.thrust_limits": [120.0, 500.0, 500.0, 100.0, 100.0, 100.0]},
            r"the surge limit \(first element\) must be > control.surge_disturbance_bound_n",
        ),
        (
            {"control.surge_disturbance_bound_n": 100.0},
            r"control.surge_disturbance_bound_n = 100.0: must be >= jet.force_n = 150 N",
        ),
    ],
)
def test_scenario_loader_refuses_an_unsafe_envelope(
    change: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        _loaded(change)


def test_a_jet_off_needs_no_bound_above_it() -> None:
    s = _loaded({"jet.enabled": False, "control.surge_disturbance_bound_n": 100.0})
    assert s.control.surge_disturbance_bound_n == 100.0  # type: ignore[attr-defined]
