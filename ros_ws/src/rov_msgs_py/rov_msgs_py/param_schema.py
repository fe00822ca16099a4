"""The one parameter layer: typed, documented, validated sections of a scenario.

Every configurable value of the project is a field of a frozen dataclass section (the plant's
``waves``, the filter's ``control.cbf``, ...). The field says once, with :func:`param`, its default,
SI unit, allowed range and a one-line description; everything else is derived from that:

* validation (:meth:`Section.__post_init__` via :func:`validate`): types (a string is never a
  number, a bool is never a number), ranges, choices, vector lengths, one error format
  ``"<section>.<key> = <value>: must be <allowed>"`` everywhere;
* parsing of a scenario mapping (:meth:`Section.from_dict`): unknown keys are rejected with the
  list of allowed ones, nested sections are parsed recursively, empty or missing sections take
  the defaults;
* ROS parameter descriptors with ranges and units (``rov_msgs_py.node_parameters``);
* the parameter reference table ``docs/parameters.md`` (``scripts/gen_param_docs.py``).

Cross-field rules (``delta_2_m < delta_1_m``) stay in the section's :meth:`Section.check`.

Run time and the safety envelope (docs/nodes.md, parameters at run time). A field's ``runtime``
flag says that a running node accepts a new value (``ros2 param set``). Fields the safety
guarantee depends on (the band edges, thrust limits, decay rates and gains of the invariance,
error bounds: the *envelope*) say so with ``envelope``:

* ``envelope=TIGHTEN_LOWER`` / ``TIGHTEN_RAISE``: settable at run time (``runtime`` is implied),
  but only in the direction that tightens the envelope, relative to the value in force: a
  smaller (``lower``) or larger (``raise``) value, element-wise for a vector; the set is refused
  otherwise, with the reason (:func:`check_tightening`). ``unset_as`` gives an optional field's
  ``None`` its place in that order (``gamma_min``: None = no lower clamp = -inf);
* ``envelope=ENVELOPE_FROZEN``: part of the envelope but with no direction that is always
  tighter (a decay rate too small gives up the restoring action, too large breaks the sampled
  loop): never settable at run time (``runtime`` must stay off);
* a node started with ``lock_envelope`` (the vehicle mode) refuses every run-time set of an
  envelope field, tightenings included.

The cross-field rules (``check``) apply to every set as at start-up.
No ROS imports.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

__all__ = [
    "ENVELOPES",
    "ENVELOPE_FROZEN",
    "TIGHTEN_LOWER",
    "TIGHTEN_RAISE",
    "ParamSpec",
    "Section",
    "check_field",
    "check_tightening",
    "declare_envelope",
    "fail",
    "field_kind",
    "param",
    "runtime_text",
    "section_rows",
    "spec_of",
    "subsection",
]

# ParamSpec.envelope: how a run-time change of an envelope field may move (module docstring).
TIGHTEN_LOWER = "lower"  # a smaller value is tighter
TIGHTEN_RAISE = "raise"  # a larger value is tighter
ENVELOPE_FROZEN = "frozen"  # envelope, fixed while the node runs
ENVELOPES = (TIGHTEN_LOWER, TIGHTEN_RAISE, ENVELOPE_FROZEN)


def _fmt(value: Any) -> str:
    return repr(value) if isinstance(value, str) else str(value)


def fail(section: str, key: str, value: Any, must: str) -> ValueError:
    """The project's one validation error: ``"<section>.<key> = <value>: must be <must>"``."""
    name = f"{section}.{key}" if section else key
    return ValueError(f"{name} = {_fmt(value)}: must be {must}")


@dataclass(frozen=True)
class ParamSpec:
    """What a field is: unit, description and the allowed values (all optional)."""

    unit: str = ""
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None  # vectors: the exact number of elements
    optional: bool = False  # None (YAML null) allowed: "off"
    derived: bool = False  # set by the program from other sections, never by the user
    runtime: bool = False  # safe to change while a node runs (gains, limits)
    # Safety envelope: "" (not part of it), TIGHTEN_LOWER / TIGHTEN_RAISE (run-time changes
    # only in that direction) or ENVELOPE_FROZEN (never at run time). See the module docstring.
    envelope: str = ""
    # An optional envelope field's None in the tightening order (-inf or inf).
    unset_as: float | None = None
    # Why the field is part of the envelope (shown by ros2 param describe and docs).
    envelope_why: str = ""

    @property
    def tightens(self) -> bool:
        """A run-time change is accepted in one direction only."""
        return self.envelope in (TIGHTEN_LOWER, TIGHTEN_RAISE)

    def bounds_text(self) -> str:
        parts = []
        if self.gt is not None:
            parts.append(f"> {self.gt:g}")
        if self.ge is not None:
            parts.append(f">= {self.ge:g}")
        if self.lt is not None:
            parts.append(f"< {self.lt:g}")
        if self.le is not None:
            parts.append(f"<= {self.le:g}")
        return " and ".join(parts)

    def in_range(self, x: float) -> bool:
        return (
            math.isfinite(x)
            and (self.gt is None or x > self.gt)
            and (self.ge is None or x >= self.ge)
            and (self.lt is None or x < self.lt)
            and (self.le is None or x <= self.le)
        )


def param(
    default: Any,
    doc: str,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: Iterable[str] | None = None,
    length: int | None = None,
    optional: bool = False,
    derived: bool = False,
    runtime: bool = False,
    envelope: str = "",
    unset_as: float | None = None,
    envelope_why: str = "",
) -> Any:
    """A dataclass field with its :class:`ParamSpec` (defaults must be immutable values).

    ``envelope`` (module docstring): TIGHTEN_LOWER / TIGHTEN_RAISE imply ``runtime``;
    ENVELOPE_FROZEN refuses ``runtime=True`` (a programming error, raised at import)."""
    if envelope and envelope not in ENVELOPES:
        raise ValueError(f"envelope = {envelope!r}: must be one of {', '.join(ENVELOPES)}")
    if envelope == ENVELOPE_FROZEN and runtime:
        raise ValueError("an envelope field frozen at run time cannot be runtime=True")
    if envelope in (TIGHTEN_LOWER, TIGHTEN_RAISE):
        runtime = True
    spec = ParamSpec(
        unit=unit,
        doc=doc,
        gt=gt,
        ge=ge,
        lt=lt,
        le=le,
        choices=None if choices is None else tuple(choices),
        length=length,
        optional=optional or default is None,
        derived=derived,
        runtime=runtime,
        envelope=envelope,
        unset_as=unset_as,
        envelope_why=envelope_why,
    )
    return dataclasses.field(default=default, metadata={"spec": spec})


def declare_envelope(cls: type, table: Mapping[str, tuple[str, str]]) -> type:
    """Mark fields of a section as part of the safety envelope, from one table beside the class:
    ``{field: (TIGHTEN_LOWER | TIGHTEN_RAISE | ENVELOPE_FROZEN, why)}``; the same ParamSpec as
    ``param(..., envelope=..., envelope_why=...)`` gives, for a section with many such fields
    (a class decorator's job, run once at import). Returns ``cls``."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name, (envelope, why) in table.items():
        if name not in fields:
            raise ValueError(f"{cls.__name__}: no field {name!r} to put in the envelope")
        if envelope not in ENVELOPES:
            raise ValueError(f"envelope = {envelope!r}: must be one of {', '.join(ENVELOPES)}")
        f = fields[name]
        spec = spec_of(f)
        runtime = envelope in (TIGHTEN_LOWER, TIGHTEN_RAISE)
        new = dataclasses.replace(spec, envelope=envelope, envelope_why=why, runtime=runtime)
        f.metadata = types.MappingProxyType({**f.metadata, "spec": new})
    return cls


def subsection(cls: type, doc: str = "", derived: bool = False) -> Any:
    """A nested section field (``control.cbf`` inside ``control``)."""
    return dataclasses.field(
        default_factory=cls, metadata={"spec": ParamSpec(doc=doc, derived=derived)}
    )


def spec_of(f: dataclasses.Field[Any]) -> ParamSpec:
    return f.metadata.get("spec", ParamSpec())


def _hints(cls: type) -> dict[str, Any]:
    cache = cls.__dict__.get("_schema_hints")
    if cache is None:
        cache = typing.get_type_hints(cls)
        type.__setattr__(cls, "_schema_hints", cache)
    return cache


def _base_type(hint: Any) -> Any:
    """float | None -> float; tuple[float, ...] -> tuple; a Section subclass stays itself."""
    args = typing.get_args(hint)
    if args and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        hint = rest[0] if len(rest) == 1 else hint
    origin = typing.get_origin(hint)
    return origin if origin is not None else hint


def field_kind(cls: type, f: dataclasses.Field[Any]) -> Any:
    """The base type of a field of ``cls``: ``float | None`` -> float, ``tuple[float, ...]`` ->
    tuple (what a ROS parameter descriptor needs to know)."""
    return _base_type(_hints(cls)[f.name])


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_value(section: str, name: str, value: Any, hint: Any, spec: ParamSpec) -> Any:
    """The validated (and normalised: int -> float, list -> tuple) value of one field."""
    if value is None:
        if spec.optional:
            return None
        raise fail(section, name, value, "set (null is not allowed here)")
    kind = _base_type(hint)
    bounds = spec.bounds_text()
    if kind is float:
        must = "a finite number" + (f" {bounds}" if bounds else "")
        if not _is_number(value) or not spec.in_range(float(value)):
            raise fail(section, name, value, must)
        return float(value)
    if kind is int:
        must = "an integer" + (f" {bounds}" if bounds else "")
        if isinstance(value, bool) or not isinstance(value, int) or not spec.in_range(value):
            raise fail(section, name, value, must)
        return int(value)
    if kind is bool:
        if not isinstance(value, bool):
            raise fail(section, name, value, "true or false")
        return value
    if kind is str:
        if spec.choices is not None:
            if not isinstance(value, str) or value not in spec.choices:
                raise fail(section, name, value, "one of " + ", ".join(spec.choices))
        elif not isinstance(value, str):
            raise fail(section, name, value, "a string")
        return value
    if kind is tuple:
        n = spec.length
        must = (f"a list of {n} numbers" if n else "a list of numbers") + (
            f", each {bounds}" if bounds else ""
        )
        if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
            raise fail(section, name, value, must)
        items = list(value)
        if n is not None and len(items) != n:
            raise fail(section, name, value, must)
        if not all(_is_number(v) and spec.in_range(float(v)) for v in items):
            raise fail(section, name, value, must)
        return tuple(float(v) for v in items)
    return value  # nested sections and derived objects: checked by their own class


def _order_value(value: Any, spec: ParamSpec) -> Any:
    if value is None:
        return spec.unset_as
    if isinstance(value, str | bytes) or not isinstance(value, Iterable):
        return float(value)
    return [float(v) for v in value]


def check_tightening(name: str, spec: ParamSpec, old: Any, new: Any) -> None:
    """Raise ValueError (the refusal's reason) unless ``new`` is at least as tight as ``old``
    under ``spec.envelope``; a field outside the envelope passes, a frozen one never does.

    ``old`` and ``new`` are validated field values (floats, tuples of floats, or None for an
    optional field, ordered by ``spec.unset_as``)."""
    if not spec.envelope:
        return
    why = f" ({spec.envelope_why})" if spec.envelope_why else ""
    if spec.envelope == ENVELOPE_FROZEN:
        raise ValueError(
            f"{name}: part of the safety envelope, frozen at run time{why}; restart the node "
            "to change it"
        )
    a, b = _order_value(old, spec), _order_value(new, spec)
    if a is None or b is None:
        if a == b:
            return
        raise ValueError(f"{name} = {_fmt(new)}: unset/set changes have no order here")
    lower = spec.envelope == TIGHTEN_LOWER
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return  # a length error: the field's own validation refuses it
        pairs = enumerate(zip(a, b, strict=True))
        loose = [i for i, (x, y) in pairs if (y > x if lower else y < x)]
        if not loose:
            return
        i = loose[0]
        shown = _fmt(list(new) if isinstance(new, tuple) else new)
        rel = "<=" if lower else ">="
        raise ValueError(
            f"{name} = {shown}: a run-time change may only tighten the safety envelope: "
            f"element {i} must be {rel} {a[i]:g}, the value in force{why}; restart the node to "
            "loosen it"
        )
    if (b > a) if lower else (b < a):
        rel = "<=" if lower else ">="
        shown_old = "unset" if old is None else _fmt(old)
        raise ValueError(
            f"{name} = {_fmt(new)}: a run-time change may only tighten the safety envelope: "
            f"must be {rel} {shown_old}, the value in force{why}; restart the node to loosen it"
        )


def runtime_text(spec: ParamSpec) -> str:
    """The *run time* column of docs/parameters.md for one field."""
    if spec.envelope == TIGHTEN_LOWER:
        return "envelope: only lower"
    if spec.envelope == TIGHTEN_RAISE:
        return "envelope: only higher"
    if spec.envelope == ENVELOPE_FROZEN:
        return "envelope: frozen"
    return "settable" if spec.runtime else ""


def check_field(cls: type, name: str, value: Any) -> Any:
    """The validated value of one field of the section ``cls``, or the section's own error
    (``"control.cbf.delta_1_m = 1.0: must be a finite number < 0"``, the scenario loader's text):
    what a node checks a start-up override with before rclpy's range check words it otherwise."""
    f = {x.name: x for x in dataclasses.fields(cls)}[name]
    return _check_value(getattr(cls, "SECTION", ""), name, value, _hints(cls)[name], spec_of(f))


class Section:
    """Mixin for a frozen parameter dataclass: validation from field metadata, ``from_dict``.

    Subclasses set ``SECTION`` (the dotted scenario key) and may override :meth:`check` for
    rules between fields, and :meth:`prepare` to fill derived fields from other sections.
    """

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        validate(self)
        self.check()

    def check(self) -> None:
        """Cross-field rules; raise :func:`fail` errors."""

    @classmethod
    def user_fields(cls) -> list[dataclasses.Field[Any]]:
        return [f for f in dataclasses.fields(cls) if not spec_of(f).derived]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None = None, **derived: Any) -> Any:
        """Parse one scenario section; ``derived`` fills the fields the program sets."""
        d = {} if d is None else d
        if not isinstance(d, Mapping):
            raise ValueError(f"{cls.SECTION} = {_fmt(d)}: must be a mapping")
        known = {f.name: f for f in cls.user_fields()}
        unknown = sorted(str(k) for k in d if k not in known)
        if unknown:
            name = f"{cls.SECTION}.{unknown[0]}" if cls.SECTION else unknown[0]
            raise ValueError(
                f"{name} = {_fmt(d[unknown[0]])}: unknown key; must be one of the known keys "
                f"({', '.join(sorted(known))})"
            )
        values: dict[str, Any] = {}
        hints = _hints(cls)
        for name, value in d.items():
            kind = _base_type(hints[name])
            if isinstance(kind, type) and issubclass(kind, Section):
                if value is not None and not isinstance(value, Mapping):
                    raise ValueError(f"{kind.SECTION} = {_fmt(value)}: must be a mapping")
                value = kind.from_dict(value)
            values[name] = value
        values.update(derived)
        return cls(**values)


def validate(obj: Any) -> None:
    """Check and normalise every non-derived field of a :class:`Section` instance in place."""
    cls = type(obj)
    hints = _hints(cls)
    for f in dataclasses.fields(obj):
        spec = spec_of(f)
        if spec.derived:
            continue
        value = getattr(obj, f.name)
        checked = _check_value(cls.SECTION, f.name, value, hints[f.name], spec)
        if checked is not value:
            object.__setattr__(obj, f.name, checked)


def section_rows(cls: type, prefix: str | None = None) -> list[tuple[str, str, str, str, str, str]]:
    """(key, default, unit, allowed, run time, description) for every user field, nested ones
    expanded; ``run time`` is :func:`runtime_text` (``settable``, the envelope's rule, or
    ``""``)."""
    prefix = cls.SECTION if prefix is None else prefix
    rows: list[tuple[str, str, str, str, str, str]] = []
    hints = _hints(cls)
    for f in cls.user_fields():
        spec = spec_of(f)
        kind = _base_type(hints[f.name])
        if isinstance(kind, type) and issubclass(kind, Section):
            rows.extend(section_rows(kind, kind.SECTION))
            continue
        default = f.default
        allowed = spec.bounds_text()
        if spec.choices:
            allowed = " / ".join(spec.choices)  # (a "|" would split a Markdown table's cell)
        if spec.length:
            allowed = f"{spec.length} values" + (f", each {allowed}" if allowed else "")
        if spec.optional:
            unset = "null = off" + (" (NaN as a ROS parameter)" if kind is float else "")
            allowed = (allowed + "; " if allowed else "") + unset
        shown = (
            "null"
            if default is None
            else _fmt(list(default) if isinstance(default, tuple) else default)
        )
        runtime = runtime_text(spec)
        rows.append((f"{prefix}.{f.name}", shown, spec.unit, allowed, runtime, spec.doc))
    return rows
