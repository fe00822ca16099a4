"""Paper-style figures of a run (Fig. 2, 3, 4 of the paper) from a Series mapping.

Figures are built on ``matplotlib.figure.Figure`` objects and rendered by the Agg canvas, so
nothing touches pyplot's global state or the process-wide backend: the functions are safe to
call from tests, scripts and worker processes alike. Missing series keys do not fail a figure;
the panel says "not recorded" instead, so partial runs (e.g. the nominal-only scenario without
filter diagnostics) still plot.

Fig. 4(c), the paper's controller activity C, is drawn as the 0/1 step trace of "filter active"
(|u_safe - u_nom| > 1e-6 N, docs/metrics.md) and, on the same 0..1 axis, its moving fraction over a
centred window (default 5 s) that makes "more active near the surface" readable at 15 Hz.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from rov_bringup.metrics import ACTIVE_THRESHOLD_N

__all__ = [
    "DPI",
    "figure_3",
    "figure_4",
    "figure_observer",
    "moving_fraction",
    "write_all_figures",
]

DPI = 150
_AXES = ("surge $X$", "sway $Y$", "heave $Z$")
_COLORS = ("tab:blue", "tab:orange", "tab:green")
_BAND_COLOR = "tab:green"


def _get(series: Mapping[str, Any], key: str, col: int | None = None) -> np.ndarray | None:
    if key not in series:
        return None
    a = np.asarray(series[key], dtype=float)
    if col is not None:
        if a.ndim != 2 or a.shape[1] <= col:
            return None
        a = a[:, col]
    return a


def _time(series: Mapping[str, Any]) -> np.ndarray:
    if "t_s" not in series:
        raise ValueError("series must contain 't_s'")
    t = np.asarray(series["t_s"], dtype=float).reshape(-1)
    if t.size < 2:
        raise ValueError("series must contain at least 2 samples to plot")
    return t


def _new_figure(n_rows: int, height_in: float) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(8.0, height_in), layout="constrained")
    axes = fig.subplots(n_rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _letter(ax: Axes, i: int) -> None:
    ax.text(
        0.005,
        0.96,
        f"({chr(ord('a') + i)})",
        transform=ax.transAxes,
        va="top",
        ha="left",
        fontweight="bold",
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
    )


def _not_recorded(ax: Axes, what: str) -> None:
    ax.text(0.5, 0.5, f"{what}: not recorded", transform=ax.transAxes, ha="center", va="center")


def _jet_on_time(series: Mapping[str, Any], t: np.ndarray) -> float | None:
    """First sample where the jet force is non-zero, to mark the step on every panel."""
    jet = _get(series, "dist_jet", 0)
    if jet is None:
        return None
    on = np.flatnonzero(np.abs(np.nan_to_num(jet)) > 1e-9)
    return float(t[on[0]]) if on.size else None


def _mark_jet(axes: Sequence[Axes], t_jet: float | None) -> None:
    if t_jet is None:
        return
    for i, ax in enumerate(axes):
        ax.axvline(t_jet, color="0.35", ls=":", lw=1.0, label="jet on" if i == 0 else None)


def _finish(
    fig: Figure,
    axes: Sequence[Axes],
    t: np.ndarray,
    path: str | os.PathLike[str],
    fixed_ylim: Sequence[bool] = (),
) -> Path:
    for i, ax in enumerate(axes):
        ax.grid(True, alpha=0.3)
        _letter(ax, i)
        if ax.get_legend_handles_labels()[0]:
            if not (i < len(fixed_ylim) and fixed_ylim[i]):
                # Head room above the data so the one-row legend never hides a trace.
                lo, hi = ax.get_ylim()
                ax.set_ylim(lo, hi + 0.22 * (hi - lo))
            ax.legend(loc="upper right", fontsize="small", framealpha=0.9, ncol=4)
    axes[-1].set_xlabel("time $t$ [s]")
    axes[-1].set_xlim(t[0], t[-1])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    fig.clear()
    return path


def _xyz_panel(ax: Axes, t: np.ndarray, w: np.ndarray | None, what: str) -> None:
    if w is None or w.ndim != 2 or w.shape[1] < 3:
        _not_recorded(ax, what)
        return
    for j in range(3):
        ax.plot(t, w[:, j], color=_COLORS[j], lw=0.9, label=_AXES[j])


# Pile face in the frame of eta_1: +L/2 of the ACOMAR vehicle, L = 0.46 m (Tab. III, D17).
PILE_FACE_M = 0.23


def figure_3(
    series: Mapping[str, Any],
    delta_2_m: float,
    delta_1_m: float,
    path: str | os.PathLike[str],
) -> Path:
    """Fig. 3: (a) surge position in the safe band, (b) wave force, (c) tether force (body)."""
    t = _time(series)
    fig, axes = _new_figure(3, 8.5)
    ax = axes[0]
    ax.axhspan(delta_2_m, delta_1_m, color=_BAND_COLOR, alpha=0.15, lw=0)
    for d, name in ((delta_1_m, r"$\delta_1$"), (delta_2_m, r"$\delta_2$")):
        ax.axhline(d, color=_BAND_COLOR, lw=1.0)
        ax.annotate(
            f"{name} = {d:g} m",
            (1.0, d),
            xycoords=("axes fraction", "data"),
            xytext=(-4, 2),
            textcoords="offset points",
            ha="right",
            va="bottom",
            fontsize="small",
            color="darkgreen",
        )
    x1 = _get(series, "eta_true", 0)
    ref = _get(series, "eta_ref", 0)
    if x1 is not None:
        ax.plot(t, x1, color="tab:blue", lw=1.0, label=r"$x_1 = \eta_1$ (truth)")
    else:
        _not_recorded(ax, "eta_true")
    if ref is not None:
        ax.plot(t, ref, color="k", ls="--", lw=1.0, label="reference")
    ax.plot([], [], color=_BAND_COLOR, alpha=0.3, lw=6, label=r"safe set $[\delta_2, \delta_1]$")
    ax.set_ylabel("surge position [m]")
    # Keep the band readable: zoom on it unless the run leaves it by a lot.
    span = delta_1_m - delta_2_m
    lo, hi = delta_2_m - 0.75 * span, delta_1_m + 0.75 * span
    if x1 is not None and np.isfinite(x1).any():
        lo = min(lo, float(np.nanmin(x1)) - 0.1 * span)
        hi = max(hi, float(np.nanmax(x1)) + 0.1 * span)
    ax.set_ylim(lo, hi)
    # The structure (docs/decisions.md D17): the pile face at N = +L/2 in the frame of eta_1.
    if PILE_FACE_M <= hi:
        ax.axhline(PILE_FACE_M, color="k", lw=2.5, label="pile face (N = +L/2)")
    else:
        ax.annotate(
            f"pile face at N = +{PILE_FACE_M:g} m (above the plot, off scale)",
            (0.99, 0.04),
            xycoords="axes fraction",
            ha="right",
            va="bottom",
            fontsize="small",
            bbox={"boxstyle": "round", "fc": "white", "ec": "k", "lw": 0.8},
        )

    _xyz_panel(axes[1], t, _get(series, "dist_waves"), "dist_waves")
    axes[1].set_ylabel("wave force [N]")
    _xyz_panel(axes[2], t, _get(series, "dist_tether"), "dist_tether")
    axes[2].set_ylabel("tether force [N]")
    _mark_jet(axes, _jet_on_time(series, t))
    fig.suptitle("Surge position and environmental forces (body frame)", fontsize="medium")
    return _finish(fig, axes, t, path)


def moving_fraction(active: np.ndarray, t: np.ndarray, window_s: float) -> np.ndarray:
    """Centred moving mean of a 0/1 signal over ``window_s`` (edges use the samples available)."""
    if window_s <= 0.0:
        raise ValueError(f"window_s = {window_s!r}: must be > 0")
    a = np.asarray(active, dtype=float)
    if a.size < 2:
        return a.copy()
    dt = float(np.median(np.diff(t)))
    # Never wider than the record: np.convolve(mode="same") returns the longer input's length.
    n = max(1, min(round(window_s / dt), a.size))
    kernel = np.ones(n)
    num = np.convolve(a, kernel, mode="same")
    den = np.convolve(np.ones_like(a), kernel, mode="same")
    return num / den


def figure_4(
    series: Mapping[str, Any],
    path: str | os.PathLike[str],
    *,
    activity_window_s: float = 5.0,
) -> Path:
    """Fig. 4: (a) surge input u_nom, u_safe and jet force, (b) gamma, (c) controller activity C."""
    t = _time(series)
    fig, axes = _new_figure(3, 8.5)
    u_nom = _get(series, "u_nom")
    if u_nom is None:
        u_nom = _get(series, "tau_nominal", 0)
    u_safe = _get(series, "u_safe")
    if u_safe is None:
        u_safe = _get(series, "tau_applied", 0)
    jet = _get(series, "dist_jet", 0)
    ax = axes[0]
    # u_safe first and u_nom on top in a thin contrasting line: where they coincide (filter
    # inactive) only the nominal shows, where they differ the filter's correction stands out.
    if u_safe is not None:
        ax.plot(t, u_safe, color="tab:blue", lw=1.3, label=r"$u_{safe}$ (applied)")
    if u_nom is not None:
        ax.plot(t, u_nom, color="tab:orange", lw=0.7, alpha=0.9, label=r"$u_{nom}$ (nominal)")
    if jet is not None:
        ax.plot(t, jet, color="tab:red", lw=1.2, ls="--", label="jet force")
    if u_nom is None and u_safe is None:
        _not_recorded(ax, "u_nom/u_safe")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel("surge force [N]")

    gamma = _get(series, "gamma")
    if gamma is not None:
        axes[1].plot(t, gamma, color="tab:purple", lw=1.0, label=r"$\gamma$")
        axes[1].axhline(0.0, color="k", lw=0.5)
    else:
        _not_recorded(axes[1], "gamma")
    axes[1].set_ylabel(r"penalty $\gamma$ [m/s$^2$]")

    ax = axes[2]
    active = _get(series, "active")
    if active is None and u_nom is not None and u_safe is not None:
        active = np.abs(u_safe - u_nom) > ACTIVE_THRESHOLD_N
    if active is not None:
        a = np.nan_to_num(np.asarray(active, dtype=float)) > 0.5
        # The per-sample 0/1 trace goes into a strip above the fraction axis so that the
        # moving fraction stays readable at 15 Hz over a 250 s run.
        ax.fill_between(
            t,
            1.05,
            1.05 + 0.15 * a.astype(float),
            step="post",
            color="tab:orange",
            lw=0,
            label="filter active (0/1 strip)",
        )
        ax.axhline(1.05, color="0.6", lw=0.5)
        ax.plot(
            t,
            moving_fraction(a, t, activity_window_s),
            color="k",
            lw=1.2,
            label=f"fraction active, {activity_window_s:g} s window",
        )
        ax.set_ylim(-0.05, 1.5)
        ax.set_yticks([0.0, 0.5, 1.0])
    else:
        _not_recorded(ax, "active")
    ax.set_ylabel("activity $C$ [-]")
    _mark_jet(axes, _jet_on_time(series, t))
    fig.suptitle("Surge input, adaptive penalty and safety-filter activity", fontsize="medium")
    return _finish(fig, axes, t, path, fixed_ylim=(False, False, True))


def figure_observer(
    series: Mapping[str, Any],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
) -> Path:
    """Fig. 2 style: (a) observer estimate vs the true surge disturbance, (b) the error."""
    t = _time(series)
    fig, axes = _new_figure(2, 6.0)
    tau_hat = _get(series, "tau_hat_surge_n")
    tau_true = _get(series, "dist_total", 0)
    ax = axes[0]
    if tau_true is not None:
        ax.plot(t, tau_true, color="k", lw=1.0, label=r"true $\tau_{dis,x}$")
    if tau_hat is not None:
        ax.plot(t, tau_hat, color="tab:red", lw=1.0, ls="--", label=r"estimate $\hat\tau_{dis,x}$")
    if tau_hat is None and tau_true is None:
        _not_recorded(ax, "tau_hat_surge_n/dist_total")
    ax.set_ylabel("surge disturbance [N]")
    ax = axes[1]
    if tau_hat is not None and tau_true is not None:
        ax.plot(t, tau_hat - tau_true, color="tab:blue", lw=0.9, label=r"$\hat\tau - \tau$")
        ax.axhline(0.0, color="k", lw=0.5)
    else:
        _not_recorded(ax, "estimation error")
    ax.set_ylabel("estimation error [N]")
    _mark_jet(axes, _jet_on_time(series, t))
    fig.suptitle(title or "Disturbance observer, surge (eq. 7)", fontsize="medium")
    return _finish(fig, axes, t, path)


def write_all_figures(
    series: Mapping[str, Any],
    delta_2_m: float,
    delta_1_m: float,
    out_dir: str | os.PathLike[str],
) -> list[Path]:
    """All three figures into ``out_dir`` as fig3_surge.png, fig4_input.png, fig2_observer.png."""
    out = Path(out_dir)
    return [
        figure_3(series, delta_2_m, delta_1_m, out / "fig3_surge.png"),
        figure_4(series, out / "fig4_input.png"),
        figure_observer(series, out / "fig2_observer.png"),
    ]
