#!/usr/bin/env python3
"""Benchmark the node graph: lockstep speed, realtime sensor-to-wrench latency, per-node CPU.

    bench_graph.py [--scenario scenarios/paper.yaml] [--lockstep-s 60] [--realtime-s 60]
                   [--out DIR]

1. Lockstep, twice: the scenario through the whole graph for ``--lockstep-s`` simulated seconds
   (the paper's case is 250 s; 60 s by default to keep the benchmark short), every contract
   topic recorded, default fidelity; once composed (``--compose``: six nodes in one process on
   one EventsExecutor, the recorder its own process) and once one process per node. Realtime
   factor = simulated seconds / wall seconds as the simulator measures it (first sample to
   last).
2. Realtime: the graph against the wall clock for ``--realtime-s``, and in the same run a bare
   relay chain of the same hop count (source -> relay -> relay -> relay, trivial rclpy nodes, one
   process each, same QoS and message types; written the plain rclpy way, with message objects,
   while the graph's nodes publish bytes and read CDR views: about 0.1 ms of its 2.3 ms median
   is that conversion). Latency of a sample = arrival of the /rov/wrench
   stamped t at this process - arrival of the /rov/odometry stamped t at this process (both
   measured on one steady clock, so neither clock offsets nor the stamping clock enter);
   likewise /bench/wrench - /bench/odometry for the bare chain.
3. CPU: user + system seconds of every node process (rusage at reaping, /proc while running),
   printed as ms per sample, in total and after sample 0 (the steady state); composed, each
   node's callback CPU (thread CPU clock around every callback) and the remainder of the process
   (executor + middleware, ``executor``); in realtime, every process's steady CPU per sample with
   the bare relays' beside it (what a trivial rclpy node costs per hop on this machine).

The last line is exactly
``composed_lockstep_rtf=<x> processes_lockstep_rtf=<y> latency_p99_over_bare=<z>``.
This module is also the relay/source node of the bare chain (``--relay`` / ``--source``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rov_bringup import cli

SCRIPTS = Path(__file__).resolve().parent
REPO = SCRIPTS.parent
BARE_TOPICS = ("/bench/odometry", "/bench/hop1", "/bench/hop2", "/bench/wrench")


# ---------------------------------------------------------------- bare chain nodes
def _relay_main(role: str) -> int:
    """Source (15 Hz Odometry stamped with the system clock) or relay (copy the stamp on)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rov_msgs_py import conversions, qos

    rclpy.init(args=sys.argv)
    node = rclpy.create_node(f"bench_{role}")
    node.declare_parameter("in_topic", "")
    node.declare_parameter("out_topic", "")
    node.declare_parameter("rate_hz", 15.0)
    p_in = node.get_parameter("in_topic").value
    p_out = node.get_parameter("out_topic").value
    q = qos.to_rclpy(qos.SENSOR)
    if role == "source":
        pub = node.create_publisher(Odometry, p_out, q)
        eta, nu = np.zeros(6), np.zeros(6)

        def tick() -> None:
            pub.publish(conversions.odometry_to_msg(node.get_clock().now().nanoseconds, eta, nu))

        node.create_timer(1.0 / node.get_parameter("rate_hz").value, tick)
    else:
        pub = node.create_publisher(WrenchStamped, p_out, q)
        in_type = Odometry if p_in == BARE_TOPICS[0] else WrenchStamped
        tau = np.zeros(6)

        def relay(msg: object) -> None:
            # Same work shape as a control node: read the stamp, convert, publish stamped.
            pub.publish(conversions.wrench_to_msg(conversions.stamp_ns(msg), tau))

        node.create_subscription(in_type, p_in, relay, q)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, Exception):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


# ---------------------------------------------------------------- measurement
class LatencyProbe:
    """Arrival times (steady clock, ns) by stamp on the four measured topics."""

    def __init__(self) -> None:
        self.arrivals: dict[str, dict[int, int]] = {}
        self.ready = False

    def __call__(self, group: object, monitor: object) -> None:
        if self.ready:
            return
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rov_msgs_py import conversions, qos, topics

        node = monitor.node  # type: ignore[attr-defined]
        for topic, kind in (
            (topics.ROV_ODOMETRY, Odometry),
            (topics.ROV_WRENCH, WrenchStamped),
            (BARE_TOPICS[0], Odometry),
            (BARE_TOPICS[-1], WrenchStamped),
        ):
            table = self.arrivals.setdefault(topic, {})

            def cb(msg: object, table: dict[int, int] = table) -> None:
                table.setdefault(conversions.stamp_ns(msg), time.perf_counter_ns())

            node.create_subscription(kind, topic, cb, qos.to_rclpy(qos.SENSOR))
        self.ready = True

    def window_ns(self, topic: str) -> tuple[int, int]:
        v = list(self.arrivals.get(topic, {}).values())
        return (min(v), max(v)) if v else (0, -1)

    def latencies_ms(self, src: str, dst: str, window: tuple[int, int]) -> np.ndarray:
        """Latencies of the samples whose source arrived inside ``window`` (steady ns): both
        chains are compared over the same stretch of wall time, the graph's running phase."""
        a, b = self.arrivals.get(src, {}), self.arrivals.get(dst, {})
        common = sorted(t for t in set(a) & set(b) if window[0] <= a[t] <= window[1])
        return np.array([(b[t] - a[t]) * 1e-6 for t in common])


class StartCpu:
    """CPU seconds of every graph process at the first /clock (sample 0; in realtime, once
    ``ready()`` says both chains deliver), read from /proc: the CPU after it is the steady
    state, without imports, construction and discovery."""

    def __init__(self, ready: Callable[[], bool] | None = None) -> None:
        self.at_start: dict[str, float] | None = None
        self.at_ns = 0  # perf_counter_ns when at_start was read
        self.ready = ready

    def __call__(self, group: object, monitor: object) -> None:
        from rov_bringup.processes import proc_cpu_seconds

        if self.at_start is not None:
            return
        if self.ready is None and monitor.snapshot().clock_count == 0:  # type: ignore[attr-defined]
            return
        if self.ready is not None and not self.ready():
            return
        self.at_ns = time.perf_counter_ns()
        self.at_start = {}
        for name, proc in group.nodes.items():  # type: ignore[attr-defined]
            cpu = proc_cpu_seconds(proc.pid) if proc.alive else None
            if cpu is not None:
                self.at_start[name] = sum(cpu)


def _stats(x: np.ndarray) -> dict[str, float]:
    if x.size == 0:
        return {"n": 0, "median_ms": float("nan"), "p99_ms": float("nan")}
    return {
        "n": int(x.size),
        "median_ms": float(np.median(x)),
        "p99_ms": float(np.percentile(x, 99)),
        "max_ms": float(np.max(x)),
    }


def _sample_rate_hz(scenario_file: Path) -> float:
    from rov_bringup.scenario import load_scenario

    return float(load_scenario(scenario_file).timing.sample_rate_hz)


def _per_sample(cpu_s: dict[str, float], samples: int) -> dict[str, float]:
    """CPU seconds -> ms per sample (nan without samples)."""
    return {n: round(1e3 * c / samples, 3) if samples else float("nan") for n, c in cpu_s.items()}


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--scenario", type=Path, default=REPO / "scenarios" / "paper.yaml")
    p.add_argument("--lockstep-s", type=float, default=60.0)
    # 60 s = 900 samples: a p99 has 9 samples above it (3 of 320 in 20 s, where single runs of
    # the same code gave ratios from 1.1 to 2.1; docs/executors.md).
    p.add_argument("--realtime-s", type=float, default=60.0)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument(
        "--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one)"
    )
    p.add_argument("--relay", choices=("source", "relay"), help=argparse.SUPPRESS)
    args, _ros = p.parse_known_args(argv)
    if args.relay:
        return _relay_main(args.relay)
    for opt, value in (("--lockstep-s", args.lockstep_s), ("--realtime-s", args.realtime_s)):
        if not value > 0:
            p.error(f"{opt} = {value}: must be > 0")
    from rov_bringup import graph_run
    from rov_msgs_py import topics

    out = args.out or Path(tempfile.mkdtemp(prefix="bench_graph_"))
    report: dict[str, object] = {"machine_cpus": os.cpu_count()}

    report["load_average_start"] = os.getloadavg()
    # 1. lockstep, composed and one process per node
    rtf: dict[str, float] = {}
    lock_ok = True
    for label, compose in (("composed", True), ("processes", False)):
        start_cpu = StartCpu()
        lock = graph_run.run_graph(
            args.scenario,
            out / f"lockstep_{label}",
            duration_s=args.lockstep_s,
            progress=True,
            domain_id=args.domain_id,
            compose=compose,
            hooks=graph_run.RunHooks(while_running=start_cpu),
        )
        status = lock.sim_status or {}
        rtf[label] = float(status.get("realtime_factor", float("nan")))
        samples = int(status.get("samples") or 0) or round(
            float(status.get("sim_time_s") or 0.0) * _sample_rate_hz(lock.scenario_file)
        )
        lock_ok = lock_ok and lock.ok
        report[f"lockstep_{label}"] = {
            "ok": lock.ok,
            "failures": lock.failures,
            "sim_s": status.get("sim_time_s"),
            "wall_s": status.get("wall_time_s"),
            "samples": samples,
            "realtime_factor": rtf[label],
            "missed_deadlines": status.get("missed_deadlines"),
            "cpu_s": {n: round(c["total_s"], 2) for n, c in lock.cpu.items()},
            "cpu_ms_per_sample": _per_sample(
                {n: c["total_s"] for n, c in lock.cpu.items()}, samples
            ),
            "steady_cpu_ms_per_sample": _per_sample(
                {
                    n: c["total_s"] - (start_cpu.at_start or {}).get(n, c["total_s"])
                    for n, c in lock.cpu.items()
                },
                samples,
            ),
            "callback_cpu_ms_per_sample": _per_sample(lock.cpu_callbacks, samples),
            "load_average_after": os.getloadavg(),
        }

    # 2. realtime with the bare chain beside it
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(SCRIPTS), *[x for x in os.environ.get("PYTHONPATH", "").split(os.pathsep) if x]]
    )
    chain = {"bare_source": ("source", "", BARE_TOPICS[0])}
    for i in range(3):
        chain[f"bare_relay{i + 1}"] = ("relay", BARE_TOPICS[i], BARE_TOPICS[i + 1])
    extra = {
        name: ("bench_graph", {"in_topic": src, "out_topic": dst})
        for name, (_role, src, dst) in chain.items()
    }
    probe = LatencyProbe()
    # Steady CPU of every process, the bare relays included (a bare hop is the floor of what
    # an rclpy node costs per sample), from the moment both chains deliver.
    rt_cpu = StartCpu(
        ready=lambda: all(probe.arrivals.get(t) for t in (topics.ROV_WRENCH, BARE_TOPICS[-1]))
    )

    def rt_hook(group: object, monitor: object) -> None:
        probe(group, monitor)
        rt_cpu(group, monitor)

    rt = graph_run.run_graph(
        args.scenario,
        out / "realtime",
        mode="realtime",
        duration_s=args.realtime_s,
        domain_id=args.domain_id,
        hooks=graph_run.RunHooks(while_running=rt_hook),
        extra_processes={n: ("bench_graph", params) for n, (_m, params) in extra.items()},
        progress=True,
        extra_args={n: ["--relay", chain[n][0]] for n in chain},
    )
    window = probe.window_ns("/rov/odometry")
    graph_lat = _stats(probe.latencies_ms("/rov/odometry", "/rov/wrench", window))
    bare_lat = _stats(probe.latencies_ms(BARE_TOPICS[0], BARE_TOPICS[-1], window))
    ratio = graph_lat["p99_ms"] / bare_lat["p99_ms"] if bare_lat["n"] else float("nan")
    # Samples after the steady-state mark: the /rov/odometry arrivals after it (both chains
    # run at the sample rate).
    rt_samples = sum(
        1 for t in probe.arrivals.get(topics.ROV_ODOMETRY, {}).values() if t >= rt_cpu.at_ns
    )
    report["realtime"] = {
        "ok": rt.ok,
        "failures": rt.failures,
        "sim_status": rt.sim_status,
        "graph_latency": graph_lat,
        "bare_chain_latency": bare_lat,
        "cpu_s": {n: round(c["total_s"], 2) for n, c in rt.cpu.items()},
        "steady_samples": rt_samples if rt_cpu.at_start is not None else 0,
        "steady_cpu_ms_per_sample": _per_sample(
            {
                n: c["total_s"] - (rt_cpu.at_start or {}).get(n, c["total_s"])
                for n, c in rt.cpu.items()
            },
            rt_samples if rt_cpu.at_start is not None else 0,
        ),
    }
    report["load_average_end"] = os.getloadavg()
    (out / "bench_graph.json").write_text(json.dumps(report, indent=2, default=str))
    print(json.dumps(report, indent=2, default=str))
    for label in ("composed", "processes"):
        lr = report[f"lockstep_{label}"]
        assert isinstance(lr, dict)
        print(
            f"lockstep {label}: CPU ms per sample ({lr['samples']} samples):"
            " process total (start-up included) / after sample 0"
        )
        for name, ms in lr["cpu_ms_per_sample"].items():
            print(f"  {name:<22} {ms:7.3f} / {lr['steady_cpu_ms_per_sample'][name]:7.3f} ms")
        for name, ms in lr["callback_cpu_ms_per_sample"].items():
            what = "rest: executor, middleware, start-up" if name == "executor" else "callbacks"
            print(f"    {name:<20} {ms:7.3f} ms in {what}")
    rr = report["realtime"]
    assert isinstance(rr, dict)
    print(
        f"realtime: CPU ms per sample after both chains deliver ({rr['steady_samples']} samples;"
        " bare_* = the bare relay chain, a trivial rclpy node per hop)"
    )
    for name, ms in rr["steady_cpu_ms_per_sample"].items():
        print(f"  {name:<22} {ms:7.3f} ms")
    print(f"load average (1, 5, 15 min) at the end: {report['load_average_end']}")
    print(f"results in {out}", file=sys.stderr)
    print(
        f"composed_lockstep_rtf={rtf['composed']:.3g} processes_lockstep_rtf={rtf['processes']:.3g}"
        f" latency_p99_over_bare={ratio:.3g}"
    )
    return 0 if lock_ok and rt.ok else 1


if __name__ == "__main__":
    sys.exit(cli.run(main))
