"""Process orchestration of the node graph: one OS process per node (DESIGN.md sections 4, 5, 8).

There is no `ros2 launch` on PyPI, so this module is the launcher library that
scripts/run_scenario.py, scripts/bench_graph.py and the graph tests share. It

- derives one ROS params file per node from a scenario (``/**: ros__parameters:`` form, the
  scenario's own key names, so a node validates a value under the name the user wrote);
- starts each node as ``python -m <module> --ros-args --params-file <file>`` with its log in
  ``logs/<node>.log``, in a child environment confined to loopback discovery and a private
  ``ROS_DOMAIN_ID`` (DESIGN.md 8), each child tied to the launcher with PR_SET_PDEATHSIG so a
  killed launcher leaves no orphan graph;
- waits until the graph is matched (:class:`GraphMonitor`, rclpy imported lazily) before the
  simulator is started, follows ``/clock`` for progress and ``/sim/status`` for the simulator's
  own health numbers;
- stops everything with SIGINT, then SIGTERM, then SIGKILL after timeouts, reaping each child
  with ``wait4`` so that its CPU time (rusage) is known without psutil.

No rclpy import at module level: the orchestration and the params files must be usable (and
testable) without a ROS context.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

# DDS (RTPS) port mapping: domain d uses UDP ports 7400 + 250 d ... + 249 (RTPS 2.x spec,
# section 9.6.1.1), so domain ids above 232 overflow the port range.
RTPS_PORT_BASE = 7400
RTPS_DOMAIN_GAIN = 250
MAX_DOMAIN_ID = 232
DEFAULT_DOMAIN_RANGE = (101, 232)

SIM_STATUS_TOPIC = "/sim/status"
SIM_GROUND_TRUTH_ACCEL_TOPIC = "/sim/ground_truth/accel"
# Everything of DESIGN.md section 4 plus the simulator's two extra topics (body acceleration for
# the IMU model, end-of-run status): a bag must let the run be re-evaluated without the simulator.
EXTRA_RECORDED_TOPICS = (
    f"{SIM_GROUND_TRUTH_ACCEL_TOPIC}:geometry_msgs/msg/AccelStamped",
    f"{SIM_STATUS_TOPIC}:std_msgs/msg/String",
)

# The graph, in start order: the simulator comes last so that nothing it publishes is lost.
CONTROL_NODES = ("reference", "observer", "controller", "filter")
NODE_MODULES: dict[str, str] = {
    "recorder": "rov_msgs_py.recorder_node",
    "sensors": "rov_sim.sensors_node",
    "reference": "rov_control.reference_node",
    "observer": "rov_control.observer_node",
    "controller": "rov_control.nominal_controller_node",
    "filter": "rov_control.cbf_filter_node",
    "simulator": "rov_sim.simulator_node",
}
GRAPH_NODES: tuple[str, ...] = tuple(NODE_MODULES)
TIME_MODES = ("lockstep", "realtime")


# ---------------------------------------------------------------- environment
def udp_ports_in_use() -> set[int]:
    """Local UDP ports bound on this machine (from /proc/net/udp{,6}; empty where unavailable)."""
    ports: set[int] = set()
    for name in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(name, encoding="ascii") as fh:
                next(fh, None)
                for line in fh:
                    parts = line.split()
                    if len(parts) > 1 and ":" in parts[1]:
                        ports.add(int(parts[1].rsplit(":", 1)[1], 16))
        except OSError:
            continue
    return ports


def domain_in_use(domain_id: int, ports: set[int] | None = None) -> bool:
    """True when any RTPS port of ``domain_id`` is bound locally (some participant lives there)."""
    ports = udp_ports_in_use() if ports is None else ports
    lo = RTPS_PORT_BASE + RTPS_DOMAIN_GAIN * domain_id
    return any(lo <= p < lo + RTPS_DOMAIN_GAIN for p in ports)


def pick_domain_id(
    lo: int = DEFAULT_DOMAIN_RANGE[0],
    hi: int = DEFAULT_DOMAIN_RANGE[1],
    rng: random.Random | None = None,
) -> int:
    """A random ROS_DOMAIN_ID in [lo, hi] that no local DDS participant uses right now."""
    if not 0 <= lo <= hi <= MAX_DOMAIN_ID:
        raise ValueError(f"domain range = [{lo}, {hi}]: must satisfy 0 <= lo <= hi <= 232")
    rng = rng or random.SystemRandom()
    ports = udp_ports_in_use()
    candidates = [d for d in range(lo, hi + 1) if not domain_in_use(d, ports)]
    if not candidates:
        raise RuntimeError(f"every ROS_DOMAIN_ID in [{lo}, {hi}] is in use on this machine")
    return rng.choice(candidates)


def venv_prefix() -> str:
    """The prefix that carries the ROS wheels' ament index (the running interpreter's)."""
    return sys.prefix


def ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Child environment of DESIGN.md 8: loopback-only discovery, private domain, ament index."""
    if not 0 <= int(domain_id) <= MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID = {domain_id}: must be in [0, 232]")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    prefix = venv_prefix()
    existing = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if prefix not in existing:
        existing.insert(0, prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(existing)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    # Fast DDS writes in the publishing thread instead of handing each sample to its async
    # writer thread: one thread hand-off less per hop (4.9x vs 4.7x lockstep here, 60 s case).
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "SYNCHRONOUS")
    env["PYTHONUNBUFFERED"] = "1"
    env["MPLBACKEND"] = "Agg"
    # Log lines carry the node name and the wall time so that the per-node logs line up.
    env.setdefault("RCUTILS_CONSOLE_OUTPUT_FORMAT", "[{severity}] [{time}] [{name}]: {message}")
    return env


# ---------------------------------------------------------------- parameters
def _ros_value(value: Any) -> Any:
    """A YAML value rcl's params parser accepts: homogeneous lists (ints promoted to float)."""
    if isinstance(value, Mapping):
        return {str(k): _ros_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        items = [_ros_value(v) for v in value]
        nums = [v for v in items if isinstance(v, int | float) and not isinstance(v, bool)]
        if nums and len(nums) == len(items) and any(isinstance(v, float) for v in nums):
            return [float(v) for v in items]
        return items
    return value


def params_document(params: Mapping[str, Any]) -> dict[str, Any]:
    """The params-file mapping: wildcard node name, nested keys as in the scenario file."""
    return {"/**": {"ros__parameters": _ros_value(dict(params))}}


def write_params_file(path: Path, params: Mapping[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(params_document(params), fh, sort_keys=False, default_flow_style=None)
    return path


def _pick(raw: Mapping[str, Any], keys: Iterable[str]) -> dict[str, Any]:
    return {k: raw[k] for k in keys if k in raw}


def node_parameters(
    scenario_raw: Mapping[str, Any],
    scenario_file: Path,
    mode: str,
    bag_dir: Path,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """Per-node parameters of one run.

    The simulator and sensors read the (already seed/duration-adjusted) scenario file; the control
    nodes get exactly the scenario sections they declare (``control``, ``reference``, ``timing``,
    ``environment``), so the graph and the in-process runner parse the same dictionaries with the
    same ``from_dict``. ``overrides`` merges node-specific extras (timeouts of a fault test).
    """
    if mode not in TIME_MODES:
        raise ValueError(f"mode = {mode!r}: must be one of {TIME_MODES}")
    control = dict(scenario_raw.get("control") or {})
    per_node: dict[str, dict[str, Any]] = {
        "simulator": {"scenario_file": str(scenario_file), "time_mode": mode},
        "sensors": {"scenario_file": str(scenario_file), "time_mode": mode},
        "reference": _pick(scenario_raw, ("reference",)),
        "observer": {
            "control": _pick(control, ("observer", "surge_model")),
            **_pick(scenario_raw, ("environment", "timing")),
        },
        "controller": {
            "control": _pick(
                control, ("mode", "thrust_limits", "nominal", "surge_model", "sliding_mode")
            ),
        },
        "filter": {
            "control": _pick(control, ("mode", "thrust_limits", "cbf", "surge_model")),
            **_pick(scenario_raw, ("timing",)),
        },
        "recorder": {
            "output_dir": str(bag_dir.parent),
            "bag_name": bag_dir.name,
            "topics": _recorded_topics(),
            "qos_depth": 1000,
        },
    }
    # The observer reads only timing.sample_rate_hz and environment.gravity_m_s2 (undeclared keys
    # of a section nobody owns are ignored by rclpy, but keep the files minimal and exact).
    per_node["observer"]["timing"] = _pick(
        per_node["observer"].get("timing", {}), ("sample_rate_hz",)
    )
    per_node["observer"]["environment"] = _pick(
        per_node["observer"].get("environment", {}), ("gravity_m_s2",)
    )
    per_node["filter"]["timing"] = _pick(per_node["filter"].get("timing", {}), ("sample_rate_hz",))
    for node in ("observer", "filter"):
        for section in ("timing", "environment"):
            if not per_node[node].get(section):
                per_node[node].pop(section, None)
    if mode == "lockstep":
        # Everyone but the clock's source runs on sim time.
        for node in per_node:
            if node != "simulator":
                per_node[node]["use_sim_time"] = True
    # The simulator waits for the whole graph, recorder included, before sample 0.
    per_node["simulator"]["startup_topics"] = simulator_startup_topics(
        str(control.get("mode", "cbf")),
        str((control.get("observer") or {}).get("input", "applied")),
    )
    for node, extra in (overrides or {}).items():
        if node not in per_node:
            raise ValueError(f"overrides: unknown node {node!r}; nodes: {sorted(per_node)}")
        _deep_merge(per_node[node], extra)
    return per_node


def _deep_merge(dst: dict[str, Any], src: Mapping[str, Any]) -> None:
    for k, v in src.items():
        if isinstance(v, Mapping) and isinstance(dst.get(k), dict):
            _deep_merge(dst[k], v)
        else:
            dst[k] = v


def _all_contract_topics() -> list[str]:
    from rov_msgs_py import topics

    return list(topics.ALL_TOPICS)


def _recorded_topics() -> list[str]:
    """Contract topics plus the simulator extras the contract table does not (yet) list; the
    recorder rejects a topic named twice."""
    contract = _all_contract_topics()
    extras = [e for e in EXTRA_RECORDED_TOPICS if e.split(":", 1)[0] not in contract]
    return [*contract, *extras]


def prepare_scenario(
    scenario_path: Path,
    out_dir: Path,
    seed: int | None = None,
    duration_s: float | None = None,
) -> tuple[dict[str, Any], Path]:
    """Copy the scenario into ``out_dir/scenario.yaml`` with seed/duration overrides applied and
    validated (rov_sim.scenario), so the nodes and the post-processing read one and the same
    file."""
    from rov_sim.scenario import Scenario, _yaml_loader

    with open(scenario_path, encoding="utf-8") as fh:
        raw = yaml.load(fh, Loader=_yaml_loader()) or {}
    if seed is not None:
        raw["seed"] = int(seed)
    if duration_s is not None:
        raw["duration_s"] = float(duration_s)
    Scenario.from_dict(raw)  # fail here, naming the key, rather than in a node
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "scenario.yaml"
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(json.loads(json.dumps(raw, default=str)), fh, sort_keys=False)
    return raw, path


# ---------------------------------------------------------------- processes
_PR_SET_PDEATHSIG = 1


def _child_setup() -> None:
    """In the child before exec: own process group (the launcher decides when Ctrl-C reaches a
    node), and SIGTERM when the launcher dies so no node outlives it."""
    os.setpgrp()
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class NodeProcess:
    name: str
    module: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    started_wall: float
    returncode: int | None = None
    cpu_user_s: float = 0.0
    cpu_system_s: float = 0.0
    stopped_by_launcher: bool = False
    exited_wall: float | None = None

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def alive(self) -> bool:
        return self.returncode is None

    @property
    def cpu_s(self) -> float:
        return self.cpu_user_s + self.cpu_system_s


def proc_cpu_seconds(pid: int) -> tuple[float, float] | None:
    """(user, system) CPU seconds of a live process (/proc/<pid>/stat, proc(5) fields 14, 15)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            text = fh.read()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    tick = os.sysconf("SC_CLK_TCK")
    return int(fields[11]) / tick, int(fields[12]) / tick


class ProcessGroup:
    """The graph's child processes: start, reap (with rusage), stop in escalating steps."""

    def __init__(self, log_dir: Path, env: Mapping[str, str]) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(env)
        self.nodes: dict[str, NodeProcess] = {}
        self._lock = threading.Lock()

    def start(
        self,
        name: str,
        module: str,
        params_file: Path | None = None,
        extra_args: Sequence[str] = (),
    ) -> NodeProcess:
        if name in self.nodes and self.nodes[name].alive:
            raise RuntimeError(f"node {name!r} already running")
        cmd = [sys.executable, "-m", module, *extra_args]
        if params_file is not None:
            cmd += ["--ros-args", "--params-file", str(params_file)]
        log_path = self.log_dir / f"{name}.log"
        log = open(log_path, "ab")
        log.write(f"$ {' '.join(cmd)}\n".encode())
        log.flush()
        try:
            popen = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                preexec_fn=_child_setup,
            )
        finally:
            log.close()
        proc = NodeProcess(name, module, popen, log_path, time.monotonic())
        self.nodes[name] = proc
        return proc

    def reap(self) -> list[NodeProcess]:
        """Collect children that exited (non-blocking); returns the newly exited ones."""
        exited = []
        with self._lock:
            for proc in self.nodes.values():
                if not proc.alive:
                    continue
                live = proc_cpu_seconds(proc.pid)
                if live is not None:
                    proc.cpu_user_s, proc.cpu_system_s = live
                try:
                    pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
                except ChildProcessError:
                    pid, status, usage = proc.pid, 0, None
                if pid == 0:
                    continue
                proc.returncode = os.waitstatus_to_exitcode(status)
                proc.popen.returncode = proc.returncode
                proc.exited_wall = time.monotonic()
                if usage is not None:
                    proc.cpu_user_s, proc.cpu_system_s = usage.ru_utime, usage.ru_stime
                exited.append(proc)
        return exited

    def alive(self) -> list[str]:
        self.reap()
        return [n for n, p in self.nodes.items() if p.alive]

    def wait(self, names: Iterable[str], timeout_s: float) -> bool:
        """Wait until the named nodes exited; True if they all did within the timeout."""
        names = list(names)
        t_end = time.monotonic() + timeout_s
        while True:
            self.reap()
            if all(not self.nodes[n].alive for n in names if n in self.nodes):
                return True
            if time.monotonic() >= t_end:
                return False
            time.sleep(0.02)

    def signal(self, name: str, sig: int) -> None:
        proc = self.nodes[name]
        if proc.alive:
            proc.stopped_by_launcher = True
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self, name: str) -> None:
        """SIGKILL one node (fault injection) and reap it."""
        self.signal(name, signal.SIGKILL)
        self.wait([name], 5.0)

    def stop(
        self,
        names: Iterable[str] | None = None,
        sigint_timeout_s: float = 10.0,
        sigterm_timeout_s: float = 5.0,
    ) -> None:
        """SIGINT (clean shutdown: the recorder closes its bag), then SIGTERM, then SIGKILL."""
        names = [n for n in (names if names is not None else self.nodes) if n in self.nodes]
        for sig, timeout in (
            (signal.SIGINT, sigint_timeout_s),
            (signal.SIGTERM, sigterm_timeout_s),
            (signal.SIGKILL, 5.0),
        ):
            live = [n for n in names if self.nodes[n].alive]
            if not live:
                return
            for n in live:
                self.signal(n, sig)
            self.wait(live, timeout)

    def cpu_report(self) -> dict[str, dict[str, float]]:
        self.reap()
        return {
            n: {"user_s": p.cpu_user_s, "system_s": p.cpu_system_s, "total_s": p.cpu_s}
            for n, p in self.nodes.items()
        }


# ---------------------------------------------------------------- graph monitor (rclpy)
@dataclass
class MonitorState:
    clock_ns: int = -1
    status: dict[str, Any] | None = None
    clock_count: int = 0
    last_clock_wall: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


class GraphMonitor:
    """An rclpy node inside the launcher: graph discovery checks, /clock progress, /sim/status.

    Runs its own context (domain of the graph) and a spinning thread, so the launcher's main loop
    stays a plain polling loop.
    """

    def __init__(self, domain_id: int, name: str = "graph_launcher") -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.setdefault("AMENT_PREFIX_PATH", venv_prefix())
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain_id))
        self.node = rclpy.create_node(name, context=self.context)
        self.state = MonitorState()
        self._lock = threading.Lock()
        self.node.create_subscription(
            Clock,
            "/clock",
            self._on_clock,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
        )
        self.node.create_subscription(String, SIM_STATUS_TOPIC, self._on_status, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutdown races end the thread quietly
                if self._stop.is_set() or not self.context.ok():
                    return
                raise

    def _on_clock(self, msg: Any) -> None:
        with self._lock:
            self.state.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
            self.state.clock_count += 1
            self.state.last_clock_wall = time.monotonic()

    def _on_status(self, msg: Any) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            return
        with self._lock:
            self.state.status = status

    def counts(self, topic: str) -> tuple[int, int]:
        """(publishers, subscribers) of ``topic`` known to this participant."""
        return self.node.count_publishers(topic), self.node.count_subscribers(topic)

    def node_names(self) -> set[str]:
        return set(self.node.get_node_names())

    def wait_for(
        self,
        publishers: Mapping[str, int],
        subscribers: Mapping[str, int],
        timeout_s: float,
        alive: Any = None,
    ) -> tuple[bool, str]:
        """Wait until each topic has at least the given publisher / subscriber counts.

        ``alive`` (callable -> list of dead node names) aborts early when a node died. Returns
        (ok, description of what is still missing).
        """
        t_end = time.monotonic() + timeout_s
        missing = ""
        while time.monotonic() < t_end:
            if alive is not None:
                dead = alive()
                if dead:
                    return False, f"node(s) exited during start-up: {', '.join(dead)}"
            lacking = []
            for topic, n in publishers.items():
                have = self.node.count_publishers(topic)
                if have < n:
                    lacking.append(f"{topic} publishers {have}/{n}")
            for topic, n in subscribers.items():
                have = self.node.count_subscribers(topic)
                if have < n:
                    lacking.append(f"{topic} subscribers {have}/{n}")
            if not lacking:
                return True, ""
            missing = "; ".join(lacking)
            time.sleep(0.05)
        return False, missing

    def snapshot(self) -> MonitorState:
        with self._lock:
            return MonitorState(
                self.state.clock_ns,
                dict(self.state.status) if self.state.status else None,
                self.state.clock_count,
                self.state.last_clock_wall,
            )

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self.context.ok():
                self._rclpy.shutdown(context=self.context)


def expected_matches(
    control_mode: str, observer_input: str
) -> tuple[dict[str, int], dict[str, int]]:
    """(publishers, subscribers) the graph must show before the simulator starts (without it).

    Subscribers: every consumer of DESIGN.md section 4 plus the recorder; publishers: every
    non-simulator producer.
    """
    from rov_msgs_py import topics as t

    subs = {
        t.SIM_GROUND_TRUTH: 2,  # sensors, recorder
        SIM_GROUND_TRUTH_ACCEL_TOPIC: 2,  # sensors, recorder
        t.ROV_ODOMETRY: 5,  # reference, observer, controller, filter, recorder
        t.ROV_IMU: 2,  # observer, recorder
        t.ROV_REFERENCE: 2,  # controller, recorder
        t.ROV_DISTURBANCE_ESTIMATE: 1,  # recorder (+ controller with feed-forward)
        t.ROV_WRENCH_NOMINAL: 2,  # filter, recorder
        t.ROV_WRENCH: 2 if observer_input == "applied" else 1,  # recorder, observer
        t.ROV_CBF_STATE: 1,  # recorder
        SIM_STATUS_TOPIC: 1,
    }
    if control_mode != "observer_open_loop":
        subs[t.ROV_DISTURBANCE_ESTIMATE] = 2
    if observer_input == "nominal":
        subs[t.ROV_WRENCH_NOMINAL] = 3
    pubs = {
        t.ROV_ODOMETRY: 1,
        t.ROV_IMU: 1,
        t.ROV_REFERENCE: 1,
        t.ROV_DISTURBANCE_ESTIMATE: 1,
        t.ROV_WRENCH_NOMINAL: 1,
        t.ROV_WRENCH: 1,
        t.ROV_CBF_STATE: 1,
    }
    return pubs, subs


def simulator_startup_topics(control_mode: str, observer_input: str) -> list[str]:
    """The simulator's ``startup_topics`` (``topic:P:S``) for the launcher's full graph:
    :func:`expected_matches` plus the simulator's own endpoints (it counts itself)."""
    from rov_msgs_py import topics as t

    pubs, subs = expected_matches(control_mode, observer_input)
    own_pubs = {t.SIM_GROUND_TRUTH, SIM_GROUND_TRUTH_ACCEL_TOPIC, SIM_STATUS_TOPIC}
    entries = []
    for topic in dict.fromkeys([*subs, *pubs]):
        p = pubs.get(topic, 0) + int(topic in own_pubs)
        n = subs.get(topic, 0) + int(topic == t.ROV_WRENCH)
        entries.append(f"{topic}:{p}:{n}")
    return entries


def format_progress(t_s: float, total_s: float, wall_s: float, width: int = 30) -> str:
    frac = 0.0 if total_s <= 0 else min(max(t_s / total_s, 0.0), 1.0)
    filled = round(frac * width)
    rtf = t_s / wall_s if wall_s > 0 else math.nan
    return (
        f"[{'#' * filled}{'.' * (width - filled)}] {t_s:7.2f}/{total_s:.2f} s sim"
        f"  {wall_s:6.1f} s wall  x{rtf:5.2f}"
    )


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


@dataclass
class RunHooks:
    """Callbacks into a running graph (fault injection, benchmarks).

    ``at_sim_time``: list of (t_s, fn(group, monitor)) run once /clock passed t_s (lockstep) or
    that much wall time passed since the simulator started (realtime). ``while_running``: called
    every loop iteration with (group, monitor).
    """

    at_sim_time: list[tuple[float, Any]] = field(default_factory=list)
    while_running: Any = None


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
) -> GraphRunResult:
    """Run the whole graph once: params, processes, matching, simulation, clean stop.

    The bag ends up in ``out_dir/bag`` and logs in ``out_dir/logs``; post-processing (Series,
    summary.json, figures) is :func:`rov_sim.bag_series.write_outputs`. ``extra_processes``
    maps a name to (module, params) of additional nodes started with the graph (benchmark relays),
    ``extra_args`` their command-line arguments before ``--ros-args``.
    ``allowed_exits`` names nodes whose early exit is not a failure (a fault test kills them).
    """
    if mode not in TIME_MODES:
        raise ValueError(f"mode = {mode!r}: must be one of {TIME_MODES}")
    out = Path(out_dir)
    bag_dir = out / "bag"
    if bag_dir.exists() and any(bag_dir.iterdir()):
        raise FileExistsError(f"{bag_dir} exists and is not empty: choose another --out")
    raw, scenario_file = prepare_scenario(Path(scenario_path), out, seed, duration_s)
    total_s = float(raw.get("duration_s", 250.0))
    params = node_parameters(raw, scenario_file.resolve(), mode, bag_dir.resolve(), overrides)
    params_dir = out / "params"
    files = {n: write_params_file(params_dir / f"{n}.yaml", p) for n, p in params.items()}
    extra = dict(extra_processes or {})
    for name, (_module, p) in extra.items():
        files[name] = write_params_file(params_dir / f"{name}.yaml", p)
    domain = pick_domain_id() if domain_id is None else int(domain_id)
    env = ros_env(domain)
    group = ProcessGroup(out / "logs", env)
    hooks = hooks or RunHooks()
    pending_hooks = sorted(hooks.at_sim_time, key=lambda h: h[0])
    allowed = set(allowed_exits)
    failures: list[str] = []
    control = raw.get("control") or {}
    control_mode = str(control.get("mode", "cbf"))
    observer_input = str((control.get("observer") or {}).get("input", "applied"))

    previous_sigint = signal.getsignal(signal.SIGINT)
    interrupted = threading.Event()

    def on_sigint(signum: int, frame: object) -> None:
        interrupted.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, on_sigint)
    monitor: GraphMonitor | None = None
    wall0 = time.monotonic()
    sim_started: float | None = None
    sim_ended: float | None = None

    def dead_early() -> list[str]:
        group.reap()
        return [
            n
            for n, p in group.nodes.items()
            if not p.alive and not p.stopped_by_launcher and n not in allowed and n != "simulator"
        ]

    try:
        monitor = GraphMonitor(domain)
        for name in GRAPH_NODES:
            if name != "simulator":
                group.start(name, NODE_MODULES[name], files[name])
        for name, (module, _p) in extra.items():
            group.start(name, module, files[name], (extra_args or {}).get(name, ()))
        pubs, subs = expected_matches(control_mode, observer_input)
        ok, missing = monitor.wait_for(pubs, subs, startup_timeout_s, alive=dead_early)
        if not ok:
            failures.append(f"graph not matched within {startup_timeout_s} s: {missing}")
            raise _Interrupted
        group.start("simulator", NODE_MODULES["simulator"], files["simulator"])
        sim_started = time.monotonic()
        first_clock: float | None = None
        tty = sys.stderr.isatty()
        cap = run_timeout_s if run_timeout_s is not None else 120.0 + 10.0 * total_s
        last_line = 0.0
        while True:
            if interrupted.is_set():
                failures.append("interrupted (Ctrl-C)")
                raise _Interrupted
            group.reap()
            dead = dead_early()
            if dead:
                failures.append(f"node(s) died: {', '.join(dead)}")
                raise _Interrupted
            sim = group.nodes["simulator"]
            snap = monitor.snapshot()
            if mode == "lockstep":
                t_sim = max(snap.clock_ns, 0) * 1e-9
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
                    t_sim, total_s, time.monotonic() - (first_clock or sim_started)
                )
                print(
                    "\r" + line if tty else line,
                    end="" if tty else "\n",
                    file=sys.stderr,
                    flush=True,
                )
            if not sim.alive:
                sim_ended = sim.exited_wall
                if sim.returncode != 0:
                    failures.append(f"simulator exited with code {sim.returncode}")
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
        others = [n for n in group.nodes if n != "recorder"]
        group.stop(others)
        # The recorder last, so it keeps everything the others published until their end.
        group.stop(["recorder"], sigint_timeout_s=20.0)
        status = monitor.snapshot().status if monitor is not None else None
        if monitor is not None:
            monitor.close()
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, previous_sigint)
    rec = group.nodes.get("recorder")
    if rec is not None and rec.returncode not in (0, None):
        failures.append(f"recorder exited with code {rec.returncode}")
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
    )
