"""Run a scenario through the ROS 2 node graph, one OS process per node, recorded to MCAP.

    run_scenario SCENARIO [--mode lockstep|realtime] [--out DIR] [--seed N] [--duration-s T]
                 [--domain-id D] [--namespace NS] [--compose] [--vehicle-mode] [--live-view [PORT]]
                 [--live-view-host HOST] [--live-view-topics T ...] [--prepare-only]
                 [--no-figures] [--quiet]

SCENARIO is a scenario file or the name of one the package installs (paper, paper_actuated).
Leaves in DIR: ``scenario.yaml`` (the exact scenario, overrides applied), ``params/<node>.yaml``
(the ROS params files), ``logs/<node>.log``, ``bag/`` (rosbag2 MCAP + metadata.yaml),
``summary.json`` and ``timeseries.npz`` computed from the bag, and the Fig. 2/3/4 PNGs.
``--live-view`` serves the graph to Foxglove while it runs; ``--prepare-only`` writes only
scenario.yaml and params/ and prints the ``ros2 launch`` command that starts the same graph.
Exit code 0 when every node lived to the end and the outputs were written, 1 otherwise, 130
on Ctrl-C, 143 on SIGTERM (both a clean stop with the summary written), 2 on a user error (one
line on stderr). See docs/running.md and docs/ros_tools.md.

Also ``scripts/run_scenario.py`` and ``ros2 run rov_bringup run_scenario``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rov_msgs_py import topics

from rov_bringup import cli, graph_run, live_view, params_files
from rov_bringup.run_report import write_run_outputs


def resolve_scenario(given: Path) -> Path:
    """A scenario file, or the name of a scenario the package installs
    (``share/rov_bringup/config/<name>/scenario.yaml``: ``paper``, ``paper_actuated``), so that
    ``ros2 run rov_bringup run_scenario paper`` works from any directory."""
    if given.exists() or given.suffix or len(given.parts) != 1:
        return given
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # pragma: no cover - the ament index is part of the ROS environment
        return given
    try:
        shipped = Path(get_package_share_directory("rov_bringup")) / "config" / str(given)
    except PackageNotFoundError:
        return given
    return shipped / "scenario.yaml" if (shipped / "scenario.yaml").is_file() else given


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
    p.add_argument(
        "--live-view",
        type=int,
        nargs="?",
        const=live_view.DEFAULT_PORT,
        default=None,
        metavar="PORT",
        help="serve every graph topic over the Foxglove WebSocket protocol on PORT"
        f" (default {live_view.DEFAULT_PORT}) while the run goes on (docs/ros_tools.md)",
    )
    p.add_argument(
        "--live-view-host",
        default=live_view.DEFAULT_HOST,
        help=f"address the live view binds (default {live_view.DEFAULT_HOST}: this machine only)",
    )
    p.add_argument(
        "--live-view-topics",
        nargs="+",
        default=None,
        metavar="TOPIC",
        help="serve only these topics (contract names, /diagnostics, /rosout, or name:pkg/msg/T)",
    )
    p.add_argument(
        "--prepare-only",
        action="store_true",
        help="write OUT/scenario.yaml and OUT/params/ and stop (for ros2 launch;"
        " docs/ros_tools.md)",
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
    if args.live_view is not None:
        try:
            live_view.check_port(args.live_view)
            live_view.check_host(args.live_view_host)
        except ValueError as exc:
            p.error(f"--live-view {args.live_view} --live-view-host {args.live_view_host}: {exc}")
        if args.live_view_topics:
            try:
                live_view.channel_specs(args.live_view_topics, args.namespace)
            except (ValueError, OSError) as exc:
                p.error(f"--live-view-topics: {cli.one_line(exc)}")
        problem = live_view.port_problem(args.live_view_host, args.live_view)
        if problem:
            p.error(f"--live-view {args.live_view}: {problem}")
    elif args.live_view_topics or args.live_view_host != live_view.DEFAULT_HOST:
        p.error("--live-view-topics / --live-view-host: only with --live-view")
    args.scenario = resolve_scenario(args.scenario)
    return args


def _exit_code(result: graph_run.GraphRunResult) -> int:
    if result.interrupted_by == "SIGINT":
        return 130
    if result.interrupted_by == "SIGTERM":
        return 143
    return 0 if result.ok else 1


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    stem = (
        args.scenario.parent.name if args.scenario.name == "scenario.yaml" else args.scenario.stem
    )
    out = args.out or Path("runs") / f"{stem}_{time.strftime('%Y%m%d_%H%M%S')}"
    if args.prepare_only:
        try:
            _scenario, scenario_file, files = graph_run.prepare_run(
                args.scenario,
                out,
                args.mode,
                args.seed,
                args.duration_s,
                None,
                args.namespace,
                vehicle_mode=args.vehicle_mode,
            )
        except (ValueError, FileNotFoundError) as exc:
            print(f"run_scenario: {cli.one_line(exc)}", file=sys.stderr)
            return 2
        params_dir = files["simulator"].parent.resolve()
        launch = "vehicle_ns" if args.namespace else "sim_graph"
        ns_arg = f" namespace:={args.namespace}" if args.namespace else ""
        print(f"wrote {scenario_file} and {params_dir}/", file=sys.stderr)
        print(
            f"ros2 launch rov_bringup {launch}.launch.xml{ns_arg} params_dir:={params_dir}"
            f" output_dir:={out.resolve()}"
        )
        return 0
    live = None
    if args.live_view is not None:
        live = graph_run.LiveView(
            args.live_view, args.live_view_host, tuple(args.live_view_topics or ())
        )
        where = (
            f"ws://{args.live_view_host}:{args.live_view}"
            if args.live_view
            else f"ws://{args.live_view_host}:<any free port, written to {out / 'live_view_port'}>"
        )
        print(
            f"live view: {where} (Foxglove: Open connection > Foxglove WebSocket; layout"
            " share/rov_bringup/foxglove/rov_layout.json)",
            file=sys.stderr,
        )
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
            live=live,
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


def entry() -> None:
    """Console script ``run_scenario`` (``ros2 run rov_bringup run_scenario ...``)."""
    sys.exit(cli.run(main))


if __name__ == "__main__":
    entry()
