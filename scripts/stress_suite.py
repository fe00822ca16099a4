#!/usr/bin/env python3
# ruff: noqa: E501  (the documented last line is longer than a line)
"""Stress suite: cases that break near-structure safety filters, N seeds each, every controller,
in-process on dask.distributed, with the physical oracle of each case (rov_bringup.stress,
rov_bringup.oracle; docs/stress.md explains the cases and the criteria).

Writes into ``--out`` (default runs/stress): ``runs/<key>.json`` (one per run; an interrupted
suite resumes, failed runs are retried), ``stress.md``, ``stress.json`` and the figures
``stress_clearance.png`` and ``stress_worst.png``. The full suite (no --quick) also writes the
report to docs/stress.md and the figures to docs/figures/ (--no-docs to skip).

The last line printed is, over the sampled-data filter's runs (the filter this project stands
behind; the tables cover every controller):

    runs=<n> contacts=<n> worst_toward_mm=<x> band_kept=<k>/<n> oracle_feasible=<m> kept_where_feasible=<j>/<m>

contacts: runs in which the hull touched the pile (clearance <= 0); worst_toward_mm: the largest
distance the body origin went past delta_1 toward the structure; band_kept: runs that kept the
band (>= 0.999 of the samples after entry, <= 5 mm outside); oracle_feasible: runs whose recorded
disturbance the oracle could hold in the band; kept_where_feasible: of those, the ones the filter
held.

Usage: stress_suite.py [--quick] [--out DIR] [--seeds N] [--comparison-seeds N]
                       [--controllers a,b] [--cases a,b]
                       [--scheduler tcp://host:port | --workers N | --serial] [--no-docs]
                       [--set key=value ...]   (overrides: results in --out only)
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FULL_SEEDS = 8
QUICK_SEEDS = 1


def main(argv: list[str] | None = None) -> int:
    from rov_bringup import cli

    ap = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="one seed, short runs (< 10 min here)")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "stress")
    ap.add_argument("--seeds", type=int, default=None, help=f"seeds per case ({FULL_SEEDS})")
    ap.add_argument("--comparison-seeds", type=int, default=None,
                    help="seeds per case for the controllers other than sampled_cbf (default: "
                         "--seeds); the headline is always the sampled filter's --seeds")  # fmt: skip
    ap.add_argument("--controllers", default=None, help="comma list (default: every one)")
    ap.add_argument("--cases", default=None, help="comma list (default: every case)")
    ap.add_argument("--scheduler", default=None, help="tcp://host:port of a dask scheduler")
    ap.add_argument("--workers", type=int, default=2, help="local Dask workers (default 2)")
    ap.add_argument("--serial", action="store_true", help="no Dask: one run after another")
    ap.add_argument("--no-docs", action="store_true", help="do not write docs/stress.md")
    ap.add_argument("--set", action="append", default=[],
                    help="override of every case's scenario, key=value (YAML), e.g. "
                         "control.sampled_cbf.variant_estimates=own")  # fmt: skip
    args = ap.parse_args(argv)

    from rov_bringup.stress import CASES, case_configs, execute_stress_run, summarise
    from rov_bringup.study import CONTROLLERS, apply_overrides, config_key
    from rov_bringup.sweep import RunSpec, read_result, run_serial, run_sweep
    from rov_msgs_py.scenario_file import read_scenario_dict

    seeds = args.seeds or (QUICK_SEEDS if args.quick else FULL_SEEDS)
    comparison_seeds = args.comparison_seeds or seeds
    if seeds < 1 or comparison_seeds < 1:
        print(f"error: --seeds = {seeds}, --comparison-seeds = {comparison_seeds}: must be >= 1",
              file=sys.stderr)  # fmt: skip
        return 2
    controllers = args.controllers.split(",") if args.controllers else list(CONTROLLERS)
    names = {c.name for c in CASES}
    chosen = args.cases.split(",") if args.cases else [c.name for c in CASES]
    unknown = [c for c in chosen if c not in names] + [
        c for c in controllers if c not in CONTROLLERS
    ]
    if unknown:
        print(f"error: unknown case or controller {unknown[0]!r}; cases: {sorted(names)}, "
              f"controllers: {list(CONTROLLERS)}", file=sys.stderr)  # fmt: skip
        return 2
    cases = [c for c in CASES if c.name in chosen]
    specs: list[RunSpec] = []
    for case in cases:
        raw = read_scenario_dict(REPO / "scenarios" / case.base)
        try:
            apply_overrides(raw, args.set)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for group, n in (([c for c in controllers if c == "sampled_cbf"], seeds),
                         ([c for c in controllers if c != "sampled_cbf"], comparison_seeds)):  # fmt: skip
            for controller, seed, cfg in case_configs(case, raw, group, range(1, n + 1),
                                                      args.quick):  # fmt: skip
                specs.append(RunSpec(controller, {"case": case.name}, seed, cfg, config_key(cfg)))
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    seed_text = f"{seeds} seed{'s' * (seeds > 1)}" + (
        "" if comparison_seeds == seeds else f" (sampled_cbf), {comparison_seeds} (the others)"
    )
    print(f"stress suite: {len(cases)} cases x {len(controllers)} controllers x {seed_text} = "
          f"{len(specs)} runs -> {out}", flush=True)  # fmt: skip
    if args.serial:
        stats = run_serial(specs, out, task=execute_stress_run)
    else:
        stats = run_sweep(specs, out, scheduler=args.scheduler, n_workers=args.workers,
                          task=execute_stress_run)  # fmt: skip
    records = []
    for spec in specs:
        rec = read_result(out, spec.key) or {"status": "missing", "controller": spec.controller}
        rec = dict(rec)
        rec.setdefault("case", spec.cell["case"])
        rec.setdefault("controller", spec.controller)
        rec.setdefault("seed", spec.seed)
        records.append(rec)
    summary = summarise(records)
    (out / "stress.json").write_text(json.dumps(summary, indent=1, default=str))
    from rov_bringup.stress_report import write_figures, write_report

    write_figures(records, cases, out)
    text = write_report(summary, cases, seed_text, controllers, args.quick, stats)
    (out / "stress.md").write_text(text)
    # docs/stress.md is the suite as shipped: a run with --set overrides writes only to --out.
    if not args.quick and not args.no_docs and not args.set:
        (REPO / "docs" / "stress.md").write_text(text)
        for name in ("stress_clearance.png", "stress_worst.png"):
            shutil.copy(out / name, REPO / "docs" / "figures" / name)
    every = summary["all_controllers"]
    print(f"all controllers: runs={every['runs']} contacts={every['contacts']} "
          f"worst_toward_mm={every['worst_toward_mm']:.1f}; ran {stats.ran}, skipped "
          f"{stats.skipped}, failed {stats.failed} in {stats.wall_s:.0f} s")  # fmt: skip
    h = summary["headline"]
    print(f"runs={h['runs']} contacts={h['contacts']} worst_toward_mm={h['worst_toward_mm']:.1f} "
          f"band_kept={h['band_kept']}/{h['runs']} oracle_feasible={h['oracle_feasible']} "
          f"kept_where_feasible={h['kept_where_feasible']}/{h['oracle_feasible']}")  # fmt: skip
    return 0 if h["failed"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
