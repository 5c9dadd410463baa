"""The walkable area of in-process JuPedSim (:mod:`sim.crowd`): the SUMO network's sidewalks,
walking areas and crosswalks as one polygon."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tasnsc.curbside.geometry import unit

from .network import Network

CORNER_ROUNDING_M = 1.0  # obstacle corners of the walkable area rounded to this radius (agents stall on sharp ones)
SLOT_SPACING_M = 0.7  # waiting-set slots: spacing across the crosswalk and between rows
SLOT_ROWS = 3
SLOT_BACK_M = 0.9  # the first row of waiting places, m back from the crosswalk (walkers overshoot by 0.5 m)
EXIT_DEPTH_M = 3.0  # exit polygon: the last metres of a sidewalk's far end
SIMPLIFY_M = 0.05  # the walkable area's outline kept within this of the rounded union (fewer vertices: JuPedSim
# routes every walker over the triangles between it and its target, and repels it from each wall nearby)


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
    area = unary_union(parts).buffer(CORNER_ROUNDING_M).buffer(-CORNER_ROUNDING_M).simplify(SIMPLIFY_M)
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
    # (side (+1, -1 across), column) -> waiting set stage id: one per column of waiting places
    # (:func:`lane_columns`), its own column's places first, so that a walker waits on its own line
    stages: dict = field(default_factory=dict)
    slots: dict = field(default_factory=dict)  # (side, column) -> its waiting places, in the order they fill
    columns: list = field(default_factory=list)  # the columns' distances from the centre line, m

    def stage_for(self, off: float) -> int:
        """The waiting set of a walker whose line is ``off`` m across (signed, as :attr:`across`)."""
        side = 1 if off >= 0 else -1
        j = int(np.argmin([abs(abs(off) - o) for o in self.columns]))
        return self.stages[(side, j)]


def lane_columns(kerb: _Kerb) -> list[float]:
    """The columns of waiting places on each side of ``kerb``'s crosswalk: m from its centre line,
    :data:`SLOT_SPACING_M` apart, kept 0.3 m inside its edge."""
    offs = [SLOT_SPACING_M * (0.5 + j) for j in range(8)]
    return [o for o in offs if o <= kerb.half_width - 0.3] or [0.0]


def waiting_slots(kerb: _Kerb, side: int, clear, lane: float) -> list[tuple[float, float]]:
    """Waiting places on ``side`` (+1 or -1 across) of ``kerb``'s crosswalk, in rows back from
    the kerb, inside ``clear`` (the walkable area kept off its walls); in each row the places
    nearest the line ``lane`` m from the centre line fill first: a walker waits on its own line
    (its column's waiting set), and the next ones beside it."""
    from shapely import contains_xy

    u = unit(kerb.far - kerb.near)
    offs = sorted(kerb.columns or lane_columns(kerb), key=lambda o: abs(o - lane))
    slots = []
    for row in range(SLOT_ROWS):
        for o in offs:
            q = kerb.near - u * (SLOT_BACK_M + SLOT_SPACING_M * row) + kerb.across * side * o
            if contains_xy(clear, *q):
                slots.append((float(q[0]), float(q[1])))
    return slots or _nearest_places(kerb, side, clear, u, lane)


def _nearest_places(kerb: _Kerb, side: int, clear, u: np.ndarray, mid: float) -> list[tuple[float, float]]:
    """Where the rows straight back from the kerb leave the walkable area (the tip of an acute
    corner, where the sidewalk behind a crosswalk is a narrow wedge): the walkable places on
    ``side`` nearest to the first row's line, up to :data:`SLOT_ROWS` times two, at least
    :data:`SLOT_SPACING_M` apart."""
    from shapely import contains_xy

    step = SLOT_SPACING_M / 2
    cands = []
    for a in np.arange(SLOT_BACK_M, SLOT_BACK_M + 4.0, step):  # back from the kerb
        for b in np.arange(0.0, kerb.half_width + 4.0, step):  # across, on this side (along its sidewalk)
            q = kerb.near - u * a + kerb.across * side * b
            if contains_xy(clear, *q):
                cands.append(((a - SLOT_BACK_M) ** 2 + (b - mid) ** 2, float(q[0]), float(q[1])))
    out: list[tuple[float, float]] = []
    for _, x, y in sorted(cands):
        if all(np.hypot(x - px, y - py) >= SLOT_SPACING_M - 1e-9 for px, py in out):
            out.append((x, y))
        if len(out) == 2 * SLOT_ROWS:
            break
    return out


def exit_polygons(net: Network, area) -> dict[str, object]:
    """Each sidewalk's exit: its last :data:`EXIT_DEPTH_M` m inside ``area``, as a convex polygon
    (JuPedSim takes convex exits only)."""
    from shapely import LineString

    out = {}
    for m in range(len(net.corners)):
        for lane in (f"in{m}_0", f"out{m}_0"):
            shape, width = net.lanes[lane]
            far = shape[0] if lane.startswith("in") else shape[-1]
            inward = unit((shape[-1] if lane.startswith("in") else shape[0]) - far)
            strip = LineString([far, far + EXIT_DEPTH_M * inward]).buffer(width / 2 - 0.05, cap_style="flat")
            out[lane] = strip.intersection(area).convex_hull
    return out
