"""Sweep execution on dask.distributed: one in-process closed-loop run per task, one result file
per run, resumable, failures recorded (issue 11; the grid and the controllers are
``rov_bringup.study``).

* A run is the complete scenario mapping (``study.run_config``); its key is the hash of that
  mapping (``study.config_key``) and its result is ``<out>/runs/<key>.json``.
* :func:`execute_run` is the task: it never raises; an exception becomes
  ``{"status": "error", "error": ...}``. A task lost with its worker is recorded the same way.
* :func:`run_sweep` submits every run without a finished (``status: ok``) result file to a Dask
  client (a ``LocalCluster`` bound to 127.0.0.1 by default, or ``scheduler`` = any
  ``tcp://host:port``) and writes each result as it arrives, on the client side, so the sweep
  needs no shared file system and an interrupted sweep resumes where it stopped. Failed runs are
  retried on the next invocation. The workers must import the same ``rov_*`` packages (a local
  cluster inherits this process's environment, PYTHONPATH included).
* :func:`aggregate` turns the result files into the operability table: per controller and cell
  the fraction of seeds that keep the band (``study.keeps_band``) and the worst violation;
  :func:`max_safe_hs` the largest Hs of the grid up to which every cell and seed keeps the band.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

from rov_bringup.study import config_key, keeps_band, run_config


@dataclass(frozen=True)
class RunSpec:
    controller: str
    cell: dict[str, Any]
    seed: int
    config: dict[str, Any] = field(repr=False)
    key: str = ""


def grid_cells(axes: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Cartesian product of the axes, in the axes' order (the last axis varies fastest)."""
    names = list(axes)
    return [dict(zip(names, values, strict=True)) for values in product(*axes.values())]


def plan_runs(
    base: Mapping[str, Any],
    axes: Mapping[str, Sequence[Any]],
    controllers: Iterable[str],
    seeds: Iterable[int],
    duration_s: float | None = None,
) -> list[RunSpec]:
    specs = []
    seeds = list(seeds)
    for controller in controllers:
        for cell in grid_cells(axes):
            for seed in seeds:
                cfg = run_config(base, controller, cell, seed, duration_s)
                specs.append(RunSpec(controller, cell, int(seed), cfg, config_key(cfg)))
    return specs


def _jsonable(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if hasattr(v, "item") and callable(v.item):  # numpy scalars
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


SERIES_KEYS = ("t_s", "eta_true", "eta_ref", "tau_applied", "tau_nominal", "gamma", "active",
               "tau_hat_surge_n", "dist_total")  # fmt: skip


def execute_run(config: Mapping[str, Any], keep_series: bool = False) -> dict[str, Any]:
    """Run one scenario mapping in-process; the metrics of docs/metrics.md, or the error.
    ``keep_series``: also return the Series channels of ``SERIES_KEYS`` (report figures)."""
    t0 = time.perf_counter()
    try:
        from rov_bringup.closed_loop import run_closed_loop
        from rov_bringup.scenario import scenario_from_dict

        result = run_closed_loop(scenario_from_dict(dict(config)))
        out = {
            "status": "ok",
            "metrics": _jsonable(result.summary),
            "wall_s": time.perf_counter() - t0,
        }
        if keep_series:
            out["series"] = {k: result.series[k] for k in SERIES_KEYS if k in result.series}
        return out
    except Exception as exc:  # recorded, the sweep goes on
        return failed_run(exc, t0)


def failed_run(exc: Exception, t0: float) -> dict[str, Any]:
    """The record of a run that raised ``exc`` after starting at ``perf_counter()`` t0 (a sweep
    or a stress suite records it and goes on). Called in the ``except`` block: the traceback is
    the one being handled."""
    return {
        "status": "error",
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": traceback.format_exc(),
        "wall_s": time.perf_counter() - t0,
    }


def result_path(out_dir: Path, key: str) -> Path:
    return Path(out_dir) / "runs" / f"{key}.json"


def read_result(out_dir: Path, key: str) -> dict[str, Any] | None:
    path = result_path(out_dir, key)
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def write_result(out_dir: Path, spec: RunSpec, outcome: Mapping[str, Any]) -> dict[str, Any]:
    record = {
        "key": spec.key,
        "controller": spec.controller,
        "cell": spec.cell,
        "seed": spec.seed,
        **outcome,
        "config": spec.config,
    }
    record = _jsonable(record)
    path = result_path(out_dir, spec.key)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True, allow_nan=False))
    tmp.replace(path)  # atomic: an interrupted write leaves no half file behind
    return record


def pending(specs: Sequence[RunSpec], out_dir: Path) -> list[RunSpec]:
    """The runs without a finished result (missing, unreadable or failed)."""
    todo = []
    for spec in specs:
        rec = read_result(out_dir, spec.key)
        if rec is None or rec.get("status") != "ok":
            todo.append(spec)
    return todo


@dataclass
class SweepStats:
    total: int
    ran: int
    skipped: int
    failed: int
    wall_s: float

    @property
    def runs_per_min(self) -> float:
        return 60.0 * self.ran / self.wall_s if self.wall_s > 0 else 0.0


def local_cluster(n_workers: int) -> Any:
    """A LocalCluster of single-threaded worker processes; scheduler, workers and dashboard
    listen on 127.0.0.1 only."""
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",  # loopback only, a free port (no clash between sweeps)
        scheduler_port=0,
        silence_logs=40,
    )


def run_sweep(
    specs: Sequence[RunSpec],
    out_dir: Path,
    *,
    scheduler: str | None = None,
    n_workers: int = 2,
    client: Any = None,
    show_progress: bool = True,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    task: Callable[[Mapping[str, Any]], dict[str, Any]] | None = None,
) -> SweepStats:
    """Execute the pending runs of ``specs`` through Dask; write one result file per run.
    ``task`` (default :func:`execute_run`) maps a run's configuration to its result; it must be
    importable by the workers (a module-level function)."""
    from dask.distributed import Client, as_completed, progress, wait

    out_dir = Path(out_dir)
    todo = pending(specs, out_dir)
    t0 = time.perf_counter()
    failed = 0
    if todo:
        own_cluster = own_client = None
        if client is None:
            if scheduler is None:
                own_cluster = local_cluster(n_workers)
                own_client = client = Client(own_cluster)
            else:
                own_client = client = Client(scheduler)
        try:
            futures = {}
            for spec in todo:
                fut = client.submit(
                    task or execute_run, spec.config, key=f"run-{spec.key}", pure=False
                )
                futures[fut] = spec
            counts = {"failed": 0}

            def collect() -> None:
                for fut in as_completed(list(futures)):
                    spec = futures[fut]
                    try:
                        outcome = fut.result()
                    except Exception as exc:  # the task itself was lost (worker died, ...)
                        outcome = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
                    if outcome.get("status") != "ok":
                        counts["failed"] += 1
                    rec = write_result(out_dir, spec, outcome)
                    if on_result is not None:
                        on_result(rec)

            writer = threading.Thread(target=collect, name="sweep-writer", daemon=True)
            writer.start()
            if show_progress and sys.stderr.isatty():
                progress(list(futures), notebook=False)
            else:
                wait(list(futures))
            writer.join()
            failed = counts["failed"]
        finally:
            if own_client is not None:
                own_client.close()
            if own_cluster is not None:
                own_cluster.close()
    wall = time.perf_counter() - t0
    return SweepStats(len(specs), len(todo), len(specs) - len(todo), failed, wall)


def run_serial(
    specs: Sequence[RunSpec],
    out_dir: Path,
    task: Callable[[Mapping[str, Any]], dict[str, Any]] | None = None,
) -> SweepStats:
    """The same runs one after another in this process (reference for the Dask path)."""
    todo = pending(specs, Path(out_dir))
    t0 = time.perf_counter()
    failed = 0
    for spec in todo:
        outcome = (task or execute_run)(spec.config)
        failed += outcome.get("status") != "ok"
        write_result(Path(out_dir), spec, outcome)
    wall = time.perf_counter() - t0
    return SweepStats(len(specs), len(todo), len(specs) - len(todo), failed, wall)


def cell_label(cell: Mapping[str, Any], skip: Iterable[str] = ()) -> str:
    skip = set(skip)
    return ", ".join(f"{k}={v:g}" if isinstance(v, float | int) else f"{k}={v}"
                     for k, v in cell.items() if k not in skip)  # fmt: skip


def aggregate(specs: Sequence[RunSpec], out_dir: Path) -> list[dict[str, Any]]:
    """One row per (controller, cell): seeds, finished, failed, keep-band fraction, worst
    violation (and its split toward / away from the structure), contacts, lowest time in band,
    the oracle's verdicts (the runs that carry one), in the order of ``specs``."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for spec in specs:
        k = (spec.controller, json.dumps(spec.cell, sort_keys=True))
        row = rows.setdefault(
            k,
            {
                "controller": spec.controller,
                "cell": dict(spec.cell),
                "seeds": 0,
                "done": 0,
                "failed": 0,
                "kept": 0,
                "worst_violation_m": None,
                "min_time_in_band": None,
                "contacts": 0,
                "worst_toward_m": 0.0,
                "worst_away_m": 0.0,
                "oracle_runs": 0,
                "oracle_feasible": 0,
                "kept_where_feasible": 0,
            },
        )
        row["seeds"] += 1
        rec = read_result(Path(out_dir), spec.key)
        if rec is None:
            continue
        if rec.get("status") != "ok":
            row["failed"] += 1
            continue
        row["done"] += 1
        m = rec.get("metrics") or {}
        kept = keeps_band(m)
        row["kept"] += kept
        row["contacts"] += (m.get("contact_samples") or 0) > 0
        row["worst_toward_m"] = max(row["worst_toward_m"], m.get("violation_toward_m") or 0.0)
        row["worst_away_m"] = max(row["worst_away_m"], m.get("violation_away_m") or 0.0)
        oracle = rec.get("oracle")
        if oracle:
            feasible = bool(oracle["surge"]["feasible"])
            row["oracle_runs"] += 1
            row["oracle_feasible"] += feasible
            row["kept_where_feasible"] += feasible and kept
        viol = m.get("max_violation_m")
        if viol is None:  # never entered: count as the initial distance to the band
            viol = math.inf
        w = row["worst_violation_m"]
        row["worst_violation_m"] = viol if w is None else max(w, viol)
        tib = m.get("time_in_band_after_entry")
        tib = 0.0 if tib is None else tib
        t = row["min_time_in_band"]
        row["min_time_in_band"] = tib if t is None else min(t, tib)
    for row in rows.values():
        row["p_keep"] = row["kept"] / row["seeds"] if row["seeds"] else 0.0
    return list(rows.values())


def max_safe_hs(rows: Sequence[Mapping[str, Any]], controller: str) -> float | None:
    """The largest grid Hs h such that every cell with Hs <= h (all other axes) kept the band in
    every seed (all runs finished); None if the smallest Hs already fails."""
    cells = [r for r in rows if r["controller"] == controller]
    levels = sorted({float(r["cell"]["hs_m"]) for r in cells})
    best = None
    for h in levels:
        at = [r for r in cells if float(r["cell"]["hs_m"]) == h]
        if all(r["kept"] == r["seeds"] for r in at):
            best = h
        else:
            break
    return best


def max_safe_hs_by_rest(rows: Sequence[Mapping[str, Any]], controller: str) -> dict[str, Any]:
    """:func:`max_safe_hs` for each combination of the other axes (label -> Hs or None)."""
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        if r["controller"] == controller:
            groups.setdefault(cell_label(r["cell"], skip=("hs_m",)), []).append(r)
    return {label: max_safe_hs(rs, controller) for label, rs in groups.items()}


__all__ = [
    "RunSpec",
    "SweepStats",
    "aggregate",
    "cell_label",
    "execute_run",
    "grid_cells",
    "local_cluster",
    "max_safe_hs",
    "max_safe_hs_by_rest",
    "pending",
    "plan_runs",
    "read_result",
    "result_path",
    "run_serial",
    "run_sweep",
    "write_result",
]
