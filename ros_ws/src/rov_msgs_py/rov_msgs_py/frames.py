"""Frame ids of the graph (docs/decisions.md, frames).

Inside the graph every message is expressed in the marine convention of Fossen (2021, section 2.1)
and the draft marine REP: world `map_ned` (North-East-Down), body `base_link_fsd`
(forward-starboard-down). REP-103 / REP-105 names the ENU world `map` and the FLU body
`base_link`; `enu_ned` converts between the two families for drivers that speak REP-103.
"""

from __future__ import annotations

MAP_NED: str = "map_ned"
BASE_LINK_FSD: str = "base_link_fsd"
MAP_ENU: str = "map"
BASE_LINK_FLU: str = "base_link"

WORLD_FRAMES: frozenset[str] = frozenset({MAP_NED, MAP_ENU})
BODY_FRAMES: frozenset[str] = frozenset({BASE_LINK_FSD, BASE_LINK_FLU})

# The REP-103 partner of each marine frame and back, so a message can be relabelled together with
# the numeric conversion in one place.
MARINE_TO_REP103: dict[str, str] = {MAP_NED: MAP_ENU, BASE_LINK_FSD: BASE_LINK_FLU}
REP103_TO_MARINE: dict[str, str] = {v: k for k, v in MARINE_TO_REP103.items()}


def with_prefix(frame_id: str, prefix: str) -> str:
    """Prefix a frame id for multi-vehicle setups (tf2 frame ids carry no leading slash)."""
    if not prefix:
        return frame_id
    if "/" in frame_id or frame_id.startswith("_"):
        raise ValueError(f"frame_id = {frame_id!r}: must be a bare frame name")
    return f"{prefix.strip('/')}/{frame_id}"
