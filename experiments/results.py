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


#: the headline tau (s) of tables with one decision block
HEADLINE_TAU = "2"
#: columns a table takes from a decision block: short name -> the block's key
DECISION_COLUMNS = {"n": "n_samples", "man": "manoeuvre_accuracy", "man_top1": "manoeuvre_top1",
                    "min_fde6": "min_fde_6", "miss": "miss_rate_2m", "brier": "brier_min_fde", "fde": "fde",
                    "fixed_man": "fixed_manoeuvre_accuracy", "fixed_head": "fixed_heading_accuracy"}


def decision_summary(metrics: dict, tau: str = HEADLINE_TAU, prefix: str = "dec_") -> dict:
    """The columns of one decision block of ``metrics`` (``metrics["decisions"][tau]``, see
    :func:`tasnsc.evaluation.evaluate.evaluate_decisions`) as flat ``prefix + name`` keys, with the
    paired differences to constant velocity as ``d_man`` / ``d_min_fde6`` ``[d, lo, hi]``. NaN
    (and empty differences) where the block is missing."""
    block = (metrics.get("decisions") or {}).get(tau) or {}
    out = {prefix + k: block.get(v, float("nan")) for k, v in DECISION_COLUMNS.items()}
    out[prefix + "n"] = block.get("n_samples", 0)
    delta = block.get("delta_vs_cv") or {}
    out[prefix + "d_man"] = delta.get("manoeuvre_accuracy")
    out[prefix + "d_min_fde6"] = delta.get("min_fde_6")
    return out


def format_delta(d, fmt: str = ".1f") -> str:
    """``[d, lo, hi]`` as ``+d [lo, hi]``; a dash for none."""
    if not d or d[0] is None or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in d):
        return "–"
    return f"{d[0]:+{fmt}} [{d[1]:+{fmt}}, {d[2]:+{fmt}}]"
