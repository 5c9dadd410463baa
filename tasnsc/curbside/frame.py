"""The curbside coordinate frame of a corner (paper, section III).

A corner is a point ``c`` and unit vectors ``u1``, ``u2`` along the two curbs that meet there.
Handedness rule: ``u2`` is ``u1`` turned counter-clockwise by ``alpha`` with ``alpha`` in
(0, pi), so the block (the sidewalk wedge between the curbs) is the quadrant ``x' > 0, y' > 0``
at every corner, mirrored or not.

The map to curbside coordinates takes contravariant components::

    p - c = x' u1 + y' u2        <=>   p' = M R(-theta1) (p - c),
    M = [[1, -cot(alpha)], [0, 1 / sin(alpha)]]

It is affine, and rigid at ``alpha = 90 deg``. Velocities map with the linear part only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: Curbs meeting at less than this (or more than 180 minus this) are rejected as parallel.
MIN_CURB_ANGLE_DEG = 10.0


def _unit(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected a finite 2-vector, got {v.tolist()}")
    n = float(np.hypot(v[0], v[1]))
    if n < 1e-9:
        raise ValueError(f"{name}: curb vector has zero length; expected a direction along the curb")
    return v / n


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class CurbsideFrame:
    """Affine map between a scene's world frame and one corner's curbside frame.

    Build it with :meth:`from_curbs`. Positions are in m, arrays have shape ``(..., 2)``.
    """

    point: tuple[float, float]
    curb1: tuple[float, float]
    curb2: tuple[float, float]

    @classmethod
    def from_curbs(cls, point, curb1, curb2, *, name: str = "corner") -> CurbsideFrame:
        """Frame at ``point`` with curbs along ``curb1`` and ``curb2`` (any length, any order).

        The two directions are relabelled by the handedness rule (``u2`` counter-clockwise
        from ``u1``), so swapping the arguments gives the same frame.
        """
        c = np.asarray(point, dtype=float).reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"{name}: point: expected finite [x, y], got {np.asarray(point).tolist()}")
        a = _unit(curb1, f"{name}: curb1")
        b = _unit(curb2, f"{name}: curb2")
        cross = a[0] * b[1] - a[1] * b[0]
        angle = float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))
        if angle < MIN_CURB_ANGLE_DEG or angle > 180.0 - MIN_CURB_ANGLE_DEG:
            raise ValueError(
                f"{name}: curbs are parallel or nearly so (angle {angle:.1f} deg); "
                f"expected {MIN_CURB_ANGLE_DEG:g}..{180 - MIN_CURB_ANGLE_DEG:g} deg"
            )
        if cross < 0:
            a, b = b, a
        return cls((float(c[0]), float(c[1])), (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))

    # -- derived quantities ------------------------------------------------------------------
    @cached_property
    def alpha(self) -> float:
        """Angle between the curbs, rad, in (0, pi)."""
        u1, u2 = np.asarray(self.curb1), np.asarray(self.curb2)
        return float(np.arctan2(u1[0] * u2[1] - u1[1] * u2[0], u1 @ u2))

    @property
    def angle_deg(self) -> float:
        """The corner angle, deg."""
        return float(np.degrees(self.alpha))

    @cached_property
    def sin_alpha(self) -> float:
        """Sine of the angle between the curbs: a curbside coordinate times this is a distance (m)."""
        return float(np.sin(self.alpha))

    @cached_property
    def basis(self) -> np.ndarray:
        """``(2, 2)`` matrix with columns ``u1``, ``u2``: world offset = basis @ p' (read-only, as
        the frame is: a predictor given a corner cannot change it for the next one).
        """
        return _read_only(np.column_stack([self.curb1, self.curb2]))

    @cached_property
    def linear(self) -> np.ndarray:
        """``(2, 2)`` linear part ``M R(-theta1)`` of the map to curbside coordinates (read-only)."""
        return _read_only(np.linalg.inv(self.basis))

    @property
    def matrix(self) -> np.ndarray:
        """``(3, 3)`` homogeneous affine matrix of the map world -> curbside."""
        lin = self.linear
        out = np.eye(3)
        out[:2, :2] = lin
        out[:2, 2] = -lin @ np.asarray(self.point)
        return out

    # -- maps --------------------------------------------------------------------------------
    def to_curb(self, p) -> np.ndarray:
        """World positions ``(..., 2)`` -> contravariant curbside coordinates ``(..., 2)``."""
        p = np.asarray(p, dtype=float)
        return (p - np.asarray(self.point)) @ self.linear.T

    def to_world(self, q) -> np.ndarray:
        """Curbside coordinates ``(..., 2)`` -> world positions ``(..., 2)``."""
        q = np.asarray(q, dtype=float)
        return q @ self.basis.T + np.asarray(self.point)

    def velocity_to_curb(self, v) -> np.ndarray:
        """World velocities ``(..., 2)`` (m/s) -> curbside components (linear part only)."""
        return np.asarray(v, dtype=float) @ self.linear.T

    def velocity_to_world(self, w) -> np.ndarray:
        """Velocities ``(..., 2)`` from curbside to world axes (m/s; no shift of origin)."""
        return np.asarray(w, dtype=float) @ self.basis.T

    def curb_distances(self, q) -> np.ndarray:
        """Perpendicular distances (m) to the curb-1 and curb-2 lines, ``(..., 2)``, from curbside coords."""
        return curb_distances(q, self.sin_alpha)

    def to_dict(self) -> dict:
        """The frame as JSON: point and the two curb directions."""
        return {"point": list(self.point), "curb1": list(self.curb1), "curb2": list(self.curb2)}


def curb_distances(q, sin_alpha) -> np.ndarray:
    """Perpendicular distances (m) of curbside positions ``q`` ``(..., 2)`` to the curb-1 and
    curb-2 lines, ``(..., 2)``: ``(|y'|, |x'|) sin(alpha)``. ``sin_alpha``: the sine of each
    position's corner angle, a number or an array broadcasting against ``q[..., 0]``.
    """
    q = np.asarray(q, dtype=float)
    s = np.asarray(sin_alpha, dtype=float)
    return np.abs(q[..., ::-1]) * s[..., None]


@dataclass(frozen=True)
class FrameStack:
    """Several curbside frames at once, for batched maps: row ``i`` of an input array maps with
    frame ``owner[i]``. Build it with :meth:`of`. Shapes: ``q`` ``(m, ..., 2)``, ``owner`` ``(m,)``.
    """

    points: np.ndarray  # (p, 2) m
    bases: np.ndarray  # (p, 2, 2): columns u1, u2 of each frame
    linears: np.ndarray  # (p, 2, 2): each frame's world -> curbside linear part
    sin_alpha: np.ndarray  # (p,)

    @classmethod
    def of(cls, frames) -> FrameStack:
        """The stack of ``frames`` (an iterable of :class:`CurbsideFrame`), frame ``i`` in row ``i``."""
        frames = list(frames)
        return cls(np.array([f.point for f in frames], float).reshape(-1, 2),
                   np.array([f.basis for f in frames], float).reshape(-1, 2, 2),
                   np.array([f.linear for f in frames], float).reshape(-1, 2, 2),
                   np.array([f.sin_alpha for f in frames], float))

    def __len__(self) -> int:
        return len(self.points)

    def _rows(self, a, owner) -> tuple[np.ndarray, np.ndarray]:
        """``a`` ``(m, ..., 2)`` as ``(m, n, 2)``, and the frame index of each row."""
        a = np.asarray(a, dtype=float)
        owner = np.arange(len(a)) if owner is None else np.asarray(owner)
        if a.ndim < 2 or a.shape[-1] != 2 or len(owner) != len(a):
            raise ValueError(f"expected positions (m, ..., 2) and m owners, got {a.shape} and {len(owner)}")
        return a.reshape(len(a), math.prod(a.shape[1:-1]), 2), owner  # (also when m is 0)

    def to_curb(self, p, owner=None) -> np.ndarray:
        """World positions ``(m, ..., 2)`` -> curbside ``(m, ..., 2)``; row ``i`` in frame ``owner[i]``
        (default: row ``i`` in frame ``i``).
        """
        p3, owner = self._rows(p, owner)
        # a batched matmul: the same arithmetic as CurbsideFrame.to_curb row by row
        q = (p3 - self.points[owner][:, None, :]) @ np.swapaxes(self.linears[owner], -1, -2)
        return q.reshape(np.shape(p))

    def to_world(self, q, owner=None) -> np.ndarray:
        """Curbside positions ``(m, ..., 2)`` -> world ``(m, ..., 2)``; row ``i`` in frame ``owner[i]``."""
        q3, owner = self._rows(q, owner)
        # bit for bit np.einsum("pij,pnj->pni", bases, q) + points, the batched map the pattern
        # predictors used before this method, several times faster (the last bit may differ from
        # CurbsideFrame.to_world's matmul)
        b = self.bases[owner][:, None]  # (m, 1, 2, 2)
        x, y = q3[..., 0], q3[..., 1]
        p = np.empty(q3.shape)
        p[..., 0] = b[..., 0, 0] * x + b[..., 0, 1] * y
        p[..., 1] = b[..., 1, 0] * x + b[..., 1, 1] * y
        p += self.points[owner][:, None, :]
        return p.reshape(np.shape(q))

    def curb_distances(self, q, owner=None) -> np.ndarray:
        """Curb distances (m) ``(m, ..., 2)`` of curbside positions ``(m, ..., 2)``, row ``i`` at
        corner ``owner[i]``.
        """
        q3, owner = self._rows(q, owner)
        return curb_distances(q3, self.sin_alpha[owner][:, None]).reshape(np.shape(q))


#: The identity frame, used by models that learn in the scene's own frame.
IDENTITY = CurbsideFrame((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))
