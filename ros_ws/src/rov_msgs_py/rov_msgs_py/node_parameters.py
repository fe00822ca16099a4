"""ROS parameters of a node, declared from the parameter sections of the math modules.

The math modules own validation (``rov_msgs_py.param_schema``): each section dataclass has a
``from_dict`` that rejects unknown keys and raises ``ValueError("control.cbf.t1_s = -1.0: must be
> 0")``. The nodes therefore name their ROS parameters exactly like the scenario keys
(``control.cbf.t1_s``, nested in a params file just as in ``scenarios/*.yaml``), declare one
parameter per dataclass field with its default, unit, range and description from the field's
metadata, read the values back and hand them to ``from_dict``. A bad value in a params file is
reported with the same name the user wrote and the allowed range, and the process exits with
status 2 (``rov_msgs_py.node_runtime.run_node``).

Parameters are declared with ``dynamic_typing`` so that a wrong type reaches ``from_dict``
(which names the parameter) instead of an rclpy type exception; an integer given for a float
parameter (``-p control.cbf.k1:=1``, ``k1: 1`` in a params file) is declared as the double it
stands for, so the parameter keeps its type (``ros2 param get`` shows a double), and a set at run
time gets the same conversion (``rov_msgs_py.runtime_params``).

The safety envelope (``rov_msgs_py.param_schema``, ``envelope``): with the read-only node
parameter ``lock_envelope`` true (the vehicle mode, ``run_scenario.py --vehicle-mode``) every
envelope field is declared read-only, so rclpy refuses a run-time set of it before any callback
of ours runs; its description says why.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from .param_schema import (
    ENVELOPE_FROZEN,
    TIGHTEN_LOWER,
    TIGHTEN_RAISE,
    ParamSpec,
    check_field,
    field_kind,
    spec_of,
)

EXIT_CONFIG_ERROR = 2

# Synchronisation timeouts (steady wall clock). In lockstep (the node runs on sim time) the
# simulator is the deadline authority: sim time stands still until it has the wrench, so a
# control node that gives up early only turns a slow hop into a wrong sample. The chain's
# timeouts are therefore long there, and the simulator's wrench_timeout_s (its own default
# LOCKSTEP_WRENCH_TIMEOUT_S) exceeds the sum over the four synchronising stages (sensors,
# observer, controller, filter). Against the wall clock a late sample is worthless: short.
LOCKSTEP_SYNC_TIMEOUT_S = 5.0
REALTIME_SYNC_TIMEOUT_S = 0.5
LOCKSTEP_WRENCH_TIMEOUT_S = 30.0
# The safety filter's wait for the nominal wrench of an odometry sample (steady clock, from the
# odometry's arrival). Realtime: well under one 15 Hz sample period, so that the command always
# goes out within the sample (a late nominal is replaced, docs/nodes.md); lockstep: the long
# wait, so that results stay deterministic (the simulator is the deadline authority).
REALTIME_NOMINAL_DEADLINE_S = 0.02
# The safety filter drops a sample older than this (against its clock) when it would act on it
# (docs/nodes.md, the filter as the last line of defence): three 15 Hz sample periods, above the
# chain's worst latency seen under load (p99 47 ms, max 64 ms: docs/interface.md) and below the
# last hop's command age limit (rov_msgs_py.command_watchdog, 0.5 s), so the filter never
# publishes a command the thrusters would drop.
REALTIME_MAX_SAMPLE_AGE_S = 0.2
# Stamp plausibility (docs/nodes.md, time and staleness): a message stamped more than one sample
# period ahead of the receiver's clock, or more than STAMP_WINDOW_S behind it, is rejected.
DEFAULT_SAMPLE_RATE_HZ = 15.0
STAMP_WINDOW_S = 1.0


class ConfigError(ValueError):
    """A parameter value was rejected at start-up; the message names the parameter."""


# ``ros2 param dump`` writes a NOT_SET parameter as ``null``, which a ``--params-file`` refuses;
# an optional float ("off" when None in the scenario) is therefore declared as NaN, and a NaN read
# back (from a params file, ``-p``, or SetParameters) means None again (docs/nodes.md).
UNSET_FLOAT = math.nan
# IntegerRange needs int64 end points; "no bound" is the int64 extreme.
_INT64_MAX = 2**63 - 1
FIXED_REASON = (
    "read-only: fixed at start-up because it shapes the node's wiring, state or time base "
    "(restart the node to change it)"
)
LOCK_ENVELOPE = "lock_envelope"
LOCKED_REASON = (
    "read-only: safety envelope, run-time sets disabled (vehicle mode, lock_envelope = true)"
)


def envelope_locked(node: Any) -> bool:
    """The node's ``lock_envelope`` parameter (declared here on first use, read-only): the
    vehicle mode, in which no envelope field is settable at run time (module docstring)."""
    if not node.has_parameter(LOCK_ENVELOPE):
        from rcl_interfaces.msg import ParameterDescriptor

        descriptor = ParameterDescriptor(
            name=LOCK_ENVELOPE,
            description=(
                "vehicle mode: refuse every run-time set of a safety-envelope parameter (band "
                "edges, thrust limits, decay rates, gains, error bounds), tightenings included; "
                "without DDS security any process on the domain can call the parameter "
                "services (docs/running.md, securing the graph); " + FIXED_REASON
            ),
            additional_constraints="true or false",
            read_only=True,
            dynamic_typing=True,
        )
        value = _declare(node, LOCK_ENVELOPE, False, descriptor)
        if not isinstance(value.value, bool):
            raise ConfigError(f"parameter {LOCK_ENVELOPE} = {value.value!r}: must be true or false")
    return bool(node.get_parameter(LOCK_ENVELOPE).value)


def _range_ends(spec: ParamSpec) -> tuple[float | None, float | None]:
    lo = spec.ge if spec.ge is not None else spec.gt
    hi = spec.le if spec.le is not None else spec.lt
    return lo, hi


def _descriptor(
    name: str,
    description: str,
    read_only: bool = True,
    spec: ParamSpec | None = None,
    kind: Any = None,
    locked: bool = False,
) -> Any:
    """A ParameterDescriptor; with a :class:`ParamSpec` it carries the unit, the allowed values,
    (for numbers) the range that ``ros2 param describe`` shows, and ``read_only`` unless the
    field is marked ``runtime`` (settable while the node runs). Exclusive bounds (``> 0``) are
    given as the closed range; the section's own validation then refuses the end point. An
    optional float has no range in the descriptor: its "unset" value NaN is in no range."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    envelope_locked_here = spec is not None and bool(spec.envelope) and locked
    if spec is not None:
        read_only = not spec.runtime or envelope_locked_here
    descriptor = ParameterDescriptor(
        name=name, description=description, dynamic_typing=True, read_only=read_only
    )
    if spec is None:
        descriptor.additional_constraints = (
            "settable at run time" if not read_only else FIXED_REASON
        )
        return descriptor
    lo, hi = _range_ends(spec)
    allowed = spec.bounds_text() or (", ".join(spec.choices) if spec.choices else "")
    if spec.optional:
        allowed = (allowed + "; " if allowed else "") + "NaN = unset (off)"
    unit = f" [{spec.unit}]" if spec.unit else ""
    when = _when_text(spec, envelope_locked_here)
    descriptor.description = (
        f"{spec.doc}{unit}" + (f"; allowed: {allowed}" if allowed else "") + f"; {when}"
    )
    descriptor.additional_constraints = allowed
    if (lo is None and hi is None) or spec.optional:
        return descriptor
    if kind is int:
        descriptor.integer_range = [
            IntegerRange(
                from_value=math.ceil(lo) if lo is not None else -_INT64_MAX,
                to_value=math.floor(hi) if hi is not None else _INT64_MAX,
                step=0,
            )
        ]
    elif kind in (float, tuple, None):
        # Arrays: rclpy checks the range on DOUBLE values only, describe still shows it.
        descriptor.floating_point_range = [
            FloatingPointRange(
                from_value=float(lo) if lo is not None else -math.inf,
                to_value=float(hi) if hi is not None else math.inf,
                step=0.0,
            )
        ]
    return descriptor


def _when_text(spec: ParamSpec, locked: bool) -> str:
    """The run-time rule of a field as its descriptor states it."""
    why = f" ({spec.envelope_why})" if spec.envelope_why else ""
    if locked:
        return LOCKED_REASON + why
    if spec.envelope == ENVELOPE_FROZEN:
        return "read-only: safety envelope, frozen at run time" + why
    if spec.envelope == TIGHTEN_LOWER:
        return "settable at run time, safety envelope: only to a lower value" + why
    if spec.envelope == TIGHTEN_RAISE:
        return "settable at run time, safety envelope: only to a higher value" + why
    return "settable at run time" if spec.runtime else FIXED_REASON


def as_declared_type(value: Any, default: Any) -> Any:
    """An integer (or integer list) given for a float (or float list) parameter as the float(s)
    it stands for; every other value unchanged (module docstring)."""
    if hasattr(value, "tolist") and not isinstance(value, str | bytes):
        value = value.tolist()
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if (
        isinstance(default, list | tuple)
        and default
        and all(isinstance(v, float) for v in default)
        and isinstance(value, list | tuple)
        and value
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        return [float(v) for v in value]
    return value


def _declare(node: Any, name: str, default: Any, descriptor: Any) -> Any:
    """declare_parameter with rclpy's own range/type refusals turned into a ConfigError, and an
    integer override of a float parameter declared as a double (:func:`as_declared_type`)."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    value, ignore_override = default, False
    override = parameter_overrides(node).get(name)
    if override is not None:
        given = override.value
        converted = as_declared_type(given, default)
        if converted is not given:
            value, ignore_override = converted, True
    try:
        return node.declare_parameter(name, value, descriptor, ignore_override=ignore_override)
    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
        raise ConfigError(f"parameter {name}: {exc}") from None


def _field_default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _ros_default(value: Any, spec: ParamSpec | None = None, kind: Any = None) -> Any:
    """Map a dataclass default onto a value rclpy can declare (tuples become lists, an unset
    optional float becomes NaN: see UNSET_FLOAT)."""
    if value is None and spec is not None and spec.optional and kind is float:
        return UNSET_FLOAT
    if isinstance(value, tuple | list):
        items = list(value)
        if items and all(isinstance(v, int | float) and not isinstance(v, bool) for v in items):
            if any(isinstance(v, float) for v in items):
                return [float(v) for v in items]
        return items
    return value


def _normalise(value: Any, default: Any, spec: ParamSpec | None = None) -> Any:
    """Undo the ROS typing of a value read back (array.array, int for a float default, NaN for
    an unset optional float, ...)."""
    if value is None:
        return None
    if hasattr(value, "tolist") and not isinstance(value, str | bytes):
        value = value.tolist()
    if spec is not None and spec.optional and isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, tuple) and isinstance(value, list):
        if all(isinstance(v, float) for v in default):
            return tuple(
                float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value
            )
        return tuple(value)
    return value


@dataclasses.dataclass(frozen=True)
class DeclaredField:
    """A parameter declared from a dataclass field: what SetParameters needs to validate it."""

    name: str  # the full ROS name, ``control.cbf.k1``
    default: Any
    spec: ParamSpec


def declared_fields(node: Any) -> dict[str, DeclaredField]:
    """The dataclass-field parameters :func:`declare_dataclass` declared on ``node``."""
    fields = getattr(node, "_rov_declared_fields", None)
    if fields is None:
        fields = {}
        node._rov_declared_fields = fields
    return fields


def ros_to_field_value(node: Any, name: str, value: Any) -> Any:
    """A ROS parameter value as the math's ``from_dict`` takes it (see :func:`_normalise`)."""
    field = declared_fields(node).get(name)
    if field is None:
        return _normalise(value, None)
    return _normalise(value, field.default, field.spec)


def declare_value(
    node: Any,
    name: str,
    default: Any,
    description: str,
    check: Callable[[Any], Any] | None = None,
) -> Any:
    """Declare one parameter and return its value, passed through ``check`` (which may raise).

    ``check`` receives the value and returns the converted value or raises ValueError; the
    message is re-raised as :class:`ConfigError` prefixed with the parameter name.
    """
    spec, kind = _spec_of_check(check, description)
    _declare(node, name, _ros_default(default), _descriptor(name, "", spec=spec, kind=kind))
    value = _normalise(node.get_parameter(name).value, default)
    if check is None:
        return value
    try:
        return check(value)
    except ValueError as exc:
        raise ConfigError(f"parameter {name} = {value!r}: {exc}") from None


def _spec_of_check(check: Callable[[Any], Any] | None, doc: str) -> tuple[ParamSpec, Any]:
    """The range a ``check_*`` validator enforces, as a read-only ParamSpec for the descriptor
    (``ros2 param describe`` shows it); other validators give the description only."""
    if check is check_positive:
        return ParamSpec(doc=doc, gt=0), float
    if check is check_non_negative:
        return ParamSpec(doc=doc, ge=0), float
    lower = getattr(check, "int_at_least", None)
    if lower is not None:
        return ParamSpec(doc=doc, ge=lower), int
    choices = getattr(check, "choices", None)
    if choices is not None:
        return ParamSpec(doc=doc, choices=tuple(choices)), str
    return ParamSpec(doc=doc), None


def uses_sim_time(node: Any) -> bool:
    return bool(node.get_parameter("use_sim_time").value)


def declare_sample_rate(node: Any) -> float:
    """``timing.sample_rate_hz``: the sensor sample rate the control nodes run at [Hz]."""
    return declare_value(
        node,
        "timing.sample_rate_hz",
        DEFAULT_SAMPLE_RATE_HZ,
        "sensor sample rate [Hz]",
        check_positive,
    )


def declare_sample_sync(node: Any) -> tuple[float, float]:
    """(``timing.sample_rate_hz``, ``sync_timeout_s``) of a node that pairs its inputs into
    samples and, on a timeout, goes on with the latest ones."""
    rate = declare_sample_rate(node)
    timeout = declare_sync_timeout(
        node,
        "sync_timeout_s",
        "wall-clock wait for a complete sample before using the latest inputs [s]",
    )
    return rate, timeout


def declare_sync_timeout(node: Any, name: str, description: str) -> float:
    """A synchronisation timeout [s, steady wall clock] whose default depends on the time mode:
    LOCKSTEP_SYNC_TIMEOUT_S on sim time, REALTIME_SYNC_TIMEOUT_S otherwise."""
    default = LOCKSTEP_SYNC_TIMEOUT_S if uses_sim_time(node) else REALTIME_SYNC_TIMEOUT_S
    return declare_value(
        node,
        name,
        default,
        f"{description} (default {default} s on sim time: lockstep)",
        check_positive,
    )


def declare_stamp_checks(node: Any, sample_rate_hz: float | None = None) -> tuple[int, int]:
    """``future_stamp_tolerance_s`` (default one sample period) and ``stamp_window_s`` (default
    STAMP_WINDOW_S): the (future tolerance, max age) in ns a StampSynchronizer checks a message's
    stamp against the receiver's clock with."""
    period = 1.0 / (sample_rate_hz or DEFAULT_SAMPLE_RATE_HZ)
    tol = declare_value(
        node,
        "future_stamp_tolerance_s",
        period,
        "an input stamped more than this ahead of the receiver's clock (sim time in lockstep, "
        "system clock in realtime) is rejected and counted [s] (default one sample period)",
        check_positive,
    )
    window = declare_value(
        node,
        "stamp_window_s",
        STAMP_WINDOW_S,
        "an input stamped more than this behind the receiver's clock is rejected [s]",
        check_positive,
    )
    return round(tol * 1e9), round(window * 1e9)


def check_period_s(timeout_s: float) -> float:
    """Period of the timer that only looks for expired timeouts: a tenth of the timeout, within
    [0.02, 0.5] s. Samples are processed in the message callbacks, never by polling."""
    return min(max(timeout_s / 10.0, 0.02), 0.5)


def parameter_overrides(node: Any) -> Mapping[str, Any]:
    """The values a params file or ``-p`` gave this node, declared or not.

    rclpy (Jazzy, 7.1) keeps them in ``Node._parameter_overrides`` and offers no public
    accessor; this is the one place the project reads that attribute. Without it a typo in a
    params file (an override nobody declares) would be ignored silently.
    """
    return getattr(node, "_parameter_overrides", {})


def is_overridden(node: Any, name: str) -> bool:
    """True when a params file or ``-p`` set ``name``."""
    return name in parameter_overrides(node)


def declare_dataclass(
    node: Any,
    prefix: str,
    cls: type,
    exclude: Iterable[str] = (),
    descriptions: Mapping[str, str] | None = None,
    only_overrides: bool = True,
) -> dict[str, Any]:
    """Declare ``<prefix>.<field>`` for every field of the dataclass ``cls``; return the values.

    Nested dataclass fields and the names in ``exclude`` are skipped (the caller declares those
    under their own section, e.g. ``control.surge_model``). With ``only_overrides`` (default) the
    result holds only the values the user set, so that ``from_dict`` applies its own defaults and
    mode-dependent rules (e.g. ``control.mode: observer_open_loop`` switching the disturbance
    feed-forward off unless it is given) exactly as for a scenario file.
    """
    skip = set(exclude)
    descriptions = dict(descriptions or {})
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name in skip or f.name.startswith("_"):
            continue
        default = _field_default(f)
        if dataclasses.is_dataclass(default):
            continue
        name = f"{prefix}.{f.name}"
        text = descriptions.get(f.name, f"{name} (default {default!r}); same key as the scenario")
        spec = spec_of(f)
        if spec.derived:
            continue
        kind = field_kind(cls, f)
        if is_overridden(node, name) and isinstance(kind, type) and kind in (float, int, tuple):
            # The section's own rule and words first (the scenario loader's error), before
            # rclpy's descriptor range check refuses the value in its own words.
            given = _normalise(
                as_declared_type(parameter_overrides(node)[name].value, default), default, spec
            )
            try:
                check_field(cls, f.name, given)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
        locked = envelope_locked(node) if spec.envelope else False
        _declare(
            node,
            name,
            _ros_default(default, spec, kind),
            _descriptor(name, text, spec=spec, kind=kind, locked=locked),
        )
        declared_fields(node)[name] = DeclaredField(name, default, spec)
        value = _normalise(node.get_parameter(name).value, default, spec)
        if only_overrides and not is_overridden(node, name):
            continue
        if value is None and default is None:
            continue
        out[f.name] = value
    return out


def declare_tree(node: Any, sections: Mapping[str, tuple[type, Iterable[str]]]) -> dict[str, Any]:
    """Declare several dataclass sections and return the overrides as a nested mapping.

    ``sections`` maps a dotted section (``"control.cbf"``) to ``(dataclass, excluded fields)``;
    the result nests like the scenario file (``{"control": {"cbf": {...}}}``) so that the math
    module's section parser (e.g. ``ControlParams.from_dict``) builds the parameters exactly as
    the in-process runner does. Unknown keys inside the sections are rejected.
    """
    tree: dict[str, Any] = {}
    for section, (cls, exclude) in sections.items():
        values = declare_dataclass(node, section, cls, exclude)
        leaf = tree
        for part in section.split("."):
            leaf = leaf.setdefault(part, {})
        leaf.update(values)
    check_unknown_overrides(node, sections)
    return tree


def check_unknown_overrides(node: Any, sections: Iterable[str]) -> None:
    """Reject a params-file key inside one of this node's sections that nothing declared.

    ROS silently ignores overrides that are never declared, so a typo such as
    ``control.cbf.t1`` would otherwise fall back to the default without a word.
    """
    owned = set(sections)
    for name in sorted(parameter_overrides(node)):
        parent = name.rsplit(".", 1)[0] if "." in name else ""
        if parent in owned and not node.has_parameter(name):
            siblings = node.get_parameters_by_prefix(parent) if parent else {}
            allowed = sorted(f"{parent}.{k}" for k in siblings if "." not in k)
            raise ConfigError(
                f"parameter {name}: unknown key in section {parent or '(root)'} "
                f"(allowed: {', '.join(allowed)})"
            )


def check_no_unknown_parameters(node: Any) -> None:
    """Refuse a params-file key or ``-p`` name that the node never declared (a typo such as
    ``odometry_timout_s``): ROS would ignore it silently and the node would run on the default.
    Call it once the node has declared everything (``rov_msgs_py.node_runtime.run_node`` does,
    right after building the node); the error names the closest known parameters."""
    import difflib

    unknown = sorted(n for n in parameter_overrides(node) if not node.has_parameter(n))
    if not unknown:
        return
    known = sorted(node.list_parameters([], 0).names)  # depth 0: recursive, every name
    name = unknown[0]
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    more = f" (and {len(unknown) - 1} more: {', '.join(unknown[1:])})" if len(unknown) > 1 else ""
    raise ConfigError(
        f"parameter {name}: unknown parameter of node {node.get_name()}{more}{hint} "
        "(`ros2 param list` on a running node shows the known ones)"
    )


def build(what: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Call a ``from_dict``-style constructor; turn its ValueError into a :class:`ConfigError`."""
    try:
        return fn(*args, **kwargs)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        text = str(exc)
        # A section's error already names the key ("control.cbf.delta_2_m = ..."): the same
        # words as the scenario loader's, without a prefix.
        named = text.startswith((f"{what}.", f"{what} =", f"{what}["))
        raise ConfigError(text if named else f"{what}: {text}") from None


def check_non_negative(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError("must be a finite number >= 0")
    if value < 0:
        raise ValueError("must be >= 0")
    return float(value)


def check_positive(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError("must be a finite number > 0")
    if value <= 0:
        raise ValueError("must be > 0")
    return float(value)


def check_choice(choices: Sequence[str]) -> Callable[[Any], str]:
    def _check(value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            raise ValueError(f"must be one of {', '.join(choices)}")
        return value

    _check.choices = tuple(choices)  # type: ignore[attr-defined]  # for the descriptor
    return _check


def check_int_at_least(lower: int) -> Callable[[Any], int]:
    def _check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lower:
            raise ValueError(f"must be an integer >= {lower}")
        return int(value)

    _check.int_at_least = lower  # type: ignore[attr-defined]  # for the descriptor
    return _check


def check_string(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError("must be a string")
    return value
