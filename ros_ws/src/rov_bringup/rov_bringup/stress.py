"""The stress suite: cases chosen to break a near-structure safety filter, several seeds each,
every controller, in-process on Dask; the oracle of each case beside the results (docs/stress.md).

A case is a base scenario, a grid cell of ``rov_bringup.study.apply_cell`` (sea state, lag,
latency, the controller's model error) or a dotted override, and a duration (the full mission,
or a quick one). A run's result (``execute_stress_run``) holds its metrics (docs/metrics.md:
clearance, violations toward and away from the structure), a decimated trace of x1 and the
clearance (the extremes of each block are kept, so no peak is lost), the filter's alarm time,
and, for the sampled-data filter's runs, the oracle of the disturbance that run recorded
(rov_bringup.oracle).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rov_bringup.study import CONTROLLERS, is_safe, keeps_band
from rov_bringup.sweep import failed_run

__all__ = [
    "CASES",
    "StressCase",
    "case_configs",
    "execute_stress_run",
    "summarise",
]

# The shallow end of the climb: 7.4 m -> 5 m in 40 s, then the work at 5 m (issue's seas).
SHALLOW = {
    "initial.eta": [-0.2, 0.0, 7.4, 0.0, 0.0, 0.0],
    "reference.start_depth_m": 7.4,
}
TRACE_BLOCK = 5  # samples per trace point (3 Hz at 15 Hz)
ORACLE_CONTROLLER = "sampled_cbf"


def _lost_thruster_layout() -> list[dict[str, Any]]:
    """The default layout without the front starboard thruster: the vehicle's allocation knows
    it is gone and uses the other seven (surge capacity 500 -> about 375 N), the controller does
    not (its thrust limit stays 500 N)."""
    from rov_sim.thrusters import DEFAULT_LAYOUT

    return [
        {"position_m": list(th.position_m), "direction": list(th.direction),
         "max_force_n": th.max_force_n}
        for th in DEFAULT_LAYOUT[1:]
    ]  # fmt: skip


@dataclass(frozen=True)
class StressCase:
    name: str
    description: str
    base: str  # a file of scenarios/
    cell: Mapping[str, Any] = field(default_factory=dict)
    duration_s: float = 300.0
    quick_duration_s: float = 90.0


CASES: tuple[StressCase, ...] = (
    StressCase("mission", "the paper's climb, then 20.8 min of work at 5 m; 0.15 s lag, 1 sample "
               "latency", "paper_actuated.yaml", {}, 1500.0, 150.0),
    StressCase("mission_ideal", "the same mission with the paper's ideal actuation",
               "paper.yaml", {}, 1500.0, 150.0),
    StressCase("shallow_hs2.5", "Hs 2.5 m, Tp 7.5 s at the shallow end (7.4 -> 5 m)",
               "paper_actuated.yaml", {"hs_m": 2.5, "tp_s": 7.5, **SHALLOW}),
    StressCase("shallow_hs3.5", "Hs 3.5 m, Tp 8.5 s at the shallow end: heave authority lost",
               "paper_actuated.yaml", {"hs_m": 3.5, "tp_s": 8.5, **SHALLOW}),
    StressCase("lag0.3_latency2", "0.3 s thruster lag, 2 samples of latency (told the truth)",
               "paper_actuated.yaml", {"lag_s": 0.3, "latency_samples": 2}),
    StressCase("model_slow", "the controller assumes 50 % more lag and one more sample of latency",
               "paper_actuated.yaml", {"model_lag_error": 0.5, "model_latency_error_samples": 1}),
    StressCase("model_fast", "the controller assumes 50 % less lag and one sample less latency",
               "paper_actuated.yaml",
               {"model_lag_error": -0.5, "model_latency_error_samples": -1}),
    StressCase("lost_thruster", "front starboard thruster lost: 375 N of surge, the controller "
               "not told",
               "paper_actuated.yaml", {"actuation.layout": "lost_thruster"}),
)  # fmt: skip


def _resolve(cell: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(cell)
    if out.get("actuation.layout") == "lost_thruster":
        out["actuation.layout"] = _lost_thruster_layout()
    return out


def case_configs(
    case: StressCase,
    base_raw: Mapping[str, Any],
    controllers: Sequence[str],
    seeds: Sequence[int],
    quick: bool,
) -> list[tuple[str, int, dict[str, Any]]]:
    """(controller, seed, complete scenario mapping) of every run of a case."""
    from rov_bringup.study import run_config

    duration = case.quick_duration_s if quick else case.duration_s
    out = []
    for controller in controllers:
        if controller not in CONTROLLERS:
            raise ValueError(f"controller = {controller!r}: must be one of {CONTROLLERS}")
        for seed in seeds:
            cfg = run_config(base_raw, controller, _resolve(case.cell), seed, duration)
            cfg["stress_case"] = case.name  # carried in the result, ignored by the scenario
            out.append((controller, int(seed), cfg))
    return out


def _trace(t: np.ndarray, x1: np.ndarray, clear: np.ndarray) -> dict[str, list[float]]:
    n = t.size // TRACE_BLOCK * TRACE_BLOCK
    if n == 0:
        return {"t_s": [], "x1_max_m": [], "x1_min_m": [], "clearance_min_m": []}
    blk = (n // TRACE_BLOCK, TRACE_BLOCK)
    return {
        "t_s": t[:n].reshape(blk)[:, 0].tolist(),
        "x1_max_m": np.nanmax(x1[:n].reshape(blk), axis=1).tolist(),
        "x1_min_m": np.nanmin(x1[:n].reshape(blk), axis=1).tolist(),
        "clearance_min_m": np.nanmin(clear[:n].reshape(blk), axis=1).tolist(),
    }


def execute_stress_run(config: Mapping[str, Any]) -> dict[str, Any]:
    """One run of the suite (a Dask task): metrics, trace, alarm time, and for the sampled-data
    filter the oracle of the recorded disturbance. Never raises."""
    t0 = time.perf_counter()
    try:
        from rov_msgs_py.structure import clearance_m
        from rov_sim.thrusters import ThrustAllocator

        from rov_bringup.closed_loop import run_closed_loop
        from rov_bringup.oracle import oracle_for_run
        from rov_bringup.scenario import scenario_from_dict
        from rov_bringup.sweep import _jsonable

        cfg = {k: v for k, v in config.items() if k != "stress_case"}
        sc = scenario_from_dict(cfg)
        result = run_closed_loop(sc)
        s = result.series
        t = np.asarray(s["t_s"])
        clear = np.asarray(clearance_m(s["eta_true"], sc.structure, sc.vehicle.dimensions_m))
        alarm = np.asarray(s.get("operability_alarm", np.zeros_like(t)), dtype=float)
        out: dict[str, Any] = {
            "status": "ok",
            "case": config.get("stress_case"),
            "metrics": _jsonable(result.summary),
            "trace": _trace(t, np.asarray(s["eta_true"])[:, 0], clear),
            "alarm_s": float(np.nansum(alarm) * sc.timing.sample_period_s),
        }
        is_sampled = sc.control.filter_enabled and sc.control.cbf.formulation == "sampled"
        if is_sampled:
            act = sc.actuation
            lag = act.time_constant_s if act.model == "thrusters" else 0.0
            alloc = ThrustAllocator(act.layout, act.saturation)
            surge_lim = min(sc.control.thrust_limits[0], alloc.single_dof_limit(0))
            heave_lim = min(sc.control.thrust_limits[2], alloc.single_dof_limit(2))
            if act.model == "ideal":
                surge_lim, heave_lim = sc.control.thrust_limits[0], sc.control.thrust_limits[2]
            v = sc.vehicle
            oracle = oracle_for_run(
                s, delta_2_m=sc.control.cbf.delta_2_m, delta_1_m=sc.control.cbf.delta_1_m,
                surge_mass_kg=v.mass_kg + v.added_mass_kg[0],
                surge_drag_n_s_m=v.damping_linear[0], surge_limit_n=surge_lim,
                heave_mass_kg=v.mass_kg + v.added_mass_kg[2],
                heave_drag_n_s_m=v.damping_linear[2], heave_limit_n=heave_lim, lag_s=lag,
                command_delay_samples=round(act.command_delay_s / sc.timing.sample_period_s),
                face_north_m=sc.structure.face_north_m, hull_m=sc.vehicle.dimensions_m,
            )  # fmt: skip
            out["oracle"] = {
                k: {"excursion_m": r.excursion_m, "feasible": r.feasible, "status": r.status}
                for k, r in oracle.items()
            }
        out["wall_s"] = time.perf_counter() - t0
        return _jsonable(out)
    except Exception as exc:  # recorded, the suite goes on
        return failed_run(exc, t0)


def summarise(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per case and controller: runs, contacts, worst toward/away, kept, min clearance; the
    oracle per case (sampled-data filter's runs); the headline of the last line."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for rec in records:
        key = (str(rec.get("case")), str(rec.get("controller")))
        row = rows.setdefault(
            key,
            {"case": key[0], "controller": key[1], "runs": 0, "failed": 0, "contacts": 0,
             "safe": 0, "kept": 0, "worst_toward_m": 0.0, "worst_away_m": 0.0,
             "min_clearance_m": math.inf, "oracle_feasible": 0, "kept_where_feasible": 0,
             "heave_feasible": 0, "alarm_s": 0.0, "worst_seed": None},
        )  # fmt: skip
        row["runs"] += 1
        if rec.get("status") != "ok":
            row["failed"] += 1
            continue
        m = rec.get("metrics") or {}
        contact = (m.get("contact_samples") or 0) > 0
        row["contacts"] += contact
        row["safe"] += is_safe(m)
        kept = keeps_band(m)
        row["kept"] += kept
        tow = m.get("violation_toward_m") or 0.0
        if tow >= row["worst_toward_m"]:
            row["worst_seed"] = rec.get("seed")
        row["worst_toward_m"] = max(row["worst_toward_m"], tow)
        row["worst_away_m"] = max(row["worst_away_m"], m.get("violation_away_m") or 0.0)
        clr = m.get("min_clearance_m")
        row["min_clearance_m"] = min(row["min_clearance_m"], math.inf if clr is None else clr)
        row["alarm_s"] = max(row["alarm_s"], rec.get("alarm_s") or 0.0)
        oracle = rec.get("oracle")
        if oracle:
            feasible = bool(oracle["surge"]["feasible"])
            row["oracle_feasible"] += feasible
            row["kept_where_feasible"] += feasible and kept
            row["heave_feasible"] += bool(oracle["heave"]["feasible"])
    table = list(rows.values())
    mine = [r for r in table if r["controller"] == ORACLE_CONTROLLER]
    head = {
        "runs": sum(r["runs"] for r in mine),
        "contacts": sum(r["contacts"] for r in mine),
        "worst_toward_mm": 1000.0 * max((r["worst_toward_m"] for r in mine), default=0.0),
        "band_kept": sum(r["kept"] for r in mine),
        "oracle_feasible": sum(r["oracle_feasible"] for r in mine),
        "kept_where_feasible": sum(r["kept_where_feasible"] for r in mine),
        "failed": sum(r["failed"] for r in mine),
    }
    every = {
        "runs": sum(r["runs"] for r in table),
        "contacts": sum(r["contacts"] for r in table),
        "worst_toward_mm": 1000.0 * max((r["worst_toward_m"] for r in table), default=0.0),
    }
    return {"rows": table, "headline": head, "all_controllers": every}
