#!/usr/bin/env python3
"""The comparative study: every controller on the paper's case, on paper_actuated and under the
reviewer's conditions, over N seeds (default 8), the Fig. 2 observer cases, and a graph
cross-check; writes docs/results.md and docs/figures/results_*.png.

Every table entry is over the seeds: the worst (lowest time in band, largest violation toward and
away from the structure, lowest clearance) or the median where it says so; the figures and the
deep/shallow table show the first seed (the scenario's own), and say so.

Controllers are configurations of the same scenario (rov_bringup.study). Runs are in-process
closed loops (rov_bringup.closed_loop), executed as Dask tasks on a local cluster bound to
127.0.0.1 (``--workers``; ``--scheduler`` for any cluster; ``--serial`` without Dask). The paper's
configuration also runs through the ROS graph in lockstep (rov_bringup.graph_run.run_graph +
rov_bringup.bag_series.series_from_bag) unless ``--no-graph``; ``--graph-duration`` shortens
that run, and the in-process run it is compared with has the same duration.

Last line (worst over the seeds): ``paper_in_band=<f> nominal_in_band=<f>
pattern_nominal_violation_mm=<f> pattern_paper_violation_mm=<f> graph_max_dx1_m=<f|nan>``.

Usage: report.py [--out-md docs/results.md] [--fig-dir docs/figures] [--duration S] [--seeds N]
                 [--no-graph] [--graph-duration S] [--workers N | --scheduler ADDR | --serial]
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SCEN = REPO / "scenarios"
# The reviewer's conditions under which the paper's pattern appears (issue 11): a slower observer
# and a rougher sea, everything else the paper's case.
PATTERN = {"observer_rate_per_s": 3.0, "hs_m": 3.0, "tp_s": 8.0}
SETS = {
    "paper": ("paper.yaml", {}),
    "paper_actuated": ("paper_actuated.yaml", {}),
    "pattern": ("paper.yaml", PATTERN),
}
SET_TITLES = {
    "paper": "The paper's case (`scenarios/paper.yaml`, Tab. II-V)",
    "paper_actuated": "Paper case with thrusters and latency (`scenarios/paper_actuated.yaml`)",
    "pattern": "Reviewer's conditions: paper case with observer a = b = 3 1/s, Hs 3.0 m, Tp 8 s",
}
OBSERVER_CASES = (
    "fig2a_observer_step.yaml",
    "fig2b_observer_waves.yaml",
    "fig2c_observer_all.yaml",
)
DEEP_M, SHALLOW_M = 15.0, 10.0  # depth windows for "near the surface" (climb 20 m -> 5 m)


def fmt(v: Any, spec: str = ".4g") -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float) and not math.isfinite(v):
        return "n/a"
    return format(v, spec)


def depth_windows(series: dict[str, np.ndarray], d1: float, d2: float) -> dict[str, Any]:
    """Filter activity, gamma and violation in the deep (D > 15 m) and shallow (D < 10 m) parts
    of the climb (after the jet is on at 20 s, so the windows compare like with like)."""
    t = series["t_s"]
    depth = series["eta_true"][:, 2]
    x1 = series["eta_true"][:, 0]
    viol = np.maximum.reduce([d2 - x1, x1 - d1, np.zeros_like(x1)])
    out = {}
    for name, mask in (
        ("deep", (depth > DEEP_M) & (t >= 25.0)),
        ("shallow", (depth < SHALLOW_M) & (t >= 25.0)),
    ):
        if not mask.any():
            out[name] = None
            continue
        g = series["gamma"][mask] if "gamma" in series else np.array([np.nan])
        act = series["active"][mask] if "active" in series else np.array([np.nan])
        gf = g[np.isfinite(g)]
        af = act[np.isfinite(act)]
        dist = series["dist_total"][mask, 0] - np.mean(series["dist_total"][mask, 0])
        out[name] = {
            "activity": float(af.mean()) if af.size else None,
            "gamma_mean": float(gf.mean()) if gf.size else None,
            "gamma_max": float(gf.max()) if gf.size else None,
            "max_violation_m": float(viol[mask].max()),
            "fwd_violation_m": float(max(0.0, (x1[mask] - d1).max())),
            "back_violation_m": float(max(0.0, (d2 - x1[mask]).max())),
            "dist_std_n": float(np.std(dist)),
        }
    return out


def overlay(
    name: str,
    runs: dict[str, dict],
    d2: float,
    d1: float,
    face: float,
    path: Path,
    window: tuple[float, float] | None = None,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rov_bringup.study import COLORS, LABELS

    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.axhspan(d2, d1, color="tab:green", alpha=0.15, label="safe band [-0.15, -0.08] m")
    ax.axhline(face, color="k", lw=2.5, label="pile face N = +0.23 m")
    for c, r in runs.items():
        s = r["series"]
        ax.plot(s["t_s"], s["eta_true"][:, 0], color=COLORS[c], lw=0.7, label=LABELS[c])
    ax.set_ylim(-0.22, face + 0.03)
    ax.set_ylabel("surge position x1 [m]")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax.set_title(f"{SET_TITLES[name]}".replace("`", ""), fontsize=10)
    ax = axes[1]
    ax.axhspan(d2, d1, color="tab:green", alpha=0.15)
    for c, r in runs.items():
        s = r["series"]
        ax.plot(s["t_s"], s["eta_true"][:, 0], color=COLORS[c], lw=0.7)
    ax.set_ylim(d2 - 0.02, d1 + 0.02)
    ax.set_ylabel("x1, band zoom [m]")
    for i, (c, r) in enumerate(runs.items()):
        s = r["series"]
        # The sampled filter's bang-bang command would hide the others: drawn behind, faint.
        z, alpha = (1, 0.35) if c == "sampled_cbf" else (2 + i, 0.9)
        axes[2].plot(s["t_s"], s["tau_applied"][:, 0], color=COLORS[c], lw=0.5, zorder=z,
                     alpha=alpha)  # fmt: skip
        if "gamma" in s and np.isfinite(s["gamma"]).any():
            axes[3].plot(s["t_s"], s["gamma"], color=COLORS[c], lw=0.8, label=LABELS[c])
    axes[2].set_ylabel("applied surge force u [N]")
    axes[3].set_ylabel("gamma [m/s^2]")
    axes[3].set_xlabel("time [s] (depth 20 m at t = 0, 5 m at t = 250 s)")
    axes[3].legend(loc="best", fontsize=7)
    for a in axes:
        a.grid(alpha=0.3)
        if window is not None:
            a.set_xlim(*window)
    if window is not None:
        axes[0].set_title(f"{axes[0].get_title()}, t = {window[0]:g}-{window[1]:g} s", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def observer_figure(runs: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 3 * len(runs)), constrained_layout=True)
    for ax, (name, r) in zip(np.atleast_1d(axes), runs.items(), strict=True):
        s = r["series"]
        ax.plot(s["t_s"], s["dist_total"][:, 0], color="k", lw=0.8, label="true surge disturbance")
        ax.plot(s["t_s"], s["tau_hat_surge_n"], color="tab:red", lw=0.8, label="estimate tau_hat")
        ax.set_ylabel("surge force [N]")
        ax.set_title(name, fontsize=9)
        ax.legend(loc="best", fontsize=7)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def execute(
    tasks: dict[Any, dict], args: argparse.Namespace, keep: set[Any] | None = None
) -> dict[Any, dict]:
    """Run every task; the series are kept for the keys in ``keep`` (all when None)."""
    from rov_bringup.sweep import execute_run, local_cluster

    def want(k: Any) -> bool:
        return keep is None or k in keep

    if args.serial:
        return {k: execute_run(cfg, keep_series=want(k)) for k, cfg in tasks.items()}
    from dask.distributed import Client, progress

    cluster = None if args.scheduler else local_cluster(args.workers)
    client = Client(args.scheduler or cluster)
    try:
        futs = {k: client.submit(execute_run, cfg, want(k), pure=False) for k, cfg in tasks.items()}
        if sys.stderr.isatty():
            progress(list(futs.values()), notebook=False)
        return {k: f.result() for k, f in futs.items()}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def graph_check(args: argparse.Namespace, raw: dict[str, Any]) -> dict[str, Any]:
    """The paper's configuration through the lockstep graph; compared with in-process."""
    from rov_bringup.bag_series import series_from_bag
    from rov_bringup.graph_run import run_graph
    from rov_bringup.metrics import compute_metrics
    from rov_bringup.study import run_config
    from rov_bringup.sweep import execute_run

    dur = args.graph_duration or args.duration or float(raw["duration_s"])
    with tempfile.TemporaryDirectory(prefix="report_graph_") as tmp:
        t0 = time.perf_counter()
        res = run_graph(SCEN / "paper.yaml", Path(tmp) / "g", mode="lockstep", duration_s=dur)
        wall = time.perf_counter() - t0
        series = series_from_bag(Path(tmp) / "g" / "bag")
    m = compute_metrics(series, -0.15, -0.08)
    ref = execute_run(run_config(raw, "paper_cbf", {}, int(raw["seed"]), dur), keep_series=True)
    s_ref = ref["series"]
    n = min(len(s_ref["t_s"]), len(series["t_s"]))
    dx = float(np.nanmax(np.abs(series["eta_true"][:n, 0] - s_ref["eta_true"][:n, 0])))
    du = float(np.nanmax(np.abs(series["tau_applied"][:n, 0] - s_ref["tau_applied"][:n, 0])))
    return {
        "duration_s": dur,
        "wall_s": wall,
        "graph": m,
        "inprocess": ref["metrics"],
        "max_dx1_m": dx,
        "max_du_n": du,
        "samples": n,
        "missed_deadlines": getattr(res, "missed_deadlines", None),
    }


def metric_table(runs: dict[str, list[dict]]) -> list[str]:
    """One row per controller, over its seeds: kept k/n, the worst and the medians."""
    from rov_bringup.study import LABELS, keeps_band

    lines = [
        "| controller | seeds kept | min in band after entry | worst toward [mm] | worst away [mm]"
        " | lowest clearance [mm] | RMS error [mm] (median) | chatter [N/s] (median) | filter "
        "active C (median) | gamma min / max [m/s^2] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c, rs in runs.items():
        ok = [r["metrics"] for r in rs if r["status"] == "ok"]
        if not ok:
            lines.append(f"| {LABELS[c]} | failed: {rs[0].get('error') if rs else 'no run'} |")
            continue

        def vals(key: str, m: list[dict] = ok) -> list[float]:
            return [float(x[key]) for x in m if x.get(key) is not None]

        def worst(key: str, f: Any = max, scale: float = 1000.0, spec: str = ".3g") -> str:
            v = vals(key)
            return fmt(scale * f(v), spec) if v else "n/a"

        def med(key: str, scale: float = 1.0, spec: str = ".3g") -> str:
            v = vals(key)
            return fmt(scale * float(np.median(v)), spec) if v else "n/a"

        g = f"{worst('gamma_min', min, 1.0)} / {worst('gamma_max', max, 1.0)}"
        lines.append(
            f"| {LABELS[c]} | {sum(keeps_band(m) for m in ok)}/{len(rs)} | "
            f"{worst('time_in_band_after_entry', min, 1.0, '.5f')} | "
            f"{worst('violation_toward_m')} | {worst('violation_away_m')} | "
            f"{worst('min_clearance_m', min)} | {med('rms_error_m', 1000.0)} | "
            f"{med('chatter_N_per_s')} | {med('filter_active_fraction', 1.0, '.4f')} | {g} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out-md", type=Path, default=REPO / "docs" / "results.md")
    p.add_argument("--fig-dir", type=Path, default=REPO / "docs" / "figures")
    p.add_argument("--duration", type=float, default=None, help="override every duration [s]")
    p.add_argument("--seeds", type=int, default=8, help="seeds per set (the scenario's seed + i)")
    p.add_argument("--no-graph", action="store_true", help="skip the graph cross-check")
    p.add_argument("--graph-duration", type=float, default=None, help="graph run length [s]")
    p.add_argument("--controllers", default=None, help="subset (default: all)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--scheduler", default=None)
    p.add_argument("--serial", action="store_true")
    p.add_argument(
        "--from-cache", action="store_true", help="re-render from runs/report_cache.pkl (no runs)"
    )
    args = p.parse_args(argv)

    from rov_bringup.study import CONTROLLERS, LABELS, ROBUST_BOUND_N, robust_gamma, run_config
    from rov_msgs_py.scenario_file import read_scenario_dict

    controllers = args.controllers.split(",") if args.controllers else list(CONTROLLERS)
    if args.seeds < 1:
        print(f"report: --seeds = {args.seeds}: must be >= 1", file=sys.stderr)
        return 2
    tasks: dict[Any, dict] = {}
    bases = {}
    keep: set[Any] = set()
    for set_name, (fname, cell) in SETS.items():
        raw = read_scenario_dict(SCEN / fname)
        bases[set_name] = raw
        seed0 = int(raw["seed"])
        for c in controllers:
            for i in range(args.seeds):
                key = (set_name, c, seed0 + i)
                tasks[key] = run_config(raw, c, cell, seed0 + i, args.duration)
                if i == 0:
                    keep.add(key)
    for fname in OBSERVER_CASES:
        raw = read_scenario_dict(SCEN / fname)
        if args.duration is not None:
            raw["duration_s"] = min(float(raw["duration_s"]), args.duration)
        tasks[("observer", fname, 0)] = raw
        keep.add(("observer", fname, 0))
    cache = REPO / "runs" / "report_cache.pkl"
    if args.from_cache:
        with cache.open("rb") as fh:
            results, wall, graph = pickle.load(fh)
    else:
        t0 = time.perf_counter()
        results = execute(tasks, args, keep)
        wall = time.perf_counter() - t0
        print(f"report: {len(tasks)} runs in {wall:.0f} s", file=sys.stderr)
        graph = None
        if not args.no_graph:
            try:
                graph = graph_check(args, bases["paper"])
            except Exception as exc:  # reported in the document, not hidden
                graph = {"error": f"{type(exc).__name__}: {exc}"}
        cache.parent.mkdir(parents=True, exist_ok=True)
        with cache.open("wb") as fh:
            pickle.dump((results, wall, graph), fh)

    args.fig_dir.mkdir(parents=True, exist_ok=True)
    paper_raw = bases["paper"]
    d2, d1 = paper_raw["control"]["cbf"]["delta_2_m"], paper_raw["control"]["cbf"]["delta_1_m"]
    face = 0.5 * float(paper_raw["vehicle"]["dimensions_m"][0])
    per_set: dict[str, dict[str, dict]] = {}  # the first seed, with its series
    seeds_of: dict[str, dict[str, list[dict]]] = {}  # every seed
    for (set_name, c, seed), r in results.items():
        if set_name == "observer":
            continue
        seeds_of.setdefault(set_name, {}).setdefault(c, []).append(r)
        if (set_name, c, seed) in keep:
            per_set.setdefault(set_name, {})[c] = r
    windows = {
        s: {c: depth_windows(r["series"], d1, d2) for c, r in runs.items() if r["status"] == "ok"}
        for s, runs in per_set.items()
    }
    for s, runs in per_set.items():
        ok = {c: r for c, r in runs.items() if r["status"] == "ok"}
        overlay(s, ok, d2, d1, face, args.fig_dir / f"results_{s}.png")
        t_end = max(float(r["series"]["t_s"][-1]) for r in ok.values()) if ok else 0.0
        zoom = (max(0.0, t_end - 30.0), t_end)  # the shallow end of the climb
        overlay(s, ok, d2, d1, face, args.fig_dir / f"results_{s}_end.png", window=zoom)
    obs = {f: r for (k, f, _), r in results.items() if k == "observer" and r["status"] == "ok"}
    if obs:
        observer_figure(obs, args.fig_dir / "results_observer.png")

    def m(s: str, c: str, key: str) -> Any:
        """The worst over the seeds: the lowest time in band, the largest anything else."""
        rs = [r for r in seeds_of.get(s, {}).get(c, []) if r["status"] == "ok"]
        vals = [r["metrics"].get(key) for r in rs if r["metrics"].get(key) is not None]
        if not vals:
            return None
        return min(vals) if key == "time_in_band_after_entry" else max(vals)

    def mm(v: Any) -> str:
        return fmt(None if v is None else 1000 * v, ".3g")

    dur = args.duration or float(paper_raw["duration_s"])
    lines = [
        "# Results: the comparative study",
        "",
        "Generated by `scripts/report.py` (do not edit by hand; rerun it). Every controller is a "
        "configuration of the same scenario, nodes and math (`rov_bringup.study`); every number "
        "comes from `rov_bringup.metrics.compute_metrics` (docs/metrics.md) on in-process "
        f"closed-loop runs (`rov_bringup.closed_loop`), {dur:g} s (the paper's climb), "
        f"{args.seeds} seeds per set (the scenario's seed and the next {args.seeds - 1}); a table "
        "entry is the worst over the seeds unless it says median, and 'seeds kept' counts the "
        "seeds that kept the band (>= 0.999 in band after entry, <= 5 mm outside). The figures "
        "and the deep/shallow table are the first seed's alone. Whole missions (the climb and "
        "20 minutes at 5 m), the heavier seas and the faults are in [stress.md](stress.md) and "
        f"[sweep_results.md](sweep_results.md). {len(tasks)} runs took {wall:.0f} s wall on a "
        "shared 2-core machine.",
        "",
        "## Controllers",
        "",
        "| name | configuration |",
        "|---|---|",
        "| paper's adaptive CBF | `control.mode: cbf`, `cbf.formulation: paper`, Tab. V gains, "
        "gamma(0) = 1, eq. (21) |",
        "| nominal only | `control.mode: nominal` (eq. 15/17 with the observer feed-forward) |",
        "| sliding-mode surge | `control.mode: sliding_mode`: s = e_dot + lambda e, u = m (x1d_ddot"
        " + lambda e_dot) + d(x2) x2 + K sat(s/phi) - tau_hat; lambda = 1 1/s, K = 200 N, "
        "phi = 0.1 m/s (the sway row's values), no filter |",
        "| HOCBF, gamma = 0 | the paper's filter with gamma0 = 0, k1 = k2 = k3 = 0 |",
        f"| robust CBF | the paper's filter with k1 = k2 = k3 = 0 and gamma fixed at D / m = "
        f"{ROBUST_BOUND_N:g} N / 257.36 kg = {robust_gamma():.3f} m/s^2 |",
        "| disturbance-aware CBF | the paper's adaptive filter with "
        "`cbf.use_disturbance_estimate: true` (u + tau_hat in eq. 20, 24) |",
        "| sampled-data adaptive CBF | `cbf.formulation: sampled` (docs/model_cbf_sampled.md), "
        "told the plant's lag and latency where it has them |",
        "",
        "**Robust margin.** With the disturbance in the dynamics, eq. (20) reads "
        "L_f B2f + L_g B2f (u + tau_dis) <= -B2f/T2 with L_g B2f = 1/m. If tau_dis <= D toward the "
        "structure, the worst case adds D/m to the left side, so the constraint with gamma = D/m "
        "as a constant acceleration margin implies the true one for every admissible disturbance. "
        f"D = {ROBUST_BOUND_N:g} N is stated, not adapted: the largest surge disturbance toward "
        "the structure (waves + tether + current, the jet pushes away) in the paper's case was "
        "75.5 N (250 s, seed 2024, `dist_total[:, 0] - dist_jet[:, 0]`), rounded up. It is a "
        "design value for the paper's sea state; in rougher seas it is exceeded, which is what the "
        "operability sweep measures. gamma acts only on the forward (structure) constraint, as in "
        "the paper's eq. (20) and (24).",
        "",
    ]
    for s in per_set:
        lines += [f"## {SET_TITLES[s]}", "", *metric_table(seeds_of[s]), ""]
        lines += [
            f"![{s}](figures/results_{s}.png)",
            "",
            f"The last 30 s (depth 6.8 m to 5 m): ![{s} end](figures/results_{s}_end.png)",
            "",
            f"Deep (D > {DEEP_M:g} m) vs shallow (D < {SHALLOW_M:g} m) part of the climb, t >= "
            "25 s (jet on), the first seed only:",
            "",
            "| controller | activity deep | activity shallow | gamma mean deep | gamma mean "
            "shallow | max viol. deep [mm] | max viol. shallow [mm] (toward pile / away) | "
            "surge dist. std deep / shallow [N] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for c, w in windows[s].items():
            dp, sh = w.get("deep"), w.get("shallow")
            if dp is None or sh is None:
                lines.append(f"| {LABELS[c]} | (run too short for both windows) |||||||")
                continue
            lines.append(
                f"| {LABELS[c]} | {fmt(dp['activity'], '.4f')} | {fmt(sh['activity'], '.4f')} | "
                f"{fmt(dp['gamma_mean'], '.3g')} | {fmt(sh['gamma_mean'], '.3g')} | "
                f"{mm(dp['max_violation_m'])} | {mm(sh['max_violation_m'])} "
                f"({mm(sh['fwd_violation_m'])} / {mm(sh['back_violation_m'])}) | "
                f"{dp['dist_std_n']:.1f} / {sh['dist_std_n']:.1f} |"
            )
        lines.append("")

    lines += ["## Fig. 2 observer cases", "", "| case | observer RMSE [N] | settling [s] |",
              "|---|---|---|"]  # fmt: skip
    for f, r in obs.items():
        mt = r["metrics"]
        lines.append(
            f"| {f} | {fmt(mt.get('observer_rmse_N'), '.3g')} | "
            f"{fmt(mt.get('observer_settling_s'), '.3g')} |"
        )
    lines += ["", "![observer](figures/results_observer.png)", ""]

    lines += ["## Graph cross-check", ""]
    if graph is None:
        lines.append("Skipped (`--no-graph`).")
    elif "error" in graph:
        lines.append(f"The lockstep graph run failed: {graph['error']}")
    else:
        g, ip = graph["graph"], graph["inprocess"]
        lines.append(
            f"The paper's configuration through the ROS graph in lockstep, {graph['duration_s']:g}"
            f" s ({graph['wall_s']:.0f} s wall), against the in-process run of the same length: "
            f"max |x1 graph - x1 in-process| = {graph['max_dx1_m']:.3g} m and max |u graph - u "
            f"in-process| = {graph['max_du_n']:.3g} N over {graph['samples']} samples; in band "
            f"{fmt(g.get('time_in_band_after_entry'), '.5f')} vs "
            f"{fmt(ip.get('time_in_band_after_entry'), '.5f')}, max violation "
            f"{mm(g.get('max_violation_m'))} vs {mm(ip.get('max_violation_m'))} mm, RMS "
            f"{mm(g.get('rms_error_m'))} vs {mm(ip.get('rms_error_m'))} mm."
        )
    lines.append("")

    # Verdicts on the paper's claims, from the numbers above.
    pv, nv = m("paper", "paper_cbf", "max_violation_m"), m("paper", "nominal", "max_violation_m")
    av, anv = (
        m("paper_actuated", "paper_cbf", "max_violation_m"),
        m("paper_actuated", "nominal", "max_violation_m"),
    )
    qv, qnv = (
        m("pattern", "paper_cbf", "max_violation_m"),
        m("pattern", "nominal", "max_violation_m"),
    )
    wp = windows.get("paper", {}).get("paper_cbf", {})
    wq = windows.get("pattern", {}).get("paper_cbf", {})

    def act(w: dict, k: str) -> str:
        return fmt((w.get(k) or {}).get("activity"), ".4f")

    def gm(w: dict, k: str) -> str:
        return fmt((w.get(k) or {}).get("gamma_mean"), ".3g")

    lines += [
        "## Which of the paper's claims hold here",
        "",
        f"Worst over the {args.seeds} seeds unless stated (3. is the first seed's).",
        "",
        f"1. *With the filter the ROV never leaves the band.* Paper case: max violation "
        f"{mm(pv)} mm, in band {fmt(m('paper', 'paper_cbf', 'time_in_band_after_entry'), '.5f')}"
        f". With thrusters and latency (paper_actuated): {mm(av)} mm. Reviewer's conditions: "
        f"{mm(qv)} mm.",
        f"2. *The nominal controller alone does not stay in the cleaning range.* Paper case: "
        f"nominal max violation {mm(nv)} mm, in band "
        f"{fmt(m('paper', 'nominal', 'time_in_band_after_entry'), '.5f')}; paper_actuated: "
        f"{mm(anv)} mm; reviewer's conditions: {mm(qnv)} mm.",
        f"3. *gamma rises and the filter acts more near the surface.* Paper case, filter activity "
        f"deep {act(wp, 'deep')} vs shallow {act(wp, 'shallow')}, mean gamma deep "
        f"{gm(wp, 'deep')} vs shallow {gm(wp, 'shallow')} m/s^2; reviewer's conditions: activity "
        f"{act(wq, 'deep')} vs {act(wq, 'shallow')}, mean gamma {gm(wq, 'deep')} vs "
        f"{gm(wq, 'shallow')} m/s^2.",
        f"4. *This project's sampled-data filter.* Toward the structure / away from it: paper "
        f"case {mm(m('paper', 'sampled_cbf', 'violation_toward_m'))} / "
        f"{mm(m('paper', 'sampled_cbf', 'violation_away_m'))} mm; paper_actuated "
        f"{mm(m('paper_actuated', 'sampled_cbf', 'violation_toward_m'))} / "
        f"{mm(m('paper_actuated', 'sampled_cbf', 'violation_away_m'))} mm; reviewer's conditions "
        f"{mm(m('pattern', 'sampled_cbf', 'violation_toward_m'))} / "
        f"{mm(m('pattern', 'sampled_cbf', 'violation_away_m'))} mm.",
        "",
    ]
    lines += (
        (REPO / "docs" / "results_discussion.md").read_text().splitlines()
        if (REPO / "docs" / "results_discussion.md").exists()
        else []
    )
    args.out_md.parent.mkdir(parents=True, exist_ok=True)
    args.out_md.write_text("\n".join(lines) + "\n")
    print(f"report: wrote {args.out_md}", file=sys.stderr)

    def num(v: Any) -> float:
        return float("nan") if v is None else float(v)

    print(
        f"paper_in_band={num(m('paper', 'paper_cbf', 'time_in_band_after_entry')):.4f} "
        f"nominal_in_band={num(m('paper', 'nominal', 'time_in_band_after_entry')):.4f} "
        f"pattern_nominal_violation_mm={1000 * num(qnv):.2f} "
        f"pattern_paper_violation_mm={1000 * num(qv):.2f} "
        f"graph_max_dx1_m={num(None if not graph or 'error' in graph else graph['max_dx1_m']):.3g}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
