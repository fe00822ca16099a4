"""The physical oracle: could any controller, knowing the whole future disturbance, have held it?

For one recorded run (a Series, docs/CONTRACTS.md) the oracle asks a linear program (HiGHS,
through scipy.optimize.linprog) for the thrust sequence that keeps an axis inside its band with
the smallest worst excursion, under the same thrust limit and thruster lag as the plant, with the
disturbance the run recorded and full knowledge of its future (docs/results.md, the oracle):

    x_{k+1} = Phi x_k + g_u v_k + g_w w_k,   x = [position, velocity, thrust],   |v_k| <= L_k
    lo - s <= position_k <= hi + s   (k from the start of the judged window),   minimise s

Phi, g_u, g_w are the exact zero-order-hold maps of m x'' = F - c x' + w, T_a F' = v - F
(rov_control.surge_prediction, paper eq. 5-6 with the lag of docs/model_actuation.md). The
disturbance w_k is recovered from the recorded run itself: the force that, with the recorded
thrust, reproduces the recorded velocity at the next sample exactly (everything but the linear
drag and the thrust: waves, tether, current, jet, the quadratic drag along the recorded
trajectory, the coupling of the other degrees of freedom). The oracle's trajectory differs from
the recorded one, so the quadratic drag is approximated there: the answer is a bound on what the
thrust allows, not a controller.

Two axes:

* ``surge``: x = N, the body origin's North position, x' = (J(Theta) nu)_1 (paper eq. 1); the
  thrust acts along North with b = cos(theta) cos(psi) of the recorded attitude (|v_k| <= b_k L);
  band [delta_2, delta_1], its forward edge moved back wherever the recorded attitude would put
  a hull corner on the pile's face first. ``feasible`` when s <= ``tolerance_m``.
* ``heave``: x = D (depth), heave thrust, band reference +- ``heave_band_m``: whether the heave
  authority could have held the depth (the heave-pitch coupling of docs/model_cbf_sampled.md).

Measurement latency does not enter: an oracle that knows the future loses nothing by seeing it
late; the command delay shifts the thrust by whole samples and is kept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
import scipy.sparse as sp
from numpy.typing import NDArray
from rov_control.cbf_sampled import north_state
from rov_control.surge_prediction import segment_map
from rov_msgs_py.kinematics import rotation_body_to_ned
from rov_msgs_py.structure import forward_reach_m

__all__ = ["AxisModel", "OracleResult", "oracle_for_run", "solve_axis"]


@dataclass(frozen=True)
class AxisModel:
    """One axis: mass incl. added mass [kg], linear drag [N s/m], thrust limit [N], lag [s]."""

    mass_kg: float
    drag_n_s_m: float
    thrust_limit_n: float
    lag_s: float
    command_delay_samples: int = 0


@dataclass(frozen=True)
class OracleResult:
    """The smallest worst excursion outside the band [m] and whether it is within tolerance."""

    axis: str
    excursion_m: float
    feasible: bool
    peak_thrust_n: float
    status: str


def _zoh(
    model: AxisModel, h: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact ZOH of [x, x', F]: the filter's own segment map (rov_control.surge_prediction)."""
    return segment_map(model.mass_kg, model.drag_n_s_m, model.lag_s, h)


def recorded_force(
    model: AxisModel,
    t_s: NDArray[np.float64],
    pos: NDArray[np.float64],
    vel: NDArray[np.float64],
    thrust_cmd: NDArray[np.float64],
    thrust_state: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """w_k: the force that reproduces the recorded velocity one sample later with the recorded
    thrust. ``thrust_cmd`` is the command issued at t_k (clipped to the plant's limit, delayed by
    the command delay); ``thrust_state`` the achieved thrust at t_k (the lag's state; rebuilt
    from the commands when None)."""
    n = t_s.size
    h = float(np.median(np.diff(t_s)))
    phi, g_u, g_w = _zoh(model, h)
    d = model.command_delay_samples
    cmd = np.clip(thrust_cmd, -model.thrust_limit_n, model.thrust_limit_n)
    acting = np.concatenate([np.zeros(d), cmd[: n - d]]) if d else cmd
    f = np.zeros(n) if thrust_state is None else np.asarray(thrust_state, dtype=float)
    w = np.zeros(n)
    for k in range(n - 1):
        nxt = phi @ np.array([pos[k], vel[k], f[k]]) + g_u * acting[k]
        w[k] = (vel[k + 1] - nxt[1]) / g_w[1]
        if thrust_state is None:
            f[k + 1] = nxt[2] if model.lag_s > 0.0 else acting[k]
    w[-1] = w[-2] if n > 1 else 0.0
    return w


def _solve_window(
    model: AxisModel,
    h: float,
    x0: NDArray[np.float64],
    w: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    lim: NDArray[np.float64],
    judged: NDArray[np.bool_],
    v_before: NDArray[np.float64],
) -> tuple[float, NDArray[np.float64]] | str:
    """One LP: (s, states (n, 3)) or HiGHS's message. ``v_before`` are the commands issued before
    the window that still act in it (the command delay)."""
    n = w.size
    phi, g_u, g_w = _zoh(model, h)
    d = model.command_delay_samples
    nx, nv = 3 * n, n
    i_s = nx + nv
    rows, cols, vals = [], [], []
    b_eq = np.zeros(3 * n)
    for i in range(3):  # x_0 fixed
        rows.append(i)
        cols.append(i)
        vals.append(1.0)
        b_eq[i] = x0[i]
    for k in range(n - 1):
        j_cmd = k - d
        for i in range(3):
            r = 3 * (k + 1) + i
            rows.append(r)
            cols.append(r)
            vals.append(1.0)
            for j in range(3):
                if phi[i, j] != 0.0:
                    rows.append(r)
                    cols.append(3 * k + j)
                    vals.append(-phi[i, j])
            b_eq[r] = g_w[i] * w[k]
            if j_cmd >= 0:
                if g_u[i] != 0.0:
                    rows.append(r)
                    cols.append(nx + j_cmd)
                    vals.append(-g_u[i])
            else:  # a command issued before the window
                b_eq[r] += g_u[i] * v_before[j_cmd]
    a_eq = sp.csr_matrix((vals, (rows, cols)), shape=(3 * n, i_s + 1))
    idx = np.flatnonzero(judged)
    m = idx.size
    a_ub = sp.csr_matrix(
        (np.concatenate([np.ones(m), -np.ones(m), -np.ones(2 * m)]),
         (np.concatenate([np.arange(2 * m), np.arange(2 * m)]),
          np.concatenate([3 * idx, 3 * idx, np.full(2 * m, i_s)]))),
        shape=(2 * m, i_s + 1),
    )  # fmt: skip
    b_ub = np.concatenate([hi[idx], -lo[idx]])
    bounds = [(None, None)] * nx + [(-float(v), float(v)) for v in lim] + [(0.0, None)]
    cost = np.zeros(i_s + 1)
    cost[i_s] = 1.0
    # Dual simplex without presolve: scipy's HiGHS crashed (SIGSEGV) in presolve on some of
    # these LPs; without it none did.
    res = scipy.optimize.linprog(
        cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs-ds",
        options={"presolve": False},
    )  # fmt: skip
    if res.status != 0 or res.x is None:
        return str(res.message)
    return float(res.x[i_s]), res.x[:nx].reshape(n, 3), res.x[nx : nx + nv]


def solve_axis(
    model: AxisModel,
    t_s: NDArray[np.float64],
    x0: tuple[float, float, float],
    w: NDArray[np.float64],
    lo_m: NDArray[np.float64] | float,
    hi_m: NDArray[np.float64] | float,
    limit_scale: NDArray[np.float64] | None = None,
    judge_from_s: float = 5.0,
    tolerance_m: float = 1e-3,
    axis: str = "surge",
    window_s: float = 60.0,
    overlap_s: float = 20.0,
) -> OracleResult:
    """The LP of the module docstring, in windows of ``window_s`` chained at the state the
    previous window's optimum reaches ``overlap_s`` before its end (the dynamics forget the
    truncated future within seconds; the chain is a feasible thrust sequence, so its excursion
    bounds the global optimum's from above)."""
    n = t_s.size
    h = float(np.median(np.diff(t_s)))
    lo = np.broadcast_to(np.asarray(lo_m, dtype=float), (n,))
    hi = np.broadcast_to(np.asarray(hi_m, dtype=float), (n,))
    scale = np.ones(n) if limit_scale is None else np.asarray(limit_scale, dtype=float)
    lim = model.thrust_limit_n * scale
    judged = t_s >= judge_from_s
    win = max(2, round(window_s / h))
    step = max(1, win - round(overlap_s / h))
    d = model.command_delay_samples
    x = np.asarray(x0, dtype=float)
    v_before = np.zeros(d)
    worst, peak = 0.0, 0.0
    start = 0
    while start < n - 1:
        stop = min(n, start + win)
        sl = slice(start, stop)
        out = _solve_window(model, h, x, w[sl], lo[sl], hi[sl], lim[sl], judged[sl], v_before)
        if isinstance(out, str):
            return OracleResult(axis, math.nan, False, math.nan, out)
        _, states, v = out
        keep = (stop - start) if stop == n else step
        pos = states[:keep, 0]
        viol = np.maximum.reduce([lo[sl][:keep] - pos, pos - hi[sl][:keep], np.zeros(keep)])
        worst = max(worst, float(np.max(viol[judged[sl][:keep]], initial=0.0)))
        peak = max(peak, float(np.max(np.abs(v[:keep]), initial=0.0)))
        if stop == n:
            break
        x = states[keep]
        v_before = v[keep - d : keep] if d else v_before
        start += keep
    return OracleResult(axis, worst, worst <= tolerance_m, peak, "optimal")


def oracle_for_run(
    series: Mapping[str, Any],
    *,
    delta_2_m: float,
    delta_1_m: float,
    surge_mass_kg: float,
    surge_drag_n_s_m: float,
    surge_limit_n: float,
    heave_mass_kg: float,
    heave_drag_n_s_m: float,
    heave_limit_n: float,
    lag_s: float,
    command_delay_samples: int = 0,
    heave_band_m: float = 0.5,
    judge_from_s: float = 5.0,
    tolerance_m: float = 1e-3,
    face_north_m: float | None = None,
    hull_m: tuple[float, float, float] | None = None,
) -> dict[str, OracleResult]:
    """Both axes of one recorded run (``eta_true``, ``nu_true``, ``tau_applied``, ``eta_ref``)."""
    t = np.asarray(series["t_s"], dtype=float)
    eta = np.asarray(series["eta_true"], dtype=float)
    nu = np.asarray(series["nu_true"], dtype=float)
    cmd = np.nan_to_num(np.asarray(series["tau_applied"], dtype=float))
    ref = np.asarray(series["eta_ref"], dtype=float)
    north = np.array([north_state(e, v) for e, v in zip(eta, nu, strict=True)])
    b = np.maximum(north[:, 2], 0.1)
    thrust = series.get("tau_thrust")
    thrust = None if thrust is None else np.asarray(thrust, dtype=float)
    surge = AxisModel(surge_mass_kg, surge_drag_n_s_m, surge_limit_n, lag_s, command_delay_samples)
    f_x = None if thrust is None else b * thrust[:, 0]
    w = recorded_force(surge, t, north[:, 0], north[:, 1], b * cmd[:, 0], f_x)
    f0 = 0.0 if f_x is None else f_x[0]
    hi = np.full(t.size, float(delta_1_m))
    if face_north_m is not None and hull_m is not None:
        # The band's forward edge, or nearer where the recorded attitude puts a hull corner on
        # the face (a flat face at face_north_m: the cylinder only curves away from it).
        reach = forward_reach_m(eta[:, 4], eta[:, 5], eta[:, 3], hull_m)
        hi = np.minimum(hi, face_north_m - reach)
    out = {
        "surge": solve_axis(
            surge, t, (north[0, 0], north[0, 1], f0), w, delta_2_m, hi,
            limit_scale=b, judge_from_s=judge_from_s, tolerance_m=tolerance_m, axis="surge",
        )
    }  # fmt: skip
    # Heave: depth D and its rate (J(Theta) nu)_3; the heave thrust acts along R_33 of it.
    heave = AxisModel(heave_mass_kg, heave_drag_n_s_m, heave_limit_n, lag_s, command_delay_samples)
    depth_ref = np.where(np.isfinite(ref[:, 2]), ref[:, 2], eta[:, 2])
    rows = np.array([rotation_body_to_ned(e[3], e[4], e[5])[2] for e in eta])
    d_dot = np.einsum("ij,ij->i", rows, nu[:, :3])
    b_z = np.maximum(rows[:, 2], 0.1)
    f_z = None if thrust is None else b_z * thrust[:, 2]
    w_z = recorded_force(heave, t, eta[:, 2], d_dot, b_z * cmd[:, 2], f_z)
    out["heave"] = solve_axis(
        heave, t, (eta[0, 2], d_dot[0], 0.0 if f_z is None else f_z[0]), w_z,
        depth_ref - heave_band_m, depth_ref + heave_band_m, limit_scale=b_z,
        judge_from_s=judge_from_s, tolerance_m=tolerance_m, axis="heave",
    )  # fmt: skip
    return out
