"""ASNSC: augmented raster vectors, constrained dictionary learning, segmentation, transitions.

Kernels are plain functions on arrays; the predictors in :mod:`tasnsc` wrap them.
Reconstruction choices (see the project's algorithm notes) are marked [ours].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.ndimage import gaussian_filter

from ..data.motion import HEADING_MIN_SPEED


@dataclass(frozen=True)
class Grid:
    """A raster of ``nx * ny`` square cells of ``cell`` m with lower-left corner ``(x0, y0)``."""

    x0: float
    y0: float
    cell: float
    nx: int
    ny: int

    @classmethod
    def covering(cls, lo, hi, cell: float) -> Grid:
        """The grid of square ``cell`` (m) cells covering the box from ``lo`` to ``hi`` ``(2,)`` (m)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n = np.maximum(np.ceil((hi - lo) / cell).astype(int), 1)
        return cls(float(lo[0]), float(lo[1]), float(cell), int(n[0]), int(n[1]))

    @property
    def n_cells(self) -> int:
        """Number of cells, ``nx * ny``."""
        return self.nx * self.ny

    def cell_index(self, q: np.ndarray) -> np.ndarray:
        """Flat cell index of each point ``(n, 2)``; -1 outside the grid."""
        ix = np.floor((q[:, 0] - self.x0) / self.cell).astype(int)
        iy = np.floor((q[:, 1] - self.y0) / self.cell).astype(int)
        ok = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return np.where(ok, iy * self.nx + ix, -1)


#: a raster larger than this is refused: 3 channels x cells x atoms floats must fit in memory
MAX_GRID_CELLS = 250_000


def robust_bounds(points: np.ndarray, max_gap: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis extent of ``points`` ``(n, d)`` that outliers cannot stretch [ours]: from the median
    outwards, the sorted coordinates up to the first empty stretch wider than ``max_gap`` m.

    Walking data has no such stretch (its points are centimetres to metres apart), so on it the
    extent is the plain min and max; a row shifted by 1e4 m (or 1e12 m) is beyond a gap and
    no longer sizes the raster.
    """
    p = np.asarray(points, float)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        raise ValueError("robust_bounds: no finite points")
    lo, hi = np.empty(p.shape[1]), np.empty(p.shape[1])
    for k in range(p.shape[1]):
        v = np.sort(p[:, k])
        mid = len(v) // 2
        wide = np.flatnonzero(np.diff(v) > max_gap)  # gap i lies between v[i] and v[i + 1]
        left, right = wide[wide < mid], wide[wide >= mid]
        lo[k] = v[left[-1] + 1] if len(left) else v[0]
        hi[k] = v[right[0]] if len(right) else v[-1]
    return lo, hi


def robust_grid(points: np.ndarray, cell: float, pad: float = 2.0, max_cells: int = MAX_GRID_CELLS) -> Grid:
    """A raster over :func:`robust_bounds` of ``points`` plus ``pad`` m; refused above ``max_cells``.

    (What :class:`tasnsc.ASNSC` needs for its scene-frame raster: points outside it are
    left out of the raster vectors, as the ones outside a region of interest are.)
    """
    lo, hi = robust_bounds(points)
    grid = Grid.covering(lo - pad, hi + pad, cell)
    if grid.n_cells > max_cells:
        raise ValueError(f"the tracks span {hi[0] - lo[0]:.4g} x {hi[1] - lo[1]:.4g} m; a raster of {cell:g} m cells "
                         f"would have {grid.n_cells:.4g} cells; expected at most {max_cells} (use a larger cell, "
                         "or check the coordinates' units)")
    return grid


def headings(q: np.ndarray, dt: float, min_speed: float = HEADING_MIN_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """Unit headings ``(n, 2)`` by central differences, and a mask of samples faster than ``min_speed``."""
    v = np.gradient(q, dt, axis=0) if len(q) > 1 else np.zeros_like(q)
    s = np.linalg.norm(v, axis=1)
    moving = s > min_speed
    h = np.zeros_like(v)
    h[moving] = v[moving] / s[moving, None]
    return h, moving


def raster_vector(q: np.ndarray, grid: Grid, dt: float, *, min_speed: float = HEADING_MIN_SPEED,
                  blur: float = 1.0) -> np.ndarray:
    """Augmented data vector ``[hx; hy; m]`` (length ``3 * n_cells``), unit norm.

    Per visited cell the mean unit heading (signed) and its magnitude (non-negative) [ours];
    each channel blurred with a Gaussian of ``blur`` cells so that offset walkers share support.
    A trajectory that never moves faster than ``min_speed`` inside the grid gives the zero
    vector (callers skip those, see :func:`moving_samples`).
    """
    h, moving = headings(q, dt, min_speed)
    idx = grid.cell_index(q)
    ok = moving & (idx >= 0)
    g = grid.n_cells
    cnt = np.bincount(idx[ok], minlength=g).astype(float)
    # float weights: bincount of no samples is int64 whatever the weights' dtype
    hx = np.bincount(idx[ok], weights=h[ok, 0], minlength=g).astype(float)
    hy = np.bincount(idx[ok], weights=h[ok, 1], minlength=g).astype(float)
    seen = cnt > 0
    hx[seen] /= cnt[seen]
    hy[seen] /= cnt[seen]
    m = np.hypot(hx, hy)
    chans = [hx, hy, m]
    if blur > 0:
        chans = [gaussian_filter(c.reshape(grid.ny, grid.nx), blur, mode="constant").ravel() for c in chans]
    x = np.concatenate(chans)
    n = np.linalg.norm(x)
    return x / n if n > 0 else x


def used_cells(trajs, grid: Grid, dt: float, *, min_speed: float = HEADING_MIN_SPEED, blur: float = 1.0) -> np.ndarray:
    """Flat indices of the cells any trajectory's raster vector can be non-zero in: the cells of
    moving samples, grown by the blur kernel's reach (``gaussian_filter``'s 4 sigma).
    """
    mask = np.zeros(grid.n_cells, bool)
    for q in trajs:
        _, moving = headings(q, dt, min_speed)
        idx = grid.cell_index(q)
        mask[idx[moving & (idx >= 0)]] = True
    if blur > 0:
        from scipy.ndimage import binary_dilation

        r = int(4.0 * blur + 0.5)
        mask = binary_dilation(mask.reshape(grid.ny, grid.nx), np.ones((2 * r + 1, 2 * r + 1), bool)).ravel()
    return np.flatnonzero(mask)


def raster_matrix(trajs, grid: Grid, dt: float, *, min_speed: float = HEADING_MIN_SPEED, blur: float = 1.0
                  ) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Raster vectors of all trajectories, restricted to the cells any of them uses [ours]:
    ``(n, 3 * m)`` with the channels ``[hx; hy; m]`` of the ``m`` used cells, and those cells.

    The dropped cells are zero in every data vector, so atoms stay zero there and learning on
    the compressed matrix is exact; it needs a fraction of the memory (most of a corner's
    region is road no walker uses). Rows are sparse (CSR): each walker's blurred raster covers a
    band of the region, and the matrix of 20,000 walkers would otherwise take a gigabyte.

    Memory: the rows are written straight into the matrix's arrays, grown in place by 1/8 when
    full (``ndarray.resize``: a ``realloc``, which moves no data for a large array) and cut to
    size at the end, so the matrix is never held twice (a list of rows plus their concatenation
    would be).
    """
    cells = used_cells(trajs, grid, dt, min_speed=min_speed, blur=blur)
    cols = np.concatenate([cells, grid.n_cells + cells, 2 * grid.n_cells + cells])
    cap = 1 << 16
    data, indices = np.empty(cap), np.empty(cap, np.int32)
    indptr = np.zeros(len(trajs) + 1, np.int64)
    nnz = 0
    for i, q in enumerate(trajs):  # sparse rows: a walker's blurred raster covers a band, not the whole region
        v = raster_vector(q, grid, dt, min_speed=min_speed, blur=blur)[cols]
        nz = np.flatnonzero(v)
        if nnz + len(nz) > cap:
            cap = max(cap + cap // 8, nnz + len(nz))
            data.resize(cap, refcheck=False)
            indices.resize(cap, refcheck=False)
        data[nnz:nnz + len(nz)] = v[nz]
        indices[nnz:nnz + len(nz)] = nz
        nnz += len(nz)
        indptr[i + 1] = nnz
    data.resize(nnz, refcheck=False)
    indices.resize(nnz, refcheck=False)
    X = sparse.csr_matrix((data, indices, indptr), shape=(len(trajs), len(cols)))
    return X, cells


def dense_rows(X, rows) -> np.ndarray:
    """Rows of a dense or sparse matrix as a dense array."""
    out = X[rows]
    return out.toarray() if sparse.issparse(out) else np.asarray(out)


def row_norms_squared(X) -> np.ndarray:
    """``|x_i|^2`` per row of a dense or sparse matrix."""
    if sparse.issparse(X):  # in blocks of rows: no squared copy of the whole matrix (each block is copied twice)
        X = X.tocsr()
        return np.concatenate([np.asarray(X[a:a + 512].multiply(X[a:a + 512]).sum(axis=1)).ravel()
                               for a in range(0, X.shape[0], 512)] or [np.zeros(0)])
    return np.einsum("ij,ij->i", X, X)


def expand_atoms(D: np.ndarray, cells: np.ndarray, n_cells: int) -> np.ndarray:
    """Atoms learned on :func:`raster_matrix`'s compressed layout, back on the whole grid."""
    m = len(cells)
    out = np.zeros((len(D), 3 * n_cells))
    for c in range(3):
        out[:, c * n_cells + cells] = D[:, c * m:(c + 1) * m]
    return out
def moving_samples(q: np.ndarray, grid: Grid, dt: float, min_speed: float = HEADING_MIN_SPEED) -> int:
    """How many samples of ``q`` move faster than ``min_speed`` inside ``grid`` (0: a stationary or
    out-of-grid trajectory, which contributes nothing to the dictionary).
    """
    if len(q) < 2:
        return 0
    _, moving = headings(q, dt, min_speed)
    return int((moving & (grid.cell_index(q) >= 0)).sum())


def project_cone(D: np.ndarray, n_cells: int) -> np.ndarray:
    """Project each atom (row of ``D``) onto ``{|(dx, dy)| <= dm per cell, |d| <= 1}``."""
    D = D.copy()
    dx, dy, dm = D[:, :n_cells], D[:, n_cells:2 * n_cells], D[:, 2 * n_cells:]
    r = np.hypot(dx, dy)
    inside = r <= dm
    dead = r <= -dm
    a = np.where(inside, dm, np.where(dead, 0.0, 0.5 * (r + dm)))
    scale = np.where(inside, 1.0, np.where(dead, 0.0, a / np.maximum(r, 1e-300)))
    D[:, :n_cells] = dx * scale
    D[:, n_cells:2 * n_cells] = dy * scale
    D[:, 2 * n_cells:] = a
    norms = np.linalg.norm(D, axis=1)
    big = norms > 1.0
    D[big] /= norms[big, None]
    return D


def encode(X: np.ndarray | sparse.csr_matrix, D: np.ndarray, lam: float, *, init: np.ndarray | None = None,
           max_iter: int = 2000, tol: float = 1e-8) -> np.ndarray:
    """Non-negative codes minimising ``0.5 |x - a D|^2 + lam |a|_1`` for each row of X.

    Coordinate descent on all rows at once [ours]: with a dozen atoms each row's problem is small,
    so one sweep updates every row's coordinate ``j`` from the Gram matrix ``D D^T`` (scikit-learn's
    ``sparse_encode(..., "lasso_cd")`` solves the same problem one row at a time, 4-6x slower
    here; the codes agree to 1e-7). A row stops when no coordinate moved by more than ``tol``
    times its largest code (at least 1) in a sweep; ``init`` warm-starts from earlier codes.
    """
    G = D @ D.T
    B = np.asarray(X @ D.T)
    n, k = B.shape
    A = np.zeros((n, k)) if init is None else np.array(init, dtype=float, copy=True)
    diag = np.diag(G).copy()
    diag[diag < 1e-12] = np.inf  # an all-zero atom keeps a zero code
    rows = np.arange(n)
    for _ in range(max_iter):
        Ar, Br = A[rows], B[rows]
        moved = np.zeros(len(rows))
        for j in range(k):
            r = Br[:, j] - Ar @ G[:, j] + Ar[:, j] * G[j, j]
            new = np.maximum(0.0, (r - lam) / diag[j])
            moved = np.maximum(moved, np.abs(new - Ar[:, j]))
            Ar[:, j] = new
        A[rows] = Ar
        rows = rows[moved > tol * np.maximum(Ar.max(axis=1), 1.0)]
        if len(rows) == 0:
            break
    return A


def _row_residuals(X, A: np.ndarray, D: np.ndarray, x2: np.ndarray, *, squared: bool = False) -> np.ndarray:
    """``|x_i - a_i D|`` per row, as ``|x|^2 - 2 a.(x D^T) + a (D D^T) a^T``: no ``(n, P)`` temporary.
    ``x2``: :func:`row_norms_squared` of X (constant over a fit).
    """
    XD = np.asarray(X @ D.T)
    r2 = x2 - 2.0 * np.einsum("ik,ik->i", A, XD) + np.einsum("ik,kl,il->i", A, D @ D.T, A)
    r2 = np.maximum(r2, 0.0)
    return r2 if squared else np.sqrt(r2)


@dataclass
class DictionaryResult:
    """Learned dictionary: atoms ``(K, 3G)``, codes ``(n, K)`` and the objective per iteration."""

    atoms: np.ndarray  # (K, 3G)
    codes: np.ndarray  # (n, K)
    objective: list[float]
    n_iter: int


def learn_dictionary(X: np.ndarray | sparse.csr_matrix, n_atoms: int, lam: float, n_cells: int, *, max_iter: int = 30,
                     tol: float = 1e-6, min_users: int = 2, seed: int = 0) -> DictionaryResult:
    """Alternate non-negative lasso codes and block-coordinate atom updates with cone projection.

    Atoms used by fewer than ``min_users`` trajectories are re-seeded from the worst-explained
    trajectory during the first half of the iterations and dropped at the end.
    """
    rng = np.random.default_rng(seed)
    n = X.shape[0]
    k = int(min(n_atoms, n))
    D = project_cone(dense_rows(X, rng.choice(n, size=k, replace=False)), n_cells)
    objective = []
    x2 = row_norms_squared(X)
    A = encode(X, D, lam)
    it = 0
    for it in range(1, max_iter + 1):
        B = np.asarray(X.T @ A)  # (P, K)
        C = A.T @ A  # (K, K)
        for j in range(k):
            if C[j, j] < 1e-12:
                continue
            D[j] += (B[:, j] - D.T @ C[:, j]) / C[j, j]
            D[j] = project_cone(D[j:j + 1], n_cells)[0]
        A = encode(X, D, lam, init=A)
        users = (A > 1e-8).sum(axis=0)
        if it <= max_iter // 2:
            dead = np.flatnonzero(users < min_users)
            if len(dead):
                resid = _row_residuals(X, A, D, x2)
                worst = np.argsort(-resid)[:len(dead)]
                D[dead] = project_cone(dense_rows(X, worst), n_cells)
                A = encode(X, D, lam)
        obj = 0.5 * float(_row_residuals(X, A, D, x2, squared=True).sum()) + lam * float(A.sum())
        objective.append(obj)
        if len(objective) > 1 and abs(objective[-2] - obj) <= tol * max(abs(objective[-2]), 1e-12):
            break
    users = (A > 1e-8).sum(axis=0)
    keep = users >= min(min_users, n)
    D, A = D[keep], A[:, keep]
    return DictionaryResult(D, A, objective, it)
