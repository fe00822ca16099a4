"""One run of the whole graph: parameters, processes, matching, simulation, clean stop."""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rov_msgs_py import topics, wiring
from rov_msgs_py.shutdown_watchdog import (
    EXIT_FAULTHANDLER,
    EXIT_SHUTDOWN_WATCHDOG,
    FAULTHANDLER_MARK,
)

from rov_bringup import composition, live_view
from rov_bringup.monitor import GraphMonitor
from rov_bringup.params_files import (
    TIME_MODES,
    lock_envelope,
    node_parameters,
    prepare_scenario,
    write_params_file,
)
from rov_bringup.processes import ProcessGroup
from rov_bringup.ros_environment import pick_domain_id, ros_env


def format_progress(
    t_s: float,
    total_s: float,
    wall_s: float,
    width: int = 30,
    live: Mapping[str, Any] | None = None,
) -> str:
    """The progress line; with the simulator's running /sim/status (``live``) also the run's
    health so far: in band since the entry, smallest clearance, missed deadlines, faults."""
    frac = 0.0 if total_s <= 0 else min(max(t_s / total_s, 0.0), 1.0)
    filled = round(frac * width)
    rtf = t_s / wall_s if wall_s > 0 else math.nan
    line = (
        f"[{'#' * filled}{'.' * (width - filled)}] {t_s:7.2f}/{total_s:.2f} s sim"
        f"  {wall_s:6.1f} s wall  x{rtf:5.2f}"
    )
    if live:
        frac_in = live.get("in_band_fraction")
        clearance = live.get("min_clearance_m")
        line += "  in band " + ("-" if frac_in is None else f"{100.0 * frac_in:5.1f} %")
        line += "  min clearance " + ("-" if clearance is None else f"{clearance:.3f} m")
        line += f"  missed {live.get('missed_deadlines', 0)}"
        faults = {
            k: v for k, v in (live.get("faults_flagged") or {}).items() if k != "missed_deadlines"
        }
        if faults:
            line += "  " + " ".join(f"{k} {v}" for k, v in sorted(faults.items()))
    return line


@dataclass(frozen=True)
class LiveView:
    """The Foxglove live view of a run (``rov_bringup.live_view_node``, docs/ros_tools.md)."""

    port: int = live_view.DEFAULT_PORT
    host: str = live_view.DEFAULT_HOST
    topics: tuple[str, ...] = ()  # () = every graph topic

    def parameters(self, mode: str, namespace: str, port_file: Path) -> dict[str, Any]:
        params: dict[str, Any] = {
            "host": self.host,
            "port": int(self.port),
            "topics": list(self.topics or live_view.default_topics()),
            "namespace": namespace,
            "port_file": str(port_file),
        }
        if mode == "lockstep":
            params["use_sim_time"] = True  # log times on the run's clock, as the recorder's
        return params


LIVE_VIEW_NODE = "live_view"
LIVE_VIEW_MODULE = "rov_bringup.live_view_node"


# Each node's answer to its inputs, for the realtime liveness watchdog: a node whose output topic
# has been silent for ``watchdog_samples`` sample periods while every one of its input topics
# delivered is a failure (a node starved by a silent upstream node is not blamed for it).
NODE_OUTPUTS: dict[str, str] = {
    "simulator": topics.SIM_GROUND_TRUTH,
    "sensors": topics.ROV_ODOMETRY,
    "reference_source": topics.ROV_REFERENCE,
    "disturbance_observer": topics.ROV_DISTURBANCE_ESTIMATE,
    "nominal_controller": topics.ROV_WRENCH_NOMINAL,
    "cbf_safety_filter": topics.ROV_WRENCH,
}
# The topics that originate the chain's time (the sensor driver's outputs) and who publishes
# them: their stamps are checked against each message's DDS source timestamp in realtime
# (rov_bringup.stamp_faults), and a stamp fault is blamed on the publisher, not on the nodes
# downstream that reject the stamps and fall silent.
STAMP_SOURCES: dict[str, str] = {topics.ROV_ODOMETRY: "sensors", topics.ROV_IMU: "sensors"}
STOP_SIGNAL_TEXT = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "interrupted (SIGTERM)"}


def _ended_by_own_watchdog(name: str, proc: Any) -> bool:
    """A node stopped by the launcher that ended itself through its shutdown watchdog or
    heartbeat (rov_msgs_py.shutdown_watchdog): exit 3, or faulthandler's exit 1 after its
    timeout dump (told from a crash by the dump's header in the node's log)."""
    if name == "recorder" or not proc.stopped_by_launcher or proc.returncode is None:
        return False
    if proc.returncode == EXIT_SHUTDOWN_WATCHDOG:
        return True
    if proc.returncode != EXIT_FAULTHANDLER:
        return False
    try:
        with open(proc.log_path, "rb") as fh:
            fh.seek(0, 2)
            fh.seek(max(fh.tell() - 65536, 0))
            tail = fh.read().decode("utf-8", "replace")
    except OSError:
        return False
    return FAULTHANDLER_MARK in tail


def failed_at_stop(
    nodes: Mapping[str, Any], alive_at_stop: set[str], excused: set[str]
) -> list[str]:
    """The nodes whose non-zero exit status is a failure of their own, in start order.

    Judged: every node still running when the stop began, and the recorder whatever ended it (a
    recorder that did not end cleanly may have lost data, even when a fault hook killed it).
    Not judged: a control or plant node a fault hook killed or that was allowed to exit (it
    ended before the stop), and the ``excused`` ones (already reported: escalated at the stop,
    died early; or ended by their own watchdog, a warning)."""
    judged = (alive_at_stop | ({"recorder"} & set(nodes))) - excused
    return [n for n, p in nodes.items() if n in judged and p.returncode not in (0, None)]


def node_inputs(options: wiring.WiringOptions) -> dict[str, list[str]]:
    """node -> the data topics it subscribes to (``rov_msgs_py.wiring``; the recorder aside)."""
    out: dict[str, list[str]] = {n: [] for n in NODE_OUTPUTS}
    for topic, (_pubs, subs) in wiring.endpoints(options).items():
        for n in subs:
            if n in out:
                out[n].append(topic)
    return out


DOMAIN_FILE = "ros_domain_id"


class InputContinuity:
    """Since when each watched topic has delivered without a gap longer than ``gap_s`` (the
    liveness watchdog's evidence). A node whose input came back a moment ago after a gap was
    starved, not silent: it is blamed only if it stays silent for ``gap_s`` after its inputs
    have been continuous again. Fed with :meth:`GraphMonitor.arrivals` every launcher loop."""

    def __init__(self, gap_s: float) -> None:
        self.gap_s = gap_s
        self._last: dict[str, float] = {}
        self._since: dict[str, float] = {}

    def update(self, arrivals: Mapping[str, tuple[int, float]]) -> None:
        for topic, (count, last) in arrivals.items():
            if count == 0:
                continue
            prev = self._last.get(topic)
            if prev is None or last - prev > self.gap_s:
                self._since[topic] = last  # first message, or the first after a gap
            self._last[topic] = last

    def continuous_for(self, topic: str, now: float) -> float:
        """Seconds the topic has delivered without a gap (0 before its first message)."""
        return max(0.0, now - self._since.get(topic, now))


def announce_domain(out_dir: Path, domain_id: int) -> Path:
    """Before any node starts: write the run's ROS_DOMAIN_ID to ``out_dir/ros_domain_id`` (what
    ``scripts/ros_env.sh RUN_DIR`` reads to attach a shell) and print it on stderr."""
    path = Path(out_dir) / DOMAIN_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(f"{int(domain_id)}\n", encoding="ascii")
    tmp.replace(path)
    print(
        f"ROS_DOMAIN_ID={int(domain_id)} (attach a shell: . scripts/ros_env.sh {out_dir})",
        file=sys.stderr,
        flush=True,
    )
    return path


@dataclass(frozen=True)
class NodeSpec:
    """How the launcher starts one node of the graph (one process per node): what
    ``rov_bringup/launch/sim_graph.launch.xml`` starts too (tests/test_ros_files.py)."""

    name: str  # node name = executable name = key of rov_msgs_py.wiring
    module: str  # python -m <module>
    params_file: Path
    ros_args: tuple[str, ...]  # after --params-file: namespace rules, log file name

    @property
    def package(self) -> str:
        return self.module.split(".", 1)[0]


def log_file_args(name: str) -> list[str]:
    """``--log-file-name NAME``: rcl names the node's log file in ~/.ros/log after the node
    (``NAME_<pid>_<time>.log``) instead of after the executable (``python3_<pid>_...``,
    whatever node a Python process runs). rcl's ``--log-file-name`` (Jazzy)."""
    return ["--log-file-name", name]


def node_specs(files: Mapping[str, Path], namespace: str = "") -> list[NodeSpec]:
    """The graph's nodes in start order (the simulator last: rov_msgs_py.wiring), each with its
    params file ``files[name]`` and its ROS arguments under ``namespace``."""
    ns_args = topics.ros_namespace_args(namespace)
    return [
        NodeSpec(
            name, wiring.NODE_MODULES[name], Path(files[name]), (*ns_args, *log_file_args(name))
        )
        for name in wiring.GRAPH_NODES
    ]


def prepare_run(
    scenario_path: str | Path,
    out_dir: str | Path,
    mode: str = "lockstep",
    seed: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    namespace: str = "",
    compose: bool = False,
    vehicle_mode: bool = False,
) -> tuple[Any, Path, dict[str, Path]]:
    """Write what a run starts from: ``out_dir/scenario.yaml`` (validated, overrides applied)
    and one params file per node in ``out_dir/params/`` (the bag goes to ``out_dir/bag``).
    Returns (scenario, scenario file, node -> params file). ``run_scenario.py --prepare-only``
    stops here, for ``ros2 launch rov_bringup sim_graph.launch.xml params_dir:=OUT/params``."""
    if mode not in TIME_MODES:
        raise ValueError(f"mode = {mode!r}: must be one of {TIME_MODES}")
    out = Path(out_dir)
    ns = topics.validate_namespace(namespace)
    scenario, scenario_file = prepare_scenario(Path(scenario_path), out, seed, duration_s)
    bag_dir = out / "bag"
    params = node_parameters(scenario, scenario_file.resolve(), mode, bag_dir.resolve(), overrides)
    params["recorder"]["namespace"] = ns
    if vehicle_mode:  # lock_envelope on every node (docs/nodes.md, parameters at run time)
        lock_envelope(params)
    if compose:
        # Composed, the simulator starts with its process, before the launcher has seen the
        # graph (per process it is started only after): it also waits for this launcher's
        # monitor (one more /sim/status reader). Without it, a short run can end before the
        # monitor has discovered the process at all (seen once: "graph not matched").
        status_readers = wiring.endpoint_counts(scenario.wiring).get(topics.SIM_STATUS, (0, 0))[1]
        params["simulator"]["startup_topics"] = [
            *params["simulator"]["startup_topics"],
            f"{topics.SIM_STATUS}:0:{status_readers + 1}",
        ]
    # The live view's too, with its defaults: what ros2 launch ... live_view:=true reads from a
    # prepared run directory (run_graph rewrites it with the run's options when it starts one).
    params[LIVE_VIEW_NODE] = LiveView().parameters(mode, ns, (out / "live_view_port").resolve())
    params_dir = out / "params"
    files = {n: write_params_file(params_dir / f"{n}.yaml", p) for n, p in params.items()}
    return scenario, scenario_file, files


# ---------------------------------------------------------------- one run of the graph
@dataclass
class GraphRunResult:
    out_dir: Path
    bag_dir: Path
    scenario_file: Path
    domain_id: int
    mode: str
    ok: bool
    failures: list[str]
    exit_codes: dict[str, int | None]
    cpu: dict[str, dict[str, float]]
    sim_status: dict[str, Any] | None
    wall_time_s: float
    sim_wall_time_s: float | None
    # One entry per failure that names a node: {"node", "what", "wall_s" (since the simulator
    # started; None before), "detail"}; ``failures`` holds the same as text.
    node_failures: list[dict[str, Any]] = field(default_factory=list)
    interrupted_by: str | None = None  # "SIGINT" | "SIGTERM" when the launcher was stopped
    # Degraded but not failed: e.g. a node whose shutdown watchdog ended it at the stop
    # (rov_msgs_py.shutdown_watchdog; its log holds the stacks of where it hung).
    warnings: list[str] = field(default_factory=list)
    composed: bool = False
    # Realtime: wall seconds from the simulator's start to its sample 0 (the first
    # /sim/ground_truth the monitor saw): node_failures' wall_s minus this is on the data's t_s.
    first_sample_wall_s: float | None = None
    # --compose: CPU seconds in each composed node's callbacks (rov_bringup.composition), and
    # the composed process's remainder under "executor" (executor + middleware); {} otherwise.
    cpu_callbacks: dict[str, float] = field(default_factory=dict)


@dataclass
class RunHooks:
    """Callbacks into a running graph (fault injection, benchmarks).

    ``at_sim_time``: list of (t_s, fn(group, monitor)) run once /clock passed t_s (lockstep) or
    that much wall time passed since the simulator started (realtime). ``while_running``: called
    every loop iteration with (group, monitor). ``before_start``: fn(monitor) called once the
    launcher's monitor node exists and before any node starts (a fault campaign's relay must
    be on the graph before the start-up wait counts its endpoints).
    """

    at_sim_time: list[tuple[float, Any]] = field(default_factory=list)
    while_running: Any = None
    before_start: Any = None


class _Interrupted(Exception):
    pass


def run_graph(
    scenario_path: str | Path,
    out_dir: str | Path,
    *,
    mode: str = "lockstep",
    seed: int | None = None,
    duration_s: float | None = None,
    domain_id: int | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    hooks: RunHooks | None = None,
    progress: bool = False,
    startup_timeout_s: float = 60.0,
    run_timeout_s: float | None = None,
    simulator_settle_s: float = 0.5,
    extra_processes: Mapping[str, tuple[str, Mapping[str, Any]]] | None = None,
    allowed_exits: Iterable[str] = (),
    extra_args: Mapping[str, Sequence[str]] | None = None,
    watchdog_samples: int | None = 15,
    namespace: str = "",
    compose: bool = False,
    live: LiveView | None = None,
    vehicle_mode: bool = False,
    node_ros_args: Mapping[str, Sequence[str]] | None = None,
    tolerated_exits: Iterable[str] = (),
) -> GraphRunResult:
    """Run the whole graph once: params, processes, matching, simulation, clean stop.

    The run's ROS_DOMAIN_ID is printed and written to ``out_dir/ros_domain_id`` before the
    first node starts (:func:`announce_domain`). The bag ends up in ``out_dir/bag`` and logs in
    ``out_dir/logs``; post-processing (Series,
    summary.json, figures) is :func:`rov_bringup.bag_series.write_outputs`. ``extra_processes``
    maps a name to (module, params) of additional nodes started with the graph (benchmark relays),
    ``extra_args`` their command-line arguments before ``--ros-args``.
    ``allowed_exits`` names nodes whose early exit is not a failure (a fault test kills them);
    ``tolerated_exits`` nodes whose early exit is a failure (``what`` = died) that does not end
    the run (a fault campaign kills the safety filter to see what the last hop does).
    ``node_ros_args`` adds ROS arguments to a graph node's command line (a remap rule, say;
    not with ``compose``).
    ``namespace`` runs the whole graph under a ROS namespace (docs/interface.md, namespaces):
    every contract topic, ``/clock`` included, is prefixed with it, so several graphs can share
    one domain; the bag records the prefixed names.

    Supervision (docs/running.md): a node that exits before the stop, or has to be ended with
    SIGTERM / SIGKILL at the stop, is a failure; in realtime a node whose output topic
    (:data:`NODE_OUTPUTS`) is silent for ``watchdog_samples`` sample periods while all its inputs
    deliver is one too (recorded once per silence, the run goes on; None disables it), and so is
    the publisher of a sensor topic whose stamps jump back, repeat or stray from its own clock
    (:data:`STAMP_SOURCES`, ``what`` = clock); the nodes that reject those stamps and fall
    silent are not blamed. SIGINT
    and SIGTERM to the launcher both stop the graph cleanly.

    ``live``: also start the Foxglove live view (:class:`LiveView`, node ``live_view``, its
    params in ``params/live_view.yaml``, the port it bound in ``out_dir/live_view_port``); it is
    stopped with the others and, like every node, a failure if it dies.

    ``vehicle_mode``: every node starts with ``lock_envelope`` true, so no safety-envelope
    parameter is settable at run time (docs/nodes.md, parameters at run time).

    ``compose``: the six nodes other than the recorder run in ONE process on one EventsExecutor
    (:mod:`rov_bringup.composition`, named ``composed`` in the logs, exit codes and CPU); it
    ends when the simulator does. The recorder stays its own process. A node of the composed
    process cannot die alone: its failure is the process's.
    """
    if mode not in TIME_MODES:
        raise ValueError(f"mode = {mode!r}: must be one of {TIME_MODES}")
    out = Path(out_dir)
    bag_dir = out / "bag"
    if bag_dir.exists() and any(bag_dir.iterdir()):
        raise FileExistsError(f"{bag_dir} exists and is not empty: choose another --out")
    ns = topics.validate_namespace(namespace)
    ros_args = topics.ros_namespace_args(ns)
    scenario, scenario_file, files = prepare_run(
        scenario_path, out, mode, seed, duration_s, overrides, ns, compose, vehicle_mode
    )
    total_s = scenario.duration_s
    # The process that carries the simulator (and with it the end of the run).
    sim_name = composition.PROCESS_NAME if compose else "simulator"
    cpu_file = out / "logs" / f"{composition.PROCESS_NAME}_cpu.json"
    extra = dict(extra_processes or {})
    if live is not None:
        extra[LIVE_VIEW_NODE] = (
            LIVE_VIEW_MODULE,
            live.parameters(mode, ns, (out / "live_view_port").resolve()),
        )
    for name, (_module, p) in extra.items():
        files[name] = write_params_file(out / "params" / f"{name}.yaml", p)
    domain = pick_domain_id() if domain_id is None else int(domain_id)
    env = ros_env(domain)
    announce_domain(out, domain)
    group = ProcessGroup(out / "logs", env)
    hooks = hooks or RunHooks()
    pending_hooks = sorted(hooks.at_sim_time, key=lambda h: h[0])
    allowed = set(allowed_exits)
    tolerated = set(tolerated_exits) - allowed
    failures: list[str] = []
    node_failures: list[dict[str, Any]] = []

    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNAL_TEXT}
    interrupted = threading.Event()
    stop_by: list[int] = []

    def on_stop_signal(signum: int, frame: object) -> None:
        stop_by.append(signum)
        interrupted.set()

    if threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNAL_TEXT:
            signal.signal(sig, on_stop_signal)
    monitor: GraphMonitor | None = None
    first_sample: float | None = None  # monotonic time of sample 0 (realtime supervision)
    wall0 = time.monotonic()
    sim_started: float | None = None
    sim_ended: float | None = None

    def since_start() -> float | None:
        return None if sim_started is None else round(time.monotonic() - sim_started, 3)

    def node_failed(node: str, what: str, detail: str, at_wall: float | None = None) -> None:
        wall_s = since_start()
        if at_wall is not None and sim_started is not None:
            wall_s = round(at_wall - sim_started, 3)
        node_failures.append({"node": node, "what": what, "wall_s": wall_s, "detail": detail})
        when = "" if wall_s is None else f" at {wall_s:.2f} s"
        failures.append(f"{node}: {detail}{when}")
        print(f"graph: FAILURE {node}: {detail}{when}", file=sys.stderr, flush=True)

    reported_dead: set[str] = set()

    def dead_early() -> list[str]:
        group.reap()
        dead = [
            n
            for n, p in group.nodes.items()
            if not p.alive and not p.stopped_by_launcher and n not in allowed and n != sim_name
        ]
        for n in dead:
            if n not in reported_dead:
                reported_dead.add(n)
                node_failed(n, "died", f"exited early with code {group.nodes[n].returncode}")
        return [n for n in dead if n not in tolerated]

    stamp_warnings: list[str] = []
    inputs_of = node_inputs(scenario.wiring)
    period_s = 1.0 / scenario.timing.sample_rate_hz
    silent_now: set[str] = set()
    continuity = InputContinuity((watchdog_samples or 0) * period_s)

    def watchdog(arrivals: Mapping[str, tuple[int, float]]) -> None:
        """Realtime liveness: output silent for watchdog_samples periods, inputs delivering
        (without a gap) for as long."""
        assert sim_started is not None and watchdog_samples is not None
        now = time.monotonic()
        limit = watchdog_samples * period_s
        continuity.update(arrivals)
        t0 = monitor.first_arrival(topics.SIM_GROUND_TRUTH) if monitor is not None else None
        if t0 is None or now - t0 < limit or (monitor is not None and monitor.finished()):
            return  # before sample 0 (start-up wait), or the simulator has finished
        assert monitor is not None
        for fault in monitor.take_stamp_faults():
            if fault.writers > 1:  # not attributable (rov_bringup.stamp_faults): a warning
                stamp_warnings.append(
                    f"{fault.text()} while {fault.writers} writers publish it (not attributed)"
                )
                print(f"WARNING: {stamp_warnings[-1]}", file=sys.stderr, flush=True)
                continue
            node_failed(STAMP_SOURCES.get(fault.topic, fault.topic), "clock", fault.text())
        # Inputs with implausible stamps are no inputs: their consumers reject them.
        unusable = monitor.faulty_stamp_topics()
        for node, out_topic in NODE_OUTPUTS.items():
            proc = group.nodes.get(sim_name if compose else node)
            if node in allowed or not proc or not proc.alive:
                continue
            count, last = arrivals.get(out_topic, (0, 0.0))
            if count == 0 and now - t0 < 30.0:
                continue  # its first output is still on the way
            last = max(last, t0)
            feeding = all(
                now - arrivals.get(t, (0, 0.0))[1] < limit
                and t not in unusable
                # Back after a gap only a moment ago: the node was starved until then.
                and continuity.continuous_for(t, now) >= limit
                for t in inputs_of[node]
                if t in arrivals
            )
            if now - last > limit and feeding:
                if node not in silent_now:
                    silent_now.add(node)
                    # The evidence with the verdict: how fresh each input was.
                    ages = ", ".join(
                        f"{t} {now - arrivals[t][1]:.2f} s ago"
                        for t in inputs_of[node]
                        if t in arrivals
                    )
                    node_failed(
                        node,
                        "silent",
                        f"no {out_topic} for {now - last:.2f} s (> {watchdog_samples} samples)"
                        f" while its inputs arrived ({ages})",
                    )
            elif now - last <= limit:
                silent_now.discard(node)

    try:
        monitor = GraphMonitor(domain, namespace=ns)
        supervise = mode == "realtime" and watchdog_samples is not None
        if supervise:
            watched = set(NODE_OUTPUTS.values()) | {t for ts in inputs_of.values() for t in ts}
            monitor.watch(sorted(watched), stamp_topics=STAMP_SOURCES)
        if hooks.before_start is not None:
            hooks.before_start(monitor)
        composed = [n for n in wiring.GRAPH_NODES if compose and n in composition.COMPOSABLE]
        more_args = {n: tuple(a) for n, a in (node_ros_args or {}).items()}
        specs = [
            NodeSpec(s.name, s.module, s.params_file, (*s.ros_args, *more_args.get(s.name, ())))
            for s in node_specs(files, ns)
        ]
        for spec in specs:
            if spec.name != "simulator" and spec.name not in composed:
                group.start(spec.name, spec.module, spec.params_file, ros_args=spec.ros_args)
        for name, (module, _p) in extra.items():
            # The live view runs in the graph's namespace like the nodes; benchmark relays not.
            extra_ros = [*(ros_args if name == LIVE_VIEW_NODE else []), *log_file_args(name)]
            group.start(name, module, files[name], (extra_args or {}).get(name, ()), extra_ros)
        if compose:
            # The simulator is built with the others and waits for the whole graph (the
            # recorder's subscriptions included) before sample 0, as it does on its own.
            group.start(
                sim_name,
                composition.MODULE,
                None,
                [
                    *(f"--node={n}={files[n]}" for n in composed),
                    f"--cpu-report={cpu_file}",
                    f"--namespace={ns or '/'}",
                ],
            )
            counts = wiring.endpoint_counts(scenario.wiring)
        else:
            counts = wiring.endpoint_counts(scenario.wiring, without=("simulator",))
        pubs = {topic: p for topic, (p, _s) in counts.items() if p}
        subs = {topic: s for topic, (_p, s) in counts.items() if s}
        ok, missing = monitor.wait_for(pubs, subs, startup_timeout_s, alive=dead_early)
        if not ok:
            failures.append(f"graph not matched within {startup_timeout_s} s: {missing}")
            raise _Interrupted
        if not compose:
            sim = next(s for s in specs if s.name == "simulator")
            group.start(sim.name, sim.module, sim.params_file, ros_args=sim.ros_args)
        sim_started = time.monotonic()
        first_clock: float | None = None
        tty = sys.stderr.isatty()
        cap = run_timeout_s if run_timeout_s is not None else 120.0 + 10.0 * total_s
        last_line = 0.0
        while True:
            if interrupted.is_set():
                raise _Interrupted
            group.reap()
            dead = dead_early()
            if dead:
                failures.append(f"node(s) died: {', '.join(dead)}")
                raise _Interrupted
            if supervise:
                watchdog(monitor.arrivals())
            sim = group.nodes[sim_name]
            snap = monitor.snapshot()
            if mode == "lockstep":
                t_sim = max(snap.clock_ns, 0) * 1e-9
            elif supervise:
                t_sim = monitor.realtime_elapsed_s()  # since sample 0, as the data's t_s
            else:
                t_sim = time.monotonic() - sim_started
            while pending_hooks and t_sim >= pending_hooks[0][0]:
                _, fn = pending_hooks.pop(0)
                fn(group, monitor)
            if hooks.while_running is not None:
                hooks.while_running(group, monitor)
            if snap.clock_count > 0 and first_clock is None:
                first_clock = time.monotonic()
            if progress and time.monotonic() - last_line > (0.25 if tty else 10.0):
                last_line = time.monotonic()
                line = format_progress(
                    t_sim, total_s, time.monotonic() - (first_clock or sim_started), live=snap.live
                )
                print(
                    "\r" + line if tty else line,
                    end="" if tty else "\n",
                    file=sys.stderr,
                    flush=True,
                )
            if first_sample is None and monitor.first_arrival(topics.SIM_GROUND_TRUTH):
                first_sample = monitor.first_arrival(topics.SIM_GROUND_TRUTH)
            if not sim.alive:
                sim_ended = sim.exited_wall
                if sim.returncode != 0:
                    failures.append(f"simulator exited with code {sim.returncode}")
                    why = (snap.status or {}).get("error") or f"see logs/{sim_name}.log"
                    node_failed(sim_name, "exit_code", f"exit code {sim.returncode}: {why}")
                break
            if time.monotonic() - sim_started > cap:
                failures.append(f"run exceeded {cap:.0f} s wall")
                break
            time.sleep(0.02)
        if progress:
            snap = monitor.snapshot()
            t_end = total_s if not failures else max(snap.clock_ns, 0) * 1e-9
            t0 = first_clock or sim_started
            line = format_progress(t_end, total_s, (sim_ended or time.monotonic()) - t0)
            print("\r" + line if tty else line, file=sys.stderr, flush=True)
        # The last /rov/wrench and cbf state answer the last sample after the simulator's final
        # publication; give them and the recorder a moment before the shutdown.
        time.sleep(0.5)
        dead = dead_early()
        if dead:
            failures.append(f"node(s) died: {', '.join(dead)}")
    except _Interrupted:
        pass
    finally:
        if stop_by:
            failures.insert(0, STOP_SIGNAL_TEXT.get(stop_by[0], "interrupted"))
        group.reap()
        # Only a node still running when the stop begins is judged by its exit status below
        # (one killed by a fault hook, or allowed to exit, ended before and is not).
        alive_at_stop = {n for n, p in group.nodes.items() if p.alive and n not in allowed}
        others = [n for n in group.nodes if n != "recorder"]
        group.stop(others)
        # The recorder last, so it keeps everything the others published until their end.
        group.stop(["recorder"], sigint_timeout_s=20.0)
        status = monitor.snapshot().status if monitor is not None else None
        if monitor is not None:
            monitor.close()
        if threading.current_thread() is threading.main_thread():
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    watchdog_exits = {
        name for name, proc in group.nodes.items() if _ended_by_own_watchdog(name, proc)
    }
    for name, sig_name in group.escalated().items():
        if name not in watchdog_exits:
            node_failed(name, "killed_at_stop", f"did not stop on SIGINT; ended with {sig_name}")
    warnings = [
        f"{name}: shutdown hung; its watchdog ended it with status {group.nodes[name].returncode}"
        f" (stacks in {group.nodes[name].log_path})"
        for name in sorted(watchdog_exits)
    ]
    warnings += [
        f"{name}: ended cleanly only after {count} SIGINTs (the first was not acted on)"
        for name, count in sorted(group.repeated_sigint().items())
    ]
    for line in warnings:
        print(f"WARNING: {line}", file=sys.stderr, flush=True)
    warnings += stamp_warnings  # already printed when seen
    # A node that ended its stop with a non-zero status (a traceback at the shutdown, say) is a
    # failure too, named with its log: the recorder's data may be incomplete, and a control
    # node's crash is a defect even after its work is done. Watchdog exits are warnings above.
    excused = set(group.escalated()) | watchdog_exits | reported_dead
    for name in failed_at_stop(group.nodes, alive_at_stop, excused):
        proc = group.nodes[name]
        node_failed(
            name,
            "exit_code",
            f"exited with code {proc.returncode}"
            + (" at the stop" if name in alive_at_stop else "")
            + f" (see {proc.log_path})",
            proc.exited_wall,
        )
    cpu_callbacks: dict[str, float] = {}
    if compose and cpu_file.is_file():
        report = json.loads(cpu_file.read_text())
        cpu_callbacks = {**report["callback_cpu_s"], "executor": report["executor_cpu_s"]}
    return GraphRunResult(
        out_dir=out,
        bag_dir=bag_dir,
        scenario_file=scenario_file,
        domain_id=domain,
        mode=mode,
        ok=not failures,
        failures=failures,
        exit_codes={n: p.returncode for n, p in group.nodes.items()},
        cpu=group.cpu_report(),
        sim_status=status,
        wall_time_s=time.monotonic() - wall0,
        sim_wall_time_s=None
        if sim_started is None or sim_ended is None
        else sim_ended - sim_started,
        node_failures=node_failures,
        interrupted_by=signal.Signals(stop_by[0]).name if stop_by else None,
        warnings=warnings,
        first_sample_wall_s=None
        if sim_started is None or first_sample is None
        else round(first_sample - sim_started, 3),
        composed=compose,
        cpu_callbacks=cpu_callbacks,
    )
