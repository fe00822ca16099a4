"""The files rov_bringup installs for the ROS tools (rov_bringup.ros_files): the committed files
are the generated ones, they are installed, and the launch files start exactly what the launcher
starts (graph_run.node_specs / prepare_run): nodes, executables, params files and their values,
remappings, namespaces, log file names.

The ``launch`` package is not in the PyPI wheels, so the launch files are read here by a small
interpreter of the XML launch frontend elements they use (arg with default and choices, node,
param from / name+value, remap, group, push-ros-namespace, set_remap, include, the ``if``
attribute, ``$(var)`` and ``$(find-pkg-share)``); that this subset behaves as in launch_xml of
Jazzy is what a full ROS 2 install checks (docs/ros_tools.md).
"""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest
import yaml
from rov_bringup import foxglove_layout, graph_run, live_view, ros_files
from rov_msgs_py import topics, wiring, workspace

REPO = Path(__file__).resolve().parents[1]
PKG_DIR = ros_files.PACKAGE_DIR
INSTALLED_SHARE = workspace.install_prefix() / "share" / "rov_bringup"


# ------------------------------------------------------------------ a launch_xml interpreter
@dataclass
class LaunchedNode:
    pkg: str
    exec: str
    name: str
    namespace: str
    params: list[tuple[str, str]]  # ("from", file) or (name, value), in order
    remaps: list[tuple[str, str]]
    ros_args: list[str]
    attrs: dict[str, str] = field(default_factory=dict)


class Launch:
    """Evaluates the XML launch files of rov_bringup with given arguments."""

    def __init__(self, share: Path, args: dict[str, str]) -> None:
        self.share = share
        self.args = dict(args)
        self.nodes: list[LaunchedNode] = []

    def subst(self, text: str, config: dict[str, str]) -> str:
        def one(m: re.Match[str]) -> str:
            kind, _, value = m.group(1).partition(" ")
            if kind == "var":
                if value not in config:
                    raise KeyError(f"launch configuration {value!r} not set")
                return config[value]
            if kind == "find-pkg-share":
                assert value == "rov_bringup", value
                return str(self.share)
            raise ValueError(f"substitution {kind!r} not interpreted here")

        prev = None
        while prev != text:
            prev, text = text, re.sub(r"\$\(([^()]*)\)", one, text)
        return text

    def run(self, file: Path) -> list[LaunchedNode]:
        self._file(file, dict(self.args), "", [])
        return self.nodes

    def _file(self, file: Path, config: dict[str, str], ns: str, remaps: list) -> None:
        root = ET.parse(file).getroot()
        assert root.tag == "launch", file
        self._children(root, config, ns, remaps)

    def _children(self, elem: ET.Element, config: dict[str, str], ns: str, remaps: list) -> None:
        for child in elem:
            cond = child.get("if")
            if cond is not None:
                value = self.subst(cond, config).lower()
                assert value in ("true", "false", "1", "0"), value
                if value in ("false", "0"):
                    continue
            tag = child.tag
            if tag == "arg":
                name = child.get("name")
                choices = [c.get("value") for c in child.findall("choice")]
                if name not in config:
                    default = child.get("default")
                    if default is None:
                        raise KeyError(f"launch argument {name!r} is required")
                    config[name] = self.subst(default, config)
                if choices:
                    assert config[name] in choices, (name, config[name], choices)
            elif tag == "group":
                self._children(child, dict(config), ns, list(remaps))
            elif tag == "push-ros-namespace":
                pushed = self.subst(child.get("namespace"), config)
                ns = "/" + "/".join(p for p in (ns + "/" + pushed).split("/") if p)
            elif tag == "set_remap":
                remaps.append(
                    (self.subst(child.get("from"), config), self.subst(child.get("to"), config))
                )
            elif tag == "include":
                inner = dict(config)
                for a in child.findall("arg"):
                    inner[a.get("name")] = self.subst(a.get("value"), config)
                self._file(Path(self.subst(child.get("file"), config)), inner, ns, list(remaps))
            elif tag == "node":
                params: list[tuple[str, str]] = []
                for p in child.findall("param"):
                    if p.get("from") is not None:
                        params.append(("from", self.subst(p.get("from"), config)))
                    else:
                        params.append((p.get("name"), self.subst(p.get("value"), config)))
                own = [
                    (self.subst(r.get("from"), config), self.subst(r.get("to"), config))
                    for r in child.findall("remap")
                ]
                self.nodes.append(
                    LaunchedNode(
                        pkg=child.get("pkg"),
                        exec=child.get("exec"),
                        name=child.get("name"),
                        namespace=ns,
                        params=params,
                        remaps=[*remaps, *own],
                        ros_args=self.subst(child.get("ros_args", ""), config).split(),
                        attrs=dict(child.attrib),
                    )
                )
            else:
                raise AssertionError(f"launch element <{tag}> not interpreted here")


def _launch(name: str, **args: str) -> list[LaunchedNode]:
    return Launch(PKG_DIR, args).run(PKG_DIR / "launch" / f"{name}.launch.xml")


def _merged_params(node: LaunchedNode) -> dict[str, Any]:
    """The parameters the node ends up with: the files in order, then the name/value ones
    (launch_ros passes them in this order; later ones win), values parsed as YAML."""
    out: dict[str, Any] = {}
    for key, value in node.params:
        if key == "from":
            doc = yaml.safe_load(Path(value).read_text(encoding="utf-8"))
            _deep_update(out, doc["/**"]["ros__parameters"])
        else:
            out[key] = yaml.safe_load(value)
    return out


def _deep_update(dst: dict[str, Any], src: dict[str, Any]) -> None:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _deep_update(dst[k], v)
        else:
            dst[k] = v


# ------------------------------------------------------------------ tests
def test_committed_files_are_the_generated_ones() -> None:
    assert ros_files.differences() == [], "run: python scripts/gen_ros_files.py"


def test_installed_share_holds_the_launch_files_and_configs() -> None:
    for rel in ros_files.generated_files():
        installed = INSTALLED_SHARE / rel
        assert installed.is_file(), f"{installed} missing: run bash scripts/setup_env.sh"
        assert installed.read_text(encoding="utf-8") == (PKG_DIR / rel).read_text(encoding="utf-8")


def test_executables_are_the_launchers_modules() -> None:
    """Every (pkg, exec) a launch file names is a console script of that package that runs the
    module the launcher starts, installed where ros2 run looks (lib/<pkg>/<exec>)."""
    scripts = {e.name: e.value for e in entry_points(group="console_scripts")}
    specs = {s.name: s for s in graph_run.node_specs({n: Path() for n in wiring.GRAPH_NODES})}
    modules = {**{n: s.module for n, s in specs.items()}, "live_view": graph_run.LIVE_VIEW_MODULE}
    for launch in ("sim_graph", "control"):
        for node in _launch(launch, live_view="true", record="true"):
            assert scripts[node.exec] == f"{modules[node.name]}:main", node.exec
            assert node.pkg == modules[node.name].split(".")[0]
            assert (workspace.install_prefix() / "lib" / node.pkg / node.exec).is_file()
    assert scripts["run_scenario"] == "rov_bringup.run_scenario_cli:entry"


def test_sim_graph_starts_what_the_launcher_starts(tmp_path: Path) -> None:
    """A run prepared by run_scenario.py --prepare-only, launched: the same nodes in the same
    order with the same params files, log file names and (no) namespace rules as run_graph."""
    _s, scenario_file, files = graph_run.prepare_run(REPO / "scenarios" / "paper.yaml", tmp_path)
    nodes = _launch(
        "sim_graph", params_dir=str(files["simulator"].parent), output_dir=str(tmp_path)
    )
    specs = graph_run.node_specs(files)
    assert [(n.pkg, n.exec, n.name) for n in nodes] == [(s.package, s.name, s.name) for s in specs]
    for node, spec in zip(nodes, specs, strict=True):
        assert node.params[0] == ("from", str(spec.params_file))
        assert node.namespace == "" and node.remaps == []
        assert node.ros_args == list(spec.ros_args) == graph_run.log_file_args(spec.name)
        merged = _merged_params(node)
        expected = ros_files.parameters_of({spec.name: spec.params_file})[spec.name]
        if spec.name in ("simulator", "sensors"):
            assert Path(merged.pop("scenario_file")).resolve() == scenario_file.resolve()
            expected.pop("scenario_file")
        if spec.name == "recorder":
            assert merged.pop("output_dir") == str(tmp_path)
            expected.pop("output_dir")
        assert merged == expected, spec.name
    assert nodes[-1].name == "simulator" and nodes[-1].attrs["on_exit"] == "shutdown"


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("scenario", ros_files.SHIPPED_SCENARIOS)
def test_installed_configs_are_what_prepare_run_writes(
    tmp_path: Path, scenario: str, mode: str
) -> None:
    """ros2 launch rov_bringup sim_graph.launch.xml scenario:=S mode:=M gives every node the
    parameters run_scenario.py S --mode M gives it, but for the values that name paths on the
    machine (scenario file, bag directory, live view port file), which come from the launch."""
    _s, scenario_file, files = graph_run.prepare_run(
        REPO / "scenarios" / f"{scenario}.yaml", tmp_path, mode
    )
    want = ros_files.parameters_of(files)
    nodes = _launch("sim_graph", scenario=scenario, mode=mode, live_view="true")
    assert {n.name for n in nodes} == set(want)
    for node in nodes:
        got = _merged_params(node)
        for key in ros_files.LAUNCH_SUPPLIED.get(node.name, ()):
            got.pop(key, None)
            want[node.name].pop(key, None)
        assert got == want[node.name], node.name
        if node.name in ("simulator", "sensors"):
            path = Path(dict(node.params)["scenario_file"]).resolve()
            assert path == (PKG_DIR / "config" / scenario / "scenario.yaml").resolve()
            assert yaml.safe_load(path.read_text()) == yaml.safe_load(scenario_file.read_text())
    live = next(n for n in nodes if n.name == "live_view")
    assert _merged_params(live)["port"] == live_view.DEFAULT_PORT
    assert _merged_params(live)["host"] == live_view.DEFAULT_HOST
    assert _merged_params(live).get("use_sim_time", False) is (mode == "lockstep")
    assert all(n.name != "live_view" for n in _launch("sim_graph", scenario=scenario, mode=mode))


def test_control_launch_remaps_the_driver_topics() -> None:
    nodes = _launch(
        "control", odometry_topic="/drv/odom", imu_topic="/drv/imu", wrench_topic="/drv/cmd"
    )
    assert [n.name for n in nodes] == list(wiring.CONTROL_NODES)
    for node in nodes:
        assert node.remaps == [
            ("rov/odometry", "/drv/odom"),
            ("rov/imu", "/drv/imu"),
            ("rov/wrench", "/drv/cmd"),
        ]
        params = _merged_params(node)
        assert "use_sim_time" not in params  # a vehicle runs on its own clock
        expected = PKG_DIR / "config" / "paper" / "params_realtime" / f"{node.name}.yaml"
        assert node.params[0] == ("from", str(expected))
    # The defaults are the contract names, relative (a namespace prefixes them).
    plain = _launch("control")
    assert plain[0].remaps[0] == (topics.relative(topics.ROV_ODOMETRY),) * 2
    recorded = _launch("control", record="true", live_view="true")
    assert [n.name for n in recorded] == ["recorder", *wiring.CONTROL_NODES, "live_view"]


@pytest.mark.parametrize("graph", ["sim_graph", "control"])
def test_vehicle_ns_is_the_launchers_namespace_rules(graph: str) -> None:
    nodes = _launch("vehicle_ns", namespace="/rov2", graph=graph)
    rules = topics.ros_namespace_args("/rov2")  # what run_graph passes every node
    assert rules == ["-r", "__ns:=/rov2", "-r", "/clock:=/rov2/clock"]
    for node in nodes:
        assert node.namespace == "/rov2"
        assert node.remaps[0] == tuple(rules[3].split(":="))
    names = [n.name for n in nodes]
    assert names == ([*wiring.GRAPH_NODES] if graph == "sim_graph" else [*wiring.CONTROL_NODES])
    with pytest.raises(KeyError, match="namespace"):
        _launch("vehicle_ns")


def test_launch_files_are_plain_xml_of_the_frontend() -> None:
    for path in sorted((PKG_DIR / "launch").glob("*.launch.xml")):
        root = ET.parse(path).getroot()
        assert root.tag == "launch"
        text = path.read_text(encoding="utf-8")
        assert ros_files.HEADER in text
        # No path of the machine that generated them: the checkout and the home directory (a
        # home of "/" is every absolute name, so it is not looked for).
        assert str(REPO) not in text
        assert len(Path.home().parts) < 2 or f"{Path.home()}/" not in text


def test_layout_reads_the_graph_topics() -> None:
    """Every topic the layout's panels name is a topic the graph publishes and the bag
    records, and every field path exists in the message definition."""
    import json

    from rov_msgs_py import msgdef

    text = (PKG_DIR / "foxglove" / "rov_layout.json").read_text(encoding="utf-8")
    layout = json.loads(text)
    assert layout["version"] == 1
    paths = re.findall(r'"(?:value|topicPath)": "(/[^"]+)"', text)
    paths += [p for _t, _y, series in foxglove_layout.PLOTS for p, *_ in series]
    assert len(paths) > 20
    for p in set(paths):
        topic, _, fields = p.partition(".")
        assert topic in topics.TOPIC_TYPES, p
        definition = msgdef.full_definition(topics.TOPIC_TYPES[topic])
        first = re.sub(r"\[.*\]$", "", fields.split(".")[0])
        assert re.search(rf"^\S+\s+{first}\b", definition, re.M), p
    assert '"/sim/scene"' in text and '"/diagnostics"' in text


def test_ros_env_sets_the_distribution() -> None:
    out = subprocess.run(
        ["bash", "-c", ". scripts/ros_env.sh && echo $ROS_DISTRO $ROS_AUTOMATIC_DISCOVERY_RANGE"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.split() == ["jazzy", "LOCALHOST"]


def test_run_scenario_takes_an_installed_scenario_by_name(tmp_path: Path) -> None:
    """ros2 run rov_bringup run_scenario paper: the name of an installed scenario is its file in
    share/rov_bringup/config/; a path stays a path."""
    from rov_bringup.run_scenario_cli import resolve_scenario

    assert resolve_scenario(Path("paper")) == INSTALLED_SHARE / "config" / "paper" / "scenario.yaml"
    given = REPO / "scenarios" / "paper.yaml"
    assert resolve_scenario(given) == given
    assert resolve_scenario(Path("no_such_scenario")) == Path("no_such_scenario")
