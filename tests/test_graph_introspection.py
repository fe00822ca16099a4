"""What the ROS CLI shows of the graph's nodes, through rclpy's own clients (the same services
``ros2 param list/describe/get/set/dump`` call, and a /diagnostics subscription).

The nodes under test run in this process on a private ROS_DOMAIN_ID (conftest, LOCALHOST only),
spun by a background executor; the client talks to them over DDS like the CLI does. One test
starts the safety filter as its own process from a dumped params file.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rov_msgs_py import conversions, qos, topics  # noqa: E402
from rov_msgs_py.wiring import NODE_MODULES  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "paper.yaml"


def _node_class(name: str) -> type:
    import importlib

    module = importlib.import_module(NODE_MODULES[name])
    classes = [
        v
        for v in vars(module).values()
        if isinstance(v, type) and issubclass(v, Node) and v is not Node
        and v.__module__ == module.__name__
    ]  # fmt: skip
    assert len(classes) == 1, classes
    return classes[0]


def _required(name: str, tmp: Path) -> list[Parameter]:
    """The parameters a node cannot start without (and a simulator that never starts)."""
    if name in ("simulator", "sensors"):
        extra = [Parameter("scenario_file", value=str(SCENARIO))]
        if name == "simulator":
            extra.append(Parameter("startup_settle_s", value=100.0))
        return extra
    if name == "recorder":
        return [Parameter("output_dir", value=str(tmp / "bags"))]
    return []


class Graph:
    """Nodes + one client node in a private context, spun in a background thread."""

    def __init__(self, domain_id: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.client = Node("introspection_client", context=self.context)
        self.executor.add_node(self.client)
        self.nodes: list[Node] = []
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def add(self, cls: type, **kwargs: Any) -> Any:
        node = cls(context=self.context, **kwargs)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove(self, node: Node) -> None:
        self.executor.remove_node(node)
        self.nodes.remove(node)
        close = getattr(node, "close", None)
        if callable(close):
            close()
        node.destroy_node()

    def params(self, remote: str) -> AsyncParameterClient:
        client = AsyncParameterClient(self.client, remote)
        assert client.wait_for_services(timeout_sec=10.0), f"{remote}: no parameter services"
        return client

    def shutdown(self) -> None:
        self._stop = True
        self._thread.join(timeout=5)
        for node in list(self.nodes):
            self.remove(node)
        self.client.destroy_node()
        rclpy.shutdown(context=self.context)


def wait(future: Any, timeout_s: float = 10.0) -> Any:
    end = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < end:
        time.sleep(0.01)
    assert future.done(), "service call timed out"
    return future.result()


def wait_for(cond: Callable[[], bool], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


@pytest.fixture
def graph(ros_domain_id: Any) -> Iterator[Graph]:
    g = Graph(ros_domain_id.domain_id)
    try:
        yield g
    finally:
        g.shutdown()


def _dump(graph: Graph, remote: str) -> dict[str, Any]:
    """name -> value of every parameter, as ``ros2 param dump`` reads them (list + get)."""
    client = graph.params(remote)
    names = list(wait(client.list_parameters()).result.names)
    values = wait(client.get_parameters(names)).values
    return {n: parameter_value_to_python(v) for n, v in zip(names, values, strict=True)}


def _dump_yaml(node_name: str, values: dict[str, Any], path: Path) -> None:
    """A params file in ``ros2 param dump`` format: the dotted names nested."""
    import yaml

    tree: dict[str, Any] = {}
    for name, value in sorted(values.items()):
        *parents, key = name.split(".")
        leaf = tree
        for part in parents:
            leaf = leaf.setdefault(part, {})
        leaf[key] = list(value) if isinstance(value, list | tuple) else value
    path.write_text(yaml.dump({f"/{node_name}": {"ros__parameters": tree}}, sort_keys=False))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def test_describe_shows_ranges_units_and_read_only(graph: Graph) -> None:
    graph.add(_node_class("cbf_safety_filter"))
    client = graph.params("cbf_safety_filter")
    names = [
        "control.cbf.t1_s",
        "control.cbf.delta_1_m",
        "control.cbf.gamma_min",
        "control.mode",
        "control.thrust_limits",
    ]
    d = {x.name: x for x in wait(client.describe_parameters(names)).descriptors}
    t1 = d["control.cbf.t1_s"]  # envelope, frozen at run time
    assert t1.read_only
    assert "[s]" in t1.description and "safety envelope, frozen at run time" in t1.description
    assert [(r.from_value, r.to_value) for r in t1.floating_point_range] == [(0.0, math.inf)]
    assert t1.additional_constraints == "> 0"
    d1 = d["control.cbf.delta_1_m"]  # envelope, only lower
    assert not d1.read_only and "only to a lower value" in d1.description
    assert [(r.from_value, r.to_value) for r in d1.floating_point_range] == [(-math.inf, 0.0)]
    gmin = d["control.cbf.gamma_min"]
    assert not gmin.read_only and "NaN = unset" in gmin.additional_constraints
    assert "only to a higher value" in gmin.description
    assert list(gmin.floating_point_range) == []  # NaN ("unset") is in no range
    mode = d["control.mode"]
    assert mode.read_only and "read-only: fixed at start-up because" in mode.description
    assert mode.additional_constraints == "cbf, nominal, observer_open_loop, sliding_mode"
    limits = d["control.thrust_limits"]
    assert not limits.read_only
    assert [(r.from_value, r.to_value) for r in limits.floating_point_range] == [(0.0, math.inf)]
    # A node-level parameter validated by check_positive: its range too, read-only.
    (deadline,) = wait(client.describe_parameters(["nominal_deadline_s"])).descriptors
    assert deadline.read_only and deadline.additional_constraints == "> 0"
    assert [(r.from_value, r.to_value) for r in deadline.floating_point_range] == [(0.0, math.inf)]
    value = wait(client.get_parameters(["control.cbf.gamma_min"])).values[0]
    assert value.type == ParameterType.PARAMETER_DOUBLE and math.isnan(value.double_value)


def _result(graph: Graph, remote: str, params: list[Parameter]) -> Any:
    return wait(graph.params(remote).set_parameters(params)).results[0]


def test_set_runtime_parameters_validated_and_refused(graph: Graph) -> None:
    node = graph.add(_node_class("cbf_safety_filter"))
    ok = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.delta_1_m", value=-0.09)])
    assert ok.successful, ok.reason
    # Above the descriptor's range: rclpy's own range check names it.
    high = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.delta_1_m", value=1.0)])
    assert not high.successful and "Max: 0.0" in high.reason
    assert "control.cbf.delta_1_m" in high.reason
    # The open end point passes the closed descriptor range; the section's rule refuses it.
    zero = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.delta_1_m", value=0.0)])
    assert not zero.successful
    assert zero.reason == "control.cbf.delta_1_m = 0.0: must be a finite number < 0"
    # Cross-field rule, the same as at start-up.
    cross = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.delta_2_m", value=-0.05)])
    assert not cross.successful
    assert cross.reason == "control.cbf.delta_2_m = -0.05: must be < control.cbf.delta_1_m = -0.09"
    fixed = _result(graph, "cbf_safety_filter", [Parameter("control.mode", value="nominal")])
    assert not fixed.successful and "read-only" in fixed.reason
    sim = _result(graph, "cbf_safety_filter", [Parameter("use_sim_time", value=True)])
    assert not sim.successful and sim.reason.startswith("use_sim_time: read-only at run time")
    values = _dump(graph, "cbf_safety_filter")
    assert values["control.cbf.delta_1_m"] == -0.09 and values["control.cbf.t1_s"] == 0.01
    assert values["control.cbf.delta_2_m"] == -0.15 and values["use_sim_time"] is False
    assert node.runtime.changed == {"control.cbf.delta_1_m": -0.09}
    # A gamma clamp: a lower clamp set (tighter than none) and back to NaN (none: looser).
    on = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.gamma_min", value=-2.0)])
    assert on.successful, on.reason
    off = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.gamma_min", value=math.nan)])
    assert not off.successful and "only tighten the safety envelope" in off.reason
    assert node.runtime.changed["control.cbf.gamma_min"] == -2.0


def test_runtime_thrust_limit_takes_effect_at_the_next_sample(graph: Graph) -> None:
    """Mode nominal: the filter passes the nominal surge force through, clipped to
    control.thrust_limits; a new limit set at run time clips the next sample."""
    graph.add(
        _node_class("cbf_safety_filter"),
        parameter_overrides=[
            Parameter("control.mode", value="nominal"),
            Parameter("nominal_deadline_s", value=0.05),
        ],
    )
    out: list[float] = []
    graph.client.create_subscription(
        WrenchStamped,
        topics.ROV_WRENCH,
        lambda m: out.append(m.wrench.force.x),
        qos.to_rclpy(qos.qos_for(topics.ROV_WRENCH)),
    )
    nominal_pub = graph.client.create_publisher(
        WrenchStamped, topics.ROV_WRENCH_NOMINAL, qos.to_rclpy(qos.qos_for(topics.ROV_WRENCH))
    )
    odom_pub = graph.client.create_publisher(
        Odometry, topics.ROV_ODOMETRY, qos.to_rclpy(qos.qos_for(topics.ROV_ODOMETRY))
    )
    import numpy as np

    assert wait_for(
        lambda: nominal_pub.get_subscription_count() > 0 and odom_pub.get_subscription_count() > 0,
        10.0,
    )

    def sample() -> float:
        n = len(out)
        t_ns = time.time_ns()
        tau = np.zeros(6)
        tau[0] = 300.0
        nominal_pub.publish(conversions.wrench_to_msg(t_ns, tau))
        odom_pub.publish(conversions.odometry_to_msg(t_ns, np.zeros(6), np.zeros(6)))
        assert wait_for(lambda: len(out) > n, 5.0), "no /rov/wrench"
        return out[-1]

    assert wait_for(lambda: graph.client.count_subscribers(topics.ROV_WRENCH) > 0, 5.0)
    time.sleep(0.3)  # the filter's /rov/wrench writer matches our reader
    assert sample() == 300.0
    limit = Parameter("control.thrust_limits", value=[250.0, 500.0, 500.0, 100.0, 100.0, 100.0])
    res = _result(graph, "cbf_safety_filter", [limit])
    assert res.successful, res.reason
    assert sample() == 250.0
    bad = _result(graph, "cbf_safety_filter", [Parameter("control.thrust_limits", value=[1.0] * 5)])
    assert not bad.successful and "a list of 6 numbers" in bad.reason
    assert sample() == 250.0


def test_controller_gains_settable_observer_gains_frozen(graph: Graph) -> None:
    """Each control node validates its own runtime parameters; the rebuilt parameters wait for
    the next sample (none here, so the live ones are unchanged)."""
    ctrl = graph.add(_node_class("nominal_controller"))
    obs = graph.add(_node_class("disturbance_observer"))
    res = _result(graph, "nominal_controller", [Parameter("control.nominal.kp", value=12.0)])
    assert res.successful, res.reason
    assert ctrl.runtime._pending.nominal.kp == 12.0 and ctrl.control.nominal.kp == 10.0
    bad = _result(graph, "nominal_controller", [Parameter("control.nominal.kd", value=-1.0)])
    assert not bad.successful and "control.nominal.kd" in bad.reason
    # The observer's gains are part of the safety envelope (the filter's error bound rests on
    # them): frozen at run time.
    res = _result(graph, "disturbance_observer", [Parameter("control.observer.a_per_s", value=5.0)])
    assert not res.successful and "read-only" in res.reason
    assert obs.runtime._pending is None
    fixed = _result(
        graph, "disturbance_observer", [Parameter("control.observer.input", value="nominal")]
    )
    assert not fixed.successful and "read-only" in fixed.reason
    for remote in ("nominal_controller", "disturbance_observer"):
        sim = _result(graph, remote, [Parameter("use_sim_time", value=True)])
        assert not sim.successful and sim.reason.startswith("use_sim_time: read-only")


@pytest.mark.parametrize("name", list(NODE_MODULES))
def test_dump_loads_back_unchanged(name: str, graph: Graph, tmp_path: Path) -> None:
    cls = _node_class(name)
    node = graph.add(cls, parameter_overrides=_required(name, tmp_path))
    dumped = _dump(graph, name)
    assert dumped, name
    graph.remove(node)
    if name == "recorder":  # the same bag directory again: the first one must be gone
        import shutil

        shutil.rmtree(tmp_path / "bags")
    path = tmp_path / f"{name}.yaml"
    _dump_yaml(name, dumped, path)
    again = graph.add(cls, cli_args=["--ros-args", "--params-file", str(path)])
    reloaded = {n: again.get_parameter(n).value for n in dumped}
    reloaded = {n: list(v) if hasattr(v, "tolist") or isinstance(v, tuple) else v
                for n, v in reloaded.items()}  # fmt: skip
    diff = {n: (dumped[n], reloaded[n]) for n in dumped if not _same(dumped[n], reloaded[n])}
    assert not diff, diff
    assert sorted(_dump(graph, name)) == sorted(dumped)


def test_dumped_filter_params_start_the_node_process(ros_domain_id: Any, tmp_path: Path) -> None:
    """The params file of a dump (a None-valued optional as NaN) starts the real executable."""
    path = tmp_path / "filter.yaml"
    path.write_text(
        "/cbf_safety_filter:\n  ros__parameters:\n    control:\n      cbf:\n"
        "        gamma_min: .nan\n        gamma_max: 3.0\n        k2: 20.0\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", NODE_MODULES["cbf_safety_filter"], "--ros-args",
         "--params-file", str(path)],
        env=ros_domain_id.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    g = Graph(ros_domain_id.domain_id)
    try:
        values = _dump(g, "cbf_safety_filter")
        assert math.isnan(values["control.cbf.gamma_min"])
        assert values["control.cbf.gamma_max"] == 3.0 and values["control.cbf.k2"] == 20.0
    finally:
        g.shutdown()
        proc.terminate()
        out = proc.communicate(timeout=20)[0]
    assert proc.returncode in (0, -15), out


def _collect_diagnostics(graph: Graph) -> dict[str, Any]:
    seen: dict[str, Any] = {}

    def cb(msg: DiagnosticArray) -> None:
        for status in msg.status:
            seen[status.name] = status

    graph.client.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS, cb, qos.to_rclpy(qos.DIAGNOSTIC)
    )
    return seen


def test_diagnostics_from_every_node(graph: Graph, tmp_path: Path) -> None:
    seen = _collect_diagnostics(graph)
    for name in NODE_MODULES:
        graph.add(_node_class(name), parameter_overrides=_required(name, tmp_path))
    names = {n.get_name() for n in graph.nodes}
    assert wait_for(lambda: {s.split(":")[0] for s in seen} >= names, 6.0), sorted(seen)
    # No odometry ever came: after odometry_timeout_s the filter publishes the safe command and
    # says so (ERROR); every other node is OK (the simulator waits for its graph).
    assert wait_for(lambda: seen["cbf_safety_filter: safety filter"].level == b"\x02", 3.0)
    levels = {s.name: s.level for s in seen.values()}
    assert levels == {
        "recorder: bag recorder": b"\x00",
        "sensors: sensor models": b"\x00",
        "reference_source: reference": b"\x00",
        "disturbance_observer: disturbance observer": b"\x00",
        "nominal_controller: nominal controller": b"\x00",
        "cbf_safety_filter: safety filter": b"\x02",
        "simulator: plant": b"\x00",
    }
    filt = {kv.key: kv.value for kv in seen["cbf_safety_filter: safety filter"].values}
    assert filt["odometry_stale"] == "true" and filt["last QP status"] == "11"
    assert seen["simulator: plant"].hardware_id == "rov"
    sim = {kv.key: kv.value for kv in seen["simulator: plant"].values}
    assert sim["waiting_for_graph"] == "true" and sim["missed deadlines"] == "0"


def test_sim_time_without_clock_warns(graph: Graph) -> None:
    seen = _collect_diagnostics(graph)
    t0 = time.monotonic()
    node = graph.add(
        _node_class("nominal_controller"),
        parameter_overrides=[Parameter("use_sim_time", value=True)],
    )
    key = "nominal_controller: nominal controller"
    assert wait_for(lambda: key in seen and seen[key].level == b"\x01", 5.0)
    # The condition is raised CLOCK_GRACE_S after start-up, checked every TICK_S.
    assert node.health.active["clock_missing"]
    values = {kv.key: kv.value for kv in seen[key].values}
    assert values["clock_missing"] == "true"
    assert "no /clock received" in seen[key].message
    assert time.monotonic() - t0 > 0.5  # not before the grace period


def test_sim_time_without_clock_logs_one_warning(ros_domain_id: Any) -> None:
    """The real executable on sim time with nobody publishing /clock: one warning line, not one
    per tick, and the node keeps running."""
    proc = subprocess.Popen(
        [sys.executable, "-m", NODE_MODULES["disturbance_observer"], "--ros-args",
         "-p", "use_sim_time:=true"],
        env=ros_domain_id.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: any("ready" in line for line in lines), 30.0), lines
        assert wait_for(lambda: any("no /clock received" in line for line in lines), 5.0), lines
        time.sleep(2.0)  # eight more watchdog ticks
        assert proc.poll() is None, lines
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    warnings = [line for line in lines if "no /clock received" in line]
    assert len(warnings) == 1 and warnings[0].startswith("[WARN]"), warnings


def test_launcher_params_file_with_null_optional_loads(graph: Graph, tmp_path: Path) -> None:
    """A scenario's explicit ``gamma_min: null`` reaches the node as NaN (unset), not as the
    string 'null' rcl would make of it."""
    from rov_bringup import params_files

    path = params_files.write_params_file(
        tmp_path / "filter.yaml", {"control": {"cbf": {"gamma_min": None, "gamma_max": 2.0}}}
    )
    node = graph.add(
        _node_class("cbf_safety_filter"), cli_args=["--ros-args", "--params-file", str(path)]
    )
    assert math.isnan(node.get_parameter("control.cbf.gamma_min").value)
    assert node.control.cbf.gamma_min is None and node.control.cbf.gamma_max == 2.0


def test_envelope_may_only_tighten_at_run_time(graph: Graph) -> None:
    """issue 18, item 3: a run-time set of an envelope parameter is refused, with the reason,
    unless it tightens the envelope relative to the value in force; the cross-field rules of
    the scenario loader apply as well (the surge limit above the disturbance bound)."""
    node = graph.add(_node_class("cbf_safety_filter"))

    def set_(name: str, value: Any) -> Any:
        return _result(graph, "cbf_safety_filter", [Parameter(name, value=value)])

    loose = set_("control.cbf.delta_1_m", -0.01)  # toward the structure
    assert not loose.successful
    assert loose.reason.startswith("control.cbf.delta_1_m = -0.01: a run-time change may only")
    assert "must be <= -0.08, the value in force" in loose.reason
    assert set_("control.cbf.delta_1_m", -0.09).successful
    again = set_("control.cbf.delta_1_m", -0.085)  # looser than the value now in force
    assert not again.successful and "must be <= -0.09" in again.reason
    assert not set_("control.cbf.delta_2_m", -0.2).successful  # a wider band
    assert set_("control.cbf.delta_2_m", -0.14).successful
    huge = set_("control.thrust_limits", [1e9, 500.0, 500.0, 100.0, 100.0, 100.0])
    assert not huge.successful and "element 0 must be <= 500" in huge.reason
    weak = set_("control.thrust_limits", [120.0, 500.0, 500.0, 100.0, 100.0, 100.0])
    assert not weak.successful
    assert "must be > control.surge_disturbance_bound_n = 200 N" in weak.reason
    assert set_("control.thrust_limits", [400.0, 500.0, 500.0, 100.0, 100.0, 100.0]).successful
    assert not set_("control.thrust_limits", [450.0, 500.0, 500.0, 100.0, 100.0, 100.0]).successful
    for name, value in (("control.cbf.k3", 0.0), ("control.cbf.t1_s", 1e9)):
        frozen = set_(name, value)
        assert not frozen.successful and "read-only" in frozen.reason, name
    assert not set_("control.cbf.gamma_max", 2.0).successful  # a clamp where none was: looser
    assert not set_("control.surge_disturbance_bound_n", 100.0).successful
    assert node.runtime.changed == {
        "control.cbf.delta_1_m": -0.09,
        "control.cbf.delta_2_m": -0.14,
        "control.thrust_limits": (400.0, 500.0, 500.0, 100.0, 100.0, 100.0),
    }
    values = _dump(graph, "cbf_safety_filter")
    assert values["control.cbf.delta_1_m"] == -0.09 and values["control.cbf.k3"] == 100.0


def test_vehicle_mode_refuses_every_envelope_set(graph: Graph) -> None:
    """lock_envelope (the vehicle mode): no envelope parameter is settable at run time, a
    tightening included; other run-time parameters still are."""
    locked = [Parameter("lock_envelope", value=True)]
    graph.add(_node_class("cbf_safety_filter"), parameter_overrides=locked)
    graph.add(_node_class("nominal_controller"), parameter_overrides=locked)
    tight = _result(graph, "cbf_safety_filter", [Parameter("control.cbf.delta_1_m", value=-0.09)])
    assert not tight.successful and "read-only" in tight.reason
    (d1,) = wait(
        graph.params("cbf_safety_filter").describe_parameters(["control.cbf.delta_1_m"])
    ).descriptors
    assert d1.read_only and "vehicle mode, lock_envelope = true" in d1.description
    limits = Parameter("control.thrust_limits", value=[400.0, 500.0, 500.0, 100.0, 100.0, 100.0])
    assert not _result(graph, "nominal_controller", [limits]).successful
    gain = _result(graph, "nominal_controller", [Parameter("control.nominal.kp", value=12.0)])
    assert gain.successful, gain.reason
    off = _result(graph, "cbf_safety_filter", [Parameter("lock_envelope", value=False)])
    assert not off.successful and "read-only" in off.reason


def test_an_integer_for_a_double_stays_a_double(graph: Graph) -> None:
    """``-p control.cbf.k1:=1`` and a run-time set of an integer: the parameter keeps its
    double type (ros2 param get shows 1.0), the value is the same number."""
    graph.add(
        _node_class("cbf_safety_filter"),
        cli_args=["--ros-args", "-p", "control.cbf.k1:=1", "-p", "odometry_timeout_s:=1"],
    )
    ctrl = graph.add(_node_class("nominal_controller"))
    client = graph.params("cbf_safety_filter")
    k1, timeout = wait(client.get_parameters(["control.cbf.k1", "odometry_timeout_s"])).values
    assert k1.type == ParameterType.PARAMETER_DOUBLE and k1.double_value == 1.0
    assert timeout.type == ParameterType.PARAMETER_DOUBLE and timeout.double_value == 1.0
    # An integer list for a list of doubles (a tighter surge limit).
    limits = Parameter("control.thrust_limits", value=[400, 500, 500, 100, 100, 100])
    edge = _result(graph, "cbf_safety_filter", [limits])
    assert edge.successful, edge.reason
    (value,) = wait(client.get_parameters(["control.thrust_limits"])).values
    assert value.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(value.double_array_value) == [400.0, 500.0, 500.0, 100.0, 100.0, 100.0]
    res = _result(graph, "nominal_controller", [Parameter("control.nominal.kp", value=12)])
    assert res.successful, res.reason
    assert ctrl.runtime._pending.nominal.kp == 12.0
    (kp,) = wait(graph.params("nominal_controller").get_parameters(["control.nominal.kp"])).values
    assert kp.type == ParameterType.PARAMETER_DOUBLE
