"""Flow tables: each pattern's GP mean flow and support tabulated on a regular grid, so that the
integrator reads them by bilinear interpolation instead of a kernel sum (:class:`FlowGrid`; split
off :mod:`tasnsc.learning.gp`, whose :class:`~tasnsc.learning.gp.FlowFieldStack` it tabulates).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .asnsc import robust_bounds

if TYPE_CHECKING:
    from .gp import FlowFieldStack


#: cells of one flow table at most (3 floats each)
MAX_TABLE_CELLS = 1_000_000


class FlowGrid:
    """Mean flow and support of each pattern tabulated on a regular grid, for fast integration [ours].

    The integrator asks for the GP mean velocity at every step of every path; with the
    position-only (or constant-context) inputs used by default, bilinear interpolation in a
    table (spacing a quarter of the shorter length scale, between ``cell`` and ``4 * cell`` m),
    built once per (pattern, context), replaces the kernel sum
    over the pattern's training points. Beyond ``margin`` length scales from the data the mean is
    the pattern's mean velocity and the support is 0, as for the exact GP.
    """

    def __init__(self, stack: FlowFieldStack, cell: float = 0.25, margin: float = 3.0):
        self.stack, self.cell, self.margin = stack, cell, margin
        self._keys: dict[tuple, int] = {}
        self._tables: list[np.ndarray] = []  # each (ny, nx, 3): vx, vy, support
        self._meta: list[tuple[float, float, int, int, float]] = []
        self._flat: np.ndarray | None = None
        self._offsets = np.zeros(0, int)
        self._pat: np.ndarray | None = None  # the pattern of each table, built when first needed

    def _build(self, p: int, ctx: tuple) -> np.ndarray:
        st = self.stack
        n = int(st.n_points[p])
        X = st.X[p, :n]
        ls = 1.0 / st.inv_ls[p]
        cell = float(np.clip(ls[:2].min() / 4.0, self.cell, 4 * self.cell))  # ~4 cells per length scale
        pad = self.margin * ls[:2]
        lo, hi = robust_bounds(X[:, :2])  # one outlier point must not size the table [ours]
        lo, hi = lo - pad, hi + pad
        cell = max(cell, float(np.sqrt(np.prod(hi - lo) / MAX_TABLE_CELLS)))  # coarser, never bigger
        nx, ny = (np.ceil((hi - lo) / cell).astype(int) + 1)
        gx = lo[0] + cell * np.arange(nx)
        gy = lo[1] + cell * np.arange(ny)
        P = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)
        Z = np.concatenate([P, np.broadcast_to(np.asarray(ctx, float), (len(P), len(ctx)))], axis=1) if ctx else P
        inv = st.inv_ls[p]
        Xs, Zs = X * inv, Z * inv
        table = np.empty((len(P), 3))
        for a in range(0, len(P), 8192):  # chunks keep the (chunk, n) block small
            z = Zs[a:a + 8192]
            e = z @ Xs.T - 0.5 * (z * z).sum(1)[:, None] - 0.5 * (Xs * Xs).sum(1)[None, :]
            table[a:a + 8192, :2] = np.exp(np.minimum(e, 0.0)) @ (st.alpha[p, :n] * st.sf2[p]) + st.mu[p]
            zp, xp = z[:, :2], Xs[:, :2]
            e_pos = zp @ xp.T - 0.5 * (zp * zp).sum(1)[:, None] - 0.5 * (xp * xp).sum(1)[None, :]
            table[a:a + 8192, 2] = np.exp(np.minimum(e_pos.max(axis=1), 0.0))
        self._meta.append((float(lo[0]), float(lo[1]), int(nx), int(ny), cell))
        return table.reshape(ny, nx, 3)

    def ids(self, patterns: np.ndarray, ctx: np.ndarray | None) -> np.ndarray:
        """Table index of each path's (pattern, context), building missing tables."""
        out = np.empty(len(patterns), int)
        for i, p in enumerate(patterns):
            key = (int(p),) + (() if ctx is None else tuple(np.round(ctx[i], 6).tolist()))
            if key not in self._keys:
                self._keys[key] = len(self._tables)
                self._tables.append(self._build(int(p), key[1:]))
                self._flat = None
            out[i] = self._keys[key]
        return out

    def _pack(self):
        if self._flat is None and not self._tables:  # nothing tabulated yet (tables are built on demand)
            self._offsets, self._flat, self._m = np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 5))
        elif self._flat is None:
            sizes = [t.shape[0] * t.shape[1] for t in self._tables]
            self._offsets = np.r_[0, np.cumsum(sizes)[:-1]].astype(int)
            self._flat = np.concatenate([t.reshape(-1, 3) for t in self._tables])
            self._m = np.array(self._meta)

    def prepare(self, ids: np.ndarray) -> dict:
        """Per-path constants for :meth:`lookup` (computed once per integration, not per step)."""
        self._pack()
        meta = self._m[ids]
        nx = meta[:, 2].astype(int)
        return {"o": meta[:, :2], "inv": 1.0 / meta[:, 4:5], "nx": nx,
                "lim": meta[:, 2:4] - 1.0, "off": self._offsets[ids],
                "nbr": np.stack([np.zeros_like(nx), np.ones_like(nx), nx, nx + 1], axis=1),
                "mu": self.stack.mu[self._pattern_of(ids)]}

    def lookup(self, P: dict, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear mean velocity ``(m, 2)`` and support ``(m,)`` at positions ``q`` ``(m, 2)``;
        ``P`` from :meth:`prepare` for the same paths. Few, whole-array operations: the
        integrator calls this once per step with a handful of paths.
        """
        f = (q - P["o"]) * P["inv"]
        inside = ((f >= 0.0) & (f < P["lim"])).all(axis=1)
        every = inside.all()
        if not every:
            f = np.clip(f, 0.0, P["lim"] - 1e-9)
        i = f.astype(int)
        r = f - i
        assert self._flat is not None  # packed by prepare()
        g = self._flat[(i[:, 1] * P["nx"] + i[:, 0] + P["off"])[:, None] + P["nbr"]]  # (m, 4, 3)
        x, y = r[:, 0:1], r[:, 1:2]
        top = g[:, 0] + x * (g[:, 1] - g[:, 0])
        v = top + y * (g[:, 2] + x * (g[:, 3] - g[:, 2]) - top)
        if every:
            return v[:, :2], v[:, 2]
        return np.where(inside[:, None], v[:, :2], P["mu"]), np.where(inside, v[:, 2], 0.0)

    def _pattern_of(self, ids: np.ndarray) -> np.ndarray:
        if self._pat is None or len(self._pat) != len(self._tables):
            self._pat = np.empty(len(self._tables), int)
            for k, i in self._keys.items():
                self._pat[i] = k[0]
        return self._pat[ids]
