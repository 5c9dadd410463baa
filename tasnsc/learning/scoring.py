"""Scoring motion patterns against an observed window: :func:`pattern_log_weights`.

The score of pattern ``p`` for a walker is ``log prior(p) + w * mean_t [log N(v_t; GP_p(z_t))
+ log density_p(x_t)]`` over points of the observed window taken every ``stride`` samples. The
position density [ours] is a kernel density over *all* the pattern's training positions,
gridded (:class:`PositionDensity`): the GP velocity likelihood alone barely tells apart patterns
that share a heading where the walker is, and the lateral offset on the sidewalk that separates
routes is about a metre, so the bandwidth has to be well under that (chosen by validation).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.ndimage import gaussian_filter

from .gp import FlowFieldStack

#: density floor (per m^2) where a pattern has no training data: a finite, strong penalty
DENSITY_FLOOR = 1e-6


class PositionDensity:
    """Per-pattern kernel densities of training positions on one regular grid (``(P, ny, nx)``,
    log per m^2, float32): a histogram blurred with a Gaussian of ``bandwidth`` m.
    """

    def __init__(self, origin, cell: float, log_density: np.ndarray, bandwidth: float):
        self.origin = np.asarray(origin, float)
        self.cell = float(cell)
        self.log_density = log_density
        self.bandwidth = float(bandwidth)

    @classmethod
    def fit(cls, positions: list[np.ndarray], lo, hi, *, bandwidth: float, cell: float) -> PositionDensity:
        """``positions``: one ``(n_p, 2)`` array per pattern; grid over ``lo..hi`` (m)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n = np.maximum(np.ceil((hi - lo) / cell).astype(int) + 1, 2)
        out = np.empty((len(positions), n[1], n[0]), np.float32)
        edges_x = lo[0] - cell / 2 + cell * np.arange(n[0] + 1)
        edges_y = lo[1] - cell / 2 + cell * np.arange(n[1] + 1)
        for p, pos in enumerate(positions):
            h, _, _ = np.histogram2d(pos[:, 1], pos[:, 0], bins=(edges_y, edges_x))
            h = gaussian_filter(h, bandwidth / cell, mode="constant", truncate=4.0)
            dens = h / (max(len(pos), 1) * cell * cell)
            out[p] = np.log(np.maximum(dens, DENSITY_FLOOR))
        return cls(lo, cell, out, bandwidth)

    def __call__(self, pos: np.ndarray) -> np.ndarray:
        """Log density ``(P, m)`` of positions ``(m, 2)`` under each pattern (bilinear; floor outside)."""
        cells, hi, top_cell, around, nx = self._lookup()
        f = (np.asarray(pos, float) - self.origin) / self.cell  # (m, 2): fractional cells along x, y
        inside = ((f >= 0) & (f <= hi)).all(axis=1)
        f = np.minimum(np.maximum(f, 0.0), top_cell)  # np.clip's numbers
        i = f.astype(int)
        r = f - i
        x, y = r[:, 0:1], r[:, 1:2]
        base = i[:, 1] * nx + i[:, 0]
        g = cells[base + around]  # the four cells around each position, every pattern: (4, m, P)
        g00, g01, g10, g11 = g[0], g[1], g[2], g[3]
        top = g00 + x * (g01 - g00)
        out = (top + y * (g10 + x * (g11 - g10) - top)).T
        if not inside.all():
            out = np.where(inside[None, :], out, np.float32(np.log(DENSITY_FLOOR)))
        return np.ascontiguousarray(out)

    def _lookup(self):
        """For :meth:`__call__` (cached): the grid cell-major, ``(ny * nx, P)`` (a position's four
        cells are then four short rows, not ``4 P`` scattered values), the largest fractional cell
        of a position inside it, the largest it is clipped to, the offsets of a cell's four
        corners ``(4, 1)``, and ``nx``.
        """
        cache = self.__dict__.get("_lookup_cache")
        if cache is None:
            P, ny, nx = self.log_density.shape
            cache = self._lookup_cache = (np.ascontiguousarray(self.log_density.reshape(P, -1).T),
                                          np.array([nx - 1, ny - 1]),
                                          np.array([nx - 1.000001, ny - 1.000001]),
                                          np.array([0, 1, nx, nx + 1])[:, None], nx)
        return cache

    def levels(self, mass: float) -> np.ndarray:
        """Each pattern's log density ``(P,)`` above which its highest-density region holds ``mass``
        of its training positions (on the grid; ``-inf`` for ``mass`` 1): a position below it is
        atypical for the pattern, whatever the pattern's extent (cached per ``mass``).
        """
        cache = self.__dict__.setdefault("_levels", {})
        if mass not in cache:
            if mass >= 1.0:
                cache[mass] = np.full(len(self.log_density), -np.inf)
            else:
                g = np.sort(self.log_density.reshape(len(self.log_density), -1).astype(float), axis=1)
                c = np.cumsum(np.exp(g), axis=1)
                c /= c[:, -1:]  # the share of the pattern's mass in cells up to each, lowest first
                i = (c < 1.0 - mass).sum(axis=1)  # each row's np.searchsorted(row, 1 - mass)
                cache[mass] = g[np.arange(len(g)), np.minimum(i, g.shape[1] - 1)]
        return cache[mass]

    def state(self) -> tuple[list, np.ndarray]:
        """JSON metadata and the log density array, for the model file."""
        return [float(self.origin[0]), float(self.origin[1]), self.cell, self.bandwidth], self.log_density

    @classmethod
    def from_state(cls, meta, arr) -> PositionDensity:
        """The inverse of :meth:`state`."""
        return cls(meta[:2], meta[2], np.asarray(arr, np.float32), meta[3])


def window_points(q: np.ndarray, stride: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints ``(s, m, 2)`` and velocities of a batch of windows ``q`` ``(s, n, 2)``, taken every
    ``stride`` samples back from the last one.
    """
    a, b, span = _point_index(q.shape[1], stride)
    qa, qb = q[:, a], q[:, b]
    pts = 0.5 * (qb + qa)
    vel = (qb - qa) / (span * dt)
    return pts, vel


@lru_cache(maxsize=64)
def _point_index(n: int, stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For :func:`window_points`: start and end samples of each step, and its length ``(1, m, 1)``."""
    idx = np.arange(n - 1, -1, -stride)[::-1]
    if len(idx) < 2:
        idx = np.array([0, n - 1])
    return idx[:-1], idx[1:], np.diff(idx)[None, :, None]


def pattern_log_weights(fields: FlowFieldStack, density: PositionDensity | None, log_prior: np.ndarray,
                        z: np.ndarray, v: np.ndarray, counts: np.ndarray, likelihood_weight: float,
                        pos: np.ndarray | None = None, pos_counts: np.ndarray | None = None,
                        levels: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Normalised pattern weights ``(S, P)`` of ``S`` walkers, and each walker's support ``(S,)``:
    the largest margin, over patterns, of the log density at its last observed position above
    the pattern's ``levels`` (``(P,)`` or one number; ``inf`` without a density). A walker with a
    negative support is where no pattern is at home.

    ``z`` ``(sum m, d)`` and ``v`` ``(sum m, 2)`` hold the GP-scored points of the walkers one
    after the other, ``counts`` ``(S,)`` how many each; ``pos`` ``(sum m', 2)`` and ``pos_counts``
    the positions scored by the density (finer than the GP points: a lookup costs little, a GP
    variance a lot). The score is the mean GP log-likelihood plus the mean log density.
    """
    ll = fields.loglik(z, v)  # (P, sum m)
    starts = np.cumsum(counts) - counts
    mean_ll = np.add.reduceat(ll, starts, axis=1) / counts
    support = np.full(len(counts), np.inf)
    if density is not None:
        if pos is None or pos_counts is None:  # the GP inputs' positions
            pos, pos_counts = z[:, :2], counts
        dstarts = np.cumsum(pos_counts) - pos_counts
        dens = density(pos)
        mean_ll = mean_ll + np.add.reduceat(dens, dstarts, axis=1) / pos_counts
        support = (dens[:, dstarts + pos_counts - 1] - np.reshape(levels, (-1, 1))).max(axis=0)
    score = log_prior[None, :] + likelihood_weight * mean_ll.T  # (S, P)
    score -= score.max(axis=1, keepdims=True)
    w = np.exp(score)
    return w / w.sum(axis=1, keepdims=True), support
