"""The comparative study (issue 11): controllers as configurations of one scenario, grid cells.

Every controller is a ``control`` configuration of the same nodes and math (docs/results.md):

* ``paper_cbf``      nominal eq. (15)/(17) + the paper's adaptive HOCBF eq. (18)-(25), Tab. V.
* ``nominal``        nominal only (``control.mode: nominal``).
* ``sliding_mode``   boundary-layer sliding-mode surge law in place of nominal + filter
                     (``control.mode: sliding_mode``, rov_control.sliding_mode).
* ``hocbf``          non-adaptive HOCBF: gamma fixed at 0 (gamma0 = 0, k1 = k2 = k3 = 0).
* ``robust_cbf``     gamma fixed at the worst-case margin ``robust_gamma(bound)`` (below).
* ``dist_aware_cbf`` the paper's adaptive filter with the observer's estimate in the
                     constraints (``control.cbf.use_disturbance_estimate: true``).
* ``sampled_cbf``    the sampled-data adaptive CBF (``control.cbf.formulation: sampled``).

Robust margin. eq. (20) with the disturbance put back into the dynamics reads
L_f B2f + L_g B2f (u + tau_dis) <= -B2f / T2, and L_g B2f = 1/m. For |tau_dis| <= D (the part
toward the structure, the only side on which gamma acts), the worst case adds D / m to the
left-hand side, so the constraint with gamma = D / m (a constant acceleration margin) implies the
true one for every admissible disturbance. D is stated, not adapted: ``ROBUST_BOUND_N`` is the
largest surge disturbance toward the structure in the paper's case (250 s, seed 2024, measured
from ``dist_total[:, 0]``, rounded up), see docs/results.md.

A grid cell is a mapping of axis name -> value; :func:`apply_cell` knows the named axes
(``hs_m``, ``tp_s``, ``current_speed_m_s``, ``current_from_deg``, ``lag_s``, ``latency_samples``,
``observer_rate_per_s``, and the model errors ``model_lag_error`` (relative) and
``model_latency_error_samples``) and takes any other key as a dotted path into the scenario
mapping.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import yaml

CONTROLLERS = (
    "paper_cbf",
    "nominal",
    "sliding_mode",
    "hocbf",
    "robust_cbf",
    "dist_aware_cbf",
    "sampled_cbf",
)
LABELS = {
    "paper_cbf": "paper's adaptive CBF",
    "nominal": "nominal only",
    "sliding_mode": "sliding-mode surge",
    "hocbf": "HOCBF, gamma = 0",
    "robust_cbf": "robust CBF, fixed margin",
    "dist_aware_cbf": "disturbance-aware CBF",
    "sampled_cbf": "sampled-data adaptive CBF",
}
COLORS = {
    "paper_cbf": "tab:red",
    "nominal": "tab:gray",
    "sliding_mode": "tab:brown",
    "hocbf": "tab:orange",
    "robust_cbf": "tab:purple",
    "dist_aware_cbf": "tab:green",
    "sampled_cbf": "tab:blue",
}
# The stated disturbance bound of the robust CBF [N] (module docstring, docs/results.md).
ROBUST_BOUND_N = 80.0
# Surge design mass m + m_a,x (Tab. III), the m of L_g B2f = 1/m.
SURGE_MASS_KG = 257.36
# Operability: a run keeps the band if it stays inside for (almost) all samples after entry and
# never leaves it by more than the tolerance (docs/results.md).
IN_BAND_MIN = 0.999
VIOLATION_TOL_M = 0.005
METRIC_KEYS = (
    "time_in_band_after_entry",
    "max_violation_m",
    "rms_error_m",
    "chatter_N_per_s",
    "effort_N2s",
    "filter_active_fraction",
    "gamma_min",
    "gamma_max",
)


def robust_gamma(bound_n: float = ROBUST_BOUND_N, mass_kg: float = SURGE_MASS_KG) -> float:
    """gamma = D / m [m/s^2]: the worst-case acceleration a disturbance |tau_dis| <= D adds."""
    return float(bound_n) / float(mass_kg)


def controller_variant(raw: Mapping[str, Any], controller: str) -> dict[str, Any]:
    """The scenario mapping with ``controller`` selected; everything else untouched."""
    if controller not in CONTROLLERS:
        raise ValueError(f"controller = {controller!r}: must be one of {CONTROLLERS}")
    d = copy.deepcopy(dict(raw))
    control = dict(d.get("control") or {})
    cbf = dict(control.get("cbf") or {})
    mode = {"nominal": "nominal", "sliding_mode": "sliding_mode"}.get(controller, "cbf")
    control["mode"] = mode
    if mode == "cbf":
        cbf["formulation"] = "sampled" if controller == "sampled_cbf" else "paper"
    if controller in ("hocbf", "robust_cbf"):
        cbf.update(k1=0.0, k2=0.0, k3=0.0)
        cbf["gamma0"] = 0.0 if controller == "hocbf" else robust_gamma()
    if controller == "dist_aware_cbf":
        cbf["use_disturbance_estimate"] = True
    control["cbf"] = cbf
    d["control"] = control
    d["name"] = f"{d.get('name', 'scenario')}_{controller}"
    return d


def apply_overrides(base: dict[str, Any], items: list[str]) -> dict[str, Any]:
    """``--set key=value`` items of the study scripts (dotted key, YAML value) applied to a
    scenario mapping in place; returns it. A malformed item raises ValueError."""
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {item!r}: must be key=value")
        _set_path(base, key.strip(), yaml.safe_load(value))
    return base


def _set_path(d: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = d
    for k in keys[:-1]:
        child = node.get(k)
        node[k] = child = dict(child) if isinstance(child, Mapping) else {}
        node = child
    node[keys[-1]] = value


def apply_cell(raw: Mapping[str, Any], cell: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario mapping with the grid cell's values set (named axes, else dotted paths)."""
    d = copy.deepcopy(dict(raw))
    for axis, value in cell.items():
        if axis == "hs_m":
            _set_path(d, "waves.hs_m", float(value))
        elif axis == "tp_s":
            _set_path(d, "waves.tp_s", float(value))
        elif axis == "current_speed_m_s":
            _set_path(d, "current.speed_m_s", float(value))
        elif axis == "current_from_deg":
            _set_path(d, "current.from_direction_rad", math.radians(float(value)))
        elif axis == "observer_rate_per_s":
            _set_path(d, "control.observer.a_per_s", float(value))
            _set_path(d, "control.observer.b_per_s", float(value))
        elif axis == "lag_s":
            lag = float(value)
            if lag > 0.0:
                _set_path(d, "actuation.model", "thrusters")
                _set_path(d, "actuation.time_constant_s", lag)
            else:
                _set_path(d, "actuation.model", "ideal")
            # The sampled-data filter is told the plant's lag, and the observer is fed the
            # thrust modelled with it (docs/model_cbf_sampled.md, observer input), as in
            # scenarios/paper_actuated.yaml.
            _set_path(d, "control.sampled_cbf.actuator_time_constant_s", lag)
            _set_path(d, "control.observer.actuator_time_constant_s", lag)
        elif axis == "latency_samples":
            delay = int(value) / _sample_rate_hz(d)
            _set_path(d, "actuation.measurement_delay_s", delay)
            _set_path(d, "control.sampled_cbf.measurement_delay_s", delay)
            _set_path(d, "control.observer.actuation_delay_s", delay)
        elif axis in ("model_lag_error", "model_latency_error_samples"):
            continue  # applied below, to whatever lag and latency the cell set
        else:
            _set_path(d, axis, value)
    # eq. (7) needs the thrust that acted (docs/model_cbf_sampled.md, observer input): with a lag
    # or a latency it is the modelled thrust, else the applied command.
    if "lag_s" in cell or "latency_samples" in cell:
        lagged = float(_get_path(d, "actuation.time_constant_s", 0.0)) > 0.0 and (
            _get_path(d, "actuation.model", "ideal") == "thrusters"
        )
        late = float(_get_path(d, "actuation.measurement_delay_s", 0.0)) > 0.0
        _set_path(d, "control.observer.input", "modelled_thrust" if lagged or late else "applied")
    # The controller's model of the actuation off by a relative lag error and whole samples of
    # latency: the filter's assumed values and the observer's thrust model, not the plant.
    if "model_lag_error" in cell:
        for key in ("sampled_cbf.actuator_time_constant_s", "observer.actuator_time_constant_s"):
            lag = float(_get_path(d, f"control.{key}", 0.0))
            _set_path(d, f"control.{key}", lag * (1.0 + float(cell["model_lag_error"])))
    if "model_latency_error_samples" in cell:
        step = int(cell["model_latency_error_samples"]) / _sample_rate_hz(d)
        for key in ("sampled_cbf.measurement_delay_s", "observer.actuation_delay_s"):
            delay = float(_get_path(d, f"control.{key}", 0.0))
            _set_path(d, f"control.{key}", max(delay + step, 0.0))
    return d


def _get_path(d: Mapping[str, Any], dotted: str, default: Any) -> Any:
    node: Any = d
    for k in dotted.split("."):
        if not isinstance(node, Mapping) or k not in node:
            return default
        node = node[k]
    return node


def _sample_rate_hz(d: Mapping[str, Any]) -> float:
    return float(_get_path(d, "timing.sample_rate_hz", 15.0))


def run_config(
    base: Mapping[str, Any],
    controller: str,
    cell: Mapping[str, Any],
    seed: int,
    duration_s: float | None = None,
) -> dict[str, Any]:
    """The complete scenario mapping of one run: base + cell + controller + seed (+ duration)."""
    d = controller_variant(apply_cell(base, cell), controller)
    d["seed"] = int(seed)
    if duration_s is not None:
        d["duration_s"] = float(duration_s)
    return d


def config_key(config: Mapping[str, Any]) -> str:
    """Stable hash of a run's complete configuration (canonical JSON, sha256, 16 hex digits)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _state_or_command_nan(metrics: Mapping[str, Any]) -> bool:
    """NaN in the vehicle's state or the applied command (never gamma or the estimate, which
    are NaN by design without a filter and before the first delayed sample)."""
    n = metrics.get("nan_samples_state_command")
    if n is None:  # a result file written before the key existed
        counts = metrics.get("nan_counts") or {}
        n = int(counts.get("x1", 0)) + int(counts.get("u_applied", 0))
    return int(n) > 0


def _criterion_values(metrics: Mapping[str, Any] | None, *keys: str) -> list[Any] | None:
    """The values of ``keys`` in a run's metrics, or None for a run that passes no criterion:
    no metrics, one of the keys missing, or NaN in the vehicle's state or the applied command."""
    if not metrics:
        return None
    values = [metrics.get(k) for k in keys]
    if any(v is None for v in values) or _state_or_command_nan(metrics):
        return None
    return values


def keeps_band(metrics: Mapping[str, Any] | None) -> bool:
    """The operability criterion of one run (the task): entered the band,
    time_in_band_after_entry >= IN_BAND_MIN and max_violation_m <= VIOLATION_TOL_M, and no NaN in
    the vehicle's state or the applied command."""
    values = _criterion_values(metrics, "time_in_band_after_entry", "max_violation_m")
    if values is None:
        return False
    tib, viol = values
    return float(tib) >= IN_BAND_MIN and float(viol) <= VIOLATION_TOL_M


def is_safe(metrics: Mapping[str, Any] | None) -> bool:
    """The safety criterion of one run: no contact (clearance > 0 on every sample) and the body
    origin never more than VIOLATION_TOL_M past delta_1 toward the structure."""
    values = _criterion_values(metrics, "violation_toward_m", "contact_samples")
    if values is None:
        return False
    toward, contacts = values
    return int(contacts) == 0 and float(toward) <= VIOLATION_TOL_M


__all__ = [
    "COLORS",
    "CONTROLLERS",
    "IN_BAND_MIN",
    "LABELS",
    "METRIC_KEYS",
    "ROBUST_BOUND_N",
    "SURGE_MASS_KG",
    "VIOLATION_TOL_M",
    "apply_cell",
    "config_key",
    "controller_variant",
    "is_safe",
    "keeps_band",
    "robust_gamma",
    "run_config",
]
