"""The structure and the hull: where the monopile is, and how far the vehicle's hull is from it.

Geometry (docs/decisions.md, structure and clearance):

* the monopile is a vertical circular cylinder of diameter ``diameter_m`` (offshore wind
  monopiles are 5-8 m; default 6 m), its face toward the vehicle at N = ``face_north_m`` in
  ``map_ned`` at E = ``axis_east_m``, so its axis is at (N, E) = (face_north_m + R, axis_east_m);
  the default face N = +0.23 m = L/2 puts the bow on the face when the body origin is at N = 0
  (eta_1 = x1 = 0, the paper's structure-relative surge position);
* the hull is the box L x W x H (Tab. III dimensions) centred on the body origin, axes along
  ``base_link_fsd``;
* the clearance is the smallest horizontal distance from the hull, at its full attitude
  (zyx Euler angles, Fossen 2021 Sec. 2.2.1), to the cylinder's surface. A contact is
  clearance <= 0. The pile is vertical and spans the water column, so only the horizontal
  projection of the hull matters: the convex polygon of its eight projected corners. The distance
  from the axis to that polygon is the minimum over the segments between corners (its edges are
  among them, the other segments lie inside it), which is never more than the distance to the
  nearest corner: at psi = 0 the bow face's centre is nearer the pile than its corners.

numpy only; no ROS imports.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rov_msgs_py.param_schema import Section, param

__all__ = [
    "HULL_DIMENSIONS_M",
    "StructureParams",
    "clearance_m",
    "forward_reach_m",
    "hull_corners_ned",
]

# Tab. III: L, W, H of ACOMAR [m] (the vehicle section's dimensions_m default).
HULL_DIMENSIONS_M = (0.46, 0.58, 0.38)
# Corner signs of the box, one row per corner (8 x 3), and the 28 corner pairs.
_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
_PAIRS = np.array(list(itertools.combinations(range(8), 2)))


@dataclass(frozen=True)
class StructureParams(Section):
    """The monopile next to the vehicle (docs/decisions.md, structure and clearance)."""

    SECTION: ClassVar[str] = "structure"
    diameter_m: float = param(6.0, "monopile diameter (5-8 m for offshore wind)", "m", gt=0)
    face_north_m: float = param(
        0.23, "North position of the pile's face at axis_east_m (L/2: bow on the face at x1 = 0)",
        "m",
    )  # fmt: skip
    axis_east_m: float = param(0.0, "East position of the pile's axis", "m")

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m

    @property
    def axis_ne_m(self) -> tuple[float, float]:
        """(N, E) of the cylinder's axis in map_ned."""
        return self.face_north_m + self.radius_m, self.axis_east_m


def _rotation_rows(eta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """First two rows of R_b^n(phi, theta, psi) per sample, shapes (K, 3) (Fossen 2021, eq. 2.18):
    the North and East components of a body vector."""
    phi, theta, psi = eta[:, 3], eta[:, 4], eta[:, 5]
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    row_n = np.stack(
        [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth]
    )
    row_e = np.stack(
        [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi]
    )
    return row_n.T, row_e.T


def hull_corners_ned(
    eta: ArrayLike, dimensions_m: ArrayLike = HULL_DIMENSIONS_M
) -> NDArray[np.float64]:
    """(K, 8, 2) North and East of the hull's eight corners for eta of shape (6,) or (K, 6)."""
    e = np.atleast_2d(np.asarray(eta, dtype=float))
    half = 0.5 * np.asarray(dimensions_m, dtype=float)
    body = _SIGNS * half  # (8, 3) corner offsets in base_link_fsd
    row_n, row_e = _rotation_rows(e)
    n = e[:, :1] + row_n @ body.T  # (K, 8)
    east = e[:, 1:2] + row_e @ body.T
    return np.stack([n, east], axis=-1)


def clearance_m(
    eta: ArrayLike,
    structure: StructureParams | None = None,
    dimensions_m: ArrayLike = HULL_DIMENSIONS_M,
) -> NDArray[np.float64] | float:
    """Smallest horizontal distance from the hull to the pile's surface [m]; <= 0 is a contact.

    ``eta`` (6,) gives a float, (K, 6) an array of K values. NaN rows give NaN.
    """
    s = StructureParams() if structure is None else structure
    e = np.asarray(eta, dtype=float)
    corners = hull_corners_ned(e, dimensions_m)  # (K, 8, 2)
    c = np.array(s.axis_ne_m)
    a = corners[:, _PAIRS[:, 0], :] - c  # (K, 28, 2) segment ends relative to the axis
    b = corners[:, _PAIRS[:, 1], :] - c
    ab = b - a
    denom = np.einsum("kij,kij->ki", ab, ab)
    t = np.clip(-np.einsum("kij,kij->ki", a, ab) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    closest = a + t[..., None] * ab
    dist = np.sqrt(np.einsum("kij,kij->ki", closest, closest)).min(axis=1)
    out = dist - s.radius_m
    return float(out[0]) if e.ndim == 1 else out


def forward_reach_m(
    theta_rad: ArrayLike,
    psi_rad: ArrayLike,
    phi_rad: ArrayLike = 0.0,
    dimensions_m: ArrayLike = HULL_DIMENSIONS_M,
) -> NDArray[np.float64] | float:
    """How far ahead (North) of the body origin the hull reaches at this attitude [m]: the
    largest North offset of a corner, max over corners of (R_b^n c)_N = sum_i |R_1i| half_i.
    At level attitude it is L/2; pitch and yaw move a corner toward the structure."""
    half = 0.5 * np.asarray(dimensions_m, dtype=float)
    phi = np.asarray(phi_rad, dtype=float)
    th = np.asarray(theta_rad, dtype=float)
    psi = np.asarray(psi_rad, dtype=float)
    r11 = np.cos(psi) * np.cos(th)
    r12 = -np.sin(psi) * np.cos(phi) + np.cos(psi) * np.sin(th) * np.sin(phi)
    r13 = np.sin(psi) * np.sin(phi) + np.cos(psi) * np.cos(phi) * np.sin(th)
    out = np.abs(r11) * half[0] + np.abs(r12) * half[1] + np.abs(r13) * half[2]
    return float(out) if out.ndim == 0 else out
