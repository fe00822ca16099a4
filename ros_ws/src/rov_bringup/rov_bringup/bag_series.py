"""A recorded bag -> the Series mapping of docs/CONTRACTS.md, summary.json and figures from it.

The graph runs' results are computed FROM THE BAG, never from a node's memory, so a recorded
real-vehicle or replayed run is evaluated exactly like a simulated one. One row per control
sample (docs/decisions.md, time): the control topics (``/rov/cbf/state`` included) are joined on
identical integer-nanosecond header stamps, the sample's identity, and a value that has no
message with that stamp is NaN (a hole in the data is visible, never interpolated). Messages
whose stamp is not a sample instant (the filter's stale safe command is stamped with its own
clock) are kept apart in ``extra_*`` entries.

Time and ground truth. The metrics are judged on ground-truth time, which no sensor can shift:

* lockstep (the odometry stamps are the simulator's sample instants): the rows are the odometry
  stamps, the ground truth is the message with the same stamp, ``t_s`` is that stamp;
* realtime (the simulator's recorded ``/sim/status`` says so; without a status, odometry stamps
  that are not the simulator's): the rows are the odometry
  messages in the order they were published (their DDS source timestamp: the publishing
  process's clock when it wrote the message, which a wrong header stamp does not change), each
  with the ground truth the simulator had published by then, and ``t_s`` is the instant of the
  message's publication since the simulator's sample 0, on the simulator's clock (it stamps
  step k with its start time plus k steps on the system clock): simulated time. A sensor clock
  that jumps back 5 s therefore shifts only ``t_ns`` (the recorded stamps), not the truth a row
  is judged by or its time (issue 18: a violation of 0.107 m in the ground truth was reported as
  0.046 m when the rows were keyed on the shifted stamps). A stamp seen again (a duplicate) is
  a row with ground truth only: the chain acts once per stamp.

Ground truth (``/sim/ground_truth``, ``/sim/disturbance/*``) is absent in a real-vehicle bag;
the rows are then the odometry stamps, those entries are NaN, and the metrics that need them
come out None.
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


def _on_truth_stamps(stamps_ns: np.ndarray, truth_ns: np.ndarray) -> bool:
    """True when the odometry stamps are the simulator's sample instants (lockstep): most of
    them are ground-truth stamps."""
    if stamps_ns.size == 0 or truth_ns.size == 0:
        return False
    return float(np.isin(stamps_ns, truth_ns).mean()) >= 0.5


def series_from_bag(
    bag: str | Path,
    invalid: dict[str, int] | None = None,
    status: dict[str, Any] | None = None,
) -> dict[str, np.ndarray]:
    """The Series (docs/CONTRACTS.md) of a bag: one row per control sample, on ground-truth
    time (module docstring). Recorded messages that are invalid for their topic are skipped and
    counted in ``invalid``; ``status``: the bag's :func:`sim_status` if the caller has read it
    already (else it is read here when the bag has ground truth)."""
    per_topic = topic_series.load_series(bag, invalid=invalid)
    odom = per_topic.get(topics.ROV_ODOMETRY)
    if odom is None or odom["t_ns"].size == 0:
        raise ValueError(f"{bag}: no {topics.ROV_ODOMETRY} messages; cannot build the sample grid")
    empty6 = (np.zeros(0, dtype=np.int64), np.zeros((0, 6)))

    def get(topic: str, key: str) -> tuple[np.ndarray, np.ndarray]:
        s = per_topic.get(topic)
        if s is None or key not in s:
            return empty6
        return s["t_ns"], np.asarray(s[key], dtype=float)

    truth = per_topic.get(topics.SIM_GROUND_TRUTH)
    series: dict[str, np.ndarray]
    # A realtime run's odometry is stamped with truth stamps too (the sensors sample the truth
    # stream's grid, docs/running.md, realtime timing), but only its publication order is immune
    # to a sensor clock fault: the simulator's recorded time mode decides, the stamps only
    # without a status.
    if status is None and truth is not None and truth["t_ns"].size:
        status = sim_status(bag)
    realtime = (status or {}).get("time_mode") == "realtime"
    if (
        truth is None
        or truth["t_ns"].size == 0
        or (not realtime and _on_truth_stamps(odom["t_ns"], truth["t_ns"]))
    ):
        grid = np.unique(odom["t_ns"])  # sorted; a duplicated stamp is one sample
        # t_s counts from the first sample (0 in lockstep, where stamps are sim time).
        series = {"t_s": (grid - grid[0]) * 1e-9, "t_ns": grid.astype(np.int64)}
        sample_ns = grid
        series["eta_true"] = _join_truth(grid, *get(topics.SIM_GROUND_TRUTH, "eta"))
        series["nu_true"] = _join_truth(grid, *get(topics.SIM_GROUND_TRUTH, "nu"))
        for key in DISTURBANCE_KEYS:
            series[f"dist_{key}"] = _join_truth(grid, *get(topics.SIM_DISTURBANCE[key], "tau"))
    else:
        series, sample_ns, truth_ns = _rows_on_truth_time(odom, truth)
        for key in DISTURBANCE_KEYS:
            # The simulator stamps every output of a step alike: the truth row's stamp.
            series[f"dist_{key}"] = _join(truth_ns, *get(topics.SIM_DISTURBANCE[key], "tau"))
    grid = np.unique(odom["t_ns"])  # every sample stamp (extra_* are the others)
    series["eta_meas"] = _join(sample_ns, *get(topics.ROV_ODOMETRY, "eta"))
    series["nu_meas"] = _join(sample_ns, *get(topics.ROV_ODOMETRY, "nu"))
    series["eta_ref"] = _join(sample_ns, *get(topics.ROV_REFERENCE, "eta_ref"))
    series["tau_nominal"] = _join(sample_ns, *get(topics.ROV_WRENCH_NOMINAL, "tau"))
    series["tau_applied"] = _join(sample_ns, *get(topics.ROV_WRENCH, "tau"))
    series["tau_hat_surge_n"] = _join(sample_ns, *get(topics.ROV_DISTURBANCE_ESTIMATE, "tau"))[:, 0]

    n = sample_ns.size
    state = per_topic.get(topics.ROV_CBF_STATE)
    labels = cbf_state.CBF_STATE_LABELS
    if state is not None and "t_ns" in state:
        st_ns = np.asarray(state["t_ns"], dtype=np.int64)  # header stamps: exact, no snapping
        on_grid = np.isin(st_ns, grid)
        for key in labels:
            series[key] = _join(sample_ns, st_ns, np.asarray(state[key], dtype=float))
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


# A row that stands for no sample (a repeated stamp) is joined on a stamp no message has.
_NO_SAMPLE_NS = np.iinfo(np.int64).min


def _rows_on_truth_time(
    odom: dict[str, np.ndarray], truth: dict[str, np.ndarray]
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """(series with t_s, t_ns, eta_true, nu_true; the sample stamp of each row, or
    _NO_SAMPLE_NS for a repeated one; the ground-truth stamp of each row) for the realtime case
    of the module docstring: the odometry messages in publication order, each with the latest
    ground truth published at or before it."""
    order = np.argsort(odom["publish_time_ns"], kind="stable")
    stamps = np.asarray(odom["t_ns"], dtype=np.int64)[order]
    published = np.asarray(odom["publish_time_ns"], dtype=np.int64)[order]
    t_order = np.argsort(truth["publish_time_ns"], kind="stable")
    t_pub = np.asarray(truth["publish_time_ns"], dtype=np.int64)[t_order]
    idx = np.searchsorted(t_pub, published, side="right") - 1
    keep = idx >= 0  # an odometry message before any ground truth samples nothing: no row
    stamps, idx, published = stamps[keep], idx[keep], published[keep]
    truth_ns = np.asarray(truth["t_ns"], dtype=np.int64)[t_order][idx]
    t0_ns = int(np.min(truth["t_ns"]))
    # The row's time: the instant of the sample's publication on the simulator's clock. The
    # realtime simulator stamps step k with its start time plus k steps on the system clock
    # (the clock the source timestamps are on too), so this is simulated time; strictly
    # increasing with the publications (two samples published after one truth message, the
    # plant late or finished, are two instants, not one). A row whose publication does not
    # come after the previous row's (identical source timestamps) is no new instant: left out.
    t_ns_sim = published - t0_ns
    later = np.ones(t_ns_sim.size, dtype=bool)
    later[1:] = np.diff(published) > 0
    stamps, idx, truth_ns, t_ns_sim = stamps[later], idx[later], truth_ns[later], t_ns_sim[later]
    first = np.zeros(stamps.size, dtype=bool)
    first[np.unique(stamps, return_index=True)[1]] = True
    sample_ns = np.where(first, stamps, _NO_SAMPLE_NS)
    series = {
        "t_s": t_ns_sim * 1e-9,
        "t_ns": stamps,
        "eta_true": np.asarray(truth["eta"], dtype=float)[t_order][idx].reshape(-1, 6),
        "nu_true": np.asarray(truth["nu"], dtype=float)[t_order][idx].reshape(-1, 6),
    }
    return series, sample_ns, truth_ns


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
    status = sim_status(bag) or {}  # read once: the series' time base and the summary use it
    series = series_from_bag(bag, invalid, status)
    if invalid:
        print(
            "invalid recorded messages skipped: "
            + ", ".join(f"{t} {n}" for t, n in sorted(invalid.items())),
            file=sys.stderr,
        )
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
