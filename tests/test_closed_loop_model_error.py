"""The stress suite's ``model_fast`` case (the controller assumes half the thruster lag and one
sample less latency than the plant has) in the in-process closed loop: with the per-variant
estimates (``control.sampled_cbf.variant_estimates: own``, rov_control.estimate_variants) the
vehicle stays behind delta_1 on this seed; with the observer's estimate given to every variant
(``shared``, the default) it goes 23 mm past it; with the initial caution
(``initial_caution_n`` 250 N decaying in 10 s) it stays behind it too (docs/model_cbf_sampled.md
section 4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rov_bringup.closed_loop import run_closed_loop
from rov_bringup.scenario import scenario_from_dict
from rov_bringup.stress import CASES, case_configs
from rov_msgs_py.scenario_file import read_scenario_dict

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SEED = 4  # the suite's worst seed of model_fast before the change
DURATION_S = 20.0  # the violation came at 13.5 s


def _toward_mm(mode: str, caution_n: float = 0.0) -> float:
    case = next(c for c in CASES if c.name == "model_fast")
    raw = read_scenario_dict(SCENARIOS / case.base)
    ((_, _, cfg),) = case_configs(case, raw, ["sampled_cbf"], [SEED], quick=True)
    cfg = {k: v for k, v in cfg.items() if k != "stress_case"}
    cfg["duration_s"] = DURATION_S
    cfg["control"]["sampled_cbf"]["variant_estimates"] = mode
    cfg["control"]["sampled_cbf"]["initial_caution_n"] = caution_n
    cfg["control"]["sampled_cbf"]["initial_caution_time_s"] = 10.0
    sc = scenario_from_dict(cfg)
    s = run_closed_loop(sc).series
    x1 = np.asarray(s["eta_true"])[:, 0]
    return 1000.0 * max(float(np.max(x1 - sc.control.cbf.delta_1_m)), 0.0)


def test_model_fast_stays_behind_delta_1() -> None:
    with_correction = _toward_mm("own")
    without = _toward_mm("shared")
    assert with_correction <= 1.0
    # The mechanism: the same run with one estimate for every variant goes past delta_1.
    assert without > 10.0


def test_model_fast_stays_behind_delta_1_with_the_initial_caution() -> None:
    assert _toward_mm("shared", caution_n=250.0) <= 1.0
