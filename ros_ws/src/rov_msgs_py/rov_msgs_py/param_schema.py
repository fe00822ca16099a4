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
No ROS imports.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

__all__ = [
    "ParamSpec",
    "Section",
    "fail",
    "field_kind",
    "param",
    "section_rows",
    "spec_of",
    "subsection",
]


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
) -> Any:
    """A dataclass field with its :class:`ParamSpec` (defaults must be immutable values)."""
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
    )
    return dataclasses.field(default=default, metadata={"spec": spec})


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
    expanded; ``run time`` is ``"settable"`` for a ``runtime`` field, else ``""``."""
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
            allowed = " | ".join(spec.choices)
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
        runtime = "settable" if spec.runtime else ""
        rows.append((f"{prefix}.{f.name}", shown, spec.unit, allowed, runtime, spec.doc))
    return rows
