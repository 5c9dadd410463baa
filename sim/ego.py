"""The ego vehicle's footprint: distances to walkers and overlap with a crosswalk (m, world frame)."""

from __future__ import annotations

import numpy as np

EGO_LENGTH, EGO_WIDTH, PED_RADIUS = 4.5, 1.8, 0.3  # m


def footprint(ego_xy, heading) -> np.ndarray:
    """Corners ``(4, 2)`` of the ego's rectangle (front bumper ``ego_xy``, unit ``heading``)."""
    f, hd = np.asarray(ego_xy, float), np.asarray(heading, float)
    side = np.array([-hd[1], hd[0]]) * EGO_WIDTH / 2
    rear = f - hd * EGO_LENGTH
    return np.array([f + side, f - side, rear - side, rear + side])


def footprint_distance(ego_xy, heading, pts: np.ndarray, radius: float = PED_RADIUS) -> np.ndarray:
    """Distance (m) from points ``(n, 2)`` to the ego's rectangle, minus ``radius`` (a walker's)."""
    centre = ego_xy - heading * EGO_LENGTH / 2
    rel = pts - centre
    lon = rel @ heading
    lat = rel @ np.array([-heading[1], heading[0]])
    dx = np.maximum(np.abs(lon) - EGO_LENGTH / 2, 0.0)
    dy = np.maximum(np.abs(lat) - EGO_WIDTH / 2, 0.0)
    return np.hypot(dx, dy) - radius


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons ``(n, 2)`` and ``(m, 2)`` overlap (separating-axis test)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for nx, ny in np.column_stack([-edges[:, 1], edges[:, 0]]):
            pa, pb = a @ (nx, ny), b @ (nx, ny)
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True
