"""Scenario files: one YAML document per run, read into a plain mapping.

A scenario file states the whole run (plant, reference, control). This module only reads it:
YAML 1.2 floats (``6.4e10`` is a number, as every scenario author expects), an empty file or an
empty section (``control: {}``, ``control:``) is refused as the mistake it almost always is (omit
a section to get its defaults), and ``base: other.yaml`` inherits from another file key by key.
What the keys mean and which values are allowed is the business of the sections that own them
(``rov_msgs_py.param_schema``). No ROS imports.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["ScenarioFileError", "merge_sections", "read_scenario_dict"]


class ScenarioFileError(ValueError):
    """A scenario file that cannot be read (missing, not YAML, not a mapping, bad ``base``)."""


# PyYAML implements YAML 1.1, where "6.4e10" (no dot, unsigned exponent) is a string; YAML 1.2
# (and every scenario author) reads it as a float. This is the YAML 1.2 core-schema float pattern.
_YAML12_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


def _yaml_loader() -> type:
    import yaml

    class _Loader(yaml.SafeLoader):
        pass

    _Loader.add_implicit_resolver("tag:yaml.org,2002:float", _YAML12_FLOAT, list("-+0123456789."))
    return _Loader


def merge_sections(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: mappings merge key by key, every other value (lists included) replaces."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_sections(out[key], value)
        else:
            out[key] = value
    return out


def read_scenario_dict(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The scenario file as one mapping, with ``base: other.yaml`` resolved.

    A study is usually "the paper's case but ...": ``base`` names a scenario file (relative to
    this one) whose sections this file's sections override key by key, so a variant states only
    what it changes and picks up every later correction of the base.
    """
    import yaml

    path = Path(path).resolve()
    if path in _chain:
        raise ScenarioFileError(
            f"scenario.base: circular chain {' -> '.join(map(str, (*_chain, path)))}"
        )
    try:
        with open(path, encoding="utf-8") as f:
            d = yaml.load(f, Loader=_yaml_loader())
    except OSError as exc:
        raise ScenarioFileError(f"scenario file {path}: cannot be read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ScenarioFileError(f"scenario file {path}:{where} is not valid YAML") from None
    if d is None:
        raise ScenarioFileError(f"scenario file {path}: is empty (no scenario in it)")
    if not isinstance(d, Mapping):
        raise ScenarioFileError(
            f"scenario file {path}: must hold a mapping, got {type(d).__name__}"
        )
    d = dict(d)
    for key, value in d.items():
        if value is None or (isinstance(value, Mapping) and not value):
            raise ScenarioFileError(
                f"scenario.{key} = {value!r} in {path}: an empty section; give its keys or"
                " leave it out for the defaults"
            )
    base = d.pop("base", None)
    if base is None:
        return d
    if not isinstance(base, str) or not base:
        raise ScenarioFileError(f"scenario.base = {base!r}: must be a scenario file name")
    base_d = read_scenario_dict(path.parent / base, (*_chain, path))
    return merge_sections(base_d, d)
