#!/usr/bin/env python3
"""Run a scenario through the ROS 2 node graph, one OS process per node, recorded to MCAP.

    run_scenario.py SCENARIO.yaml [--mode lockstep|realtime] [--out DIR] [--seed N]
                    [--duration-s T] [--domain-id D] [--no-figures]

Leaves in DIR: ``scenario.yaml`` (the exact scenario, overrides applied), ``params/<node>.yaml``
(the ROS params files), ``logs/<node>.log``, ``bag/`` (rosbag2 MCAP + metadata.yaml),
``summary.json`` and ``timeseries.npz`` computed from the bag, and the Fig. 2/3/4 PNGs.
Exit code 0 when every node lived to the end and the outputs were written, 1 otherwise, 130
on Ctrl-C, 143 on SIGTERM (both a clean stop with the summary written), 2 on a user error (one
line on stderr). See docs/running.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rov_bringup import cli, graph_run, params_files
from rov_bringup.run_report import write_run_outputs
from rov_msgs_py import topics


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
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
    p.add_argument(
        "--namespace",
        default="",
        help="ROS namespace of the whole graph (default '/': the contract names as they are)",
    )
    p.add_argument(
        "--compose",
        action="store_true",
        help="run the six nodes besides the recorder in ONE process on one EventsExecutor"
        " (default: one process per node, for realtime and fault isolation)",
    )
    p.add_argument(
        "--vehicle-mode",
        action="store_true",
        help="lock_envelope on every node: no run-time set of a safety-envelope parameter (band"
        " edges, thrust limits, decay rates, gains, error bounds), tightenings included; without"
        " DDS security any process on the domain can call the parameter services",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.seed is not None and args.seed < 0:
        p.error(f"--seed = {args.seed}: must be >= 0")
    if args.duration_s is not None and not args.duration_s > 0:
        p.error(f"--duration-s = {args.duration_s}: must be > 0")
    try:
        topics.validate_namespace(args.namespace)
    except ValueError as exc:
        p.error(f"--{exc}")
    return args


def _exit_code(result: graph_run.GraphRunResult) -> int:
    if result.interrupted_by == "SIGINT":
        return 130
    if result.interrupted_by == "SIGTERM":
        return 143
    return 0 if result.ok else 1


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
            namespace=args.namespace,
            compose=args.compose,
            vehicle_mode=args.vehicle_mode,
        )
    except (ValueError, FileExistsError, FileNotFoundError) as exc:  # a user error: one line
        print(f"run_scenario: {cli.one_line(exc)}", file=sys.stderr)
        return 2
    # The failure first, before any post-processing can fail or take long.
    if not result.ok:
        print("FAILED: " + "; ".join(result.failures), file=sys.stderr, flush=True)
    print(f"domain {result.domain_id}; logs in {out / 'logs'}", file=sys.stderr)
    for name, cpu in result.cpu.items():
        print(
            f"  {name:<11} exit {result.exit_codes[name]!s:>4}  cpu {cpu['total_s']:7.2f} s",
            file=sys.stderr,
        )
    for name, cpu_s in result.cpu_callbacks.items():  # --compose: inside the composed process
        print(f"    {name:<20} callbacks cpu {cpu_s:7.2f} s", file=sys.stderr)
    summary, processed = write_run_outputs(
        result, out, runner=f"graph_{args.mode}", figures=not args.no_figures
    )
    if not processed:
        return _exit_code(result) or 1
    keys = ("t_enter_s", "time_in_band_after_entry", "max_violation_m", "rms_error_m")
    keys += ("filter_active_fraction", "missed_deadlines", "realtime_factor")
    print(json.dumps({k: summary.get(k) for k in keys}, indent=1))
    print(f"wrote {out}", file=sys.stderr)
    if not result.ok:
        print("FAILED: " + "; ".join(result.failures), file=sys.stderr)
    return _exit_code(result)


if __name__ == "__main__":
    sys.exit(cli.run(main))
