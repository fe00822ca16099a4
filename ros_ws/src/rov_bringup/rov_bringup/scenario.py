"""A whole run: the plant's sections, the reference and the controller, and the rules between them.

``rov_sim.plant_config.PlantConfig`` holds what the simulator and sensors need; this class adds the
``reference`` and ``control`` sections (owned by ``rov_control``) and checks, before anything
starts, the rules that span the two: the reference must lie inside the safe band, the controller
samples at the sensor rate, the observer's gravity is the plant's, and the controller's surge
disturbance bound (the floor of its surge thrust limit) covers the plant's jet. This is the only
module that sees both packages (``rov_bringup`` is the floor above them).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from rov_control.controller_params import ControlParams, wiring_options
from rov_control.reference import ReferenceParams
from rov_msgs_py.param_schema import fail, subsection
from rov_msgs_py.scenario_file import read_scenario_dict
from rov_msgs_py.wiring import WiringOptions
from rov_sim.plant_config import CONTROL_SECTIONS, PlantConfig

__all__ = ["Scenario", "load_scenario", "scenario_from_dict"]


@dataclass(frozen=True)
class Scenario(PlantConfig):
    """One run; parsed from a scenario mapping by :func:`scenario_from_dict`."""

    SECTION: ClassVar[str] = "scenario"
    reference: ReferenceParams = subsection(ReferenceParams, derived=True)
    control: ControlParams = subsection(ControlParams, derived=True)

    def check(self) -> None:
        super().check()
        cbf = self.control.cbf
        x_ref = self.reference.surge_m
        if self.control.filter_enabled and not cbf.delta_2_m < x_ref < cbf.delta_1_m:
            raise fail(
                "reference",
                "surge_m",
                x_ref,
                f"inside the safe band (control.cbf.delta_2_m = {cbf.delta_2_m} < surge_m < "
                f"control.cbf.delta_1_m = {cbf.delta_1_m})",
            )

        # The controller's envelope must cover the plant's sustained push: the thrust limits'
        # floor (control.surge_disturbance_bound_n, ControlParams.check) is judged against it.
        bound = self.control.surge_disturbance_bound_n
        if self.jet.enabled and self.jet.force_n > bound:
            raise fail(
                "control",
                "surge_disturbance_bound_n",
                bound,
                f">= jet.force_n = {self.jet.force_n:g} N (the largest sustained surge push the "
                "controller must overcome includes the jet)",
            )

    @property
    def wiring(self) -> WiringOptions:
        return wiring_options(self.control)


def scenario_from_dict(d: Mapping[str, Any]) -> Scenario:
    """Validate a whole scenario mapping (every section, then the cross-section rules)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"scenario = {d!r}: must be a mapping")
    for key in CONTROL_SECTIONS:
        if d.get(key) is not None and not isinstance(d[key], Mapping):
            raise ValueError(f"{key} = {d[key]!r}: must be a mapping")
    plant = PlantConfig.from_dict({k: v for k, v in d.items() if k not in CONTROL_SECTIONS})
    d = _with_filter_geometry(d, plant)
    environment = plant.environment
    reference = ReferenceParams.from_dict(d.get("reference") or {})
    control = ControlParams.from_dict(d.get("control") or {}, environment.gravity_m_s2)
    values = {f.name: getattr(plant, f.name) for f in dataclasses.fields(plant)}
    values.update(reference=reference, control=control, raw=dict(d))
    return Scenario(**values)


def _with_filter_geometry(d: Mapping[str, Any], plant: PlantConfig) -> dict[str, Any]:
    """The scenario with the sampled-data filter told the structure's face, the hull and the
    sensor noise of this plant, where the control section does not set them itself: one source
    of truth for each (the filter node gets them through its parameters like any other key)."""
    out = dict(d)
    control = dict(out.get("control") or {})
    sampled = dict(control.get("sampled_cbf") or {})
    facts = {
        "face_north_m": plant.structure.face_north_m,
        "hull_dimensions_m": list(plant.vehicle.dimensions_m),
        "position_noise_m": plant.sensors.position_sigma_m,
        "velocity_noise_m_s": plant.sensors.linear_velocity_sigma_m_s,
    }
    changed = {k: v for k, v in facts.items() if k not in sampled}
    if not changed:
        return out
    sampled.update(changed)
    control["sampled_cbf"] = sampled
    out["control"] = control
    return out


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (``base:`` resolved, YAML 1.2 floats)."""
    return scenario_from_dict(read_scenario_dict(path))
