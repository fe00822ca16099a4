#!/usr/bin/env python3
"""Plant speed: simulated seconds per wall second, sections toggled on the paper scenario.

Cases (each over --duration simulated seconds, zero thrust, stepped at the 15 Hz sample rate the
simulator node uses): vehicle only, + waves, + tether, and the full paper case (waves, current,
tether, jet). Then a cProfile top-10 of the full case. The last line printed is exactly
`full_paper_realtime_factor=<x> tether_ea_scale=<s>`, s the scenario's tether.ea_scale (1 = the
paper's Tab. II stiffness). Each case line also gives the factor on process CPU time, which is
less disturbed by other work on the machine than the wall-clock one.

Usage: scripts/bench_plant.py [--duration 60] [--scenario scenarios/paper.yaml]
"""

from __future__ import annotations

import copy
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from rov_bringup import cli
from rov_bringup.scenario import Scenario, load_scenario, scenario_from_dict
from rov_sim.plant import Plant
from rov_sim.tether import TetherParams

REPO = Path(__file__).resolve().parents[1]

CASES: dict[str, dict[str, bool]] = {
    "vehicle_only": {"waves": False, "current": False, "tether": False, "jet": False},
    "vehicle+waves": {"waves": True, "current": False, "tether": False, "jet": False},
    "vehicle+tether": {"waves": False, "current": False, "tether": True, "jet": False},
    "full_paper": {"waves": True, "current": True, "tether": True, "jet": True},
}


def build(base: dict[str, Any], toggles: dict[str, bool]) -> Scenario:
    raw = copy.deepcopy(base)
    for section, enabled in toggles.items():
        raw[section] = {**raw.get(section, {}), "enabled": enabled}
    return scenario_from_dict(raw)


def run(scenario: Scenario, duration_s: float) -> tuple[float, float, float]:
    """(construction wall s, realtime factor of the stepping alone, the same on CPU time)."""
    t0 = time.perf_counter()
    plant = Plant(scenario)
    t1 = time.perf_counter()
    dt = scenario.timing.sample_period_s
    n = round(duration_s / dt)
    tau = np.zeros(6)
    c2, t2 = time.process_time(), time.perf_counter()
    for _ in range(n):
        plant.step(tau, dt)
    c3, t3 = time.process_time(), time.perf_counter()
    plant.close()
    return t1 - t0, n * dt / (t3 - t2), n * dt / max(c3 - c2, 1e-9)


def main() -> None:
    ap = cli.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per case")
    ap.add_argument("--scenario", type=Path, default=REPO / "scenarios" / "paper.yaml")
    args = ap.parse_args()
    if args.duration < 60.0:
        print(f"note: --duration {args.duration} s is below the 60 s the benchmark is defined on")
    base = copy.deepcopy(dict(load_scenario(args.scenario).raw))

    factors = {}
    for name, toggles in CASES.items():
        setup_s, factor, cpu_factor = run(build(base, toggles), args.duration)
        factors[name] = factor
        print(
            f"{name:16s} setup {setup_s:6.2f} s   realtime factor {factor:8.1f}x   "
            f"(CPU time {cpu_factor:8.1f}x)"
        )

    prof = cProfile.Profile()
    sc = build(base, CASES["full_paper"])
    prof.enable()
    run(sc, args.duration)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(10)
    print("cProfile, full paper case, top 10 by own time:")
    print(buf.getvalue().strip())
    ea_scale = float(base.get("tether", {}).get("ea_scale", TetherParams().ea_scale))
    print(f"full_paper_realtime_factor={factors['full_paper']:.2f} tether_ea_scale={ea_scale:g}")


if __name__ == "__main__":
    sys.exit(cli.run(main))
