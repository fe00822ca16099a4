#!/usr/bin/env python3
"""Benchmark of the surge safety filter (eq. 25) and, when available, the in-process closed loop.

Prints the persistent-OSQP filter step time (median, p99), the closed-form step time and the same
QP built and solved through cvxpy (solver OSQP) each step, as ratios. The last line is exactly

    filter_p99_us=<n> cvxpy_over_filter=<n> inprocess_realtime_factor=<n>

with ``nan`` for the realtime factor if rov_sim.closed_loop is not importable.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
from rov_bringup import cli
from rov_control.cbf_filter import CbfParams, CbfSafetyFilter, closed_form_safe_input, input_bounds

REPO = Path(__file__).resolve().parents[1]
DT = 1.0 / 15.0


def _states(n: int, seed: int) -> np.ndarray:
    """Seeded (x1, x2, u_nom) around the paper's operating point."""
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.normal(-0.1, 0.03, n), rng.normal(0.0, 0.1, n), rng.normal(0.0, 200.0, n)]
    )


def filter_times_us(n: int, seed: int) -> np.ndarray:
    flt = CbfSafetyFilter(CbfParams(), DT)
    out = np.empty(n)
    for k, (x1, x2, u_nom) in enumerate(_states(n, seed)):
        t0 = time.perf_counter()
        flt.step(k * DT, x1, x2, u_nom)
        out[k] = (time.perf_counter() - t0) * 1e6
    return out


def closed_form_times_us(n: int, seed: int) -> np.ndarray:
    p = CbfParams()
    out = np.empty(n)
    for k, (x1, x2, u_nom) in enumerate(_states(n, seed)):
        t0 = time.perf_counter()
        u_min, u_max = input_bounds(p, x1, x2, p.gamma0)
        closed_form_safe_input(u_nom, u_min, u_max, p.thrust_limit_n)
        out[k] = (time.perf_counter() - t0) * 1e6
    return out


def cvxpy_times_us(n: int, seed: int) -> np.ndarray:
    """The same QP through cvxpy each step (parameters, so the problem is compiled once)."""
    import cvxpy as cp

    p = CbfParams()
    u = cp.Variable()
    u_nom, lo, hi = cp.Parameter(), cp.Parameter(), cp.Parameter()
    prob = cp.Problem(cp.Minimize(cp.square(u - u_nom)), [u >= lo, u <= hi])
    out = np.empty(n)
    lim = p.thrust_limit_n
    for k, (x1, x2, un) in enumerate(_states(n, seed)):
        t0 = time.perf_counter()
        u_min, u_max = input_bounds(p, x1, x2, p.gamma0)
        lo_v = -lim if u_min > u_max else u_min
        u_nom.value, lo.value, hi.value = un, min(max(lo_v, -lim), lim), min(max(u_max, -lim), lim)
        prob.solve(solver=cp.OSQP, warm_start=True)
        out[k] = (time.perf_counter() - t0) * 1e6
    return out


def inprocess_realtime_factor(duration_s: float = 10.0) -> float:
    """Simulated / wall seconds of rov_sim.closed_loop on the paper scenario; nan if unavailable."""
    try:
        from rov_bringup.closed_loop import run_closed_loop
        from rov_bringup.scenario import load_scenario
    except ImportError:
        return math.nan
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml")
    scenario = dataclasses.replace(scenario, duration_s=duration_s)
    result = run_closed_loop(scenario)
    return duration_s / result.wall_time_s


def main() -> None:
    ap = cli.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--cvxpy-steps", type=int, default=500)
    ap.add_argument("--loop-duration-s", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()

    filt = filter_times_us(args.steps, args.seed)
    closed = closed_form_times_us(args.steps, args.seed)
    cvx = cvxpy_times_us(args.cvxpy_steps, args.seed)
    f_med, f_p99 = np.median(filt), np.percentile(filt, 99)
    c_med, x_med = np.median(closed), np.median(cvx)
    print(f"filter step (persistent OSQP): median {f_med:.1f} us, p99 {f_p99:.1f} us")
    print(f"closed-form step:              median {c_med:.2f} us ({f_med / c_med:.1f}x faster)")
    print(f"cvxpy + OSQP step:             median {x_med:.1f} us ({x_med / f_med:.1f}x slower)")
    try:
        rtf = inprocess_realtime_factor(args.loop_duration_s)
    except Exception as exc:  # the loop belongs to another module; report, don't die
        print(f"in-process closed loop failed: {exc!r}")
        rtf = math.nan
    ratio = x_med / f_med
    last = f"filter_p99_us={f_p99:.1f} cvxpy_over_filter={ratio:.1f}"
    print(f"{last} inprocess_realtime_factor={rtf:.2f}")


if __name__ == "__main__":
    sys.exit(cli.run(main))
