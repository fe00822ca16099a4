"""Parameter validation shared by the rov_control parameter dataclasses.

Every error names the scenario key (``control.cbf.t1_s``) and the allowed range, so a typo in a
scenario file is found at load time and not as a strange run (docs/CONTRACTS.md, scenario file).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any


def reject_unknown_keys(section: str, d: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Raise ValueError for keys that no parameter consumes (typos must not fall back silently)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{section} = {d!r}: must be a mapping")
    allowed_set = set(allowed)
    unknown = sorted(str(k) for k in d if k not in allowed_set)
    if unknown:
        raise ValueError(
            f"{section}: unknown key(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(allowed_set))}"
        )


def as_float(name: str, value: Any) -> float:
    """Convert to a finite float or raise ValueError naming the parameter."""
    if isinstance(value, bool):
        raise ValueError(f"{name} = {value!r}: must be a finite number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a finite number") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} = {value!r}: must be a finite number")
    return x


def check_positive(name: str, value: Any) -> float:
    x = as_float(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} = {value!r}: must be > 0")
    return x


def check_non_negative(name: str, value: Any) -> float:
    x = as_float(name, value)
    if x < 0.0:
        raise ValueError(f"{name} = {value!r}: must be >= 0")
    return x


def check_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    options = tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} = {value!r}: must be one of {', '.join(options)}")
    return value


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} = {value!r}: must be true or false")
    return value


def check_vector(name: str, value: Any, length: int, positive: bool = False) -> tuple[float, ...]:
    """A fixed-length tuple of finite floats (optionally all > 0)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ValueError(f"{name} = {value!r}: must be a list of {length} finite numbers")
    items = list(value)
    if len(items) != length:
        raise ValueError(f"{name} = {value!r}: must be a list of {length} finite numbers")
    check = check_positive if positive else as_float
    return tuple(check(f"{name}[{i}]", v) for i, v in enumerate(items))


def set_checked(obj: Any, section: str, key: str, check: Any) -> None:
    """Validate attribute ``key`` of a frozen dataclass with ``check`` and store the result."""
    object.__setattr__(obj, key, check(f"{section}.{key}", getattr(obj, key)))
