#!/usr/bin/env python3
"""The measurement behind the last hop's retreat defaults (rov_msgs_py.command_watchdog).

    retreat_check.py [--scenario scenarios/paper.yaml] [--seed N] [--horizon-s 60]
                     [--fault-at 5,12,19,60,150,240]

1. The largest push toward the structure: the in-process closed loop runs the scenario once
   (seed from the scenario or --seed), with the jet as given and once with the jet off (a
   mission phase without the jet); the surge disturbance without the jet's share
   (``dist_total - dist_jet``, +x = toward the pile) is reported before the jet's switch-on and
   over the whole run.
2. What each fallback does: the plant is replayed with the closed loop's own commands up to the
   fault time (bit-identical to the closed loop: same plant, same seed, same wrenches), then the
   command stream stops and the last hop applies a fallback for ``--horizon-s``: ``zero``
   (thrusters idle, the old behaviour), ``watchdog`` (the defaults of CommandWatchdogParams:
   the last command for timeout_s, the retreat, then the hold) and ``hold30`` (the same with a
   30 N hold along body -x instead of zero). Reported: the largest x1 after the fault (x1 = 0
   is the bow on the face), x1 when the retreat ended and the largest x1 after that (during the
   hold), whether it passed delta_1, and x1 at the end.

The last line is exactly ``worst_watchdog_x_m=<x> worst_hold_x_m=<x> worst_zero_x_m=<x>
max_push_toward_n=<f>``.
Takes about a minute of CPU per scenario variant (the plant runs some 60 s of simulated time per
case at ~100x real time).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from rov_bringup import cli
from rov_bringup.closed_loop import run_closed_loop
from rov_bringup.scenario import load_scenario
from rov_msgs_py.command_watchdog import CommandWatchdog, CommandWatchdogParams
from rov_msgs_py.stamps import sample_time_ns
from rov_sim.plant import Plant

REPO = Path(__file__).resolve().parents[1]


def replay_then_fallback(
    scenario: object, tau_applied: np.ndarray, t_fault_s: float, horizon_s: float, profile: str
) -> tuple[float, float, float, float]:
    """(max x1 after the fault, x1 when the retreat ended, max x1 after that, x1 at the end)
    for one fallback ``profile``."""
    rate = scenario.timing.sample_rate_hz  # type: ignore[attr-defined]
    k_fault = round(t_fault_s * rate)
    with Plant(scenario) as plant:  # type: ignore[arg-type]
        # The closed loop reads the plant's output before every step, sample 0 included; the
        # first read fills the plant's water cache, so the replay does the same (else it
        # differs from the closed loop from the third sample on, by 1e-7 m).
        plant.output()
        for k in range(k_fault):
            dt = (sample_time_ns(k + 1, rate) - sample_time_ns(k, rate)) * 1e-9
            plant.step(tau_applied[k], dt)
        h = plant.physics_step_s
        params = CommandWatchdogParams()
        if profile == "hold30":
            params = dataclasses.replace(params, hold_force_n=30.0)
        watchdog = CommandWatchdog(params)
        retreat_end_s = params.timeout_s + params.retreat_duration_s
        t0_ns = round(plant.t_s * 1e9)
        # The last command the chain sent before it stopped.
        watchdog.offer(t0_ns, tau_applied[k_fault - 1], t0_ns)
        x_max = x_hold_max = -np.inf
        x_retreat_end = np.nan
        for n in range(round(horizon_s / h)):
            now_ns = t0_ns + round(n * h * 1e9)
            tau = np.zeros(6) if profile == "zero" else watchdog.wrench(now_ns)
            out = plant.step(tau, h)
            x = float(out.eta[0])
            x_max = max(x_max, x)
            if (n + 1) * h <= retreat_end_s:
                x_retreat_end = x
            else:
                x_hold_max = max(x_hold_max, x)
        return x_max, x_retreat_end, x_hold_max, float(plant.eta[0])


def main() -> int:
    ap = cli.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "paper.yaml"))
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--horizon-s", type=float, default=60.0)
    ap.add_argument("--fault-at", default="5,12,19,60,150,240")
    args = ap.parse_args()
    base = load_scenario(args.scenario)
    if args.seed is not None:
        base = dataclasses.replace(base, seed=args.seed)
    fault_times = [float(v) for v in args.fault_at.split(",") if v.strip()]
    delta_1 = base.control.cbf.delta_1_m
    worst = {"zero": -np.inf, "hold30": -np.inf, "watchdog": -np.inf}
    worst_hold = -np.inf
    push = -np.inf
    for jet_on in (True, False):
        no_jet = dataclasses.replace(base.jet, enabled=False)
        scenario = base if jet_on else dataclasses.replace(base, jet=no_jet)
        label = "jet on" if jet_on else "jet off"
        series = run_closed_loop(scenario).series
        t = series["t_s"]
        toward = series["dist_total"][:, 0] - series["dist_jet"][:, 0]
        pre = t < base.jet.on_time_s
        push = max(push, float(toward.max()))
        print(
            f"{label}: surge disturbance without the jet (+ = toward the pile): before "
            f"{base.jet.on_time_s:g} s max {toward[pre].max():+.1f} N "
            f"mean {toward[pre].mean():+.1f} N; "
            f"whole run max {toward.max():+.1f} N mean {toward.mean():+.1f} N"
        )
        for t_fault in fault_times:
            if t_fault + 1.0 > scenario.duration_s:
                continue
            cells = []
            for profile in worst:
                x_max, x_retreat, x_hold, x_end = replay_then_fallback(
                    scenario, series["tau_applied"], t_fault, args.horizon_s, profile
                )
                worst[profile] = max(worst[profile], x_max)
                flag = " PAST delta_1" if x_max > delta_1 else ""
                text = f"{profile}: max x1 {x_max:+.3f} m"
                if profile != "zero":
                    text += f", {x_retreat:+.2f} m after the retreat, then max {x_hold:+.2f} m"
                if profile == "watchdog":
                    worst_hold = max(worst_hold, x_hold)
                cells.append(f"{text}, end {x_end:+.2f} m{flag}")
            print(f"  {label} fault at {t_fault:6.1f} s | " + " | ".join(cells), flush=True)
    print(
        f"worst_watchdog_x_m={worst['watchdog']:.4f} worst_hold_x_m={worst_hold:.4f} "
        f"worst_zero_x_m={worst['zero']:.4f} max_push_toward_n={push:.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
