"""Metrics: 40-degree classification accuracy, modified Hausdorff distance, ADE and FDE.

Direction of a path [ours, the paper leaves it open]: the displacement from the last observed
point to the path's end. When the ground truth moves less than ``still_m`` (the walker waits),
a predicted path is correct when it too moves less than ``still_m``.
"""

from __future__ import annotations

import numpy as np


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unsigned angle (deg) between vectors ``(..., 2)``."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    return np.degrees(np.abs(np.arctan2(cross, dot)))


def correct_paths(paths: np.ndarray, truth: np.ndarray, origin: np.ndarray, *,
                  tol_deg: float = 40.0, still_m: float = 1.0) -> np.ndarray:
    """``(k,)`` booleans: is each path ``(k, H, 2)`` within ``tol_deg`` of the ground truth ``(H, 2)``?"""
    g = truth[-1] - origin
    p = paths[:, -1] - origin
    if np.hypot(*g) < still_m:
        return np.hypot(p[:, 0], p[:, 1]) < still_m
    return (angle_between(p, g[None]) <= tol_deg) & (np.hypot(p[:, 0], p[:, 1]) >= 1e-9)


def classification_accuracy(paths, weights, truth, origin, **kw) -> float:
    """Likelihood-weighted share of correct paths, in percent."""
    ok = correct_paths(np.asarray(paths), np.asarray(truth), np.asarray(origin), **kw)
    w = np.asarray(weights, float)
    return float(100.0 * w[ok].sum() / w.sum())


def modified_hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Dubuisson and Jain (1994): ``max(d(A, B), d(B, A))``, ``d`` the mean nearest-point distance (m)."""
    d = np.linalg.norm(np.asarray(a)[:, None, :] - np.asarray(b)[None, :, :], axis=-1)
    return float(max(d.min(axis=1).mean(), d.min(axis=0).mean()))


def ade(path: np.ndarray, truth: np.ndarray) -> float:
    n = min(len(path), len(truth))
    return float(np.linalg.norm(path[:n] - truth[:n], axis=-1).mean())


def fde(path: np.ndarray, truth: np.ndarray) -> float:
    n = min(len(path), len(truth))
    return float(np.linalg.norm(path[n - 1] - truth[n - 1]))


def sample_metrics(paths: np.ndarray, weights: np.ndarray, truth: np.ndarray, origin: np.ndarray) -> dict:
    """All per-sample metrics; MHD, ADE and FDE of the best-weighted path, plus min over paths."""
    best = paths[int(np.argmax(weights))]
    ades = [ade(p, truth) for p in paths]
    fdes = [fde(p, truth) for p in paths]
    return {"accuracy": classification_accuracy(paths, weights, truth, origin),
            "mhd": modified_hausdorff(best, truth), "ade": ade(best, truth), "fde": fde(best, truth),
            "min_ade": float(min(ades)), "min_fde": float(min(fdes))}


METRIC_KEYS = ("accuracy", "mhd", "ade", "fde", "min_ade", "min_fde")


def aggregate(rows: list[dict], labels: list[str] | None = None) -> dict:
    """Mean of each metric over samples, ``n_samples``, and the same per manoeuvre label."""
    out = {k: (float(np.mean([r[k] for r in rows])) if rows else float("nan")) for k in METRIC_KEYS}
    out["n_samples"] = len(rows)
    if labels is not None:
        per = {}
        for lab in sorted(set(labels)):
            sub = [r for r, l in zip(rows, labels) if l == lab]
            per[lab] = {k: float(np.mean([r[k] for r in sub])) for k in METRIC_KEYS}
            per[lab]["n_samples"] = len(sub)
        out["per_manoeuvre"] = per
    return out


def bootstrap_interval(values, *, n_boot: int = 1000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values``."""
    v = np.asarray(values, float)
    if len(v) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(n_boot, len(v)))].mean(axis=1)
    lo, hi = np.percentile(means, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)
