"""Run metrics: the single definition of docs/metrics.md, used by every runner and report.

Input is a Series mapping (docs/CONTRACTS.md "Series": one row per 15 Hz control sample). Every
metric is computed from ground truth (``eta_true``), never from the noisy measurement. The exact
conventions (sampling, zero-order hold, NaN handling, "never entered") are listed in
docs/metrics.md; they are repeated beside the code that implements them.

Output values are plain ``float``/``int``/``bool``/``None``/``dict`` so that ``json.dump`` works
without a custom encoder, and NaN never reaches the JSON file (it becomes ``None``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from rov_msgs_py.structure import HULL_DIMENSIONS_M, StructureParams, clearance_m

__all__ = [
    "ACTIVE_THRESHOLD_N",
    "SETTLING_FRACTION",
    "compute_metrics",
    "json_safe",
    "write_summary",
]

# docs/metrics.md: a control step counts as "filter active" (the paper's C, Fig. 4c) when the filter
# moved the nominal input by more than this; below it the difference is solver round-off.
ACTIVE_THRESHOLD_N = 1e-6
# docs/metrics.md: the observer has settled once its error stays within 5 % of the step.
SETTLING_FRACTION = 0.05


def _column(series: Mapping[str, Any], key: str, col: int | None) -> np.ndarray | None:
    if key not in series:
        return None
    a = np.asarray(series[key], dtype=float)
    if col is not None:
        if a.ndim != 2:
            raise ValueError(f"series[{key!r}] has shape {a.shape}: must be (K, 6)")
        a = a[:, col]
    return a.reshape(-1)


def _opt(x: float | np.floating | None) -> float | None:
    """Plain float, with NaN/inf mapped to None so the summary stays valid JSON."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _settling_time(
    t: np.ndarray, err: np.ndarray, t_step: float, step: float, window_s: float | None
) -> float | None:
    """Time after ``t_step`` from which |err| <= 5 % |step| holds for every later sample.

    "Later" means up to ``t_step + window_s`` (the whole remaining run if None): with waves the
    error never settles forever, so Fig. 2-style cases bound the horizon they judge.
    """
    t_end = t[-1] if window_s is None else t_step + window_s
    sel = (t >= t_step) & (t <= t_end + 1e-12) & np.isfinite(err)
    ts, es = t[sel], err[sel]
    if ts.size == 0 or step == 0.0:
        return None
    outside = np.abs(es) > SETTLING_FRACTION * abs(step)
    if not outside.any():
        return float(ts[0] - t_step)
    last_out = int(np.flatnonzero(outside)[-1])
    if last_out == ts.size - 1:
        return None  # still outside at the end of the horizon: never settled
    return float(ts[last_out + 1] - t_step)


def compute_metrics(
    series: Mapping[str, Any],
    delta_2_m: float,
    delta_1_m: float,
    *,
    observer_step_time_s: float | None = None,
    observer_step_n: float | None = None,
    settling_window_s: float | None = None,
    wall_time_s: float | None = None,
    missed_deadlines: int | None = 0,
    structure: StructureParams | None = None,
    hull_m: tuple[float, float, float] = HULL_DIMENSIONS_M,
) -> dict[str, Any]:
    """docs/metrics.md metrics of one run.

    ``delta_2_m < delta_1_m`` is the safe band of the surge position x1 = eta_true[:, 0].
    Observer settling is computed only if ``observer_step_time_s`` is given; the step size is
    ``observer_step_n`` or, if None, the change of the mean true surge disturbance between the
    second before and the second after the step. Metrics that need absent keys are None.
    """
    if not (math.isfinite(delta_2_m) and math.isfinite(delta_1_m) and delta_2_m < delta_1_m):
        raise ValueError(
            f"delta_2_m = {delta_2_m!r}, delta_1_m = {delta_1_m!r}: must be finite, "
            "delta_2_m < delta_1_m"
        )
    if "t_s" not in series or "eta_true" not in series:
        raise ValueError("series must contain 't_s' and 'eta_true'")
    t = np.asarray(series["t_s"], dtype=float).reshape(-1)
    if t.size == 0:
        raise ValueError("series is empty: 't_s' has no samples")
    if not np.all(np.isfinite(t)):
        raise ValueError("series 't_s' contains NaN/inf")
    if t.size > 1 and not np.all(np.diff(t) > 0.0):
        raise ValueError("series 't_s' must be strictly increasing")
    n = t.size

    x1 = _column(series, "eta_true", 0)
    x1_ref = _column(series, "eta_ref", 0)
    # Applied surge force: what the vehicle actually got (tau_applied), else the filter output.
    u_applied = _column(series, "tau_applied", 0)
    if u_applied is None:
        u_applied = _column(series, "u_safe", None)
    # Filter activity compares the filter's own input and output.
    u_safe = _column(series, "u_safe", None)
    if u_safe is None:
        u_safe = _column(series, "tau_applied", 0)
    u_nom = _column(series, "u_nom", None)
    if u_nom is None:
        u_nom = _column(series, "tau_nominal", 0)
    gamma = _column(series, "gamma", None)
    tau_hat = _column(series, "tau_hat_surge_n", None)
    tau_true = _column(series, "dist_total", 0)

    used = {
        "x1": x1,
        "x1_ref": x1_ref,
        "u_applied": u_applied,
        "u_safe": u_safe,
        "u_nom": u_nom,
        "gamma": gamma,
        "tau_hat_surge_n": tau_hat,
        "tau_true_surge_n": tau_true,
    }
    for name, arr in used.items():
        if arr is not None and arr.size != n:
            raise ValueError(f"series {name} has {arr.size} samples, t_s has {n}")
    # NaN are never averaged silently: every metric uses the finite samples only and the number
    # of non-finite samples per channel is reported next to the result.
    nan_counts = {
        k: int(np.count_nonzero(~np.isfinite(a))) for k, a in used.items() if a is not None
    }

    duration = float(t[-1] - t[0])
    dt = np.diff(t)
    out: dict[str, Any] = {
        "n_samples": int(n),
        "duration_s": duration,
        "delta_2_m": float(delta_2_m),
        "delta_1_m": float(delta_1_m),
    }

    # --- safe band (docs/metrics.md; band [delta_2, delta_1] of the paper's K_1, eq. 18-23) ---
    finite_x = np.isfinite(x1)
    inside = finite_x & (x1 >= delta_2_m) & (x1 <= delta_1_m)
    if inside.any():
        k_enter = int(np.argmax(inside))
        after = np.arange(n) >= k_enter
        valid = after & finite_x
        out["t_enter_s"] = float(t[k_enter])
        out["time_in_band_after_entry"] = float(np.count_nonzero(inside & after) / valid.sum())
        violation = np.maximum.reduce(
            [delta_2_m - x1[valid], x1[valid] - delta_1_m, np.zeros(valid.sum())]
        )
        out["max_violation_m"] = float(violation.max())
        if x1_ref is not None:
            e = (x1 - x1_ref)[after]
            e = e[np.isfinite(e)]
            out["rms_error_m"] = _opt(np.sqrt(np.mean(e**2))) if e.size else None
            out["max_error_m"] = _opt(np.max(np.abs(e))) if e.size else None
        else:
            out["rms_error_m"] = out["max_error_m"] = None
    else:
        # Never inside the band: every "after entry" metric is undefined, reported as None.
        out["t_enter_s"] = None
        out["time_in_band_after_entry"] = None
        out["max_violation_m"] = None
        out["rms_error_m"] = None
        out["max_error_m"] = None
    out["entered_band"] = bool(inside.any())

    # --- safety (toward the structure) and task (away from it) split, clearance ---
    # A violation past delta_1 moves the vehicle toward the pile: a safety failure wherever it
    # happens, so it is measured over the whole run; one past delta_2 is a task failure,
    # measured after entry like the band metrics (the paper's case starts outside, at -0.2 m).
    toward = x1[finite_x] - delta_1_m
    out["violation_toward_m"] = float(max(toward.max(), 0.0)) if toward.size else None
    if inside.any():
        away = delta_2_m - x1[valid]
        out["violation_away_m"] = float(max(away.max(), 0.0)) if away.size else None
    else:
        out["violation_away_m"] = None
    eta_true = series["eta_true"]
    if structure is not None and np.ndim(eta_true) == 2 and np.shape(eta_true)[1] == 6:
        clear = np.asarray(clearance_m(np.asarray(eta_true, dtype=float), structure, hull_m))
        ok = np.isfinite(clear)
        out["min_clearance_m"] = _opt(clear[ok].min()) if ok.any() else None
        out["t_min_clearance_s"] = _opt(t[ok][np.argmin(clear[ok])]) if ok.any() else None
        out["contact_samples"] = int(np.count_nonzero(ok & (clear <= 0.0)))
    else:
        out["min_clearance_m"] = out["t_min_clearance_s"] = None
        out["contact_samples"] = None

    # --- filter activity, the paper's C (Fig. 4c) ---
    if u_safe is not None and u_nom is not None:
        ok = np.isfinite(u_safe) & np.isfinite(u_nom)
        active = np.abs(u_safe - u_nom) > ACTIVE_THRESHOLD_N
        out["filter_active_fraction"] = (
            _opt(np.count_nonzero(active & ok) / ok.sum()) if ok.any() else None
        )
    else:
        out["filter_active_fraction"] = None

    # --- input quality ---
    if u_applied is not None:
        ok = np.isfinite(u_applied)
        # Total variation over consecutive finite samples, per second of run.
        uf = u_applied[ok]
        tv = float(np.sum(np.abs(np.diff(uf)))) if uf.size > 1 else 0.0
        out["chatter_N_per_s"] = tv / duration if duration > 0.0 else None
        # The input is a zero-order hold (docs/decisions.md, time): u_k acts on [t_k, t_k+1), so the
        # left-rectangle sum is the exact integral of the applied force squared. The last sample
        # has no interval inside the run.
        seg_ok = ok[:-1]
        out["effort_N2s"] = float(np.sum(u_applied[:-1][seg_ok] ** 2 * dt[seg_ok]))
    else:
        out["chatter_N_per_s"] = None
        out["effort_N2s"] = None

    # --- adaptive penalty gamma, eq. (21) ---
    if gamma is not None and np.isfinite(gamma).any():
        gf = gamma[np.isfinite(gamma)]
        out["gamma_min"] = float(gf.min())
        out["gamma_max"] = float(gf.max())
        out["gamma_final"] = _opt(gamma[-1])
    else:
        out["gamma_min"] = out["gamma_max"] = out["gamma_final"] = None

    # --- disturbance observer, eq. (7) / Fig. 2 ---
    observer: dict[str, Any] = {"rmse_N": None, "settling_s": None, "step_N": None}
    if tau_hat is not None and tau_true is not None:
        err = tau_hat - tau_true
        ef = err[np.isfinite(err)]
        observer["rmse_N"] = _opt(np.sqrt(np.mean(ef**2))) if ef.size else None
        if observer_step_time_s is not None:
            t0 = float(observer_step_time_s)
            if observer_step_n is not None:
                step = float(observer_step_n)
            else:
                before = (t >= t0 - 1.0) & (t < t0) & np.isfinite(tau_true)
                after_s = (t >= t0) & (t < t0 + 1.0) & np.isfinite(tau_true)
                step = (
                    float(tau_true[after_s].mean() - tau_true[before].mean())
                    if before.any() and after_s.any()
                    else float("nan")
                )
            observer["step_N"] = _opt(step)
            if math.isfinite(step):
                observer["settling_s"] = _settling_time(t, err, t0, step, settling_window_s)
    out["observer"] = observer
    out["observer_rmse_N"] = observer["rmse_N"]
    out["observer_settling_s"] = observer["settling_s"]

    # --- lockstep health (docs/decisions.md, time) ---
    # None when unknown (no /sim/status recorded), never a made-up 0.
    out["missed_deadlines"] = None if missed_deadlines is None else int(missed_deadlines)
    if wall_time_s is not None and wall_time_s > 0.0:
        out["realtime_factor"] = duration / float(wall_time_s)
        out["wall_time_s"] = float(wall_time_s)
    else:
        out["realtime_factor"] = None
        out["wall_time_s"] = _opt(wall_time_s)

    out["nan_counts"] = nan_counts
    out["nan_samples_total"] = int(sum(nan_counts.values()))
    # What the vehicle did and was told: a NaN here is a fault; gamma or the estimate are NaN by
    # design in runs without a filter or before the first sample arrives (latency).
    out["nan_samples_state_command"] = int(nan_counts.get("x1", 0) + nan_counts.get("u_applied", 0))
    return out


def json_safe(x: Any) -> Any:
    """Recursively turn numpy scalars/arrays into JSON-native values; NaN/inf become None."""
    if isinstance(x, Mapping):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return [json_safe(v) for v in x.tolist()]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return _opt(x)
    return x


def write_summary(
    path: str | os.PathLike[str],
    metrics: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write ``summary.json``: the metrics at top level, plus ``extra`` (scenario name, seed, ...).

    A key in ``extra`` that collides with a metric is an error rather than a silent overwrite.
    Returns the dictionary written.
    """
    summary = dict(metrics)
    for k, v in (extra or {}).items():
        if k in summary:
            raise ValueError(f"write_summary: extra key {k!r} collides with a metric")
        summary[k] = v
    summary = json_safe(summary)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=2, sort_keys=True, allow_nan=False)
        fh.write("\n")
    return summary
