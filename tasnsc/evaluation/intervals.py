"""Intervals by track: samples of one walker are not independent, so resample walkers.

A track contributes many sliding windows (and sometimes several corner events); a bootstrap
over samples treats them as independent and gives intervals that are too narrow. Here whole
tracks are drawn with replacement, and the statistic is the mean over all samples of the drawn
tracks (each track as often as it was drawn).
"""

from __future__ import annotations

import numpy as np


def bootstrap_by_track(values, tracks, *, n_boot: int = 1000, level: float = 0.95,
                       seed: int = 0) -> tuple[float, float]:
    """Percentile interval of the sample mean of ``values`` under a bootstrap over ``tracks``
    (one track id per value). NaN for no values; a single track gives a zero-width interval.
    """
    v = np.asarray(values, float)
    t = np.asarray(tracks).astype(str)
    if len(v) != len(t):
        raise ValueError(f"bootstrap_by_track: {len(v)} values but {len(t)} track ids")
    if len(v) == 0:
        return float("nan"), float("nan")
    ids, inv = np.unique(t, return_inverse=True)
    sums = np.bincount(inv, weights=v, minlength=len(ids))
    counts = np.bincount(inv, minlength=len(ids)).astype(float)
    rng = np.random.default_rng(seed)
    draw = rng.integers(0, len(ids), size=(n_boot, len(ids)))
    means = sums[draw].sum(axis=1) / counts[draw].sum(axis=1)
    lo, hi = np.percentile(means, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)
