"""The array part of the sampled-data filter's step (rov_control.cbf_sampled), compiled with numba.

Per sample the backup barrier evaluates some twenty array expressions over the stacked horizon
of every actuation variant (540 rows with the paper_actuated parameters) and reduces them to six
numbers. In numpy each expression is a ufunc call whose fixed cost (about 2-3 thousand
instructions) outweighs its arithmetic, and the step's budget (issue 20: p99 <= 150 us) does not
hold sixty of them. Here the same expressions run as loops: element by element the same IEEE
operations in the same order as the numpy form (numba without fast-math neither reassociates
nor fuses a multiply and an add), so every element is the same number. The reductions take the
minimum or maximum of the same values, NaN propagating as in numpy; only the sign of an exact
zero result could depend on the order of a reduction. The matrix products stay in numpy (BLAS)
in the caller. tests/test_closed_loop_sampled_step.py holds the step equal to the plain numpy
form bit for bit. Without numba (a pinned requirement) the loops run as Python: correct, slow.

numpy and numba only; no ROS imports.
"""

from __future__ import annotations

import math

import numpy as np
from rov_msgs_py.jit import AVAILABLE, njit

__all__ = ["AVAILABLE", "backup_bounds", "update_error_level"]


@njit(cache=True)
def _lower(m: float, x: float) -> float:  # pragma: no cover - compiled
    """One step of numpy's NaN-propagating minimum."""
    return x if (x < m or math.isnan(x)) else m


@njit(cache=True)
def _upper(m: float, x: float) -> float:  # pragma: no cover - compiled
    """One step of numpy's NaN-propagating maximum."""
    return x if (x > m or math.isnan(x)) else m


@njit(cache=True)
def backup_bounds(
    products: np.ndarray,
    rows: np.ndarray,
    successor_rows: np.ndarray,
    successor_rows_nominal: np.ndarray,
    n_nominal: int,
    scalars: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The backup barrier's bounds of one step into out (6,): h_f, h_b, u_max, u_min and the
    operability interval's upper and lower end (rov_control.cbf_sampled, step).

    products (2, n): P p (x1 on the horizon with u_k = U = 0) and P p_rest (the vehicle at rest
    holding the estimated force) per row of the stacked horizon; rows (4, n): the tables' tube
    shape H0, margins, beta and kappa (few arguments: numba's dispatch costs per argument). The
    backward (task-side) condition holds on the first n_nominal rows (all of them, or the
    assumed variant's). scalars (9,): level + m gamma, level, edge,
    b, L_b, lambda, the recovery rate, delta_2 and the command that holds the vehicle at rest.
    """
    free, rest_free = products[0], products[1]
    tube, margin, beta, kappa = rows[0], rows[1], rows[2], rows[3]
    c_f, level, edge, b = scalars[0], scalars[1], scalars[2], scalars[3]
    back, lam, recovery, delta_2, hold = scalars[4], scalars[5], scalars[6], scalars[7], scalars[8]
    n = free.shape[0]
    slack_f = np.empty(n)
    edge_room = np.empty(n)
    beta_b = np.empty(n)
    kappa_back = np.empty(n)
    h_f = math.inf
    for i in range(n):
        tube_f = c_f * tube[i] + margin[i]  # E_f = (level + m gamma) H0 + margins
        beta_b[i] = beta[i] * b
        kappa_back[i] = kappa[i] * b * back
        edge_room[i] = edge - tube_f
        slack_f[i] = edge_room[i] - free[i] + kappa_back[i]
        v = slack_f[i] + beta_b[i] * back
        h_f = v if i == 0 else _lower(h_f, v)
    slack_b = np.empty(n_nominal)
    tube_b = np.empty(n_nominal)
    h_b = math.inf
    for i in range(n_nominal):
        tube_b[i] = level * tube[i] + margin[i]  # E_b = level H0 + margins
        slack_b[i] = free[i] + kappa_back[i] - tube_b[i] - delta_2
        v = slack_b[i] + beta_b[i] * back
        h_b = v if i == 0 else _lower(h_b, v)
    decay_f = (1.0 - lam) * h_f
    u_max = math.inf
    for j in range(successor_rows.shape[0]):
        i = successor_rows[j]
        v = (slack_f[i] - decay_f) / beta_b[i]
        u_max = v if j == 0 else _lower(u_max, v)
    lam_b = lam if h_b >= 0.0 else recovery
    decay_b = (1.0 - lam_b) * h_b
    u_min = -math.inf
    for j in range(successor_rows_nominal.shape[0]):
        i = successor_rows_nominal[j]
        v = -(slack_b[i] - decay_b) / beta_b[i]
        u_min = v if j == 0 else _upper(u_min, v)
    hi = math.inf
    lo = -math.inf
    for i in range(n):
        rest = rest_free[i] + beta_b[i] * hold
        v = edge_room[i] - rest + kappa_back[i]
        hi = v if i == 0 else _lower(hi, v)
        if i < n_nominal:
            v = tube_b[i] + delta_2 - rest - kappa_back[i]
            lo = v if i == 0 else _upper(lo, v)
    out[0], out[1], out[2], out[3], out[4], out[5] = h_f, h_b, u_max, u_min, hi, lo


@njit(cache=True)
def update_error_level(
    err_ms: np.ndarray, x1: float, predicted: np.ndarray, clip: float, a: float
) -> None:  # pragma: no cover - compiled
    """err_ms += a (e^2 - err_ms) with e = clip(x1 - predicted, -clip, clip), in place (the
    filter's measured prediction-error level, rov_control.cbf_sampled._error_bound_n)."""
    for i in range(err_ms.shape[0]):
        e = x1 - predicted[i]
        # numpy.clip: minimum(maximum(e, -clip), clip), NaN propagating
        if not math.isnan(e):
            e = clip if e > clip else (-clip if e < -clip else e)
        err_ms[i] += a * (e * e - err_ms[i])
