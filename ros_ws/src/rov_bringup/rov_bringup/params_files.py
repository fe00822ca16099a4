"""Per-node parameter files of one run, written from the validated scenario."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from rov_msgs_py import topics, wiring
from rov_msgs_py.scenario_file import read_scenario_dict

from rov_bringup.scenario import Scenario, scenario_from_dict

TIME_MODES = ("lockstep", "realtime")


def _ros_value(value: Any) -> Any:
    """A YAML value rcl's params parser accepts: homogeneous lists (ints promoted to float), and
    NaN for None (rcl reads ``null`` as the string 'null'; NaN is the nodes' "unset" optional
    float, docs/nodes.md, parameters at run time)."""
    if value is None:
        return math.nan
    if isinstance(value, Mapping):  # rcl's parser refuses an empty mapping: leave it out
        return {
            str(k): _ros_value(v)
            for k, v in value.items()
            if not (isinstance(v, Mapping) and not v)
        }
    if isinstance(value, list | tuple):
        items = [_ros_value(v) for v in value]
        nums = [v for v in items if isinstance(v, int | float) and not isinstance(v, bool)]
        if nums and len(nums) == len(items) and any(isinstance(v, float) for v in nums):
            return [float(v) for v in items]
        return items
    return value


def params_document(params: Mapping[str, Any]) -> dict[str, Any]:
    """The params-file mapping: wildcard node name, nested keys as in the scenario file."""
    return {"/**": {"ros__parameters": _ros_value(dict(params))}}


def write_params_file(path: Path, params: Mapping[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(params_document(params), fh, sort_keys=False, default_flow_style=None)
    return path


def _pick(raw: Mapping[str, Any], keys: Iterable[str]) -> dict[str, Any]:
    return {k: raw[k] for k in keys if k in raw}


def recorded_topics() -> list[str]:
    """Every topic of the contract table: a bag must let the run be re-evaluated without the
    simulator."""
    return list(topics.ALL_TOPICS)


def node_parameters(
    scenario: Scenario,
    scenario_file: Path,
    mode: str,
    bag_dir: Path,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """Per-node parameters of one run, keyed by node name (``rov_msgs_py.wiring``).

    The simulator and sensors read the (already seed/duration-adjusted) scenario file; the control
    nodes get exactly the scenario sections they declare (``control``, ``reference``, ``timing``,
    ``environment``), so the graph and the in-process runner parse the same dictionaries with the
    same ``from_dict``. ``overrides`` merges node-specific extras (timeouts of a fault test).
    """
    if mode not in TIME_MODES:
        raise ValueError(f"mode = {mode!r}: must be one of {TIME_MODES}")
    raw = scenario.raw
    control = dict(raw.get("control") or {})
    rate = {"sample_rate_hz": scenario.timing.sample_rate_hz}
    per_node: dict[str, dict[str, Any]] = {
        "simulator": {
            "scenario_file": str(scenario_file),
            "time_mode": mode,
            # The safe band of /sim/status and /sim/clearance: the filter's, from control.cbf.
            "band_m": [scenario.control.cbf.delta_2_m, scenario.control.cbf.delta_1_m],
            # The last hop clips to the scenario's limits, as the in-process runner's controllers
            # do: a scenario above 500 N is not silently clipped in the graph alone.
            "wrench_limits": [float(v) for v in scenario.control.thrust_limits],
        },
        "sensors": {"scenario_file": str(scenario_file), "time_mode": mode},
        "reference_source": _pick(raw, ("reference",)),
        "disturbance_observer": {
            "control": _pick(control, ("observer", "surge_model", "input_gate")),
            "timing": rate,
            "environment": {"gravity_m_s2": scenario.environment.gravity_m_s2},
        },
        "nominal_controller": {
            "control": _pick(
                control,
                (
                    "mode",
                    "thrust_limits",
                    "surge_disturbance_bound_n",
                    "nominal",
                    "surge_model",
                    "sliding_mode",
                    "input_gate",
                ),
            ),
            "timing": rate,
        },
        "cbf_safety_filter": {
            "control": _pick(
                control,
                (
                    "mode",
                    "thrust_limits",
                    "surge_disturbance_bound_n",
                    "cbf",
                    "sampled_cbf",
                    "observer",
                    "surge_model",
                    "input_gate",
                    "fallback",
                ),
            ),
            "timing": rate,
        },
        "recorder": {
            "output_dir": str(bag_dir.parent),
            "bag_name": bag_dir.name,
            "topics": recorded_topics(),
            "qos_depth": 1000,
        },
    }
    if mode == "lockstep":
        # Everyone but the clock's source runs on sim time.
        for node in per_node:
            if node != "simulator":
                per_node[node]["use_sim_time"] = True
    # The simulator waits for the whole graph, recorder included, before sample 0.
    per_node["simulator"]["startup_topics"] = wiring.startup_entries(scenario.wiring)
    for node, extra in (overrides or {}).items():
        if node not in per_node:
            raise ValueError(f"overrides: unknown node {node!r}; nodes: {sorted(per_node)}")
        _deep_merge(per_node[node], extra)
    return per_node


def lock_envelope(per_node: dict[str, dict[str, Any]]) -> None:
    """The vehicle mode: ``lock_envelope`` true for every node (each declares it,
    rov_msgs_py.node_parameters.envelope_locked), so no safety-envelope parameter is settable
    at run time."""
    for params in per_node.values():
        params["lock_envelope"] = True


def _deep_merge(dst: dict[str, Any], src: Mapping[str, Any]) -> None:
    for k, v in src.items():
        if isinstance(v, Mapping) and isinstance(dst.get(k), dict):
            _deep_merge(dst[k], v)
        else:
            dst[k] = v


def prepare_scenario(
    scenario_path: Path,
    out_dir: Path,
    seed: int | None = None,
    duration_s: float | None = None,
) -> tuple[Scenario, Path]:
    """Validate the scenario (``base:`` resolved, seed/duration overrides applied) and write it,
    flattened, to ``out_dir/scenario.yaml``, so the nodes and the post-processing read one and
    the same file. Nothing starts if the scenario is invalid."""
    raw = read_scenario_dict(scenario_path)
    if seed is not None:
        raw["seed"] = int(seed)
    if duration_s is not None:
        raw["duration_s"] = float(duration_s)
    scenario = scenario_from_dict(raw)  # fail here, naming the key, rather than in a node
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "scenario.yaml"
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(json.loads(json.dumps(raw, default=str)), fh, sort_keys=False)
    return scenario, path
