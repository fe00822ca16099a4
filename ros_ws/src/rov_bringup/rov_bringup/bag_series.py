"""A recorded bag -> the Series mapping of docs/CONTRACTS.md, summary.json and figures from it.

The graph runs' results are computed FROM THE BAG, never from a node's memory, so a recorded
real-vehicle or replayed run is evaluated exactly like a simulated one. The sample grid is the
stamps of ``/rov/odometry`` (one row per control sample t_k, docs/decisions.md, time); every other
topic is joined on identical integer-nanosecond header stamps (``/rov/cbf/state`` included), and a
value that has no message with that stamp is NaN (a hole in the data is visible, never
interpolated). Messages whose stamp is not a sample instant (the filter's stale safe command is
stamped with its own clock) are kept apart in ``extra_*`` entries.

Ground truth (``/sim/ground_truth``, ``/sim/disturbance/*``) is absent in a real-vehicle bag;
those entries are then NaN, and the metrics that need them come out None.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rov_msgs_py import cbf_state, mcap_io, topic_series, topics

from rov_bringup.metrics import compute_metrics, write_summary

DISTURBANCE_KEYS = topics.DISTURBANCE_COMPONENTS


def _join(grid_ns: np.ndarray, t_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Rows of ``values`` whose stamp equals each grid stamp; NaN where none (last one wins)."""
    shape = (grid_ns.size, *values.shape[1:])
    out = np.full(shape, np.nan)
    if t_ns.size == 0:
        return out
    index = {int(t): i for i, t in enumerate(t_ns)}
    for row, t in enumerate(grid_ns):
        i = index.get(int(t))
        if i is not None:
            out[row] = values[i]
    return out


def _join_truth(grid_ns: np.ndarray, t_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Simulator output at each sample: the message with the sample's stamp (lockstep), else the
    latest one at or before it (realtime: the simulator publishes every physics step on its own
    clock and the sensors sample the latest truth they hold, so this is the state they saw to
    within one physics step). NaN before the first message."""
    out = _join(grid_ns, t_ns, values)
    missing = np.isnan(out.reshape(grid_ns.size, -1)).any(axis=1)
    if t_ns.size == 0 or not missing.any():
        return out
    order = np.argsort(t_ns, kind="stable")
    ts, vs = np.asarray(t_ns)[order], values[order]
    idx = np.searchsorted(ts, grid_ns[missing], side="right") - 1
    fill = np.full((idx.size, *values.shape[1:]), np.nan)
    ok = idx >= 0
    fill[ok] = vs[idx[ok]]
    out[missing] = fill
    return out


def sim_status(bag: str | Path) -> dict[str, Any] | None:
    """The simulator's JSON end-of-run status, if it was recorded: the last one marked
    ``final`` (or without the key: bags from before the running status), else the last running
    one (a run stopped before the simulator's end)."""
    final = last = None
    name = topics.namespaced(topics.SIM_STATUS, topic_series.bag_namespace(bag))
    for m in mcap_io.read_bag(bag, [name]):
        try:
            status = json.loads(m.msg.data)
        except (ValueError, AttributeError):
            continue
        if not isinstance(status, dict):
            continue
        last = status
        if status.get("final", True):
            final = status
    return final if final is not None else last


def series_from_bag(
    bag: str | Path, invalid: dict[str, int] | None = None
) -> dict[str, np.ndarray]:
    """The Series (docs/CONTRACTS.md) of a bag: one row per /rov/odometry stamp. Recorded
    messages that are invalid for their topic are skipped and counted in ``invalid``."""
    per_topic = topic_series.load_series(bag, invalid=invalid)
    odom = per_topic.get(topics.ROV_ODOMETRY)
    if odom is None or odom["t_ns"].size == 0:
        raise ValueError(f"{bag}: no {topics.ROV_ODOMETRY} messages; cannot build the sample grid")
    grid = np.unique(odom["t_ns"])  # sorted; a duplicated stamp is one sample
    n = grid.size
    empty6 = (np.zeros(0, dtype=np.int64), np.zeros((0, 6)))

    def get(topic: str, key: str) -> tuple[np.ndarray, np.ndarray]:
        s = per_topic.get(topic)
        if s is None or key not in s:
            return empty6
        return s["t_ns"], np.asarray(s[key], dtype=float)

    # t_s counts from the first sample (0 in lockstep, where stamps are sim time; the system
    # clock's epoch in realtime), so that scenario times (jet switch-on, metrics) line up in both
    # modes; t_ns keeps the stamps themselves.
    series: dict[str, np.ndarray] = {
        "t_s": (grid - grid[0]) * 1e-9,
        "t_ns": grid.astype(np.int64),
    }
    series["eta_true"] = _join_truth(grid, *get(topics.SIM_GROUND_TRUTH, "eta"))
    series["nu_true"] = _join_truth(grid, *get(topics.SIM_GROUND_TRUTH, "nu"))
    series["eta_meas"] = _join(grid, *get(topics.ROV_ODOMETRY, "eta"))
    series["nu_meas"] = _join(grid, *get(topics.ROV_ODOMETRY, "nu"))
    series["eta_ref"] = _join(grid, *get(topics.ROV_REFERENCE, "eta_ref"))
    series["tau_nominal"] = _join(grid, *get(topics.ROV_WRENCH_NOMINAL, "tau"))
    series["tau_applied"] = _join(grid, *get(topics.ROV_WRENCH, "tau"))
    series["tau_hat_surge_n"] = _join(grid, *get(topics.ROV_DISTURBANCE_ESTIMATE, "tau"))[:, 0]
    for key in DISTURBANCE_KEYS:
        series[f"dist_{key}"] = _join_truth(grid, *get(topics.SIM_DISTURBANCE[key], "tau"))

    state = per_topic.get(topics.ROV_CBF_STATE)
    labels = cbf_state.CBF_STATE_LABELS
    if state is not None and "t_ns" in state:
        st_ns = np.asarray(state["t_ns"], dtype=np.int64)  # header stamps: exact, no snapping
        on_grid = np.isin(st_ns, grid)
        for key in labels:
            series[key] = _join(grid, st_ns, np.asarray(state[key], dtype=float))
        # Off-grid states: the stale-odometry safe command stamped with the filter's clock.
        for key in ("stamp_s", "u_safe", "input_stale", "input_fault"):
            series[f"extra_state_{key}"] = np.asarray(state[key], dtype=float)[~on_grid]
    else:
        for key in labels:
            series[key] = np.full(n, np.nan)
    wrench = per_topic.get(topics.ROV_WRENCH)
    if wrench is not None:
        off = ~np.isin(wrench["t_ns"], grid)
        series["extra_wrench_t_s"] = wrench["t_ns"][off] * 1e-9
        series["extra_wrench_tau"] = np.asarray(wrench["tau"], dtype=float)[off].reshape(-1, 6)
    return series


def observer_step(scenario: Any, series: Mapping[str, np.ndarray]) -> tuple[Any, Any, Any]:
    """(step time, step size, window) for the settling metric, as the in-process runner does."""
    from rov_bringup.closed_loop import control_params, observer_step_for

    step_t, step_n, window = observer_step_for(scenario)
    if step_n is None and len(series["t_s"]) > 0:
        tau0 = float(series["dist_total"][0, 0])
        step_n = tau0 - control_params(scenario).observer.initial_estimate_n
    return step_t, step_n, window


def write_outputs(
    bag: str | Path,
    scenario_file: str | Path,
    out_dir: str | Path,
    *,
    runner: str = "graph_lockstep",
    extra: Mapping[str, Any] | None = None,
    figures: bool = True,
) -> dict[str, Any]:
    """summary.json (docs/metrics.md, plus the simulator's missed_deadlines / realtime_factor),
    timeseries.npz and the Fig. 2/3/4 PNGs into ``out_dir``, all computed from the bag."""
    from rov_bringup.closed_loop import control_params
    from rov_bringup.scenario import load_scenario

    out = Path(out_dir)
    scenario = load_scenario(scenario_file)
    params = control_params(scenario)
    invalid: dict[str, int] = {}
    series = series_from_bag(bag, invalid)
    if invalid:
        print(
            "invalid recorded messages skipped: "
            + ", ".join(f"{t} {n}" for t, n in sorted(invalid.items())),
            file=sys.stderr,
        )
    status = sim_status(bag) or {}
    step_t, step_n, window = observer_step(scenario, series)
    wall = status.get("wall_time_s")
    metrics = compute_metrics(
        {k: v for k, v in series.items() if not k.startswith("extra_")},
        params.cbf.delta_2_m,
        params.cbf.delta_1_m,
        observer_step_time_s=step_t,
        observer_step_n=step_n,
        settling_window_s=window,
        wall_time_s=float(wall) if wall else None,
        missed_deadlines=(
            int(status["missed_deadlines"]) if "missed_deadlines" in status else None
        ),
    )
    if "realtime_factor" in status:
        metrics["realtime_factor"] = status["realtime_factor"]
    from rov_bringup.deadlines import deadline_report

    metrics["deadlines"] = deadline_report(
        bag, scenario.timing.sample_period_s, status, series.get("nominal_late")
    )
    info = mcap_io.bag_info(bag)
    meta: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "runner": runner,
        "scenario_duration_s": scenario.duration_s,
        "sample_rate_hz": scenario.timing.sample_rate_hz,
        "control_mode": params.mode,
        "bag": str(Path(bag).name),
        "bag_message_counts": dict(sorted(info.counts.items())),
        "sim_status": status,
        "invalid_messages": dict(sorted(invalid.items())),
    }
    meta.update(extra or {})
    np.savez_compressed(out / "timeseries.npz", **series)
    summary = write_summary(out / "summary.json", metrics, meta)
    if figures:
        from rov_bringup.figures import write_all_figures

        try:
            write_all_figures(series, params.cbf.delta_2_m, params.cbf.delta_1_m, out)
        except ValueError as exc:  # a plotting limit must not lose the run's numbers
            print(f"figures not written: {exc}", file=sys.stderr)
    return summary
