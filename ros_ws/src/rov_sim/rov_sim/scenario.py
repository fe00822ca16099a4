"""Scenario file: one YAML document describes a whole run (docs/CONTRACTS.md, "Scenario file").

This module owns the top-level keys (`name`, `description`, `duration_s`, `seed`, `timing`,
`environment`) and the validation helpers every section uses, so that all error messages have the
one form ``"<section>.<key> = <value>: must be <allowed range>"``. Each other section is parsed by
the `from_dict` of the module that owns it; those modules are imported lazily so that a missing
or unfinished module elsewhere in the tree does not break the sections that exist.

No ROS imports: numpy and PyYAML only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "EnvironmentParams",
    "Scenario",
    "TimingParams",
    "check_keys",
    "load_scenario",
    "read_bool",
    "read_float",
    "read_int",
    "read_str",
    "read_vector",
    "stream_seed",
]


# --------------------------------------------------------------------------------------------
# Validation helpers (shared by every section owned by rov_sim)
# --------------------------------------------------------------------------------------------
def _fmt(value: Any) -> str:
    return repr(value) if isinstance(value, str) else str(value)


def _fail(section: str, key: str, value: Any, must: str) -> ValueError:
    return ValueError(f"{section}.{key} = {_fmt(value)}: must be {must}")


def check_keys(section: str, d: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """Reject unknown keys: a typo must never fall back silently to a default."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{section} = {_fmt(d)}: must be a mapping")
    allowed = sorted(allowed)
    for key in d:
        if key not in allowed:
            raise _fail(section, str(key), d[key], f"one of the known keys ({', '.join(allowed)})")


def reject_unknown_fields(section: str, d: Mapping[str, Any], params_cls: type) -> None:
    """Reject keys of ``d`` that are not fields of the frozen params dataclass ``params_cls``
    (``"<section>.<key> = <value>: unknown key (allowed: ...)"``)."""
    from dataclasses import fields

    known = {f.name for f in fields(params_cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(
            f"{section}.{unknown[0]} = {d[unknown[0]]!r}: unknown key "
            f"(allowed: {', '.join(sorted(known))})"
        )


def _bounds_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {gt}")
    if ge is not None:
        parts.append(f">= {ge}")
    if lt is not None:
        parts.append(f"< {lt}")
    if le is not None:
        parts.append(f"<= {le}")
    return "a finite number" + ("" if not parts else " " + " and ".join(parts))


def read_float(
    section: str,
    key: str,
    value: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    """A finite real number within the given bounds (bool is not a number here)."""
    must = _bounds_text(gt, ge, lt, le)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(section, key, value, must)
    x = float(value)
    if (
        not math.isfinite(x)
        or (gt is not None and not x > gt)
        or (ge is not None and not x >= ge)
        or (lt is not None and not x < lt)
        or (le is not None and not x <= le)
    ):
        raise _fail(section, key, value, must)
    return x


def read_int(section: str, key: str, value: Any, *, ge: int | None = None) -> int:
    """An integer (no bool, no float) >= ge."""
    must = "an integer" + ("" if ge is None else f" >= {ge}")
    if isinstance(value, bool) or not isinstance(value, int) or (ge is not None and value < ge):
        raise _fail(section, key, value, must)
    return int(value)


def read_bool(section: str, key: str, value: Any) -> bool:
    """A YAML boolean (true/false); 0/1 or strings are refused to keep files unambiguous."""
    if not isinstance(value, bool):
        raise _fail(section, key, value, "true or false")
    return value


def read_str(section: str, key: str, value: Any, choices: Iterable[str] | None = None) -> str:
    """A string, optionally one of `choices`."""
    if choices is not None:
        choices = tuple(choices)
        if not isinstance(value, str) or value not in choices:
            raise _fail(section, key, value, "one of " + ", ".join(choices))
    elif not isinstance(value, str):
        raise _fail(section, key, value, "a string")
    return value


def read_vector(
    section: str,
    key: str,
    value: Any,
    n: int,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> tuple[float, ...]:
    """A list of exactly n finite numbers, each within the bounds."""
    must = f"a list of {n} numbers, each " + _bounds_text(gt, ge, lt, le)
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
        raise _fail(section, key, value, must)
    items = list(value)
    if len(items) != n:
        raise _fail(section, key, value, must)
    out = []
    for x in items:
        try:
            out.append(read_float(section, key, x, gt=gt, ge=ge, lt=lt, le=le))
        except ValueError:
            raise _fail(section, key, value, must) from None
    return tuple(out)


# Independent random streams from the one scenario seed: if waves and sensor noise both called
# default_rng(seed) they would draw from the same bit stream. Fixed stream ids keep a run
# reproducible and let a stream be added without changing the others.
_STREAMS = {"waves": 1, "sensors": 2, "tether": 3, "misc": 4}


def stream_seed(seed: int, stream: str) -> int:
    """A 63-bit seed for `stream` derived from the scenario seed (numpy SeedSequence spawn key)."""
    import numpy as np

    if stream not in _STREAMS:
        raise ValueError(f"stream = {stream!r}: must be one of {', '.join(_STREAMS)}")
    ss = np.random.SeedSequence(int(seed), spawn_key=(_STREAMS[stream],))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


# --------------------------------------------------------------------------------------------
# Sections owned here
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EnvironmentParams:
    """Gravity, water density and water depth (Tab. II, Tab. III)."""

    gravity_m_s2: float = 9.82  # Tab. III
    rho_kg_m3: float = 1000.0  # Tab. III
    water_depth_m: float = 50.0  # Tab. II, d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> EnvironmentParams:
        d = {} if d is None else d
        s = "environment"
        check_keys(s, d, ("gravity_m_s2", "rho_kg_m3", "water_depth_m"))
        base = cls()
        return cls(
            gravity_m_s2=read_float(
                s, "gravity_m_s2", d.get("gravity_m_s2", base.gravity_m_s2), gt=0
            ),
            rho_kg_m3=read_float(s, "rho_kg_m3", d.get("rho_kg_m3", base.rho_kg_m3), gt=0),
            water_depth_m=read_float(
                s, "water_depth_m", d.get("water_depth_m", base.water_depth_m), gt=0
            ),
        )


# A physics step must tile the sample period; 1e-9 s is far below any step anyone would use
# and far above the rounding of a decimal literal such as 0.016666666666666666.
_TILING_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class TimingParams:
    """Control/sensor sample rate and the plant's fixed RK4 step."""

    sample_rate_hz: float = 15.0  # paper Section V
    physics_step_s: float = 1.0 / 60.0  # 4 RK4 sub-steps per 15 Hz sample

    @property
    def sample_period_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    @property
    def steps_per_sample(self) -> int:
        return round(self.sample_period_s / self.physics_step_s)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> TimingParams:
        d = {} if d is None else d
        s = "timing"
        check_keys(s, d, ("sample_rate_hz", "physics_step_s"))
        base = cls()
        rate = read_float(s, "sample_rate_hz", d.get("sample_rate_hz", base.sample_rate_hz), gt=0)
        h = read_float(s, "physics_step_s", d.get("physics_step_s", base.physics_step_s), gt=0)
        period = 1.0 / rate
        n = round(period / h)
        if n < 1 or abs(n * h - period) > _TILING_TOLERANCE_S:
            raise _fail(
                s, "physics_step_s", h, f"> 0 and divide 1/sample_rate_hz = {period} s to 1e-9 s"
            )
        return cls(sample_rate_hz=rate, physics_step_s=h)


_TOP_KEYS = (
    "name",
    "description",
    "duration_s",
    "seed",
    "timing",
    "environment",
    "vehicle",
    "initial",
    "waves",
    "current",
    "tether",
    "jet",
    "sensors",
    "reference",
    "control",
    "actuation",
)


def _try_import(module: str, attr: str) -> Any | None:
    """The class `module.attr`, or None while that module has not been written yet."""
    import importlib

    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module.startswith(exc.name):
            return None
        raise
    return getattr(mod, attr, None)


def _section(d: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = d.get(key)
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{key} = {_fmt(value)}: must be a mapping")
    return value


@dataclass(frozen=True)
class Scenario:
    """A whole run. Sections whose owner module does not exist yet are kept as plain dicts."""

    name: str = "unnamed"
    description: str = ""
    duration_s: float = 250.0
    seed: int = 0
    timing: TimingParams = field(default_factory=TimingParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    vehicle: Any = None  # rov_sim.vehicle.VehicleParams
    initial: Any = None  # rov_sim.vehicle.InitialState
    waves: Any = None  # rov_sim.waves.WaveParams
    current: Any = None  # rov_sim.current.CurrentParams
    tether: Any = None  # rov_sim.tether.TetherParams
    jet: Any = None  # rov_sim.jet.JetParams
    sensors: Any = None  # rov_sim.sensors.SensorParams
    reference: Any = None  # rov_control.reference.ReferenceParams (or the raw dict)
    control: Any = None  # rov_control.controller_params.ControlParams (or the raw dict)
    actuation: Any = None  # rov_sim.thrusters.ActuationParams
    raw: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scenario:
        from rov_sim.current import CurrentParams
        from rov_sim.jet import JetParams
        from rov_sim.thrusters import ActuationParams
        from rov_sim.vehicle import InitialState, VehicleParams

        if not isinstance(d, Mapping):
            raise ValueError(f"scenario = {_fmt(d)}: must be a mapping")
        check_keys("scenario", d, _TOP_KEYS)
        s = "scenario"
        name = read_str(s, "name", d.get("name", "unnamed"))
        description = read_str(s, "description", d.get("description", ""))
        duration = read_float(s, "duration_s", d.get("duration_s", 250.0), gt=0)
        seed = read_int(s, "seed", d.get("seed", 0), ge=0)

        def parse(module: str, cls_name: str, key: str) -> Any:
            klass = _try_import(module, cls_name)
            section = _section(d, key)
            return dict(section) if klass is None else klass.from_dict(section)

        environment = EnvironmentParams.from_dict(_section(d, "environment"))
        timing = TimingParams.from_dict(_section(d, "timing"))
        control_cls = _try_import("rov_control.controller_params", "ControlParams")
        control_d = _section(d, "control")
        control = (
            dict(control_d)
            if control_cls is None
            else control_cls.from_dict(control_d, environment.gravity_m_s2)
        )
        return cls(
            name=name,
            description=description,
            duration_s=duration,
            seed=seed,
            timing=timing,
            environment=environment,
            vehicle=VehicleParams.from_dict(_section(d, "vehicle")),
            initial=InitialState.from_dict(_section(d, "initial")),
            waves=parse("rov_sim.waves", "WaveParams", "waves"),
            current=CurrentParams.from_dict(_section(d, "current")),
            tether=parse("rov_sim.tether", "TetherParams", "tether"),
            jet=JetParams.from_dict(_section(d, "jet")),
            sensors=parse("rov_sim.sensors", "SensorParams", "sensors"),
            reference=parse("rov_control.reference", "ReferenceParams", "reference"),
            control=control,
            actuation=ActuationParams.from_dict(_section(d, "actuation"), timing),
            raw=dict(d),
        )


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
        raise ValueError(f"scenario.base: circular chain {' -> '.join(map(str, (*_chain, path)))}")
    with open(path, encoding="utf-8") as f:
        d = yaml.load(f, Loader=_yaml_loader())
    d = {} if d is None else d
    if not isinstance(d, Mapping):
        raise ValueError(f"scenario file {path}: must hold a mapping, got {type(d).__name__}")
    d = dict(d)
    base = d.pop("base", None)
    if base is None:
        return d
    if not isinstance(base, str) or not base:
        raise ValueError(f"scenario.base = {base!r}: must be a scenario file name")
    base_d = read_scenario_dict(path.parent / base, (*_chain, path))
    return merge_sections(base_d, d)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (floats per YAML 1.2, e.g. 6.4e10; ``base`` files
    resolved by :func:`read_scenario_dict`)."""
    return Scenario.from_dict(read_scenario_dict(path))
