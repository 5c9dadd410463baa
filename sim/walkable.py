"""The walkable area of in-process JuPedSim (:mod:`sim.crowd`): the SUMO network's sidewalks,
walking areas and crosswalks as one polygon."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .network import Network

CORNER_ROUNDING_M = 1.0  # obstacle corners of the walkable area rounded to this radius (agents stall on sharp ones)


class CrowdError(RuntimeError):
    """The walkable area or a walker's journey could not be built."""


def walkable_area(net: Network):
    """The union of the network's sidewalks, walking areas and crossings, as one shapely Polygon."""
    from shapely import LineString, Polygon, unary_union

    parts = []
    for lane_id, (shape, width) in net.lanes.items():
        if lane_id.startswith(":C_w"):
            parts.append(Polygon(shape).buffer(0))
        elif lane_id.startswith(":C_c") or lane_id.endswith("_0") and lane_id[:2] in ("in", "ou"):
            parts.append(LineString(shape).buffer(width / 2, cap_style="flat"))
    # rounded with 4 segments a quarter circle and simplified to 5 cm: JuPedSim's cost grows with the walls' vertices
    r = CORNER_ROUNDING_M
    area = unary_union(parts).buffer(r, quad_segs=4).buffer(-r, quad_segs=4).simplify(0.05)
    if area.geom_type == "MultiPolygon":
        big = max(area.geoms, key=lambda g: g.area)
        if area.area - big.area > 1.0:
            raise CrowdError(f"{net.net_file}: the walkable area falls apart into {len(area.geoms)} pieces "
                             f"({area.area - big.area:.1f} m^2 beside the largest); expected one")
        area = big
    return area


@dataclass
class _Kerb:
    """One end of a crosswalk: its waiting set, the far end's point and direction."""

    crossing: str  # lane id
    corner: int  # the corner this end belongs to
    near: np.ndarray
    far: np.ndarray
    across: np.ndarray  # unit, perpendicular to the crosswalk
    half_width: float
    stage: int = -1
    slots: list = field(default_factory=list)
