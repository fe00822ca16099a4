#!/usr/bin/env python3
"""Plot a run and print its docs/metrics.md metrics.

    plot_run.py RUN_DIR [--out DIR] [--delta-2 M --delta-1 M] [--write-summary]
                        [--observer-step-time S [--observer-step-n N] [--settling-window S]]
                        [--loader module:function]

RUN_DIR holds ``timeseries.npz`` (docs/CONTRACTS.md "Series"), or is a bag directory / .mcap
file once a bag loader is available. Loaders are pluggable: each entry of ``LOADERS`` says
whether it can read a path and returns the Series mapping; ``--loader module:function`` puts a
loader of your own in front (it receives the path and returns the mapping). The safe band comes
from the command line, else from ``RUN_DIR/scenario.yaml`` (control.cbf.delta_*_m), else the
paper's [-0.15, -0.08] m. ``wall_time_s`` and ``missed_deadlines`` are taken from an existing
``RUN_DIR/summary.json`` when present.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import cli
from rov_bringup.figures import write_all_figures
from rov_bringup.metrics import compute_metrics, json_safe, write_summary

SeriesLoader = Callable[[Path], Mapping[str, np.ndarray]]
PAPER_DELTA_2_M, PAPER_DELTA_1_M = -0.15, -0.08


def _npz_path(path: Path) -> Path | None:
    if path.is_file() and path.suffix == ".npz":
        return path
    candidate = path / "timeseries.npz"
    return candidate if candidate.is_file() else None


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Series from ``timeseries.npz`` (a run directory or the file itself)."""
    npz = _npz_path(path)
    if npz is None:
        raise FileNotFoundError(f"no timeseries.npz in {path}")
    with np.load(npz, allow_pickle=False) as data:
        return {k: np.asarray(data[k]) for k in data.files}


def _is_bag(path: Path) -> bool:
    """A .mcap file, a bag directory, or a run directory holding ``bag/``."""
    if path.is_file():
        return path.suffix == ".mcap"
    if path.is_dir() and not any(path.glob("*.mcap")) and (path / "bag").is_dir():
        path = path / "bag"
    return path.is_dir() and any(path.glob("*.mcap"))


def _run_dir(path: Path) -> Path:
    """The run directory of RUN_DIR, RUN_DIR/bag, RUN_DIR/bag/bag_0.mcap or a .npz file."""
    run_dir = path if path.is_dir() else path.parent
    if run_dir.name == "bag" and (run_dir.parent / "scenario.yaml").is_file():
        run_dir = run_dir.parent
    return run_dir


def load_bag(path: Path) -> Mapping[str, np.ndarray]:
    """Series from an MCAP bag (a bag directory, a run directory holding ``bag/``, or the file)."""
    from rov_bringup.bag_series import series_from_bag

    if path.is_file():
        path = path.parent
    if path.is_dir() and not any(path.glob("*.mcap")) and (path / "bag").is_dir():
        path = path / "bag"
    return series_from_bag(path)


# Tried in order; the first whose predicate accepts the path loads it.
LOADERS: list[tuple[str, Callable[[Path], bool], SeriesLoader]] = [
    ("npz", lambda p: _npz_path(p) is not None, load_npz),
    ("mcap", _is_bag, load_bag),
]


def register_loader(name: str, can_load: Callable[[Path], bool], load: SeriesLoader) -> None:
    """Put a loader in front of the built-in ones."""
    LOADERS.insert(0, (name, can_load, load))


def _import_callable(spec: str) -> SeriesLoader:
    module, _, func = spec.partition(":")
    if not module or not func:
        raise ValueError(f"--loader {spec!r}: must be module:function")
    return getattr(importlib.import_module(module), func)


def load_series(path: Path, loader: str | None = None) -> Mapping[str, np.ndarray]:
    if loader is not None:
        return _import_callable(loader)(path)
    for _name, can_load, load in LOADERS:
        if can_load(path):
            return load(path)
    raise FileNotFoundError(f"{path}: no loader accepts it (expected timeseries.npz or *.mcap)")


def _band_from_scenario(run_dir: Path) -> tuple[float | None, float | None]:
    scenario = run_dir / "scenario.yaml"
    if not (run_dir.is_dir() and scenario.is_file()):
        return None, None
    import yaml

    cbf = ((yaml.safe_load(scenario.read_text()) or {}).get("control") or {}).get("cbf") or {}
    return cbf.get("delta_2_m"), cbf.get("delta_1_m")


def _health_from_summary(run_dir: Path) -> dict[str, Any]:
    summary = run_dir / "summary.json"
    if not (run_dir.is_dir() and summary.is_file()):
        return {}
    old = json.loads(summary.read_text())
    return {k: old[k] for k in ("wall_time_s", "missed_deadlines") if old.get(k) is not None}


def main(argv: Sequence[str] | None = None) -> int:
    ap = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("run", type=Path, help="run directory, timeseries.npz or bag")
    ap.add_argument("--out", type=Path, default=None, help="figure directory (default: RUN_DIR)")
    ap.add_argument("--delta-2", type=float, default=None, help="lower band edge [m]")
    ap.add_argument("--delta-1", type=float, default=None, help="upper band edge [m]")
    ap.add_argument("--observer-step-time", type=float, default=None, help="step time [s]")
    ap.add_argument("--observer-step-n", type=float, default=None, help="step size [N]")
    ap.add_argument("--settling-window", type=float, default=None, help="settling horizon [s]")
    ap.add_argument("--loader", default=None, help="module:function returning the Series")
    ap.add_argument("--write-summary", action="store_true", help="(over)write summary.json")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)

    run: Path = args.run
    if not run.exists():
        raise FileNotFoundError(f"{run}: no such run directory, timeseries.npz or bag")
    run_dir = _run_dir(run)
    series = load_series(run, args.loader)
    sc_d2, sc_d1 = _band_from_scenario(run_dir)
    d2 = next(v for v in (args.delta_2, sc_d2, PAPER_DELTA_2_M) if v is not None)
    d1 = next(v for v in (args.delta_1, sc_d1, PAPER_DELTA_1_M) if v is not None)
    health = _health_from_summary(run_dir)
    metrics = compute_metrics(
        {k: v for k, v in series.items() if not k.startswith("extra_")},
        float(d2),
        float(d1),
        observer_step_time_s=args.observer_step_time,
        observer_step_n=args.observer_step_n,
        settling_window_s=args.settling_window,
        wall_time_s=health.get("wall_time_s"),
        missed_deadlines=health.get("missed_deadlines"),
    )
    if not args.no_figures:
        out = args.out or run_dir
        for p in write_all_figures(series, float(d2), float(d1), out):
            print(f"wrote {p}", file=sys.stderr)
    if args.write_summary:
        write_summary(run_dir / "summary.json", metrics)
    # Same conversion as the summary file, so the printed text is valid JSON.
    print(json.dumps(json_safe(metrics), indent=2, sort_keys=True, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
