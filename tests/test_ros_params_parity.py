"""Every section a control node declares reaches it through the generated params file.

A node runs on the defaults of any section the launcher does not forward to it (ROS ignores
what is not in the file, and the node only sees a default): the graph then differs from the
in-process runner without a word (docs/extending.md measured it: a new controller section left
out gave 98.7 N of nominal surge force in the graph against 243.3 N in-process). The sections
are read from each node's ``declare_tree`` call (its source, no ROS needed) and the forwarded
keys from ``rov_bringup.params_files.node_parameters`` for a scenario that sets every section.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest
from rov_bringup.params_files import node_parameters
from rov_bringup.scenario import load_scenario
from rov_control.controller_params import ControlParams

REPO = Path(__file__).resolve().parents[1]
NODES = {
    "disturbance_observer": "disturbance_observer_node.py",
    "nominal_controller": "nominal_controller_node.py",
    "cbf_safety_filter": "cbf_safety_filter_node.py",
}
SOURCE = REPO / "ros_ws" / "src" / "rov_control" / "rov_control"


def declared_sections(module: Path) -> set[str]:
    """The dotted section names of the module's ``declare_tree(self, {...})`` dict literal."""
    tree = ast.parse(module.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Call)
            and getattr(node.func, "id", getattr(node.func, "attr", "")) == "declare_tree"
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Dict)
        ):
            found |= {k.value for k in node.args[1].keys if isinstance(k, ast.Constant)}
    return found


def test_every_control_node_declares_its_sections_with_declare_tree() -> None:
    for name, file in NODES.items():
        assert declared_sections(SOURCE / file), f"{name}: no declare_tree call found"


@pytest.mark.parametrize("node", sorted(NODES))
def test_declared_control_sections_are_forwarded(node: str, tmp_path: Path) -> None:
    sc = load_scenario(REPO / "scenarios" / "vehicle.yaml")
    control = dict(sc.raw.get("control") or {})
    top = [f.name for f in dataclasses.fields(ControlParams)]
    # A control mapping that sets every section and top-level key (empty sections: the keys are
    # what is forwarded, not the values).
    full = {**{k: {} for k in top}, **control}
    for key in ("mode", "thrust_limits", "surge_disturbance_bound_n"):
        full[key] = control.get(key, getattr(sc.control, key))
    raw = {**sc.raw, "control": full}
    per_node = node_parameters(
        dataclasses.replace(sc, raw=raw), tmp_path / "scenario.yaml", "lockstep", tmp_path / "bag"
    )
    forwarded = set(per_node[node].get("control", {}))
    declared = declared_sections(SOURCE / NODES[node])
    wanted = {s.split(".", 1)[1] for s in declared if s.startswith("control.")}
    if "control" in declared:  # the top-level keys of ControlParams' own section
        wanted |= {"mode", "thrust_limits", "surge_disturbance_bound_n"}
    missing = sorted(wanted - forwarded)
    assert not missing, f"{node} declares control.{missing} but its params file omits them"
