"""The scene around the vehicle for 3D displays (Foxglove's 3D panel, RViz): the monopile, the
hull, the safe band and the tether, as marker specifications. numpy in, message fields out; no
ROS imports (the simulator's thin publisher, ``rov_sim.sim_monitor_node``, turns them into a
``visualization_msgs/MarkerArray``).

Frame: every marker is in ``map`` (REP-103: East, North, Up), not ``map_ned``. Both are frames of
the contract (docs/decisions.md, frames; ``rov_msgs_py.enu_ned`` converts), and the display tools
assume z up: in ``map_ned`` the vehicle at 20 m depth would be drawn 20 m above the surface and
upside down. Markers in ``map`` need no transform at all (no tf2 in the PyPI wheels), so the fixed
frame of a display is simply ``map``.

What is drawn (all positions from the contract's geometry, never re-derived here):

* ``structure`` id 0: the monopile, a CYLINDER of ``StructureParams.diameter_m`` with its axis at
  (N, E) = ``StructureParams.axis_ne_m``, from the sea bed (``water_depth_m``) to ``PILE_ABOVE_M``
  above the surface;
* ``hull`` id 0: the hull, a CUBE of the vehicle's ``dimensions_m`` at the vehicle's pose (the
  same box ``rov_msgs_py.structure.clearance_m`` measures);
* ``band`` id 0 / 1: the band edges delta_1 (forward, structure side) and delta_2 (backward) as thin
  vertical plates at N = delta. The band constrains the body origin, x1 = N, so the hull's centre
  stays between the plates while the bow reaches L/2 further toward the pile;
* ``tether`` id 0 (LINE_STRIP) and id 1 (SPHERE_LIST): the tether's nodes, when the plant has one;
* ``label`` id 0: a text above the hull with x1 and the clearance.

Plots read the band edges from this topic too: the plate of ns ``band`` id 0 has
``pose.position.y`` = delta_1 (ENU y = North).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rov_msgs_py import enu_ned, frames
from rov_msgs_py.structure import HULL_DIMENSIONS_M, StructureParams

__all__ = [
    "CUBE",
    "CYLINDER",
    "LINE_STRIP",
    "SCENE_FRAME",
    "SPHERE_LIST",
    "TEXT_VIEW_FACING",
    "MarkerSpec",
    "scene_markers",
]

# visualization_msgs/msg/Marker type constants (common_interfaces, Marker.msg).
CUBE = 1
CYLINDER = 3
LINE_STRIP = 4
SPHERE_LIST = 7
TEXT_VIEW_FACING = 9
SCENE_FRAME = frames.MAP_ENU  # "map", REP-103 ENU: see the module note
PILE_ABOVE_M = 5.0  # the pile's top above the surface: where an operator sees the waterline
BAND_PLATE_WIDTH_M = 3.0  # East extent of a band plate, a few hull widths
BAND_PLATE_THICKNESS_M = 0.004
TETHER_WIDTH_M = 0.03
LABEL_HEIGHT_M = 0.15
LABEL_ABOVE_M = 0.6

# RGBA in [0, 1].
COLOR_PILE = (0.55, 0.55, 0.6, 1.0)
COLOR_HULL = (1.0, 0.8, 0.0, 0.9)
COLOR_BAND_FORWARD = (1.0, 0.3, 0.1, 0.35)
COLOR_BAND_BACKWARD = (0.1, 0.5, 1.0, 0.35)
COLOR_TETHER = (0.1, 0.9, 0.3, 1.0)
COLOR_LABEL = (1.0, 1.0, 1.0, 1.0)
IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class MarkerSpec:
    """The fields of one visualization_msgs/Marker (action ADD), all in ``SCENE_FRAME``."""

    ns: str
    id: int
    type: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # x, y, z, w
    scale: tuple[float, float, float]
    color: tuple[float, float, float, float]
    points: tuple[tuple[float, float, float], ...] = field(default_factory=tuple)
    text: str = ""


def _t3(v: ArrayLike) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float).reshape(3)
    return float(a[0]), float(a[1]), float(a[2])


def scene_markers(
    eta: ArrayLike,
    *,
    band_m: tuple[float, float],
    structure: StructureParams | None = None,
    dimensions_m: ArrayLike = HULL_DIMENSIONS_M,
    water_depth_m: float = 50.0,
    tether_ned: NDArray[np.float64] | None = None,
    clearance_m: float | None = None,
) -> list[MarkerSpec]:
    """The markers of the scene for the vehicle at ``eta`` = [N, E, D, phi, theta, psi] (map_ned,
    zyx Euler). ``band_m`` = (delta_2, delta_1) with delta_2 < delta_1; ``tether_ned`` (n, 3)
    node positions in map_ned (None: no tether drawn); ``clearance_m`` goes into the label."""
    s = StructureParams() if structure is None else structure
    e = np.asarray(eta, dtype=float).reshape(6)
    delta_2, delta_1 = (float(b) for b in band_m)
    if not delta_2 < delta_1:
        raise ValueError(f"band_m = {band_m!r}: must be (delta_2, delta_1) with delta_2 < delta_1")
    if not water_depth_m > 0:
        raise ValueError(f"water_depth_m = {water_depth_m!r}: must be > 0")
    dims = _t3(dimensions_m)
    axis_n, axis_e = s.axis_ne_m
    # The pile spans the sea bed (D = water depth) to PILE_ABOVE_M above the surface (D < 0).
    pile_height = water_depth_m + PILE_ABOVE_M
    pile_centre_d = 0.5 * (water_depth_m - PILE_ABOVE_M)
    out = [
        MarkerSpec(
            "structure",
            0,
            CYLINDER,
            _t3(enu_ned.ned_to_enu(np.array([axis_n, axis_e, pile_centre_d]))),
            IDENTITY_Q,  # the cylinder's axis is the marker's z: vertical in ENU
            (s.diameter_m, s.diameter_m, pile_height),
            COLOR_PILE,
        )
    ]
    position_enu, q_enu = enu_ned.eta_ned_to_pose_enu(e)
    q = np.asarray(q_enu, dtype=float)
    out.append(
        MarkerSpec(
            "hull",
            0,
            CUBE,
            _t3(position_enu),
            (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            dims,  # a CUBE's scale is its full size along the body axes (FLU: L, W, H)
            COLOR_HULL,
        )
    )
    # Band plates at the band edges, across the vehicle's East position and the water column.
    plate_d = 0.5 * water_depth_m
    for ident, delta, color in (
        (0, delta_1, COLOR_BAND_FORWARD),
        (1, delta_2, COLOR_BAND_BACKWARD),
    ):
        out.append(
            MarkerSpec(
                "band",
                ident,
                CUBE,
                _t3(enu_ned.ned_to_enu(np.array([delta, e[1], plate_d]))),
                IDENTITY_Q,
                # ENU x = East, y = North, z = Up: thin in North, wide in East, the water column.
                (BAND_PLATE_WIDTH_M, BAND_PLATE_THICKNESS_M, water_depth_m),
                color,
            )
        )
    if tether_ned is not None:
        nodes = np.asarray(tether_ned, dtype=float).reshape(-1, 3)
        # All nodes in one conversion (indexing only, so the same floats as node by node; one
        # call per node was half of this function's time).
        pts = tuple(tuple(p) for p in enu_ned.ned_to_enu(nodes).tolist())
        out.append(
            MarkerSpec(
                "tether",
                0,
                LINE_STRIP,
                (0.0, 0.0, 0.0),
                IDENTITY_Q,
                (TETHER_WIDTH_M, 0.0, 0.0),  # LINE_STRIP: scale.x is the line width
                COLOR_TETHER,
                pts,
            )
        )
        out.append(
            MarkerSpec(
                "tether",
                1,
                SPHERE_LIST,
                (0.0, 0.0, 0.0),
                IDENTITY_Q,
                (3 * TETHER_WIDTH_M,) * 3,
                COLOR_TETHER,
                pts,
            )
        )
    label = f"x1 {e[0]:+.3f} m"
    if clearance_m is not None and np.isfinite(clearance_m):
        label += f"   clearance {clearance_m:.3f} m"
    out.append(
        MarkerSpec(
            "label",
            0,
            TEXT_VIEW_FACING,
            _t3(enu_ned.ned_to_enu(e[:3] - np.array([0.0, 0.0, LABEL_ABOVE_M]))),
            IDENTITY_Q,
            (0.0, 0.0, LABEL_HEIGHT_M),  # TEXT_VIEW_FACING: scale.z is the text height
            COLOR_LABEL,
            text=label,
        )
    )
    return out
