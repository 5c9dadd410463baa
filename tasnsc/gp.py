"""Gaussian-process flow fields: position (+ context) -> velocity, one per motion pattern.

Each field is a pair of GPs (``vx'``, ``vy'``) sharing a squared-exponential kernel with a
length scale per input dimension plus white noise. Hyperparameters are fitted by marginal
likelihood with bounds (scikit-learn) on a subsample; the factorisation on the capped training
set is cached, so prediction is matrix-vector work. Fields are stacked into padded arrays
(:class:`FlowFieldStack`) so that many patterns and many walkers are evaluated in one call.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

_FAR = 1e6  # padding points sit this far away, so their kernel value is exactly 0


@dataclass
class FlowField:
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
                   seed: int = 0) -> FlowField:
    """Fit one flow field to inputs ``Z`` ``(n, d)`` and velocities ``V`` ``(n, 2)`` (m/s)."""
    rng = np.random.default_rng(seed)
    d = Z.shape[1]
    bounds = length_bounds or [(0.5, 10.0)] * d
    ls0 = np.asarray(initial_length or [2.0] * d, float)
    mu = V.mean(axis=0)
    Y = V - mu
    var0 = float(max(Y.var(axis=0).mean(), 1e-3))
    ls, sf2, sn2 = ls0, var0, 0.1 * var0
    if optimise and len(Z) >= 5:
        sub = rng.choice(len(Z), size=min(fit_points, len(Z)), replace=False)
        kernel = (ConstantKernel(var0, (1e-3, 1e2)) * RBF(ls0, bounds)
                  + WhiteKernel(0.1 * var0, (1e-4, 1e1)))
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


def _kernel(A: np.ndarray, B: np.ndarray, inv_ls: np.ndarray, sf2: float) -> np.ndarray:
    d = (A[:, None, :] - B[None, :, :]) * inv_ls
    return sf2 * np.exp(-0.5 * np.einsum("ijk,ijk->ij", d, d))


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
    def from_fields(cls, fields: list[FlowField]) -> "FlowFieldStack":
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

    def _sqdist(self, z: np.ndarray, inv_ls: np.ndarray, dims=slice(None)) -> np.ndarray:
        """Scaled squared distances of ``z`` ``(m, d)`` to every pattern's data: ``(P, m, n)``."""
        Zs = z[None, :, dims] * inv_ls[:, None, :]  # (P, m, d)
        Xs = self.X[:, :, dims] * inv_ls[:, None, :]  # (P, n, d)
        sq = (Zs * Zs).sum(-1)[:, :, None] + (Xs * Xs).sum(-1)[:, None, :] - 2.0 * np.matmul(Zs, Xs.transpose(0, 2, 1))
        return np.maximum(sq, 0.0)

    def kernel_rows(self, z: np.ndarray) -> np.ndarray:
        """Kernel of points ``z`` ``(m, d)`` against every pattern's data: ``(P, m, n)``."""
        return self.sf2[:, None, None] * np.exp(-0.5 * self._sqdist(z, self.inv_ls))

    def loglik(self, z: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Gaussian log-likelihood of velocities ``v`` ``(m, 2)`` at inputs ``z`` ``(m, d)`` per pattern: ``(P, m)``."""
        k = self.kernel_rows(z)
        mean = np.matmul(k, self.alpha) + self.mu[:, None, :]
        quad = (np.matmul(k, self.Kinv) * k).sum(-1)
        var = np.maximum(self.sf2[:, None] - quad, 0.0) + self.sn2[:, None]
        r2 = np.sum((v[None] - mean) ** 2, axis=-1)
        return -0.5 * r2 / var - np.log(2 * np.pi * var)

    def log_density(self, pos: np.ndarray, bandwidth: float) -> np.ndarray:
        """Log kernel density of positions ``pos`` ``(m, 2)`` under each pattern's training positions: ``(P, m)``.

        Makes the pattern likelihood generative in position too [ours]: the GP velocity
        likelihood alone barely tells apart patterns that share a heading at the observed place.
        """
        inv = np.full((len(self), 2), 1.0 / bandwidth)
        e = -0.5 * self._sqdist(pos, inv, slice(0, 2))
        mx = e.max(axis=2, keepdims=True)
        lse = np.log(np.exp(e - mx).sum(axis=2)) + mx[..., 0]
        return lse - np.log(self.n_points)[:, None] - np.log(2 * np.pi * bandwidth**2)

    def gather(self, b: np.ndarray) -> "GatheredFields":
        return GatheredFields.build(self.X[b], self.alpha[b], self.inv_ls[b], self.sf2[b], self.mu[b])


@dataclass
class GatheredFields:
    """One field per path (``m`` paths), for the integration loop; data pre-scaled by 1 / length."""

    Xs: np.ndarray  # (m, n, d) scaled inputs
    Xs2_pos: np.ndarray  # (m, n) squared norm of the scaled position dims
    Xs2_ctx: np.ndarray  # (m, n) squared norm of the scaled context dims
    alpha_sf2: np.ndarray  # (m, n, 2)
    inv_ls: np.ndarray  # (m, d)
    mu: np.ndarray  # (m, 2)

    @classmethod
    def build(cls, X, alpha, inv_ls, sf2, mu) -> "GatheredFields":
        Xs = X * inv_ls[:, None, :]
        sq = Xs * Xs
        return cls(Xs, sq[..., :2].sum(-1), sq[..., 2:].sum(-1), alpha * sf2[:, None, None], inv_ls, mu)

    def mean_and_support(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean velocity ``(m, 2)`` at ``z`` ``(m, d)`` and support in [0, 1]: the largest
        kernel value over the position dimensions (1 on a training point, 0 far from all)."""
        Zs = z * self.inv_ls
        cross = np.matmul(self.Xs, Zs[:, :, None])[..., 0]  # (m, n)
        zp = (Zs[:, :2] ** 2).sum(-1)[:, None]
        sq_pos = np.maximum(zp + self.Xs2_pos - 2.0 * np.matmul(self.Xs[..., :2], Zs[:, :2, None])[..., 0], 0.0)
        if z.shape[1] > 2:
            zc = (Zs[:, 2:] ** 2).sum(-1)[:, None]
            sq = np.maximum(zp + zc + self.Xs2_pos + self.Xs2_ctx - 2.0 * cross, 0.0)
        else:
            sq = sq_pos
        k = np.exp(-0.5 * sq)
        mean = np.matmul(k[:, None, :], self.alpha_sf2)[:, 0, :] + self.mu
        support = np.exp(-0.5 * sq_pos.min(axis=1))
        return mean, support
