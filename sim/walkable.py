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
    area = unary_union(parts).buffer(CORNER_ROUNDING_M).buffer(-CORNER_ROUNDING_M).simplify(0.01)
    if area.geom_type == "MultiPolygon":
        big = max(area.geoms, key=lambda g: g.area)
        if area.area - big.area > 1.0:
            raise CrowdError(f"{net.net_file}: the walkable area falls apart into {len(area.geoms)} pieces "
                             f"({area.area - big.area:.1f} m^2 beside the largest); expected one")
        area = big
    return area


@dataclass
class _Kerb:
    """One end of a crosswalk: its waiting sets (one each side of the centre line), the far end's
    point and direction."""

    crossing: str  # lane id
    corner: int  # the corner this end belongs to
    near: np.ndarray
    far: np.ndarray
    across: np.ndarray  # unit, perpendicular to the crosswalk
    half_width: float
    stages: dict = field(default_factory=dict)  # side (+1, -1 across) -> waiting set stage id
    slots: dict = field(default_factory=dict)  # side -> its waiting places
