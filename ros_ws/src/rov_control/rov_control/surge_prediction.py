"""Linear prediction of the vehicle's North position under known commands, thruster lag and delay.

The model is the surge design model of paper eq. (5)-(6), written for the North position of the
body origin instead of the body surge velocity (docs/model_cbf_sampled.md, section 1):

    x1' = x2                           x1 = N, x2 = N_dot = (J(Theta) nu)_1   (paper eq. 1)
    m x2' = F - c x2 + w               c: linear drag (Tab. IV), w: every other force, held
    T_a F' = b u(t - D) - F            thruster lag (Fossen 2021 Ch. 11); T_a = 0: F = b u

with b = cos(theta) cos(psi), the share of a body-x force that acts along North. Every quantity
the filter needs is a linear function of one parameter vector

    p = [x1, x2, w, b u_{k-1}, ..., b u_{k-H}, (b u_k, b u_{k+1}, ...)]

so it is computed once, as a matrix, by propagating the sensitivities of the state to p through
the exact zero-order-hold discretisation of each piece of the command timeline (Van Loan's
matrix exponential). Time s = 0 is the instant the command u_k starts to act; command u_{k+i}
acts on [iT, (i+1)T); the measurement is taken at s = -D (D = measurement + command delay); the
lag state starts from 0 at s = -H T, so H samples of history reconstruct it (the older commands'
share decays as exp(-H T / T_a)).

numpy and scipy only; no ROS imports.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

__all__ = [
    "ActuationVariant",
    "LinearSurgeModel",
    "position_map",
    "segment_map",
    "tube_shape",
    "velocity_error_shape",
]

# Index of x1, x2, w in the parameter vector; the command history follows.
X1, X2, W = 0, 1, 2
N_STATE_PARAMS = 3


@dataclass(frozen=True)
class LinearSurgeModel:
    """m [kg] and the linear drag c [N s/m] of the design model (Tab. III, IV)."""

    mass_kg: float
    drag_n_s_m: float


@dataclass(frozen=True)
class ActuationVariant:
    """One assumed actuation: thruster lag T_a [s] and total delay D [s] (measurement + command)."""

    lag_s: float
    delay_s: float


@lru_cache(maxsize=256)
def _segment(
    mass_kg: float, drag: float, lag_s: float, h_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(Phi, g_u, g_w) of the state [x1, x2, F] over h with u and w held (exact ZOH, Van Loan)."""
    m = mass_kg
    if lag_s > 0.0:
        a = np.array([[0.0, 1.0, 0.0], [0.0, -drag / m, 1.0 / m], [0.0, 0.0, -1.0 / lag_s]])
        b = np.array([[0.0, 0.0], [0.0, 1.0 / m], [1.0 / lag_s, 0.0]])
        big = np.zeros((5, 5))
        big[:3, :3] = a
        big[:3, 3:] = b
        e = scipy.linalg.expm(big * h_s)
        return e[:3, :3], e[:3, 3], e[:3, 4]
    # No lag: F follows the command at once; it is kept as a state equal to the last command.
    a = np.array([[0.0, 1.0], [0.0, -drag / m]])
    b = np.array([[0.0, 0.0], [1.0 / m, 1.0 / m]])
    big = np.zeros((4, 4))
    big[:2, :2] = a
    big[:2, 2:] = b
    e = scipy.linalg.expm(big * h_s)
    phi = np.zeros((3, 3))
    phi[:2, :2] = e[:2, :2]
    g_u = np.array([e[0, 2], e[1, 2], 1.0])
    g_w = np.array([e[0, 3], e[1, 3], 0.0])
    return phi, g_u, g_w


def segment_map(
    mass_kg: float, drag_n_s_m: float, lag_s: float, h_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(Phi, g_u, g_w) of [x1, x2, F] over h_s (cached): the one discretisation of the model."""
    return _segment(float(mass_kg), float(drag_n_s_m), float(lag_s), round(float(h_s), 12))


def position_map(
    model: LinearSurgeModel,
    variant: ActuationVariant,
    sample_period_s: float,
    history: int,
    future: Sequence[int],
    eval_times_s: Sequence[float],
    n_params: int,
) -> NDArray[np.float64]:
    """Matrix Q (len(eval_times) x n_params) with x1(s_j) = Q[j] @ p.

    ``future[i]`` is the index in p of the command acting on [iT, (i+1)T) (the last one holds
    beyond); command k - i (i = 1..history) is p[N_STATE_PARAMS + i - 1]. Evaluation times are
    relative to s = 0 and may be negative (>= -D); they must be sorted.
    """
    t = float(sample_period_s)
    d = float(variant.delay_s)
    times = [float(s) for s in eval_times_s]
    if any(b < a for a, b in itertools.pairwise(times)):
        raise ValueError("eval_times_s must be sorted")
    if times and times[0] < -d - 1e-12:
        raise ValueError("eval_times_s must not precede the measurement (s >= -D)")

    def command_at(s: float) -> int:
        i = math.floor(s / t + 1e-9)
        if i < 0:
            j = -i  # u_{k-j}
            if j > history:
                return -1  # before the history: no command (thrusters idle)
            return N_STATE_PARAMS + j - 1
        return future[min(i, len(future) - 1)]

    s_start = -history * t
    # Breakpoints: command changes, the measurement instant, the evaluation times.
    end = max([0.0, *times])
    cuts = {s_start, -d, end, *times}
    i = math.ceil(s_start / t - 1e-9)
    while i * t < end - 1e-12:
        cuts.add(i * t)
        i += 1
    grid = sorted(c for c in cuts if c >= s_start - 1e-12)
    sens = np.zeros((3, n_params))  # rows x1, x2, F: d state / d p
    out = np.zeros((len(times), n_params))
    j_eval = 0
    measured = False
    for a, b in itertools.pairwise(grid):
        if not measured and a >= -d - 1e-12:
            sens[0] = 0.0
            sens[1] = 0.0
            sens[0, X1] = 1.0
            sens[1, X2] = 1.0
            measured = True
        while j_eval < len(times) and abs(times[j_eval] - a) < 1e-12:
            out[j_eval] = sens[0]
            j_eval += 1
        h = b - a
        if h < 1e-12:
            continue
        phi, g_u, g_w = _segment(model.mass_kg, model.drag_n_s_m, variant.lag_s, round(h, 12))
        idx = command_at(a + 0.5 * h)
        sens = phi @ sens
        if idx >= 0:
            sens[:, idx] += g_u
        if measured:
            sens[:, W] += g_w
        else:  # before the measurement only the lag state matters: x1, x2 are reset at -D
            sens[:2] = 0.0
    if not measured:
        sens[0] = 0.0
        sens[1] = 0.0
        sens[0, X1] = 1.0
        sens[1, X2] = 1.0
    while j_eval < len(times):
        out[j_eval] = sens[0]
        j_eval += 1
    return out


def tube_shape(model: LinearSurgeModel, age_s: NDArray[np.float64]) -> NDArray[np.float64]:
    """H0(tau) [m/N]: the largest x1 displacement that a force error of 1 N, of either sign but
    held, causes tau seconds after the measurement: int_0^tau h(s) ds with the impulse response
    h(s) = (1 - exp(-c s / m)) / c of m x'' + c x' = e (closed form; tau^2 / (2 m) for small tau).
    """
    m, c = model.mass_kg, model.drag_n_s_m
    tau = np.maximum(np.asarray(age_s, dtype=float), 0.0)
    if c <= 0.0:
        return tau**2 / (2.0 * m)
    alpha = c / m
    return (tau - (1.0 - np.exp(-alpha * tau)) / alpha) / c


def velocity_error_shape(
    model: LinearSurgeModel, age_s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """x1 displacement per 1 m/s of velocity error at the measurement, tau seconds later [s]."""
    m, c = model.mass_kg, model.drag_n_s_m
    tau = np.maximum(np.asarray(age_s, dtype=float), 0.0)
    if c <= 0.0:
        return tau
    alpha = c / m
    return (1.0 - np.exp(-alpha * tau)) / alpha
