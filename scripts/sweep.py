#!/usr/bin/env python3
"""Operability sweep over sea states, current, thruster lag and latency, on dask.distributed.

A grid over Hs, Tp, current speed and direction, thruster lag and measurement latency, several
wave seeds per cell, for a chosen set of controllers (rov_bringup.study), each run in-process as a
Dask task (rov_bringup.stress.execute_stress_run: the metrics and, for the sampled-data filter,
the physical oracle of the recorded disturbance, rov_bringup.oracle). Writes into ``--out``:
``runs/<key>.json`` (one per run, keyed by the hash of its configuration; an interrupted sweep
resumes, failed runs are retried), ``operability.md`` / ``operability.json`` (per controller and
cell: fraction of seeds that keep the band, worst violation toward and away from the structure,
contacts, and the oracle's verdict) and ``operability.png`` (one map per controller and the
oracle's). A run keeps the band when time_in_band_after_entry >= 0.999 and max_violation_m <=
5 mm (no NaN in the state or the command). The default (full) grid is the shallow end of the
climb, 150 s, Hs 1.0-3.5 m, lag 0 / 0.15 / 0.3 s, latency 0 / 1 / 2 samples, 8 seeds.

The last line printed is

    cells=<n> runs=<n> runs_per_min=<x> max_hs_paper_m=<y> max_hs_best_m=<z>

(cells of the grid, runs executed in this invocation, their rate over the wall time, the largest
Hs up to which the paper's filter / the best controller keeps the band in every cell and seed;
0 when not even the smallest Hs of the grid passes).

Usage: sweep.py [--quick] [--out DIR] [--scheduler tcp://host:port | --workers N | --serial]
                [--base YAML] [--controllers a,b] [--hs 1.8,3] [--tp 6.75] [--current 0.2]
                [--current-from-deg -45] [--lag 0] [--seeds N] [--duration S] [--set key=value]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
# The quick grid: the last 40 s of the climb (7.4 m -> 5 m, where the waves act hardest), jet on
# at 20 s, the paper's observer; 3 sea states x 2 seeds x 3 controllers = 18 runs.
QUICK = {
    "controllers": "paper_cbf,nominal,sampled_cbf",
    "hs": "1.0,1.8,3.0",
    "tp": "8.0",
    "current": "0.2",
    "current_from_deg": "-45",
    "lag": "0",
    "latency": "0",
    "seeds": 2,
    "duration": 40.0,
    "set": [
        "initial.eta=[-0.2, 0.0, 7.4, 0.0, 0.0, 0.0]",
        "reference.start_depth_m=7.4",
    ],
}
# The full grid of the operability map (docs/sweep_results.md): the shallow end of the climb and
# 110 s of work at 5 m, every lag and latency the stress suite asks of the filter.
FULL_SET = list(QUICK["set"])


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


SHORT = {
    "tp_s": ("Tp", "s"),
    "current_speed_m_s": ("U", "m/s"),
    "current_from_deg": ("from", "deg"),
    "lag_s": ("lag", "s"),
    "latency_samples": ("latency", "samples"),
    "observer_rate_per_s": ("a=b", "1/s"),
}


def short_label(cell: dict[str, Any]) -> str:
    parts = []
    for k, v in cell.items():
        if k == "hs_m":
            continue
        name, unit = SHORT.get(k, (k, ""))
        parts.append(f"{name} {v:g} {unit}".strip() if isinstance(v, float | int) else f"{k}={v}")
    return ", ".join(parts)


def plot(rows: list[dict[str, Any]], controllers: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from rov_bringup.study import LABELS

    hs = sorted({float(r["cell"]["hs_m"]) for r in rows})
    # Rows are labelled by the axes that vary (the constant ones go into the title).
    keys = [k for k in rows[0]["cell"] if k != "hs_m"]
    varying = [k for k in keys if len({repr(r["cell"][k]) for r in rows}) > 1]
    fixed = {k: rows[0]["cell"][k] for k in keys if k not in varying}

    def row_label(cell: dict[str, Any]) -> str:
        return short_label({k: cell[k] for k in varying}) or "-"

    others: list[str] = []
    for r in rows:
        lab = row_label(r["cell"])
        if lab not in others:
            others.append(lab)
    with_oracle = [c for c in controllers if any(r["controller"] == c and r.get("oracle_runs")
                                                  for r in rows)]  # fmt: skip
    panels = [(c, False) for c in controllers] + [(c, True) for c in with_oracle[:1]]
    n = len(panels)
    fig, axes = plt.subplots(
        1,
        n,
        figsize=(3.0 + 0.9 * len(hs) * n, 2.2 + 0.36 * len(others)),
        squeeze=False,
        constrained_layout=True,
    )
    im = None
    for i, (c, is_oracle) in enumerate(panels):
        ax = axes[0][i]
        grid = np.full((len(others), len(hs)), np.nan)
        for r in rows:
            if r["controller"] != c:
                continue
            y = others.index(row_label(r["cell"]))
            x = hs.index(float(r["cell"]["hs_m"]))
            if is_oracle:
                runs = r.get("oracle_runs") or 0
                grid[y, x] = r["oracle_feasible"] / runs if runs else np.nan
                txt = f"{r['oracle_feasible']}/{runs}"
            else:
                grid[y, x] = r["p_keep"]
                txt = "fail" if r["done"] == 0 else (
                    f"{1000 * r['worst_toward_m']:.0f}|{1000 * r['worst_away_m']:.0f}"
                )  # fmt: skip
            ax.text(x, y, txt, ha="center", va="center", fontsize=7)
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto", origin="lower")
        ax.set_xticks(range(len(hs)), [f"{h:g}" for h in hs])
        ax.set_yticks(range(len(others)), others if i == 0 else [], fontsize=7)
        ax.set_xlabel("Hs [m]")
        title = (
            "oracle:\nband holdable"
            if is_oracle
            else LABELS.get(c, c).replace(" adaptive", "\nadaptive")
        )
        ax.set_title(title, fontsize=9)
    if im is not None:
        fig.colorbar(im, ax=axes, label="fraction of seeds [-]", shrink=0.8)
    fixed_text = short_label(fixed) if fixed else ""
    fig.suptitle(
        "Operability" + (f" ({fixed_text})" if fixed_text else "") + ": colour = fraction of "
        "seeds that keep the band\n(oracle: that could have); text = worst mm toward | away "
        "from the structure",
        fontsize=9,
    )
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table_md(rows: list[dict[str, Any]], header: str) -> str:
    from rov_bringup.sweep import cell_label

    lines = [
        header,
        "",
        "| controller | cell | seeds | failed | P(keep) | worst toward [mm] | worst away [mm] | "
        "contacts | min in-band | oracle feasible | kept where feasible |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        tib = r["min_time_in_band"]
        oracle = kwf = "-"
        if r.get("oracle_runs"):
            oracle = f"{r['oracle_feasible']}/{r['oracle_runs']}"
            kwf = f"{r['kept_where_feasible']}/{r['oracle_feasible']}"
        lines.append(
            f"| {r['controller']} | {cell_label(r['cell'])} | {r['seeds']} | {r['failed']} | "
            f"{r['p_keep']:.2f} | {1000 * r['worst_toward_m']:.1f} | "
            f"{1000 * r['worst_away_m']:.1f} | {r['contacts']} | "
            f"{'n/a' if tib is None else f'{tib:.4f}'} | {oracle} | {kwf} |"
        )
    return "\n".join(lines) + "\n"


def log_result(rec: dict[str, Any]) -> None:
    """One line per finished run when stderr is not a terminal (dask's bar needs one)."""
    m = rec.get("metrics") or {}
    print(
        f"sweep: {rec['status']:5s} {rec['controller']:14s} seed {rec['seed']} {rec['cell']} "
        f"in_band={m.get('time_in_band_after_entry')} viol={m.get('max_violation_m')} "
        f"{rec.get('error', '')}",
        file=sys.stderr,
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the small grid (under 5 minutes)")
    p.add_argument("--out", type=Path, default=None, help="output directory (runs/sweep)")
    p.add_argument("--base", type=Path, default=REPO / "scenarios" / "paper.yaml")
    p.add_argument("--controllers", default="paper_cbf,nominal,sampled_cbf")
    p.add_argument("--hs", default="1.0,1.8,2.5,3.0,3.5", help="significant wave heights [m]")
    p.add_argument("--tp", default="8.0", help="peak periods [s]")
    p.add_argument("--current", default="0.2", help="current speeds [m/s]")
    p.add_argument("--current-from-deg", default="-45", help="current from-directions [deg]")
    p.add_argument("--lag", default="0,0.15,0.3", help="thruster time constants [s] (0: ideal)")
    p.add_argument("--latency", default="0,1,2", help="measurement latencies [samples]")
    p.add_argument("--seeds", type=int, default=8, help="wave seeds per cell (base seed + i)")
    p.add_argument("--duration", type=float, default=150.0, help="override duration_s [s]")
    p.add_argument("--set", action="append", default=[], help="base override key=value (YAML)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (default: local)")
    p.add_argument("--workers", type=int, default=2, help="local cluster worker processes")
    p.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    p.add_argument("--no-progress", action="store_true")
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--quick" in argv:  # the quick grid's values are defaults: explicit options still win
        p.set_defaults(**{k: v for k, v in QUICK.items() if k != "set"})
    args = p.parse_args(argv)
    args.set = list(QUICK["set"] if args.quick else FULL_SET) + list(args.set)

    from rov_bringup import study
    from rov_bringup.study import CONTROLLERS
    from rov_bringup.sweep import (
        aggregate,
        max_safe_hs,
        max_safe_hs_by_rest,
        plan_runs,
        run_serial,
        run_sweep,
    )
    from rov_msgs_py.scenario_file import read_scenario_dict

    controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad:
        print(f"sweep: unknown controllers {bad}; choose from {CONTROLLERS}", file=sys.stderr)
        return 2
    base = read_scenario_dict(args.base)
    try:
        study.apply_overrides(base, args.set)
    except ValueError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    axes = {
        "hs_m": floats(args.hs),
        "tp_s": floats(args.tp),
        "current_speed_m_s": floats(args.current),
        "current_from_deg": floats(args.current_from_deg),
        "lag_s": floats(args.lag),
        "latency_samples": [int(x) for x in floats(args.latency)],
    }
    seed0 = int(base.get("seed", 0))
    seeds = [seed0 + i for i in range(args.seeds)]
    specs = plan_runs(base, axes, controllers, seeds, args.duration)
    # Validate every configuration before anything runs (a bad axis value fails here, once).
    from rov_bringup.scenario import scenario_from_dict

    try:
        for spec in specs[:: max(1, len(specs) // len(controllers))]:
            scenario_from_dict(spec.config)
    except ValueError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    out = args.out or REPO / "runs" / ("sweep_quick" if args.quick else "sweep")
    out.mkdir(parents=True, exist_ok=True)
    n_cells = math.prod(len(v) for v in axes.values())
    print(
        f"sweep: {n_cells} cells x {len(seeds)} seeds x {len(controllers)} controllers = "
        f"{len(specs)} runs -> {out}",
        file=sys.stderr,
    )
    from rov_bringup.stress import execute_stress_run

    if args.serial:
        stats = run_serial(specs, out, task=execute_stress_run)
    else:
        stats = run_sweep(
            specs,
            out,
            scheduler=args.scheduler,
            n_workers=args.workers,
            show_progress=not args.no_progress,
            on_result=None if sys.stderr.isatty() else log_result,
            task=execute_stress_run,
        )
    rows = aggregate(specs, out)
    safe = {c: max_safe_hs(rows, c) for c in controllers}
    header = (
        f"Base `{args.base.name}`{' (quick grid)' if args.quick else ''}, "
        f"duration {specs[0].config['duration_s']:g} s, seeds {seeds}, overrides {args.set}. "
        f"A run keeps the band when time_in_band_after_entry >= {study.IN_BAND_MIN} and "
        f"max_violation_m <= {1000 * study.VIOLATION_TOL_M:g} mm. Largest safe Hs: "
        + ", ".join(f"{c} {'none' if v is None else f'{v:g} m'}" for c, v in safe.items())
        + f". This invocation: {stats.ran} runs in {stats.wall_s:.1f} s "
        f"({stats.skipped} already done, {stats.failed} failed)."
    )
    by_rest = {c: max_safe_hs_by_rest(rows, c) for c in controllers}
    rests = list(next(iter(by_rest.values())).keys()) if by_rest else []
    safe_lines = [
        "",
        "Largest Hs [m] up to which every seed keeps the band, per combination of the other axes "
        "('none': not even the smallest Hs of the grid):",
        "",
        "| other axes | " + " | ".join(controllers) + " |",
        "|---|" + "---|" * len(controllers),
    ]
    for rest in rests:
        vals = [by_rest[c].get(rest) for c in controllers]
        safe_lines.append(
            f"| {rest} | " + " | ".join("none" if v is None else f"{v:g}" for v in vals) + " |"
        )
    (out / "operability.md").write_text(table_md(rows, header) + "\n".join(safe_lines) + "\n")
    (out / "operability.json").write_text(
        json.dumps(
            {
                "rows": rows,
                "max_safe_hs_m": safe,
                "max_safe_hs_by_rest_m": by_rest,
                "header": header,
            },
            indent=1,
            default=str,
        )
    )
    try:
        plot(rows, controllers, out / "operability.png")
    except Exception as exc:  # the table is the result; a figure failure is reported only
        print(f"sweep: figure not written: {exc}", file=sys.stderr)
    print(table_md(rows, header) + "\n".join(safe_lines), file=sys.stderr)

    def hs_num(v: float | None) -> float:
        return 0.0 if v is None else v

    best = max(controllers, key=lambda c: hs_num(safe[c]))
    paper = hs_num(safe.get("paper_cbf"))
    print(
        f"cells={n_cells} runs={stats.ran} runs_per_min={stats.runs_per_min:.2f} "
        f"max_hs_paper_m={paper:g} max_hs_best_m={hs_num(safe[best]):g}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
