#!/usr/bin/env python3
"""Run a scenario with the in-process closed loop (no ROS): plant, sensors and control chain in one
process. Writes timeseries.npz, summary.json, scenario.yaml and the Fig. 2/3/4-style PNGs.

    python scripts/run_inprocess.py scenarios/paper.yaml --out runs/paper_inprocess
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from rov_bringup import cli
from rov_bringup.closed_loop import run_closed_loop, write_run
from rov_bringup.scenario import load_scenario


def main(argv: list[str] | None = None) -> int:
    ap = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("scenario", type=Path, help="scenario YAML (see scenarios/)")
    ap.add_argument("--out", type=Path, default=None, help="output directory")
    ap.add_argument("--seed", type=int, default=None, help="override the scenario seed")
    ap.add_argument("--duration-s", type=float, default=None, help="override the duration [s]")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = ap.parse_args(argv)

    try:
        scenario = load_scenario(args.scenario)
        if args.seed is not None:
            scenario = dataclasses.replace(scenario, seed=args.seed)
        if args.duration_s is not None:
            if not args.duration_s > 0:
                raise ValueError(f"--duration-s = {args.duration_s}: must be > 0")
            scenario = dataclasses.replace(scenario, duration_s=args.duration_s)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / f"{scenario.name}_inprocess"
    if out.exists() and any(out.iterdir()):
        print(f"error: --out {out} exists and is not empty: choose another", file=sys.stderr)
        return 2

    def progress(t: float, total: float) -> None:
        width = 40
        done = int(width * min(t / total, 1.0))
        print(f"\r[{'#' * done}{'.' * (width - done)}] {t:7.1f}/{total:.0f} s", end="", flush=True)

    result = run_closed_loop(scenario, progress=progress)
    print()
    write_run(result, scenario, out, figures=not args.no_figures)
    keys = (
        "t_enter_s",
        "time_in_band_after_entry",
        "max_violation_m",
        "rms_error_m",
        "filter_active_fraction",
        "gamma_min",
        "gamma_max",
        "observer_rmse_N",
        "realtime_factor",
    )
    print(json.dumps({k: result.summary.get(k) for k in keys}, indent=2))
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
