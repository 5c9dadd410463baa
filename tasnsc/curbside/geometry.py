"""Plane geometry shared by the scene loader, the importers and the SUMO network reader.

One of each: a total-least-squares line fit, the meeting point of two lines, a strip (a
crosswalk's rectangle) around a segment, a polygon's centreline, and which crosswalks belong to
which corner. Points are in m, arrays ``(n, 2)``; directions are unit 2-vectors.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np


def unit(v) -> np.ndarray:
    """``v`` ``(2,)`` scaled to length 1."""
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def left_normal(d) -> np.ndarray:
    """``d`` ``(2,)`` turned counter-clockwise by 90 deg (same length)."""
    return np.array([-d[1], d[0]])


def fit_line(pts) -> tuple[np.ndarray, np.ndarray]:
    """Total least squares line through ``pts`` ``(n, 2)``: centre ``(2,)`` and unit direction
    ``(2,)`` (the first principal axis; its sign is the SVD's).
    """
    pts = np.asarray(pts, dtype=float)
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    return c, vt[0]


def line_intersection(p, d, q, e) -> np.ndarray:
    """Where the line through ``p`` along ``d`` meets the line through ``q`` along ``e`` ``(2,)``.

    Parallel lines raise :class:`numpy.linalg.LinAlgError`.
    """
    p, d, q, e = (np.asarray(a, dtype=float) for a in (p, d, q, e))
    s = np.linalg.solve(np.column_stack([d, -e]), q - p)
    return p + s[0] * d


def strip_polygon(a, b, half_width: float) -> np.ndarray:
    """The rectangle ``(4, 2)`` of half width ``half_width`` (m) around the segment ``a``-``b``:
    ``a`` and ``b`` shifted to the left of ``a -> b``, then ``b`` and ``a`` shifted to the right.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = left_normal(unit(b - a)) * half_width
    return np.array([a + n, b + n, b - n, a - n])


def polygon_centreline(pts) -> np.ndarray:
    """Centreline ``(2, 2)`` of a long polygon ``(n, 2)``: its extent along its principal axis."""
    c, d = fit_line(pts)
    proj = (np.asarray(pts, dtype=float) - c) @ d
    return np.array([c + proj.min() * d, c + proj.max() * d])


def assign_crossings(corners: list, crossings: list, max_dist: float = 40.0, near_m: float = 5.0) -> list:
    """Fill in each corner's ``crossing1`` / ``crossing2`` from the crossings' geometry.

    ``crossing1`` is the crossing with an end near the curb-1 line (within ``near_m`` m of it, on
    the block side ``x' > -1``) and the other end across it (``y' < -1``), nearest the corner;
    ``crossing2`` likewise for curb 2. Ends farther
    than ``max_dist`` m from the corner point do not count. A corner's own crossings are kept.
    """
    out = []
    for c in corners:
        f = c.frame
        best = {1: (np.inf, None), 2: (np.inf, None)}
        for x in crossings:
            ends = np.asarray(x.centreline)[[0, -1]]
            q = f.to_curb(ends)
            dist = f.curb_distances(q)  # (2, 2): each end's distance to the curb-1 and curb-2 lines
            span = np.abs(q[1] - q[0])  # a crossing over curb k's road runs mostly across that curb
            for qe, de, pe, qo in zip(q, dist, ends, q[::-1]):  # qo: the crossing's other end
                if np.linalg.norm(pe - np.asarray(c.point)) > max_dist:
                    continue
                if (de[0] < near_m and qe[0] > -1 and qo[1] < -1 and span[1] > span[0]
                        and qe[0] < best[1][0]):
                    best[1] = (qe[0], x.id)
                if (de[1] < near_m and qe[1] > -1 and qo[0] < -1 and span[0] > span[1]
                        and qe[1] < best[2][0]):
                    best[2] = (qe[1], x.id)
        out.append(replace(c, crossing1=c.crossing1 or best[1][1], crossing2=c.crossing2 or best[2][1]))
    return out


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unsigned angle (deg) between vectors ``(..., 2)``."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    return np.degrees(np.abs(np.arctan2(cross, dot)))
