"""The ``environment`` section: gravity, water density, water depth (paper Tab. II, Tab. III)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from rov_msgs_py.param_schema import Section, param

__all__ = ["EnvironmentParams"]


@dataclass(frozen=True)
class EnvironmentParams(Section):
    """Gravity, water density and water depth (Tab. II, Tab. III)."""

    SECTION: ClassVar[str] = "environment"
    gravity_m_s2: float = param(9.82, "gravitational acceleration g (Tab. III)", "m/s^2", gt=0)
    rho_kg_m3: float = param(1000.0, "water density rho (Tab. III)", "kg/m^3", gt=0)
    water_depth_m: float = param(50.0, "water depth d at the monopile (Tab. II)", "m", gt=0)
