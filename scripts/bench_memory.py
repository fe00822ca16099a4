#!/usr/bin/env python3
"""Memory of the realtime graph: RSS growth of every node process over one run.

    bench_memory.py [--scenario scenarios/paper.yaml] [--duration-s 60] [--settle-s 10]
                    [--out DIR]

The paper's case runs against the wall clock (realtime mode, every contract topic recorded) for
``--duration-s``; once a second the resident set size (VmRSS) of every node process is read from
/proc. After ``--settle-s`` (imports, DDS discovery, first allocations) a least-squares line
through each node's samples gives its growth rate in KB/s. A leak shows as a steady slope: the
rclpy wake-up leak fixed in ``rov_msgs_py.node_runtime.spin_until_done`` grew the simulator by
about 20 KB/s; allocator noise without a leak is a few KB/s over windows of tens of seconds.
The exact, deterministic check of that fix is the pending-callback count in
tests/test_msgs_node_runtime.py; this script is the measurement, not a pass/fail test.

The last line is exactly ``max_rss_growth_kb_per_s=<x> node=<name>``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import cli

REPO = Path(__file__).resolve().parents[1]


def rss_kb(pid: int) -> int | None:
    """VmRSS of a process in KB, None once it is gone."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def growth_kb_per_s(samples: list[tuple[float, int]]) -> float:
    """Least-squares slope of RSS over time (KB/s); NaN with fewer than three samples."""
    if len(samples) < 3:
        return float("nan")
    t = np.array([s[0] for s in samples])
    kb = np.array([s[1] for s in samples], dtype=float)
    return float(np.polyfit(t - t[0], kb, 1)[0])


def main() -> int:
    ap = cli.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "paper.yaml"))
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--settle-s", type=float, default=10.0)
    ap.add_argument("--out", default=None, help="run directory (default: a temporary one)")
    args = ap.parse_args()
    if not args.duration_s > args.settle_s + 5.0:
        ap.error("--duration-s must exceed --settle-s by more than 5 s")
    if args.settle_s < 0.0:
        ap.error("--settle-s must be >= 0")

    from rov_bringup import graph_run

    series: dict[str, list[tuple[float, int]]] = {}
    t_start: list[float] = []

    def sample(group: Any, _monitor: Any) -> None:
        now = time.monotonic()
        if not t_start:
            t_start.append(now)
        if now - t_start[0] < args.settle_s:
            return
        for name, proc in group.nodes.items():
            samples = series.setdefault(name, [])
            if proc.alive and (not samples or now - samples[-1][0] >= 1.0):
                kb = rss_kb(proc.pid)
                if kb is not None:
                    samples.append((now, kb))

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_memory_"))
    result = graph_run.run_graph(
        args.scenario,
        out,
        mode="realtime",
        duration_s=args.duration_s,
        hooks=graph_run.RunHooks(while_running=sample),
    )
    if not result.ok:
        print(f"bench_memory: the graph run failed: {result.failures}", file=sys.stderr)
        return 1
    rates = {name: growth_kb_per_s(s) for name, s in sorted(series.items())}
    print(f"{'node':<22} {'samples':>7} {'rss_end_kb':>10} {'growth_kb_per_s':>15}")
    for name, rate in rates.items():
        s = series[name]
        print(f"{name:<22} {len(s):>7d} {s[-1][1] if s else 0:>10d} {rate:>15.2f}")
    finite = {n: r for n, r in rates.items() if np.isfinite(r)}
    if not finite:
        print("bench_memory: no RSS samples after the settle time", file=sys.stderr)
        return 1
    worst = max(finite, key=lambda n: finite[n])
    print(f"max_rss_growth_kb_per_s={finite[worst]:.2f} node={worst}")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
