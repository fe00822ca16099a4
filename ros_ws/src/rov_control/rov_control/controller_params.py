"""The scenario's ``control`` section: mode, thrust limits and the controllers' subsections."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from rov_msgs_py.command_watchdog import CommandWatchdogParams
from rov_msgs_py.param_schema import ENVELOPE_FROZEN, TIGHTEN_LOWER, Section, param, subsection
from rov_msgs_py.wiring import WiringOptions

from rov_control.cbf_filter import CbfParams
from rov_control.cbf_sampled import SampledCbfParams
from rov_control.input_gate import InputGateParams
from rov_control.nominal_controller import NominalParams
from rov_control.observer import ObserverParams
from rov_control.sliding_mode import SlidingModeParams
from rov_control.surge_model import SurgeModelParams

SECTION = "control"
MODES = ("cbf", "nominal", "observer_open_loop", "sliding_mode")
# Not published in the paper (docs/decisions.md, thrust limits): four vectored horizontal
# thrusters of about 180 N give 500 N in surge and sway.
DEFAULT_THRUST_LIMITS = (500.0, 500.0, 500.0, 100.0, 100.0, 100.0)
# The largest sustained surge disturbance the controller must overcome (either direction): the
# paper's 150 N jet plus the environment's mean push (about 20 N before the jet, -17 N over the
# mission, scripts/retreat_check.py) and a margin. Transient peaks (tether snaps up to about
# 330 N) are not sustained: the thrust limit must only leave the filter authority beyond this.
DEFAULT_SURGE_DISTURBANCE_BOUND_N = 200.0
_SUBSECTIONS = (
    "surge_model", "observer", "nominal", "sliding_mode", "cbf", "sampled_cbf", "input_gate",
    "fallback",
)  # fmt: skip


# The last hop's watchdog measured these values (rov_msgs_py.command_watchdog): the filter's
# fallback is the same policy, so its defaults are those, written once.
_WATCHDOG = CommandWatchdogParams()
_FALLBACK_WHY = "measured as the safe retreat (scripts/retreat_check.py)"


@dataclass(frozen=True)
class FallbackParams(Section):
    """What the safety filter commands on samples it cannot trust (docs/nodes.md, fallback): the
    last hop's policy and values, measured on the paper's case (docs/interface.md, vehicle driver
    contract): a 200 N retreat beats the largest push toward the structure (+75 N at 5 m) twice
    over and opens 2-3 m in 3 s; zero afterwards never brought the vehicle back within 2 m."""

    SECTION: ClassVar[str] = "control.fallback"
    retreat_force_n: float = param(
        _WATCHDOG.retreat_force_n,
        "surge force along body -x (away from the structure) on untrusted samples", "N", ge=0,
        envelope=ENVELOPE_FROZEN, envelope_why=_FALLBACK_WHY,
    )  # fmt: skip
    retreat_duration_s: float = param(
        _WATCHDOG.retreat_duration_s, "how long the retreat lasts", "s", ge=0,
        envelope=ENVELOPE_FROZEN, envelope_why=_FALLBACK_WHY,
    )  # fmt: skip
    hold_force_n: float = param(
        _WATCHDOG.hold_force_n, "after the retreat, along body -x", "N", ge=0,
        envelope=ENVELOPE_FROZEN, envelope_why=_FALLBACK_WHY,
    )  # fmt: skip

    def check(self) -> None:
        if self.hold_force_n > self.retreat_force_n:
            raise ValueError(
                f"{self.SECTION}.hold_force_n = {self.hold_force_n!r}: must be <= "
                f"{self.SECTION}.retreat_force_n = {self.retreat_force_n!r}"
            )


@dataclass(frozen=True)
class ControlParams(Section):
    """mode cbf: nominal + filter; nominal: no filter; observer_open_loop: no disturbance
    feed-forward (Fig. 2) unless control.nominal.disturbance_feedforward says otherwise;
    sliding_mode: sliding-mode surge law in place of nominal + filter (no filter)."""

    SECTION: ClassVar[str] = "control"
    mode: str = param("cbf", "cbf: nominal + safety filter; nominal: no filter; "
                      "observer_open_loop: no feed-forward (Fig. 2); sliding_mode: "
                      "SMC surge law, no filter", choices=MODES)  # fmt: skip
    surge_model: SurgeModelParams = subsection(SurgeModelParams)
    observer: ObserverParams = subsection(ObserverParams)
    nominal: NominalParams = subsection(NominalParams)
    sliding_mode: SlidingModeParams = subsection(SlidingModeParams)
    cbf: CbfParams = subsection(CbfParams)
    sampled_cbf: SampledCbfParams = subsection(SampledCbfParams)
    input_gate: InputGateParams = subsection(InputGateParams)
    fallback: FallbackParams = subsection(FallbackParams)
    thrust_limits: tuple[float, ...] = param(
        DEFAULT_THRUST_LIMITS, "|tau_i| limits per DOF, applied by the filter", "N, N m",
        gt=0, length=6, envelope=TIGHTEN_LOWER,
        envelope_why="the filter must not command more than the thrusters give; the surge "
        "limit must stay above control.surge_disturbance_bound_n",
    )  # fmt: skip
    surge_disturbance_bound_n: float = param(
        DEFAULT_SURGE_DISTURBANCE_BOUND_N, "largest sustained surge disturbance, either "
        "direction, the controller must overcome (jet included); the surge thrust limit must "
        "exceed it", "N", gt=0, envelope=ENVELOPE_FROZEN,
        envelope_why="the thrust limits' floor",
    )  # fmt: skip

    def check(self) -> None:
        bound = self.surge_disturbance_bound_n
        if self.thrust_limits[0] <= bound:
            raise ValueError(
                f"control.thrust_limits = {list(self.thrust_limits)}: the surge limit (first "
                f"element) must be > control.surge_disturbance_bound_n = {bound:g} N (below it "
                "the vehicle cannot hold station against the jet and the filter has no authority "
                "left to keep the band)"
            )

    @property
    def filter_enabled(self) -> bool:
        return self.mode == "cbf"

    @property
    def filter_uses_estimate(self) -> bool:
        """The filter needs the observer's estimate: the sampled formulation always (it predicts
        with it), the paper's only with control.cbf.use_disturbance_estimate."""
        return self.filter_enabled and (
            self.cbf.formulation == "sampled" or self.cbf.use_disturbance_estimate
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None = None, gravity_m_s2: float = 9.82) -> Any:
        """Parse the section; the subsections get the shared surge model, the gravity of the
        environment and their share of the thrust limits."""
        d = {} if d is None else d
        if not isinstance(d, Mapping):
            raise ValueError(f"control = {d!r}: must be a mapping")
        for key in _SUBSECTIONS:
            if d.get(key) is not None and not isinstance(d[key], Mapping):
                raise ValueError(f"control.{key} = {d[key]!r}: must be a mapping")
        top = {k: v for k, v in d.items() if k not in _SUBSECTIONS}
        base = Section.from_dict.__func__(cls, top)  # validates mode, thrust_limits, unknown keys
        model = SurgeModelParams.from_dict(d.get("surge_model"))
        limits = base.thrust_limits
        nominal_d = dict(d.get("nominal") or {})
        if base.mode == "observer_open_loop":
            nominal_d.setdefault("disturbance_feedforward", False)
        cbf = CbfParams.from_dict(d.get("cbf"), model=model, thrust_limit_n=limits[0])
        return cls(
            mode=base.mode,
            surge_disturbance_bound_n=base.surge_disturbance_bound_n,
            surge_model=model,
            observer=ObserverParams.from_dict(
                d.get("observer"), model=model, gravity_m_s2=gravity_m_s2
            ),
            nominal=NominalParams.from_dict(nominal_d, model=model),
            sliding_mode=SlidingModeParams.from_dict(
                d.get("sliding_mode"), thrust_limits=limits[1:]
            ),
            cbf=cbf,
            sampled_cbf=SampledCbfParams.from_dict(
                d.get("sampled_cbf"),
                model=model,
                thrust_limit_n=limits[0],
                delta_1_m=cbf.delta_1_m,
                delta_2_m=cbf.delta_2_m,
            ),
            input_gate=InputGateParams.from_dict(d.get("input_gate")),
            fallback=FallbackParams.from_dict(d.get("fallback")),
            thrust_limits=limits,
        )


def wiring_options(control: ControlParams) -> WiringOptions:
    """The subscriptions this control configuration makes (``rov_msgs_py.wiring``)."""
    return WiringOptions(
        observer_input=control.observer.input,
        disturbance_feedforward=control.nominal.disturbance_feedforward,
        filter_uses_estimate=control.filter_uses_estimate,
    )


__all__ = ["DEFAULT_THRUST_LIMITS", "MODES", "ControlParams", "wiring_options"]
