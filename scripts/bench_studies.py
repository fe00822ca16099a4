#!/usr/bin/env python3
"""Study throughput on a Dask cluster of separate processes: the quick sweep's runs per minute
with 1, 2 and 4 workers.

For each worker count it starts ``dask scheduler`` and that many ``dask worker`` processes on
127.0.0.1 (rov_bringup.dask_cli.LoopbackCluster: the command line a cluster of several machines
runs, docs/studies.md), runs ``scripts/sweep.py --quick --scheduler tcp://...`` into a fresh
output directory (so every run executes), reads the sweep's own ``runs_per_min`` (runs over the
wall time from the first submission to the last result, the workers' start-up included) and stops
the processes. The last line is

    runs_per_min_1=<x> runs_per_min_2=<y> runs_per_min_4=<z>

Throughput depends on the cores free while it runs: say what else was running when quoting it.

Usage: bench_studies.py [--workers 1,2,4] [--out DIR]
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def sweep_runs_per_min(address: str, out: Path) -> float:
    """The quick sweep through the scheduler at ``address``; its runs_per_min."""
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "sweep.py"), "--quick", "--no-progress",
         "--scheduler", address, "--out", str(out)],
        cwd=REPO, env=dict(os.environ), capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"sweep failed: {done.stderr[-2000:]}")
    last = done.stdout.strip().splitlines()[-1]
    return float(dict(p.split("=", 1) for p in last.split())["runs_per_min"])


def main() -> int:
    from rov_bringup import cli
    from rov_bringup.dask_cli import LoopbackCluster

    ap = cli.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", default="1,2,4", help="worker counts (comma list)")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here (default: temp)")
    args = ap.parse_args()
    try:
        counts = [int(x) for x in args.workers.split(",") if x.strip()]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise ValueError(f"--workers {args.workers!r}: must be a comma list of counts >= 1")
    root = args.out or Path(tempfile.mkdtemp(prefix="bench_studies_"))
    rates = {}
    try:
        for n in counts:
            with LoopbackCluster(n, root / f"cluster_{n}") as cluster:
                rates[n] = sweep_runs_per_min(cluster.address, root / f"sweep_{n}")
            print(f"{n} worker(s): {rates[n]:.2f} runs/min (18 runs of the quick sweep)")
    finally:
        if args.out is None:
            shutil.rmtree(root, ignore_errors=True)
    print(" ".join(f"runs_per_min_{n}={rates[n]:.2f}" for n in counts))
    return 0


if __name__ == "__main__":
    from rov_bringup import cli

    sys.exit(cli.run(main))
