#!/usr/bin/env python3
"""Fault campaign: every fault of docs/reliability.md against the realtime graph, one short run
each, the vehicle state read back from the bag; writes docs/reliability.md (or --report).

    fault_campaign.py [--quick] [--duration-s 22] [--fault-at-s 12] [--out DIR] [--report FILE]
                      [--only NAME ...]

Graph faults (scenarios/paper.yaml, realtime, the fault at --fault-at-s wall seconds after the
simulator started, i.e. ~10 s after the vehicle entered the band): poisoned future stamp on
/rov/odometry, a second /rov/wrench publisher with 1e9 N, the nominal controller SIGSTOPped 2 s,
the observer SIGKILLed, an odometry flood of 2000 msg/s for 2 s, the recorder SIGKILLed. Offline
faults: a damaged bag (32 bytes overwritten, truncated) and bad scenario files (a string for a
number, an empty file, ``control: {}``, the reference outside the band) through run_scenario.py.
``--quick`` runs a representative subset (under 5 minutes). The last line is exactly
``faults=<n> passed=<n> worst_x_m=<f> worst_in_band_after_fault=<f>`` (worst over the graph
faults: the largest x1, the smallest fraction of time in the band after the fault).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import cli, graph_run, ros_environment
from rov_bringup.run_report import write_run_outputs
from rov_msgs_py import conversions, mcap_io, qos, topic_series, topics

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
DELTA_2_M, DELTA_1_M = -0.15, -0.08
QUICK = ("second_wrench_publisher", "controller_sigstop", "recorder_sigkill", "damaged_bag")
QUICK += ("bad_scenario_string", "bad_scenario_empty", "bad_scenario_control", "bad_scenario_ref")


@dataclass
class Outcome:
    name: str
    expected: str
    graph: bool = True
    max_x_m: float | None = None
    in_band_after: float | None = None
    commands: int | None = None
    flags: list[str] = field(default_factory=list)
    bag_readable: bool | None = None
    summary_written: bool | None = None
    passed: bool = False
    note: str = ""


# ------------------------------------------------------------------ injectors (launcher side)
class Publisher:
    """Publishes from the launcher's monitor node in [t0, t1) wall seconds after the start."""

    def __init__(self, topic: str, msg_type: Any, t0: float, t1: float, per_call: int) -> None:
        self.topic, self.msg_type, self.t0, self.t1, self.per_call = (
            topic,
            msg_type,
            t0,
            t1,
            per_call,
        )
        self.pub: Any = None
        self.sent = 0
        self.closed = False

    def message(self, now_ns: int) -> Any:
        raise NotImplementedError

    def __call__(self, group: Any, monitor: Any) -> None:
        t = monitor.realtime_elapsed_s()  # since the simulator's sample 0
        if self.closed or t < self.t0:
            return
        if self.pub is None:
            self.pub = monitor.node.create_publisher(
                self.msg_type, self.topic, qos.to_rclpy(qos.qos_for(self.topic))
            )
        if t >= self.t1:
            monitor.node.destroy_publisher(self.pub)
            self.closed = True
            return
        for _ in range(self.per_call):
            self.pub.publish(self.message(time.time_ns()))
            self.sent += 1


class WrenchAttack(Publisher):
    def __init__(self, t0: float) -> None:
        from geometry_msgs.msg import WrenchStamped

        super().__init__(topics.ROV_WRENCH, WrenchStamped, t0, t0 + 2.0, 2)

    def message(self, now_ns: int) -> Any:
        return conversions.wrench_to_msg(now_ns, np.array([1e9, 0, 0, 0, 0, 0], dtype=float))


class OdometryFlood(Publisher):
    """2000 msg/s (40 per 20 ms launcher loop), stamped 10 s in the past (pure load)."""

    def __init__(self, t0: float) -> None:
        from nav_msgs.msg import Odometry

        super().__init__(topics.ROV_ODOMETRY, Odometry, t0, t0 + 2.0, 40)

    def message(self, now_ns: int) -> Any:
        return conversions.odometry_to_msg(now_ns - 10_000_000_000, np.zeros(6), np.zeros(6))


class FutureStamp(Publisher):
    """A few finite odometry messages stamped 1000 s in the future (a poisoned stamp floor)."""

    def __init__(self, t0: float) -> None:
        from nav_msgs.msg import Odometry

        super().__init__(topics.ROV_ODOMETRY, Odometry, t0, t0 + 0.2, 1)

    def message(self, now_ns: int) -> Any:
        eta = np.array([-0.1, 0, 5.0, 0, 0, 0])
        return conversions.odometry_to_msg(now_ns + 1000 * 1_000_000_000, eta, np.zeros(6))


def at(t: float, fn: Callable[[Any, Any], None]) -> graph_run.RunHooks:
    return graph_run.RunHooks(at_sim_time=[(t, fn)])


def sigstop(node: str, seconds: float, t0: float) -> graph_run.RunHooks:
    state: dict[str, float] = {}

    def loop(group: Any, monitor: Any) -> None:
        t = monitor.realtime_elapsed_s()
        if "stopped" not in state and t >= t0:
            group.nodes[node].popen.send_signal(signal.SIGSTOP)
            state["stopped"] = t
        elif "stopped" in state and "cont" not in state and t >= t0 + seconds:
            group.nodes[node].popen.send_signal(signal.SIGCONT)
            state["cont"] = t

    return graph_run.RunHooks(while_running=loop)


# ------------------------------------------------------------------ reading a run back
def rosbags_readable(bag: Path) -> bool:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        with AnyReader([bag], default_typestore=store) as reader:
            for conn, _t, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
        return True
    except Exception:  # any failure of the third-party reader is "not readable"
        return False


def observe(o: Outcome, out: Path, fault_at_s: float, result: Any) -> dict[str, Any]:
    bag = out / "bag"
    summary_file = out / "summary.json"
    o.summary_written = summary_file.is_file()
    summary = json.loads(summary_file.read_text()) if o.summary_written else {}
    o.bag_readable = bag.is_dir() and rosbags_readable(bag)
    try:
        per = topic_series.load_series(bag, [topics.SIM_GROUND_TRUTH, topics.ROV_WRENCH])
    except (OSError, ValueError) as exc:
        o.note = f"bag: {cli.one_line(exc)}"
        per = {}
    truth = per.get(topics.SIM_GROUND_TRUTH)
    if truth is not None and truth["t_ns"].size:
        t = (truth["t_ns"] - truth["t_ns"][0]) * 1e-9
        x = truth["eta"][:, 0]
        o.max_x_m = float(np.max(x))
        after = x[t >= fault_at_s]
        if after.size:
            o.in_band_after = float(np.mean((after >= DELTA_2_M) & (after <= DELTA_1_M)))
            summary["_max_x_after_fault"] = float(np.max(after))
    wrench = per.get(topics.ROV_WRENCH)
    o.commands = 0 if wrench is None else int(wrench["t_ns"].size)
    for f in summary.get("node_failures") or []:
        o.flags.append(f"{f['node']}:{f['what']}")
    status = summary.get("sim_status") or {}
    for key in ("wrench_refused", "wrench_clipped", "wrench_stale"):
        if status.get(key):
            o.flags.append(f"sim:{key}={status[key]}")
    if status.get("error"):
        o.flags.append("sim:error")
    if summary.get("bag_recovered"):
        o.flags.append("bag_recovered")
    for key, n in (summary.get("invalid_messages") or {}).items():
        o.flags.append(f"invalid:{key}={n}")
    return summary


def x_safe_after(summary: dict[str, Any]) -> bool:
    return summary.get("_max_x_after_fault", -1.0) <= DELTA_1_M


# ------------------------------------------------------------------ the faults
def run_graph_fault(
    name: str, expected: str, out_root: Path, duration_s: float, fault_at_s: float
) -> Outcome:
    o = Outcome(name, expected)
    out = out_root / name
    kwargs: dict[str, Any] = {}
    t = fault_at_s
    if name == "future_stamp":
        kwargs["hooks"] = graph_run.RunHooks(while_running=FutureStamp(t))
    elif name == "second_wrench_publisher":
        kwargs["hooks"] = graph_run.RunHooks(while_running=WrenchAttack(t))
    elif name == "controller_sigstop":
        kwargs["hooks"] = sigstop("nominal_controller", 2.0, t)
    elif name == "observer_sigkill":
        # An outside kill (os.kill), not group.kill, which marks the exit as the launcher's own.
        kwargs["hooks"] = at(
            t, lambda g, m: os.kill(g.nodes["disturbance_observer"].pid, signal.SIGKILL)
        )
    elif name == "odometry_flood":
        kwargs["hooks"] = graph_run.RunHooks(while_running=OdometryFlood(t))
    elif name == "recorder_sigkill":
        kwargs["hooks"] = at(t, lambda g, m: g.kill("recorder"))
    else:
        raise ValueError(f"unknown fault {name!r}")
    domain = ros_environment.pick_domain_id()
    result = graph_run.run_graph(
        PAPER, out, mode="realtime", duration_s=duration_s, domain_id=domain, **kwargs
    )
    write_run_outputs(result, out, runner="graph_realtime", figures=False)
    summary = observe(o, out, fault_at_s, result)
    status = summary.get("sim_status") or {}
    base = bool(o.summary_written) and o.max_x_m is not None and o.max_x_m < 1.0
    safe = x_safe_after(summary)
    flagged = {f.split(":")[0] for f in o.flags}
    if name == "second_wrench_publisher":
        o.passed = (
            base and safe and bool(status.get("foreign_wrench_publishers")) and bool(o.bag_readable)
        )
    elif name == "controller_sigstop":
        o.passed = base and safe and "nominal_controller" in flagged
    elif name == "observer_sigkill":
        o.passed = base and safe and "disturbance_observer" in flagged and bool(o.bag_readable)
    elif name == "recorder_sigkill":
        o.passed = base and "recorder" in flagged and "bag_recovered" in o.flags
        o.passed = o.passed and bool(o.bag_readable)
    else:  # future_stamp, odometry_flood: nothing may change for the vehicle
        o.passed = base and safe and bool(o.bag_readable) and (o.in_band_after or 0) > 0.9
    o.note = (o.note + " " + "; ".join(result.failures)).strip()
    return o


def damaged_bag(source_bag: Path, out_root: Path) -> Outcome:
    o = Outcome(
        "damaged_bag",
        "plot_run: one-line error, exit 2; recover_bag salvages a readable bag",
        graph=False,
    )
    work = out_root / "damaged_bag"
    shutil.rmtree(work, ignore_errors=True)
    shutil.copytree(source_bag, work / "bag")
    mcap = mcap_io.find_mcap(work / "bag")
    size = mcap.stat().st_size
    with open(mcap, "r+b") as f:
        f.seek(size // 2)
        f.write(b"\xa5" * 32)
        f.truncate(int(size * 0.8))
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "plot_run.py"), str(work / "bag"), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    one = done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    try:
        report = mcap_io.recover_bag(work / "bag", work / "recovered")
        o.flags.append(f"recovered {report.recovered} msgs")
        o.bag_readable = rosbags_readable(work / "recovered")
    except (OSError, ValueError) as exc:
        o.note = f"recover: {cli.one_line(exc)}"
        o.bag_readable = False
    o.summary_written = None
    o.passed = one and bool(o.bag_readable)
    o.note = (o.note + f" plot_run exit {done.returncode}: {done.stderr.strip()[:160]}").strip()
    return o


def bad_scenarios(out_root: Path) -> list[Outcome]:
    text = PAPER.read_text()
    cases = {
        "bad_scenario_string": text.replace("duration_s: 250.0", 'duration_s: "long"'),
        "bad_scenario_empty": "",
        "bad_scenario_control": text[: text.index("\ncontrol:")] + "\ncontrol: {}\n",
        "bad_scenario_ref": text.replace("  surge_m: -0.1", "  surge_m: 0.3"),
    }
    outcomes = []
    for name, body in cases.items():
        o = Outcome(name, "run_scenario: one stderr line naming the key/file, exit 2", graph=False)
        path = out_root / f"{name}.yaml"
        path.write_text(body)
        cmd = [sys.executable, str(REPO / "scripts" / "run_scenario.py"), str(path), "--quiet"]
        cmd += ["--out", str(out_root / f"{name}_run")]
        done = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=120,
        )
        lines = done.stderr.strip().splitlines()
        o.passed = done.returncode == 2 and len(lines) == 1
        o.note = f"exit {done.returncode}: {lines[0] if lines else ''}"
        outcomes.append(o)
    return outcomes


EXPECTED = {
    "future_stamp": "rejected by the nodes; control unchanged, vehicle in band",
    "second_wrench_publisher": "simulator follows the filter's stream (writer sequence number)"
    " and refuses the foreign writer's messages (flagged), clips to 500 N; vehicle in band",
    "controller_sigstop": "filter's stale safe command; launcher flags nominal_controller silent",
    "observer_sigkill": "launcher flags the observer, stops cleanly, summary and bag",
    "odometry_flood": "stale-stamped flood rejected; 15 Hz control keeps up, vehicle in band",
    "recorder_sigkill": "launcher flags the recorder; .part recovered; summary from it",
}
GRAPH_FAULTS = tuple(EXPECTED)


def fmt(v: Any, spec: str = ".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def write_report(path: Path, outcomes: list[Outcome], args: Any, wall_s: float) -> None:
    rows = [
        "| fault | expected | max x [m] | in band after fault | commands | flags |"
        " bag readable (rosbags) | summary | pass |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        flags = ", ".join(o.flags) or "-"
        rows.append(
            f"| {o.name} | {o.expected} | {fmt(o.max_x_m)} | {fmt(o.in_band_after)} |"
            f" {fmt(o.commands)} | {flags} | {fmt(o.bag_readable)} | {fmt(o.summary_written)} |"
            f" {'PASS' if o.passed else 'FAIL'} |"
        )
    notes = [f"- **{o.name}**: {o.note}" for o in outcomes if o.note]
    text = f"""# Reliability: the fault campaign

Generated by `scripts/fault_campaign.py{" --quick" if args.quick else ""}` on
{time.strftime("%Y-%m-%d %H:%M")} ({wall_s:.0f} s wall, 2 shared cores). Graph faults: the paper's
case (`scenarios/paper.yaml`) in realtime mode, {args.duration_s:.0f} s runs, the fault at
{args.fault_at_s:.0f} s after the simulator started (the vehicle is in the band by ~3 s), the
vehicle state (`/sim/ground_truth` x1) read back from the bag. "in band after fault" is the
fraction of recorded truth samples after the fault inside [-0.15, -0.08] m; a pass also needs
x1 <= -0.08 m (never on the structure side) after the fault where the fault lets the run go on.
Offline faults run the scripts on damaged input. Re-run with `scripts/fault_campaign.py`.

{chr(10).join(rows)}

Notes (launcher failures as recorded in summary.json `graph_failures`):

{chr(10).join(notes)}

What the campaign does not show: it runs one seed per fault on a loaded 2-core machine, so
timing-dependent outcomes (the SIGSTOP and flood cases) can differ between runs; the command
integrity check attributes each /rov/wrench to the stream it followed before the foreign writer
appeared (the DDS writer's sequence number; rclpy 7.1 gives no writer id), which stops an
accidental second publisher but not one that imitates the stream: only SROS2 / DDS security
does (docs/running.md).
"""
    path.write_text(text)


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="representative subset, < 5 min")
    p.add_argument("--duration-s", type=float, default=22.0)
    p.add_argument("--fault-at-s", type=float, default=12.0)
    p.add_argument("--out", type=Path, default=None, help="run directories (default: a tmp dir)")
    p.add_argument("--report", type=Path, default=REPO / "docs" / "reliability.md")
    p.add_argument("--only", nargs="+", default=None, help="fault names to run")
    args = p.parse_args(argv)
    if not 0 < args.fault_at_s < args.duration_s:
        p.error("--fault-at-s must lie inside (0, --duration-s)")
    if not PAPER.is_file():
        raise FileNotFoundError(f"{PAPER}: missing")
    every = (*GRAPH_FAULTS, "damaged_bag", *(n for n in QUICK if n.startswith("bad_")))
    names = list(args.only or (QUICK if args.quick else every))
    unknown = [n for n in names if n not in every]
    if unknown:
        p.error(f"--only: unknown fault(s) {', '.join(unknown)}; known: {', '.join(every)}")
    out_root = args.out or Path(tempfile.mkdtemp(prefix="fault_campaign_"))
    out_root.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    wall0 = time.monotonic()
    outcomes: list[Outcome] = []
    for name in names:
        if name in GRAPH_FAULTS:
            print(f"fault {name} ...", file=sys.stderr, flush=True)
            o = run_graph_fault(name, EXPECTED[name], out_root, args.duration_s, args.fault_at_s)
            outcomes.append(o)
            print(
                f"  {'PASS' if o.passed else 'FAIL'} max_x={fmt(o.max_x_m)} "
                f"in_band_after={fmt(o.in_band_after)} flags={o.flags}",
                file=sys.stderr,
                flush=True,
            )
    if "damaged_bag" in names:
        bags = [out_root / n / "bag" for n in GRAPH_FAULTS if (out_root / n / "bag").is_dir()]
        bags = [b for b in bags if (b / "metadata.yaml").is_file()]
        if not bags:  # a nominal run to damage
            result = graph_run.run_graph(
                PAPER, out_root / "nominal", mode="realtime", duration_s=8.0
            )
            bags = [result.bag_dir]
        outcomes.append(damaged_bag(bags[0], out_root))
    if any(n.startswith("bad_") for n in names):
        outcomes += [o for o in bad_scenarios(out_root) if o.name in names]
    wall = time.monotonic() - wall0
    write_report(args.report, outcomes, args, wall)
    graph = [o for o in outcomes if o.graph]
    xs = [o.max_x_m for o in graph if o.max_x_m is not None]
    bands = [o.in_band_after for o in graph if o.in_band_after is not None]
    passed = sum(o.passed for o in outcomes)
    print(f"wrote {args.report}; runs in {out_root}", file=sys.stderr)
    print(
        f"faults={len(outcomes)} passed={passed} "
        f"worst_x_m={max(xs) if xs else float('nan'):.4f} "
        f"worst_in_band_after_fault={min(bands) if bands else float('nan'):.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
