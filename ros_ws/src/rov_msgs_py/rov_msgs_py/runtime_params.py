"""Parameters changed while a node runs (SetParameters, ``ros2 param set``): validated with the
start-up rules, applied by the node at its next sample.

Which parameters may change is the field metadata's ``runtime`` flag
(:mod:`rov_msgs_py.param_schema`): their descriptors are not read-only, every other parameter is
declared read-only (rclpy refuses a set of it before any callback). A set of a runtime parameter
rebuilds the node's parameter dataclass from the start-up overrides plus every value changed so
far, with the same ``from_dict`` and cross-field checks as at start-up; a ValueError refuses the
set with its message (``"control.cbf.t1_s = -1.0: must be a finite number > 0"``), so the
parameter keeps its value. A built dataclass waits in :meth:`RuntimeParameters.take` until the
node's next sample, so a sample is always computed with one consistent set of values (and
nothing changes for a node nobody sets: lockstep stays bit-identical).

The safety envelope (:mod:`rov_msgs_py.param_schema`, ``envelope``): a set of an envelope field
must tighten it relative to the value in force (:func:`~rov_msgs_py.param_schema.check_tightening`:
``control.cbf.delta_1_m`` only lower, ``control.thrust_limits`` only lower, element-wise, ...) and
then pass the same cross-field rules as at start-up (``Section.check``: the surge limit above
``control.surge_disturbance_bound_n``, ``delta_2_m < delta_1_m``); otherwise it is refused with
the reason (``ros2 param set`` prints it) and logged. Frozen envelope fields are read-only; with
``lock_envelope`` (the vehicle mode) every envelope field is, and this callback refuses them too.

An integer set for a double parameter is taken as the double (a pre-set callback converts it
before rclpy stores it), so a parameter never changes its type at run time.

``use_sim_time`` is refused at run time in every node: the time base, timeouts and stamp checks
are chosen from it at start-up (docs/nodes.md).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from .node_parameters import (
    FIXED_REASON,
    LOCKED_REASON,
    as_declared_type,
    check_no_unknown_parameters,
    declared_fields,
    envelope_locked,
    ros_to_field_value,
)
from .param_schema import check_tightening

USE_SIM_TIME_REASON = (
    "use_sim_time: read-only at run time: the node chose its clocks, timeouts and stamp checks "
    "for its time mode at start-up (restart the node with the other mode)"
)


def nest(tree: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of the nested ``tree`` with the dotted ``changes`` (``control.cbf.k1``) set
    in it, as a scenario file would nest them."""
    out = copy.deepcopy(dict(tree))
    for dotted, value in changes.items():
        *parents, key = dotted.split(".")
        leaf = out
        for part in parents:
            leaf = leaf.setdefault(part, {})
        leaf[key] = value
    return out


class RuntimeParameters:
    """The on-set / post-set callbacks of one node.

    ``rebuild(tree)`` builds the node's parameter object from a scenario-like nested mapping and
    raises ValueError for a bad value; ``None`` (a node without runtime parameters) only guards
    ``use_sim_time``. Register it after the node declared all its parameters: rclpy calls the
    on-set callbacks for declarations too, and a parameter override (params file, ``-p``) that
    no declaration took is refused here as unknown (ConfigError).
    """

    def __init__(
        self,
        node: Any,
        rebuild: Callable[[Mapping[str, Any]], Any] | None = None,
        base_tree: Mapping[str, Any] | None = None,
    ) -> None:
        self.node = node
        self._rebuild = rebuild
        self._base = copy.deepcopy(dict(base_tree or {}))
        self.changed: dict[str, Any] = {}  # dotted name -> value, set at run time so far
        self._candidate: tuple[dict[str, Any], Any] | None = None
        self._pending: Any = None
        # Declared here for the nodes without envelope fields, so every node has it (the
        # launcher's vehicle mode passes it to all of them).
        self.locked = envelope_locked(node)
        # Everything is declared now: a params-file key or -p name that nothing declared is a
        # typo, an error at start-up (ROS would ignore it and run on the default).
        check_no_unknown_parameters(node)
        node.add_pre_set_parameters_callback(self._on_pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)

    def _on_pre_set(self, params: list[Any]) -> list[Any]:
        """An integer (list) for a double (list) parameter becomes the double (list)."""
        from rclpy.parameter import Parameter

        out = []
        for p in params:
            if self.node.has_parameter(p.name):
                current = self.node.get_parameter(p.name).value
                if hasattr(current, "tolist"):
                    current = current.tolist()
                value = as_declared_type(p.value, current)
                if value is not p.value:
                    p = Parameter(p.name, value=value)
            out.append(p)
        return out

    def _refuse(self, reason: str) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        self.node.get_logger().warning(f"parameter set refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _on_set(self, params: Iterable[Any]) -> Any:
        from rcl_interfaces.msg import SetParametersResult

        changes = dict(self.changed)
        envelope = []
        for p in params:
            if p.name == "use_sim_time":
                return SetParametersResult(successful=False, reason=USE_SIM_TIME_REASON)
            field = declared_fields(self.node).get(p.name)
            if self._rebuild is None or field is None or not field.spec.runtime:
                return SetParametersResult(successful=False, reason=f"{p.name}: {FIXED_REASON}")
            if field.spec.envelope and self.locked:
                return self._refuse(f"{p.name}: {LOCKED_REASON}")
            changes[p.name] = ros_to_field_value(self.node, p.name, p.value)
            if field.spec.envelope:
                envelope.append((p.name, field.spec))
        assert self._rebuild is not None
        try:
            # Types, ranges and the cross-field rules, exactly as at start-up.
            built = self._rebuild(nest(self._base, changes))
        except (ValueError, TypeError) as exc:
            return self._refuse(str(exc))
        for name, spec in envelope:  # then: only toward a tighter envelope
            in_force = ros_to_field_value(self.node, name, self.node.get_parameter(name).value)
            try:
                check_tightening(name, spec, in_force, changes[name])
            except ValueError as exc:
                return self._refuse(str(exc))
        self._candidate = (changes, built)
        return SetParametersResult(successful=True)

    def _on_post_set(self, params: Iterable[Any]) -> None:
        if self._candidate is None:
            return
        self.changed, self._pending = self._candidate
        self._candidate = None
        names = ", ".join(f"{p.name} = {p.value!r}" for p in params)
        self.node.get_logger().info(f"parameters set at run time: {names} (from the next sample)")

    def take(self) -> Any:
        """The parameter object built by the last successful set, once; else None."""
        pending, self._pending = self._pending, None
        return pending
