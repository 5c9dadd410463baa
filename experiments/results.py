"""Result dictionaries: empty sample sets are marked as such, never reported as NaN numbers."""

from __future__ import annotations

import math

from tasnsc.evaluation.metrics import METRIC_KEYS


def _nan_to_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _nan_to_none(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_nan_to_none(x) for x in v]
    return v


def mark_empty(metrics: dict) -> dict:
    """``metrics`` with every NaN as ``null`` and, for a sample set with no samples, an ``empty``
    field saying why there is no number (the corner events at the top level, ``windows`` below)."""
    out = _nan_to_none(metrics)
    if out.get("n_samples", 0) == 0:
        sk = out.get("skipped", {})
        out["empty"] = ("no corner entry events to score (skipped: "
                        + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in sk.items()) + "); "
                        + ", ".join(METRIC_KEYS) + " are null")
    w = out.get("windows")
    if isinstance(w, dict) and w.get("n_samples", 0) == 0:
        w["empty"] = "no sliding windows to score (tracks shorter than the observed plus predicted window)"
    return out
