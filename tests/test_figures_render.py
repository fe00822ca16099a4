"""Figures render to non-trivial PNGs from a synthetic paper-like series, without pyplot state."""

from __future__ import annotations

import sys

import matplotlib.image as mpimg
import numpy as np
import pytest
from rov_bringup.figures import (
    DPI,
    figure_3,
    figure_4,
    figure_observer,
    moving_fraction,
    write_all_figures,
)

D2, D1 = -0.15, -0.08


def synthetic_series(seed: int = 3, duration_s: float = 60.0, rate_hz: float = 15.0) -> dict:
    """A Series (docs/CONTRACTS.md) that looks like the paper's case, built from closed forms."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    k = t.size
    eta_true = np.zeros((k, 6))
    eta_true[:, 0] = -0.1 - 0.1 * np.exp(-t / 3.0) + 0.01 * np.sin(2 * np.pi * t / 6.75)
    eta_true[:, 2] = np.maximum(20.0 - 0.06 * t, 5.0)
    eta_ref = np.zeros((k, 6))
    eta_ref[:, 0] = -0.1
    eta_ref[:, 2] = eta_true[:, 2]
    waves = np.zeros((k, 6))
    growth = 1.0 + t / duration_s
    for j, amp in enumerate((60.0, 35.0, 80.0)):
        waves[:, j] = amp * growth * np.sin(2 * np.pi * t / 6.75 + j)
    tether = np.zeros((k, 6))
    tether[:, :3] = np.array([-20.0, 3.0, -10.0]) + rng.normal(0.0, 2.0, (k, 3))
    jet = np.zeros((k, 6))
    jet[t >= 20.0, 0] = -150.0
    total = waves + tether + jet
    u_nom = -total[:, 0] + rng.normal(0.0, 5.0, k)
    active = rng.random(k) < 0.1 * growth
    u_safe = np.where(active, u_nom + 20.0, u_nom)
    tau_hat = total[:, 0] + rng.normal(0.0, 4.0, k)
    gamma = 1.0 + np.cumsum(rng.normal(0.0, 0.02, k))
    tau_nom = np.zeros((k, 6))
    tau_nom[:, 0] = u_nom
    tau_app = np.zeros((k, 6))
    tau_app[:, 0] = u_safe
    return {
        "t_s": t,
        "eta_true": eta_true,
        "nu_true": np.zeros((k, 6)),
        "eta_ref": eta_ref,
        "tau_nominal": tau_nom,
        "tau_applied": tau_app,
        "tau_hat_surge_n": tau_hat,
        "dist_total": total,
        "dist_waves": waves,
        "dist_tether": tether,
        "dist_current": np.zeros((k, 6)),
        "dist_jet": jet,
        "gamma": gamma,
        "u_nom": u_nom,
        "u_safe": u_safe,
        "active": active.astype(float),
    }


def _assert_nontrivial_png(path, min_width: int = 900) -> None:
    img = mpimg.imread(path)
    h, w = img.shape[:2]
    assert w >= min_width and h >= 0.6 * min_width
    gray = img[..., :3].mean(axis=2)
    # Not blank: a meaningful share of pixels is drawn, and there is real contrast.
    assert np.mean(gray < 0.9) > 0.01
    assert gray.std() > 0.05


def test_figures_written_and_not_blank(tmp_path) -> None:
    s = synthetic_series()
    p3 = figure_3(s, D2, D1, tmp_path / "f3.png")
    p4 = figure_4(s, tmp_path / "f4.png")
    p2 = figure_observer(s, tmp_path / "sub" / "f2.png")
    for p in (p3, p4, p2):
        assert p.exists() and p.stat().st_size > 20_000
        _assert_nontrivial_png(p)
    # 8 in wide at 150 dpi.
    assert mpimg.imread(p3).shape[1] == 8 * DPI


def test_write_all_figures_and_partial_series(tmp_path) -> None:
    s = synthetic_series(duration_s=10.0)
    paths = write_all_figures(s, D2, D1, tmp_path)
    assert [p.name for p in paths] == ["fig3_surge.png", "fig4_input.png", "fig2_observer.png"]
    # A nominal-only run has no filter diagnostics and no wave breakdown: still plots.
    partial = {k: s[k] for k in ("t_s", "eta_true", "eta_ref", "tau_nominal", "tau_applied")}
    for p in write_all_figures(partial, D2, D1, tmp_path / "partial"):
        _assert_nontrivial_png(p)


def test_no_pyplot_state_leaks(tmp_path) -> None:
    figure_3(synthetic_series(duration_s=5.0), D2, D1, tmp_path / "f.png")
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_moving_fraction() -> None:
    t = np.arange(300) / 15.0
    a = np.zeros(300)
    a[::4] = 1.0
    f = moving_fraction(a, t, 4.0)
    assert f[150] == pytest.approx(0.25, abs=0.02)
    assert np.all((f >= 0.0) & (f <= 1.0))
    np.testing.assert_allclose(moving_fraction(np.ones(300), t, 2.0), 1.0)
    with pytest.raises(ValueError, match="window_s"):
        moving_fraction(a, t, 0.0)


def test_too_short_series_rejected(tmp_path) -> None:
    with pytest.raises(ValueError, match="2 samples"):
        figure_4({"t_s": np.zeros(1)}, tmp_path / "x.png")


def test_moving_fraction_on_records_shorter_than_the_window() -> None:
    """A 2 s run with a 5 s window keeps its length; the window is the whole record."""
    from rov_bringup.figures import moving_fraction

    t = np.arange(30) / 15.0
    a = (t >= 1.0).astype(float)  # 15 of 30 samples active
    frac = moving_fraction(a, t, 5.0)
    assert frac.shape == (30,)
    assert np.all((frac >= 0.0) & (frac <= 1.0))
    # Full-width kernel: the centre sample sees every sample, so the mean of the record.
    assert frac[15] == pytest.approx(0.5)
    assert np.array_equal(moving_fraction(np.ones(1), t[:1], 5.0), np.ones(1))
