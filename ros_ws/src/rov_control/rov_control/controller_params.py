"""The scenario's ``control`` section (docs/CONTRACTS.md, scenarios/paper.yaml)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rov_control.cbf_filter import CbfParams
from rov_control.nominal_controller import NominalParams
from rov_control.observer import ObserverParams
from rov_control.sliding_mode import SlidingModeParams
from rov_control.surge_model import SurgeModelParams
from rov_control.validation import check_choice, check_vector, reject_unknown_keys

SECTION = "control"
MODES = ("cbf", "nominal", "observer_open_loop")
DEFAULT_THRUST_LIMITS = (500.0, 500.0, 500.0, 100.0, 100.0, 100.0)  # DESIGN.md 6.16


@dataclass(frozen=True)
class ControlParams:
    """mode cbf: nominal + filter; nominal: no filter; observer_open_loop: no disturbance
    feed-forward (Fig. 2) unless control.nominal.disturbance_feedforward says otherwise."""

    mode: str = "cbf"
    surge_model: SurgeModelParams = field(default_factory=SurgeModelParams)
    observer: ObserverParams = field(default_factory=ObserverParams)
    nominal: NominalParams = field(default_factory=NominalParams)
    sliding_mode: SlidingModeParams = field(default_factory=SlidingModeParams)
    cbf: CbfParams = field(default_factory=CbfParams)
    thrust_limits: tuple[float, ...] = DEFAULT_THRUST_LIMITS

    def __post_init__(self) -> None:
        check_choice(f"{SECTION}.mode", self.mode, MODES)
        lim = check_vector(f"{SECTION}.thrust_limits", self.thrust_limits, 6, positive=True)
        object.__setattr__(self, "thrust_limits", lim)

    @property
    def filter_enabled(self) -> bool:
        return self.mode == "cbf"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], gravity_m_s2: float = 9.82) -> ControlParams:
        reject_unknown_keys(
            SECTION,
            d,
            ("mode", "surge_model", "observer", "nominal", "sliding_mode", "cbf", "thrust_limits"),
        )
        mode = check_choice(f"{SECTION}.mode", d.get("mode", "cbf"), MODES)
        limits = check_vector(
            f"{SECTION}.thrust_limits", d.get("thrust_limits", DEFAULT_THRUST_LIMITS), 6, True
        )
        model = SurgeModelParams.from_dict(d.get("surge_model") or {})
        nominal_d = dict(d.get("nominal") or {})
        if mode == "observer_open_loop":
            nominal_d.setdefault("disturbance_feedforward", False)
        return cls(
            mode=mode,
            surge_model=model,
            observer=ObserverParams.from_dict(d.get("observer") or {}, model, gravity_m_s2),
            nominal=NominalParams.from_dict(nominal_d, model),
            sliding_mode=SlidingModeParams.from_dict(d.get("sliding_mode") or {}, limits[1:]),
            cbf=CbfParams.from_dict(d.get("cbf") or {}, model, limits[0]),
            thrust_limits=limits,
        )
