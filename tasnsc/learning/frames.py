"""The two learning frames of the pattern models: the scene's own world frame (ASNSC) and the
curbside frames of every corner, pooled (TASNSC). Each says where a walker is described, which
training trajectories it learns from, which raster the primitives live on, and where a walker is
outside the region the model knows.
"""

from __future__ import annotations

import numpy as np

from ..curbside.frame import IDENTITY, CurbsideFrame
from ..data.scene import Corner, Scene
from . import asnsc
from .training import corner_visits, default_roi, gp_inputs


class SceneFrame:
    """ASNSC's frame: world coordinates, whole tracks, a raster over the data; no corner, no
    context (walk signals, curb distances), and no region of interest.
    """

    curbside = False
    contextual = False

    def frame(self, corner: Corner | None, owner: str = "ASNSC") -> CurbsideFrame:
        """The frame a walker at ``corner`` is described in: the identity."""
        return IDENTITY

    def roi(self, scenes: list[Scene], roi) -> tuple[float, float]:
        """The region of interest ``(lo, hi)`` (m): given, or from the data (:func:`default_roi`)."""
        return (float(roi[0]), float(roi[1])) if roi is not None else default_roi(scenes)

    def trajectories(self, scenes: list[Scene], roi, dt: float, horizon_s: float, use_signal: bool,
                     use_curb_distance: bool, visits: list | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Every track of every scene at ``dt``, its own GP input (see :meth:`CurbsideFrames.trajectories`)."""
        out = []
        for sc in scenes:
            xys = [tr.xy for tr in sc.resampled_tracks(dt)]
            out += [(xy, xy) for xy in xys]  # no context in the scene frame: z is q
            if visits is not None:
                visits += [(np.zeros((0, 2)), 1.0, None)] * len(xys)
        return out

    def raster(self, trajs, roi, cell: float) -> tuple[asnsc.Grid, np.ndarray, np.ndarray]:
        """The primitives' raster over the data (one outlier cannot stretch it) and its bounds (m)."""
        allq = np.concatenate([q for q, _ in trajs])
        grid = asnsc.robust_grid(allq, cell, pad=2.0)
        lo = np.array([grid.x0, grid.y0])
        hi = np.array([grid.x0 + grid.nx * grid.cell, grid.y0 + grid.ny * grid.cell])
        return grid, lo, hi

    def outside(self, roi) -> tuple[float, float] | None:
        """The region outside which a walker falls back: none in the scene frame."""
        return None


class CurbsideFrames(SceneFrame):
    """TASNSC's frames: each corner's curbside frame, the corner visits of every track pooled, a
    square raster over the region of interest, context on request, and a fallback outside it.
    """

    curbside = True
    contextual = True

    def frame(self, corner: Corner | None, owner: str = "TASNSC") -> CurbsideFrame:
        """The curbside frame of the walker's corner (required; ``owner`` names the model in the error)."""
        if corner is None:
            raise ValueError(f"{owner}.predict: a corner is required (curbside frames)")
        return corner.frame

    def trajectories(self, scenes: list[Scene], roi, dt: float, horizon_s: float, use_signal: bool,
                     use_curb_distance: bool, visits: list | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Training trajectories in the learning frame with their GP inputs: ``[(q, z), ...]``.

        ``visits``: a list to receive, per trajectory, ``(tail, sin_a, signal)``: where its walker
        went next (up to one horizon of positions after it left the region, same frame; exemplar
        futures are then not only those of walkers who stayed inside [ours]), the sine of its
        corner's angle and its walk signals (``(n, 2)`` or None).
        """
        out = []
        min_len = max(3, int(round(2.0 / dt)))
        H = int(round(horizon_s / dt))
        contextual = use_signal or use_curb_distance
        for sc in scenes:
            tracks = sc.resampled_tracks(dt)  # one at a time: no resampled table (the signals are sc's)
            for tr, corner, a, b, q in corner_visits(sc, roi, min_len, tracks):
                sig = sc.walk_signal(corner, tr.t[a:b]) if use_signal else None
                qv = q[a:b]  # GP inputs: with context, the features; else the positions themselves (no copy)
                sin_a = np.sin(corner.frame.alpha)
                out.append((qv, gp_inputs(qv, sin_a, sig, use_signal, use_curb_distance) if contextual else qv))
                if visits is not None:
                    visits.append((q[b:b + H].copy(), float(sin_a), sig))
        return out

    def raster(self, trajs, roi, cell: float) -> tuple[asnsc.Grid, np.ndarray, np.ndarray]:
        """A square raster over the region of interest ``roi`` (both curbside axes) and its bounds."""
        lo, hi = np.array((roi[0],) * 2), np.array((roi[1],) * 2)
        return asnsc.Grid.covering(lo, hi, cell), lo, hi

    def outside(self, roi) -> tuple[float, float] | None:
        """The region outside which a walker falls back: the region of interest."""
        return roi


SCENE_FRAME = SceneFrame()
CURBSIDE_FRAMES = CurbsideFrames()
