"""Node health (rov_msgs_py.diagnostics), runtime parameter merging (rov_msgs_py.runtime_params)
and the descriptors / "unset" representation of the parameter layer (rov_msgs_py.node_parameters).
"""

from __future__ import annotations

import math

import pytest
from rov_msgs_py import node_health, node_parameters
from rov_msgs_py.diagnostics import (
    CLOCK_MISSING,
    ERROR,
    OK,
    WARN,
    Condition,
    NodeHealth,
)
from rov_msgs_py.param_schema import ParamSpec
from rov_msgs_py.runtime_params import nest

CONDITIONS = {
    "odometry_stale": Condition(ERROR, "odometry stale"),
    "nominal_late": Condition(WARN, "nominal late"),
    "waiting": Condition(OK, "waiting for the graph"),
}


def test_no_condition_is_ok_with_every_key() -> None:
    h = NodeHealth(CONDITIONS)
    r = h.report(0.0)
    assert (r.level, r.message) == (OK, "ok")
    assert r.value("odometry_stale") == "false" and r.value(CLOCK_MISSING) == "false"
    assert r.value("rejected total") == "0" and r.value("stale inputs") == ""


def test_level_is_the_highest_active_condition_and_message_lists_them() -> None:
    h = NodeHealth(CONDITIONS)
    h.set("nominal_late", True)
    assert h.report(0.0).level == WARN
    h.set("odometry_stale", True)
    r = h.report(0.0)
    assert r.level == ERROR == h.level(0.0)
    assert r.message == "odometry stale; nominal late"
    h.set("odometry_stale", False)
    h.set("nominal_late", False)
    h.set("waiting", True)
    r = h.report(0.0)
    assert (r.level, r.message) == (OK, "waiting for the graph")


def test_unknown_condition_is_refused() -> None:
    with pytest.raises(KeyError, match="typo"):
        NodeHealth(CONDITIONS).set("typo", True)


def test_rejections_warn_until_the_next_periodic_report_and_are_counted_by_reason() -> None:
    h = NodeHealth(CONDITIONS)
    h.reject("nominal", "non-finite")
    h.reject("nominal", "non-finite")
    h.reject("odometry", "future stamp")
    r = h.report(1.0)
    assert h.level(1.0) == WARN
    assert r.level == WARN and r.message == "3 input message(s) rejected"
    assert r.value("rejected nominal non-finite") == "2"
    assert r.value("rejected odometry future stamp") == "1"
    assert h.report(1.0, periodic=True).level == WARN  # this window still had them
    r = h.report(2.0)
    assert r.level == OK and r.value("rejected total") == "3"  # cumulative counts stay


def test_an_input_that_stops_is_stale_on_the_steady_clock() -> None:
    h = NodeHealth(CONDITIONS, stale_after_s=2.0)
    assert h.report(100.0).level == OK  # never seen: waiting, not stale
    h.seen("odometry", 10.0)
    assert h.report(12.0).level == OK
    r = h.report(12.5)
    assert h.level(12.5) == WARN
    assert r.level == WARN and r.value("stale inputs") == "odometry"
    assert r.value("input age odometry [s]") == "2.5"


def test_values_are_strings() -> None:
    h = NodeHealth({})
    h.values.update({"gamma": 1.25, "solve": math.nan, "n": 3, "on": True})
    r = h.report(0.0)
    assert [r.value(k) for k in ("gamma", "solve", "n", "on")] == ["1.25", "nan", "3", "true"]


def test_clock_warning_comes_within_one_second() -> None:
    assert node_health.CLOCK_GRACE_S + node_health.TICK_S < 1.0
    assert node_health.PERIOD_S == 1.0


def test_nest_puts_dotted_changes_into_a_copy() -> None:
    tree = {"control": {"cbf": {"k1": 0.5}}}
    out = nest(tree, {"control.cbf.k2": 30.0, "control.thrust_limits": (1.0,) * 6})
    assert out == {"control": {"cbf": {"k1": 0.5, "k2": 30.0}, "thrust_limits": (1.0,) * 6}}
    assert tree == {"control": {"cbf": {"k1": 0.5}}}


def test_descriptor_ranges_units_and_read_only() -> None:
    pytest.importorskip("rcl_interfaces")
    d = node_parameters._descriptor(
        "x.t_s", "", spec=ParamSpec(unit="s", doc="a time", gt=0, runtime=True), kind=float
    )
    assert not d.read_only and d.description.startswith("a time [s]; allowed: > 0")
    assert [(r.from_value, r.to_value) for r in d.floating_point_range] == [(0.0, math.inf)]
    d = node_parameters._descriptor("x.n", "", spec=ParamSpec(ge=1, le=9), kind=int)
    assert d.read_only and "read-only: fixed at start-up because" in d.description
    assert [(r.from_value, r.to_value) for r in d.integer_range] == [(1, 9)]
    assert list(d.floating_point_range) == []
    d = node_parameters._descriptor("x.g", "", spec=ParamSpec(optional=True, ge=0), kind=float)
    assert list(d.floating_point_range) == [] and "NaN = unset" in d.additional_constraints


def test_unset_optional_float_is_nan_on_the_ros_side_and_none_back() -> None:
    spec = ParamSpec(optional=True)
    assert math.isnan(node_parameters._ros_default(None, spec, float))
    assert node_parameters._normalise(math.nan, None, spec) is None
    assert node_parameters._normalise(2, None, spec) == 2
    # A NaN is "unset" only where None is allowed: elsewhere it reaches the validation.
    assert math.isnan(node_parameters._normalise(math.nan, 1.0, ParamSpec()))
