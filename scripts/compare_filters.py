#!/usr/bin/env python3
"""Nominal-only vs the paper's adaptive CBF vs the sampled-data adaptive CBF on one scenario.

Runs the three controllers in-process (``rov_bringup.closed_loop``) on the same scenario, seed and
sea, writes ``compare.md`` (the metrics table), ``compare.json`` and ``compare_filters.png``
(surge position with the safe band and the pile face, surge command, gamma) into ``--out``, and
prints as its last line (one line; wrapped here)

    nominal_in_band=<f> paper_cbf_in_band=<f> sampled_cbf_in_band=<f>
    sampled_cbf_max_violation_m=<f>

(fractions of samples inside the band after the first entry; docs/metrics.md).

Usage: compare_filters.py SCENARIO [--out DIR] [--duration S] [--lag S] [--delay-samples N]
``--lag`` / ``--delay-samples`` override the scenario's actuation (thrusters with that lag, that
many samples of measurement latency) and tell the sampled filter and the observer's thrust model
(``control.observer.input: modelled_thrust``) the same.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from rov_bringup import cli
from rov_bringup.study import METRIC_KEYS, controller_variant

CONTROLLERS = ("nominal", "paper_cbf", "sampled_cbf")


def variant(raw: dict[str, Any], controller: str) -> dict[str, Any]:
    """The scenario mapping with the controller selected (``rov_bringup.study``), named after it."""
    return controller_variant(raw, controller)


def with_actuation(raw: dict[str, Any], lag_s: float | None, delay_samples: int | None) -> None:
    rate = float((raw.get("timing") or {}).get("sample_rate_hz", 15.0))
    act = dict(raw.get("actuation") or {})
    control = raw.setdefault("control", {}) or {}
    raw["control"] = control
    sampled = dict(control.get("sampled_cbf") or {})
    observer = dict(control.get("observer") or {})
    observer["input"] = "modelled_thrust"
    if lag_s is not None:
        act["model"] = "thrusters"
        act["time_constant_s"] = float(lag_s)
        sampled["actuator_time_constant_s"] = float(lag_s)
        observer["actuator_time_constant_s"] = float(lag_s)
    if delay_samples is not None:
        act["measurement_delay_s"] = delay_samples / rate
        sampled["measurement_delay_s"] = delay_samples / rate
    # Latency from a command's stamp to its acting: measurement + command delay.
    observer["actuation_delay_s"] = float(act.get("measurement_delay_s", 0.0)) + float(
        act.get("command_delay_s", 0.0)
    )
    control["sampled_cbf"] = sampled
    control["observer"] = observer


def plot(
    results: dict[str, Any], delta_2: float, delta_1: float, face_m: float, path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"nominal": "tab:gray", "paper_cbf": "tab:red", "sampled_cbf": "tab:blue"}
    labels = {
        "nominal": "nominal only",
        "paper_cbf": "paper's adaptive CBF",
        "sampled_cbf": "sampled-data adaptive CBF",
    }
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.axhspan(delta_2, delta_1, color="tab:green", alpha=0.15, label="safe band")
    ax.axhline(face_m, color="k", lw=2.5, label="pile face (N = +L/2)")
    for name, r in results.items():
        s = r["series"]
        ax.plot(s["t_s"], s["eta_true"][:, 0], color=colors[name], lw=0.8, label=labels[name])
    lo = min(
        delta_2 - 0.05, *(float(r["series"]["eta_true"][:, 0].min()) for r in results.values())
    )
    ax.set_ylim(max(lo, -0.6), face_m + 0.03)
    ax.set_ylabel("surge position x1 [m]")
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    ax.set_title("Surge position against the safe band and the structure")
    for name, r in results.items():
        s = r["series"]
        axes[1].plot(s["t_s"], s["tau_applied"][:, 0], color=colors[name], lw=0.6)
        if name != "nominal":
            axes[2].plot(s["t_s"], s["gamma"], color=colors[name], lw=0.8, label=labels[name])
    axes[1].set_ylabel("surge command u [N]")
    axes[2].set_ylabel("gamma [m/s^2]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", type=Path)
    p.add_argument("--out", type=Path, default=None, help="output directory (runs/compare_<name>)")
    p.add_argument("--duration", type=float, default=None, help="override duration_s [s]")
    p.add_argument("--lag", type=float, default=None, help="thruster time constant [s]")
    p.add_argument("--delay-samples", type=int, default=None, help="measurement latency")
    p.add_argument("--no-figure", action="store_true")
    args = p.parse_args(argv)

    from rov_bringup.closed_loop import run_closed_loop
    from rov_bringup.scenario import scenario_from_dict
    from rov_msgs_py.scenario_file import read_scenario_dict

    try:
        raw = read_scenario_dict(args.scenario)
        if args.duration is not None:
            raw["duration_s"] = float(args.duration)
        if args.lag is not None or args.delay_samples is not None:
            with_actuation(raw, args.lag, args.delay_samples)
        scenarios = {c: scenario_from_dict(variant(raw, c)) for c in CONTROLLERS}
    except ValueError as exc:
        print(f"compare_filters: {exc}", file=sys.stderr)
        return 2
    base = scenarios["paper_cbf"]
    out = args.out or Path("runs") / f"compare_{raw.get('name', args.scenario.stem)}"
    out.mkdir(parents=True, exist_ok=True)

    results: dict[str, Any] = {}
    for name, scenario in scenarios.items():
        run = run_closed_loop(scenario)
        results[name] = {"series": run.series, "metrics": run.summary, "wall_s": run.wall_time_s}
        m = run.summary
        print(
            f"{name:12s} in_band={m.get('time_in_band_after_entry')} "
            f"max_violation_m={m.get('max_violation_m')} ({run.wall_time_s:.1f} s wall)",
            file=sys.stderr,
        )

    def num(v: Any) -> float:
        return float("nan") if v is None else float(v)

    table = {n: {k: r["metrics"].get(k) for k in METRIC_KEYS} for n, r in results.items()}
    (out / "compare.json").write_text(json.dumps(table, indent=2, default=str))
    lines = [
        f"Scenario `{raw.get('name')}`, {base.duration_s:g} s, seed {base.seed}, actuation "
        f"{base.actuation.model} (lag {base.actuation.time_constant_s:g} s, measurement delay "
        f"{base.actuation.measurement_delay_s:.4g} s).",
        "",
        "| controller | " + " | ".join(METRIC_KEYS) + " |",
        "|---|" + "---|" * len(METRIC_KEYS),
    ]
    for n, row in table.items():
        cells = [("n/a" if row[k] is None else f"{num(row[k]):.4g}") for k in METRIC_KEYS]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    (out / "compare.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines), file=sys.stderr)
    if not args.no_figure:
        cbf = base.control.cbf
        face = 0.5 * base.vehicle.dimensions_m[0]  # docs/decisions.md D17
        plot(results, cbf.delta_2_m, cbf.delta_1_m, face, out / "compare_filters.png")

    def in_band(name: str) -> float:
        return num(table[name]["time_in_band_after_entry"])

    print(
        f"nominal_in_band={in_band('nominal'):.4f} paper_cbf_in_band={in_band('paper_cbf'):.4f} "
        f"sampled_cbf_in_band={in_band('sampled_cbf'):.4f} "
        f"sampled_cbf_max_violation_m={num(table['sampled_cbf']['max_violation_m']):.4f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
