#!/usr/bin/env python3
"""Benchmark of the surge safety filters (eq. 25) and, when available, the in-process closed loop.

Prints the step time (median, p99) of the paper's filter (persistent OSQP), of the sampled-data
filter (control.cbf.formulation: sampled, docs/model_cbf_sampled.md, with the actuation of
scenarios/paper_actuated.yaml: 9 actuation variants), the closed-form step time and the paper's QP
built and solved through cvxpy (solver OSQP) each step, as ratios; then the in-process closed
loop's realtime factor on the paper's case (formulation paper) and, on a line of its own,
paper_actuated with the sampled-data filter. The last line is exactly

    filter_p99_us=<n> sampled_filter_p99_us=<n> cvxpy_over_filter=<n> inprocess_realtime_factor=<n>

(the realtime factor is the paper's case) with ``nan`` for a realtime factor if
rov_bringup.closed_loop is not importable. Timings depend on the machine's load: say what else
ran when quoting them.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from rov_bringup import cli
from rov_control.cbf_filter import CbfParams, CbfSafetyFilter, closed_form_safe_input, input_bounds
from rov_control.cbf_sampled import SampledCbfParams, SampledCbfSafetyFilter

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


def _sampled_params() -> SampledCbfParams:
    """The sampled filter of scenarios/paper_actuated.yaml (0.15 s lag, one sample of latency)."""
    from rov_bringup.scenario import load_scenario

    return load_scenario(REPO / "scenarios" / "paper_actuated.yaml").control.sampled_cbf


def sampled_filter_times_us(n: int, seed: int, params: SampledCbfParams) -> np.ndarray:
    """The sampled-data filter's step on seeded measurements around the operating point (x1,
    surge velocity and the nominal as :func:`_states`, a few cm/s of sway and heave and a few
    degrees of attitude, the estimate within +-50 N)."""
    flt = SampledCbfSafetyFilter(params, DT)
    rng = np.random.default_rng(seed + 1)
    out = np.empty(n)
    for k, (x1, x2, u_nom) in enumerate(_states(n, seed)):
        eta = np.array([x1, 0.0, 10.0, *rng.normal(0.0, 0.05, 3)])
        nu = np.array([x2, *rng.normal(0.0, 0.05, 2), *rng.normal(0.0, 0.02, 3)])
        tau_hat = float(rng.normal(0.0, 50.0))
        t0 = time.perf_counter()
        flt.step(k * DT, eta, nu, u_nom, tau_hat)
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


def inprocess_realtime_factor(
    duration_s: float = 60.0, name: str = "paper", formulation: str = "paper"
) -> float:
    """Simulated / wall seconds of the in-process closed loop (the loop only, not the set-up) on
    scenarios/<name>.yaml with control.cbf.formulation; nan if unavailable."""
    try:
        from rov_bringup.closed_loop import run_closed_loop
        from rov_bringup.scenario import scenario_from_dict
        from rov_msgs_py.scenario_file import read_scenario_dict
    except ImportError:
        return math.nan
    raw = dict(read_scenario_dict(REPO / "scenarios" / f"{name}.yaml"))
    raw["duration_s"] = duration_s
    control = dict(raw.get("control") or {})
    control["cbf"] = {**(control.get("cbf") or {}), "formulation": formulation}
    raw["control"] = control
    result = run_closed_loop(scenario_from_dict(raw))
    return duration_s / result.wall_time_s


def main() -> None:
    ap = cli.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--cvxpy-steps", type=int, default=500)
    ap.add_argument("--loop-duration-s", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()

    filt = filter_times_us(args.steps, args.seed)
    sampled = sampled_filter_times_us(args.steps, args.seed, _sampled_params())
    closed = closed_form_times_us(args.steps, args.seed)
    cvx = cvxpy_times_us(args.cvxpy_steps, args.seed)
    f_med, f_p99 = np.median(filt), np.percentile(filt, 99)
    s_med, s_p99 = np.median(sampled), np.percentile(sampled, 99)
    c_med, x_med = np.median(closed), np.median(cvx)
    print(f"filter step (persistent OSQP): median {f_med:.1f} us, p99 {f_p99:.1f} us")
    print(f"sampled-data filter step:      median {s_med:.1f} us, p99 {s_p99:.1f} us")
    print(f"closed-form step:              median {c_med:.2f} us ({f_med / c_med:.1f}x faster)")
    print(f"cvxpy + OSQP step:             median {x_med:.1f} us ({x_med / f_med:.1f}x slower)")
    rtf = {}
    for name, formulation in (("paper", "paper"), ("paper_actuated", "sampled")):
        try:
            rtf[name] = inprocess_realtime_factor(args.loop_duration_s, name, formulation)
        except Exception as exc:  # the loop belongs to another module; report, don't die
            print(f"in-process closed loop ({name}) failed: {exc!r}")
            rtf[name] = math.nan
        print(
            f"in-process closed loop, {name} ({formulation} filter, {args.loop_duration_s:g} s): "
            f"{rtf[name]:.2f}x real time"
        )
    ratio = x_med / f_med
    last = f"filter_p99_us={f_p99:.1f} sampled_filter_p99_us={s_p99:.1f}"
    print(f"{last} cvxpy_over_filter={ratio:.1f} inprocess_realtime_factor={rtf['paper']:.2f}")


if __name__ == "__main__":
    sys.exit(cli.run(main))
