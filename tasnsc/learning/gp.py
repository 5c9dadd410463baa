"""Gaussian-process flow fields: position (+ context) -> velocity, one per motion pattern.

Each field is a pair of GPs (``vx'``, ``vy'``) sharing a squared-exponential kernel with a
length scale per input dimension plus white noise. Hyperparameters are fitted by marginal
likelihood with bounds (scikit-learn) on a subsample; the factorisation on the capped training
set is cached, so prediction is matrix-vector work. Fields are stacked into padded arrays
(:class:`FlowFieldStack`) so that many patterns and many walkers are evaluated in one call.
"""

from __future__ import annotations

import functools
import warnings
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from .workspace import thread_workspace

_FAR = 1e6  # padding points sit this far away, so their kernel value is exactly 0


@dataclass
class FlowField:
    """One motion pattern's GP mean flow: training inputs, weights and hyperparameters."""

    X: np.ndarray  # (n, d) training inputs
    alpha: np.ndarray  # (n, 2) K^-1 (v - mu)
    Kinv: np.ndarray  # (n, n)
    length_scale: np.ndarray  # (d,)
    sf2: float
    sn2: float
    mu: np.ndarray  # (2,) mean velocity


def fit_flow_field(Z: np.ndarray, V: np.ndarray, *, max_points: int = 100, fit_points: int = 120,
                   length_bounds: list[tuple[float, float]] | None = None,
                   initial_length: list[float] | None = None, optimise: bool = True,
                   noise_floor: float = 1e-4, seed: int = 0) -> FlowField:
    """Fit one flow field to inputs ``Z`` ``(n, d)`` and velocities ``V`` ``(n, 2)`` (m/s).

    ``noise_floor`` (m^2/s^2) is the smallest velocity noise variance the fit may choose: it keeps
    a pattern whose flow is nearly constant from claiming near-certainty about velocities.
    """
    rng = np.random.default_rng(seed)
    d = Z.shape[1]
    bounds = length_bounds or [(0.5, 10.0)] * d
    ls0 = np.asarray(initial_length or [2.0] * d, float)
    mu = V.mean(axis=0)
    Y = V - mu
    var0 = float(max(Y.var(axis=0).mean(), 1e-3))
    ls, sf2, sn2 = ls0, var0, max(0.1 * var0, noise_floor)
    if optimise and len(Z) >= 5:
        sub = rng.choice(len(Z), size=min(fit_points, len(Z)), replace=False)
        kernel = (ConstantKernel(var0, SIGNAL_VARIANCE_BOUNDS) * RBF(ls0, bounds)
                  + WhiteKernel(max(0.1 * var0, noise_floor), (noise_floor, 1e1)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gpr = GaussianProcessRegressor(kernel, optimizer="fmin_l_bfgs_b", n_restarts_optimizer=0,
                                           random_state=seed, copy_X_train=False).fit(Z[sub], Y[sub])
        k = gpr.kernel_
        sf2 = float(k.k1.k1.constant_value)
        ls = np.atleast_1d(np.asarray(k.k1.k2.length_scale, float)) * np.ones(d)
        sn2 = float(k.k2.noise_level)
    keep = rng.choice(len(Z), size=min(max_points, len(Z)), replace=False)
    X, Yk = Z[keep], Y[keep]
    K = _kernel(X, X, 1.0 / ls, sf2) + (sn2 + 1e-8) * np.eye(len(X))
    cf = cho_factor(K, lower=True)
    alpha = cho_solve(cf, Yk)
    Kinv = cho_solve(cf, np.eye(len(X)))
    return FlowField(X, alpha, Kinv, ls, sf2, sn2, mu)


SIGNAL_VARIANCE_BOUNDS = (1e-3, 1e2)


def hyperparameter_report(stack: FlowFieldStack, length_bounds, noise_floor: float, rtol: float = 0.01) -> dict:
    """How many fitted fields sit at a hyperparameter bound: a flat field (signal variance at its
    floor), a length scale at either end of its range (per input dimension), noise at its floor.
    """
    ls = 1.0 / stack.inv_ls
    lo = np.array([b[0] for b in length_bounds])[: ls.shape[1]]
    hi = np.array([b[1] for b in length_bounds])[: ls.shape[1]]
    return {"fields": len(stack),
            "flat": int((stack.sf2 <= SIGNAL_VARIANCE_BOUNDS[0] * (1 + rtol)).sum()),
            "length_at_lower": int((ls <= lo * (1 + rtol)).any(axis=1).sum()),
            "length_at_upper": int((ls >= hi * (1 - rtol)).any(axis=1).sum()),
            "noise_at_floor": int((stack.sn2 <= noise_floor * (1 + rtol)).sum())}


def _kernel(A: np.ndarray, B: np.ndarray, inv_ls: np.ndarray, sf2: float) -> np.ndarray:
    d = (A[:, None, :] - B[None, :, :]) * inv_ls
    return sf2 * np.exp(-0.5 * np.einsum("ijk,ijk->ij", d, d))


def _sum_last(a: np.ndarray) -> np.ndarray:
    """``a.sum(-1)`` over a short last axis (up to 8): the same numbers (NumPy adds a short axis in
    order), without the reduction machinery.
    """
    d = a.shape[-1]
    if d > 8 or d == 0:
        return a.sum(-1)
    out = a[..., 0].copy() if d == 1 else a[..., 0] + a[..., 1]
    for j in range(2, d):
        out += a[..., j]
    return out


#: up to this many points a variance product is small enough that BLAS runs it on one thread anyway
SMALL_POINTS = 32
#: bytes of log kernel :meth:`FlowFieldStack.loglik` computes at a time (a few patterns; stays in cache)
CHUNK_BYTES = 320 << 10


@functools.cache
def _blas_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # (finds the loaded libraries once: slow)


def single_thread_blas():
    """A context in which BLAS runs on one thread (threadpoolctl). The products of prediction are
    small (a few hundred rows): a second thread gains little and, whenever another process holds
    a core, stalls each product for a time slice (prediction 10-20 times slower). The thread
    count changes how BLAS splits a product, hence the last bits of single-precision results.
    """
    return _blas_controller().limit(limits=1, user_api="blas")


class NoPatternError(ValueError):
    """No motion pattern to build flow fields for (too little data for the model's thresholds)."""


@dataclass
class FlowFieldStack:
    """``P`` flow fields padded to a common ``n`` for vectorised evaluation."""

    X: np.ndarray  # (P, n, d)
    alpha: np.ndarray  # (P, n, 2)
    Kinv: np.ndarray  # (P, n, n)
    inv_ls: np.ndarray  # (P, d)
    sf2: np.ndarray  # (P,)
    sn2: np.ndarray  # (P,)
    mu: np.ndarray  # (P, 2)
    n_points: np.ndarray  # (P,) real (unpadded) training points per pattern

    @classmethod
    def from_fields(cls, fields: list[FlowField]) -> FlowFieldStack:
        """Stack fields of different sizes, padded to the largest (raises NoPatternError if none)."""
        if not fields:
            raise NoPatternError("no motion pattern to build a flow field for: no transition pattern has samples "
                                 "(every dictionary atom was used by too few trajectories)")
        P, d = len(fields), fields[0].X.shape[1]
        n = max(len(f.X) for f in fields)
        X = np.full((P, n, d), _FAR)
        alpha = np.zeros((P, n, 2))
        Kinv = np.zeros((P, n, n))
        for i, f in enumerate(fields):
            m = len(f.X)
            X[i, :m], alpha[i, :m], Kinv[i, :m, :m] = f.X, f.alpha, f.Kinv
        return cls(X, alpha, Kinv, np.array([1.0 / f.length_scale for f in fields]),
                   np.array([f.sf2 for f in fields]), np.array([f.sn2 for f in fields]),
                   np.array([f.mu for f in fields]), np.array([len(f.X) for f in fields]))

    def __len__(self) -> int:
        return len(self.sf2)

    def _scaled(self) -> tuple[np.ndarray, np.ndarray]:
        """Training inputs scaled by ``1 / length scale``, as ``(P, d + 2, n)`` rows ``x^T``, ones and
        ``-|x|^2 / 2`` (the log kernel's right factor, see :meth:`_kernel_inputs`), and ``inv_ls`` as
        ``(P, 1, d)`` (cached).
        """
        cache = self.__dict__.setdefault("_cache", {})
        if "gp" not in cache:
            Xs = self.X * self.inv_ls[:, None, :]
            P, n = Xs.shape[:2]
            cache["gp"] = (np.concatenate([Xs.transpose(0, 2, 1), np.ones((P, 1, n)),
                                           (-0.5 * (Xs * Xs).sum(-1))[:, None, :]], axis=1), self.inv_ls[:, None, :])
        return cache["gp"]

    def _kernel_inputs(self, z: np.ndarray) -> np.ndarray:
        """``[z / l, -|z / l|^2 / 2, 1]`` per pattern, ``(P, m, d + 2)``: times :meth:`_scaled`'s
        ``[x, 1, -|x|^2/2]`` it gives the log kernel ``-0.5 * |(z - x) / l|^2`` of points ``z`` ``(m, d)``
        against every pattern's data, ``(P, m, n)``, expanded as ``z.x - |z|^2/2 - |x|^2/2`` so that it
        is one matrix product (one pass over the memory-bound ``(P, m, n)`` block; rounding can leave
        values a few 1e-13 above 0, which the single-precision kernel of :meth:`loglik` does not see).
        """
        A, inv = self._scaled()
        d = A.shape[1] - 2
        Zb = np.empty((len(self), len(z), d + 2))
        Zs = np.multiply(z[None], inv, out=Zb[..., :d])  # (P, m, d)
        Zb[..., d] = -0.5 * _sum_last(Zs * Zs)
        Zb[..., d + 1] = 1.0
        return Zb

    def _single(self) -> tuple[np.ndarray, np.ndarray]:
        """``sf2 * alpha`` ``(P, n, 2)`` and ``sf2^2 * Kinv`` ``(P, n, n)`` in single precision, for
        :meth:`loglik` on the unscaled kernel ``exp(log kernel)`` (cached).
        """
        cache = self.__dict__.setdefault("_cache", {})
        if "single" not in cache:
            s = self.sf2[:, None, None]
            cache["single"] = ((self.alpha * s).astype(np.float32), (self.Kinv * (s * s)).astype(np.float32))
        return cache["single"]

    def loglik(self, z: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Gaussian log-likelihood of velocities ``v`` ``(m, 2)`` at inputs ``z`` ``(m, d)`` per pattern: ``(P, m)``.

        The log kernel is computed in double precision (it is a difference of large terms), the
        kernel, the mean and the variance product in single precision: plenty for a likelihood, and
        the exponential and the products are most of the cost of prediction (float32 halves the
        memory they move and lets the exponential vectorise). The fitted noise variance (0.02 and more
        on the built-in scenes) keeps the variance away from the cancellation in ``sf2 - k Kinv k``.

        The patterns are taken a few at a time (:data:`CHUNK_BYTES` of log kernel), so that each
        ``(patterns, m, n)`` block stays in cache from the log kernel to the variance: every number is
        what one pass over all patterns gives (each pattern's products are their own BLAS calls
        either way), with a fraction of the memory traffic.
        """
        work = thread_workspace()  # the large temporaries reuse memory from call to call (no fresh pages)
        P, m, n = len(self), len(z), self.X.shape[1]
        Zb = self._kernel_inputs(z)
        A = self._scaled()[0]
        alpha, kinv = self._single()
        c = max(1, min(P, CHUNK_BYTES // max(1, m * n * 8)))
        e = work.get("e", (c, m, n), np.float64)
        k = work.get("k32", (c, m, n), np.float32)
        kk = work.get("kk", (c, m, n), np.float32)
        mean = np.empty((P, m, 2), np.float32)
        quad = np.empty((P, m))
        with single_thread_blas() if m > SMALL_POINTS else nullcontext():
            for a in range(0, P, c):
                b = min(a + c, P)
                ek, kc, kkc = e[:b - a], k[:b - a], kk[:b - a]
                np.matmul(Zb[a:b], A[a:b], out=ek)
                np.exp(ek, out=kc, dtype=np.float32)  # 0 far from the data
                np.matmul(kc, alpha[a:b], out=mean[a:b])
                np.matmul(kc, kinv[a:b], out=kkc)
                kkc *= kc
                kkc.sum(-1, dtype=np.float64, out=quad[a:b])
        var = np.maximum(self.sf2[:, None] - quad, 0.0) + self.sn2[:, None]
        dx = v[:, 0] - mean[..., 0] - self.mu[:, None, 0]
        dy = v[:, 1] - mean[..., 1] - self.mu[:, None, 1]
        r2 = dx * dx + dy * dy
        return -0.5 * r2 / var - np.log(2 * np.pi * var)

    def gather(self, b: np.ndarray) -> GatheredFields:
        """The fields of patterns ``b`` ``(m,)``, one per path, for repeated evaluation."""
        return GatheredFields(self.X[b], self.alpha[b], self.inv_ls[b], self.sf2[b], self.mu[b])


class GatheredFields:
    """One field per path (``m`` paths), for the integration loop; data pre-scaled by 1 / length.

    Written with one array per input dimension: for the handful of dimensions here that is
    several times faster than batched tiny matrix products.
    """

    def __init__(self, X, alpha, inv_ls, sf2, mu):
        f32 = np.float32  # the mean field does not need double precision; halves memory traffic
        Xs = (X * inv_ls[:, None, :]).astype(f32)  # (m, n, d)
        self.cols = [np.ascontiguousarray(Xs[..., j]) for j in range(Xs.shape[2])]
        self.norm_pos = (Xs[..., :2] ** 2).sum(-1)
        self.norm_all = (Xs ** 2).sum(-1)
        self.ax = np.ascontiguousarray(alpha[..., 0] * sf2[:, None], dtype=f32)
        self.ay = np.ascontiguousarray(alpha[..., 1] * sf2[:, None], dtype=f32)
        self.inv_ls, self.mu = inv_ls.astype(f32), mu

    def mean_and_support(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean velocity ``(m, 2)`` at ``z`` ``(m, d)`` and support in [0, 1]: the largest
        kernel value over the position dimensions (1 on a training point, 0 far from all).
        """
        Zs = z.astype(np.float32) * self.inv_ls
        cross_pos = self.cols[0] * Zs[:, 0:1] + self.cols[1] * Zs[:, 1:2]
        zp = Zs[:, 0:1] ** 2 + Zs[:, 1:2] ** 2
        sq_pos = zp + self.norm_pos - 2.0 * cross_pos
        if len(self.cols) > 2:
            cross = cross_pos
            for j in range(2, len(self.cols)):
                cross = cross + self.cols[j] * Zs[:, j:j + 1]
            sq = (Zs ** 2).sum(-1)[:, None] + self.norm_all - 2.0 * cross
        else:
            sq = sq_pos
        k = np.exp(np.minimum(-0.5 * sq, 0.0))
        mean = np.empty((len(k), 2))
        mean[:, 0] = np.einsum("mn,mn->m", k, self.ax)
        mean[:, 1] = np.einsum("mn,mn->m", k, self.ay)
        mean += self.mu
        support = np.exp(-0.5 * np.maximum(sq_pos.min(axis=1), 0.0))
        return mean, support
