"""``rgb_array`` frames of the environment: junction, walkers, ego and predicted paths (matplotlib Agg)."""

from __future__ import annotations

import numpy as np

from .ego import footprint
from .network import Network

ROAD, SIDEWALK, CROSSWALK, BACKGROUND = "#5a5a5a", "#c8c8c8", "#f4f4f4", "#7fa36b"
WALKER, EGO, PATH = "#1f4fd6", "#d62728", "#ff9f1c"


def _band(shape: np.ndarray, width: float) -> np.ndarray:
    """A polyline ``(n, 2)`` widened to a polygon ``(2n, 2)`` of ``width`` m."""
    d = np.diff(shape, axis=0)
    d = np.vstack([d, d[-1:]])
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    nrm = np.column_stack([-d[:, 1], d[:, 0]]) * width / 2
    return np.vstack([shape + nrm, (shape - nrm)[::-1]])


def draw_frame(net: Network, *, ego_xy=None, heading=None, walkers=None, paths=(),
               extent_m: float = 40.0, size_px: tuple[int, int] = (480, 480)) -> np.ndarray:
    """An RGB frame ``(H, W, 3)`` uint8 of the junction of ``net`` within ``extent_m`` of its centre:
    road and sidewalk lanes, walking areas and crosswalks, walkers ``(n, 2)`` (m), the ego (front
    bumper ``ego_xy``, unit ``heading``) and predicted paths (each ``(H, 2)``, m)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    w, h = size_px
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    fig.patch.set_facecolor(BACKGROUND)
    ax = fig.add_axes((0, 0, 1, 1))
    crossing_ids = {x.id for x in net.crossings}
    for lane_id, (shape, width) in sorted((net.lanes or {}).items()):
        if lane_id in crossing_ids or len(shape) < 2:
            continue
        walkingarea = lane_id.startswith(":") and "_w" in lane_id
        if walkingarea and len(shape) >= 3:
            ax.add_patch(Polygon(shape, closed=True, facecolor=SIDEWALK, edgecolor="none", zorder=2))
            continue
        sidewalk = lane_id.endswith("_0") and not lane_id.startswith(":")
        colour = SIDEWALK if sidewalk else ROAD
        ax.add_patch(Polygon(_band(np.asarray(shape, float), width), closed=True, facecolor=colour,
                             edgecolor="none", zorder=2 if sidewalk else 1))
    for x in net.crossings:
        poly = np.asarray(x.polygon if x.polygon is not None else _band(np.asarray(x.centreline), 3.0))
        ax.add_patch(Polygon(poly, closed=True, facecolor=CROSSWALK, edgecolor="#999999", hatch="||", zorder=3))
    for p in paths:
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], color=PATH, lw=1.2, alpha=0.9, zorder=4)
    if walkers is not None and len(walkers):
        pts = np.asarray(walkers)
        ax.scatter(pts[:, 0], pts[:, 1], s=14, color=WALKER, zorder=5)
    if ego_xy is not None and heading is not None:
        ax.add_patch(Polygon(footprint(ego_xy, heading), closed=True, facecolor=EGO, edgecolor="black", zorder=6))
    ax.set_xlim(-extent_m, extent_m)
    ax.set_ylim(-extent_m, extent_m)
    ax.set_aspect("equal")
    ax.axis("off")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
