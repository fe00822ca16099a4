#!/usr/bin/env python3
"""Run a scenario through the ROS 2 node graph, one OS process per node, recorded to MCAP.

    run_scenario.py SCENARIO.yaml [--mode lockstep|realtime] [--out DIR] [--seed N]
                    [--duration-s T] [--domain-id D] [--no-figures]

Leaves in DIR: ``scenario.yaml`` (the exact scenario, overrides applied), ``params/<node>.yaml``
(the ROS params files), ``logs/<node>.log``, ``bag/`` (rosbag2 MCAP + metadata.yaml),
``summary.json`` and ``timeseries.npz`` computed from the bag, and the Fig. 2/3/4 PNGs.
Exit code 0 when every node lived to the end and the outputs were written, 1 otherwise, 130
on Ctrl-C. See docs/running.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rov_bringup import graph_run, params_files
from rov_bringup.bag_series import write_outputs
from rov_msgs_py import mcap_io


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("scenario", type=Path, help="scenario YAML (scenarios/*.yaml)")
    p.add_argument("--mode", choices=params_files.TIME_MODES, default="lockstep")
    p.add_argument(
        "--out", type=Path, default=None, help="output directory (default runs/<name>_<time>)"
    )
    p.add_argument("--seed", type=int, default=None, help="override the scenario seed")
    p.add_argument("--duration-s", type=float, default=None, help="override the scenario duration")
    p.add_argument(
        "--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free random one)"
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.seed is not None and args.seed < 0:
        p.error(f"--seed = {args.seed}: must be >= 0")
    if args.duration_s is not None and not args.duration_s > 0:
        p.error(f"--duration-s = {args.duration_s}: must be > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = args.out or Path("runs") / f"{args.scenario.stem}_{time.strftime('%Y%m%d_%H%M%S')}"
    try:
        result = graph_run.run_graph(
            args.scenario,
            out,
            mode=args.mode,
            seed=args.seed,
            duration_s=args.duration_s,
            domain_id=args.domain_id,
            progress=not args.quiet,
        )
    except (ValueError, FileExistsError) as exc:  # a user error: one line, nothing started
        print(f"run_scenario: {exc}", file=sys.stderr)
        return 2
    # A recorder that had to be killed leaves only its .part file: recover what it wrote.
    try:
        report = mcap_io.ensure_bag_closed(result.bag_dir)
    except (FileNotFoundError, ValueError) as exc:
        report = None
        print(f"bag: {exc}", file=sys.stderr)
    if report is not None:
        print(f"bag recovered: {report.line()}", file=sys.stderr)
    print(f"domain {result.domain_id}; logs in {out / 'logs'}", file=sys.stderr)
    for name, cpu in result.cpu.items():
        print(
            f"  {name:<11} exit {result.exit_codes[name]!s:>4}  cpu {cpu['total_s']:7.2f} s",
            file=sys.stderr,
        )
    if not result.bag_dir.joinpath("metadata.yaml").is_file():
        print("no closed bag was written: " + "; ".join(result.failures), file=sys.stderr)
        return 130 if "interrupted (Ctrl-C)" in result.failures else 1
    summary = write_outputs(
        result.bag_dir,
        result.scenario_file,
        out,
        runner=f"graph_{args.mode}",
        extra={
            "graph_ok": result.ok,
            "graph_failures": result.failures,
            "node_exit_codes": result.exit_codes,
            "node_cpu_s": {n: round(c["total_s"], 3) for n, c in result.cpu.items()},
            "ros_domain_id": result.domain_id,
        },
        figures=not args.no_figures,
    )
    keys = ("t_enter_s", "time_in_band_after_entry", "max_violation_m", "rms_error_m")
    keys += ("filter_active_fraction", "missed_deadlines", "realtime_factor")
    print(json.dumps({k: summary.get(k) for k in keys}, indent=1))
    print(f"wrote {out}", file=sys.stderr)
    if not result.ok:
        print("FAILED: " + "; ".join(result.failures), file=sys.stderr)
        return 130 if "interrupted (Ctrl-C)" in result.failures else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
