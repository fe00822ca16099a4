"""The plant's part of a scenario: timing, environment, vehicle, disturbances, sensors.

A scenario file (``rov_msgs_py.scenario_file``) describes a whole run. The sections the plant and
its sensors need are parsed here, each by the section class of the module that owns it, with the
one validation layer of ``rov_msgs_py.param_schema``; the ``reference`` and ``control`` sections
belong to ``rov_control`` and are left to it (the composition of the two, with the rules between
them, is ``rov_bringup.scenario``). The simulator and sensors nodes read their scenario file
through :func:`load_plant_config`, so they never need the controller package.

No ROS imports.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from rov_msgs_py.param_schema import ParamSpec, Section, fail, param, subsection
from rov_msgs_py.scenario_file import read_scenario_dict
from rov_msgs_py.structure import StructureParams

from rov_sim.current import CurrentParams
from rov_sim.environment import EnvironmentParams
from rov_sim.jet import JetParams
from rov_sim.sensors import SensorParams
from rov_sim.tether import TetherParams
from rov_sim.thrusters import ActuationParams
from rov_sim.vehicle import InitialState, VehicleParams
from rov_sim.waves import WaveParams

__all__ = [
    "PLANT_SECTIONS",
    "EnvironmentParams",
    "PlantConfig",
    "TimingParams",
    "load_plant_config",
]

# A physics step must tile the sample period; 1e-9 s is far below any step anyone would use
# and far above the rounding of a decimal literal such as 0.016666666666666666.
_TILING_TOLERANCE_S = 1e-9
# A scenario longer than a day of simulated time is a typo (1e12 s would run for centuries).
MAX_DURATION_S = 86400.0


@dataclass(frozen=True)
class TimingParams(Section):
    """Control/sensor sample rate and the plant's fixed RK4 step."""

    SECTION: ClassVar[str] = "timing"
    sample_rate_hz: float = param(
        15.0,
        "control and sensor sample rate (paper Section V: 15 Hz feedback)",
        "Hz",
        gt=0,
        le=1000,
    )
    physics_step_s: float = param(
        1.0 / 60.0, "fixed RK4 step of the plant; must tile the sample period", "s", gt=0, le=1
    )

    @property
    def sample_period_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    @property
    def steps_per_sample(self) -> int:
        return round(self.sample_period_s / self.physics_step_s)

    def check(self) -> None:
        period = self.sample_period_s
        n = round(period / self.physics_step_s)
        if n < 1 or abs(n * self.physics_step_s - period) > _TILING_TOLERANCE_S:
            raise fail(
                "timing",
                "physics_step_s",
                self.physics_step_s,
                f"> 0 and divide 1/sample_rate_hz = {period} s to 1e-9 s",
            )


@dataclass(frozen=True)
class PlantConfig(Section):
    """Everything the simulator and the sensor model need from a scenario."""

    SECTION: ClassVar[str] = "scenario"
    name: str = param("unnamed", "scenario name (used in run directories and plots)")
    description: str = param("", "free text")
    duration_s: float = param(250.0, "simulated duration", "s", gt=0, le=MAX_DURATION_S)
    seed: int = param(0, "scenario seed; waves, sensor noise and tether draw own streams", ge=0)
    timing: TimingParams = subsection(TimingParams)
    environment: EnvironmentParams = subsection(EnvironmentParams)
    vehicle: VehicleParams = subsection(VehicleParams)
    initial: InitialState = subsection(InitialState)
    waves: WaveParams = subsection(WaveParams)
    current: CurrentParams = subsection(CurrentParams)
    tether: TetherParams = subsection(TetherParams)
    jet: JetParams = subsection(JetParams)
    sensors: SensorParams = subsection(SensorParams)
    actuation: ActuationParams = subsection(ActuationParams)
    structure: StructureParams = subsection(StructureParams)
    raw: Mapping[str, Any] = field(default_factory=dict, metadata={"spec": ParamSpec(derived=True)})

    def check(self) -> None:
        # Delays live on the plant's grids: commands on the physics step, samples on the period.
        self.actuation.command_delay_steps(self.timing.physics_step_s)
        self.actuation.measurement_delay_samples(self.timing.sample_period_s)
        if abs(self.sensors.rate_hz - self.timing.sample_rate_hz) > 1e-9:
            raise fail(
                "sensors",
                "rate_hz",
                self.sensors.rate_hz,
                f"equal to timing.sample_rate_hz = {self.timing.sample_rate_hz} (the sensors "
                "sample the plant on the control sample grid)",
            )


# Top-level keys of a scenario file that the plant owns (the rest belongs to the controller).
PLANT_SECTIONS = tuple(f.name for f in PlantConfig.user_fields())
CONTROL_SECTIONS = ("reference", "control")


def plant_config_from_dict(d: Mapping[str, Any]) -> PlantConfig:
    """The plant sections of a whole-scenario mapping (``reference``/``control`` are skipped,
    every other unknown key is an error)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"scenario = {d!r}: must be a mapping")
    plant = {k: v for k, v in d.items() if k not in CONTROL_SECTIONS}
    config = PlantConfig.from_dict(plant)
    object.__setattr__(config, "raw", dict(d))
    return config


def load_plant_config(path: str | Path) -> PlantConfig:
    """Read a scenario file (``base:`` resolved) and parse its plant sections."""
    return plant_config_from_dict(read_scenario_dict(path))
