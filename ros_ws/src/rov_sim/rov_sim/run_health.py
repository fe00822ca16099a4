"""The run's health so far, from the plant's true state: what ``/sim/status`` reports once a
second while the run goes on (docs/nodes.md, simulator). numpy only, no ROS imports.

Definitions are those of docs/metrics.md, evaluated on the samples the simulator has published so
far (control samples in lockstep, physics steps in realtime), on the true surge position x1 =
eta[0] (map_ned North of the body origin):

* ``entered_band``: x1 has been inside [delta_2, delta_1] at least once; ``t_enter_s`` the first;
* ``in_band_fraction``: samples inside the band since (and including) the first entry, over the
  samples since the first entry (``time_in_band_after_entry`` of summary.json; None before the
  entry);
* ``violation_toward_m``: the largest x1 - delta_1 > 0 over the whole run (toward the pile);
  ``violation_away_m``: the largest delta_2 - x1 > 0 after the entry;
* ``min_clearance_m``: the smallest hull-to-pile distance (``rov_msgs_py.structure.clearance_m``),
  ``contact_samples`` the samples with clearance <= 0.

A non-finite state is counted (``invalid_samples``) and otherwise skipped.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from rov_msgs_py.structure import HULL_DIMENSIONS_M, StructureParams, clearance_m

__all__ = ["RunHealth"]


class RunHealth:
    """Running band and clearance statistics of one run."""

    def __init__(
        self,
        band_m: tuple[float, float],
        structure: StructureParams | None = None,
        dimensions_m: ArrayLike = HULL_DIMENSIONS_M,
    ) -> None:
        delta_2, delta_1 = (float(b) for b in band_m)
        if not (math.isfinite(delta_2) and math.isfinite(delta_1) and delta_2 < delta_1):
            raise ValueError(
                f"band_m = {list(band_m)!r}: must be [delta_2, delta_1], finite, delta_2 < delta_1"
            )
        self.delta_2_m, self.delta_1_m = delta_2, delta_1
        self.structure = StructureParams() if structure is None else structure
        self.dimensions_m = tuple(float(d) for d in np.asarray(dimensions_m, dtype=float))
        self.samples = 0
        self.invalid_samples = 0
        self.t_enter_s: float | None = None
        self.after_entry = 0
        self.in_band_after_entry = 0
        self.violation_toward_m = 0.0
        self.violation_away_m = 0.0
        self.min_clearance_m = math.inf
        self.contact_samples = 0
        self.last_x1_m = math.nan
        self.last_clearance_m = math.nan
        self.in_band = False

    def add(self, t_s: float, eta: ArrayLike) -> float:
        """Account for the state at one sample; returns its clearance [m] (NaN if invalid)."""
        e = np.asarray(eta, dtype=float).reshape(6)
        self.samples += 1
        if not np.all(np.isfinite(e)):
            self.invalid_samples += 1
            return math.nan
        x1 = float(e[0])
        self.last_x1_m = x1
        self.in_band = self.delta_2_m <= x1 <= self.delta_1_m
        if self.in_band and self.t_enter_s is None:
            self.t_enter_s = float(t_s)
        if self.t_enter_s is not None:
            self.after_entry += 1
            self.in_band_after_entry += int(self.in_band)
            self.violation_away_m = max(self.violation_away_m, self.delta_2_m - x1)
        self.violation_toward_m = max(self.violation_toward_m, x1 - self.delta_1_m)
        c = float(clearance_m(e, self.structure, self.dimensions_m))
        self.last_clearance_m = c
        self.min_clearance_m = min(self.min_clearance_m, c)
        self.contact_samples += int(c <= 0.0)
        return c

    @property
    def in_band_fraction(self) -> float | None:
        return None if not self.after_entry else self.in_band_after_entry / self.after_entry

    def report(self) -> dict[str, Any]:
        """JSON-ready mapping (None where a value is not defined yet)."""

        def opt(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "samples_done": self.samples,
            "band_m": [self.delta_2_m, self.delta_1_m],
            "entered_band": self.t_enter_s is not None,
            "t_enter_s": self.t_enter_s,
            "in_band": self.in_band,
            "in_band_fraction": self.in_band_fraction,
            "violation_toward_m": self.violation_toward_m,
            "violation_away_m": self.violation_away_m if self.t_enter_s is not None else None,
            "x1_m": opt(self.last_x1_m),
            "clearance_m": opt(self.last_clearance_m),
            "min_clearance_m": opt(self.min_clearance_m),
            "contact_samples": self.contact_samples,
            "invalid_samples": self.invalid_samples,
        }
