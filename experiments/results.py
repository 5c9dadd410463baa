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
    moving = block.get("moving") or {}
    out[prefix + "moving_man"] = moving.get("manoeuvre_accuracy", float("nan"))
    out[prefix + "moving_n"] = moving.get("n_samples", 0)
    delta = block.get("delta_vs_cv") or {}
    out[prefix + "d_man"] = delta.get("manoeuvre_accuracy")
    out[prefix + "d_min_fde6"] = delta.get("min_fde_6")
    return out


def decision_flat(metrics: dict, tau: str) -> dict:
    """:func:`decision_summary` of one tau as flat table columns ``dec{tau}_...``: the differences
    as three columns each (``_d_man``, ``_d_man_lo``, ``_d_man_hi``; likewise ``_d_min_fde6``)."""
    prefix = f"dec{tau}_"
    out = decision_summary(metrics, tau, prefix)
    for k in ("d_man", "d_min_fde6"):
        d = out.pop(prefix + k) or [float("nan")] * 3
        d = [float("nan") if v is None else v for v in d]
        out[prefix + k], out[prefix + k + "_lo"], out[prefix + k + "_hi"] = d
    return out


def decision_columns(taus) -> list[str]:
    """The flat columns of :func:`decision_flat` for each tau, in order."""
    names = list(DECISION_COLUMNS) + ["moving_man", "moving_n", "d_man", "d_man_lo", "d_man_hi", "d_min_fde6",
                                      "d_min_fde6_lo", "d_min_fde6_hi"]
    return [f"dec{t}_{n}" for t in taus for n in names]


def format_delta(d, fmt: str = ".1f") -> str:
    """``[d, lo, hi]`` as ``+d [lo, hi]``; a dash for none."""
    if not d or d[0] is None or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in d):
        return "–"
    return f"{d[0]:+{fmt}} [{d[1]:+{fmt}}, {d[2]:+{fmt}}]"


def pooled_decisions(metrics_list: list[dict], tau: str, *, seed: int = 0, prefix: str | None = None,
                     track_prefixes=None) -> dict:
    """The columns of :func:`decision_flat` for the decision events at ``tau`` pooled over several
    evaluations (``metrics.json`` contents with their per-sample ``samples``: folds of one site,
    seeds of one sweep angle), the paired differences to constant velocity bootstrapped by track.
    ``track_prefixes``: one per evaluation, to keep tracks of different scenes apart."""
    import numpy as np

    from tasnsc.evaluation.intervals import bootstrap_by_track

    prefix = f"dec{tau}_" if prefix is None else prefix
    keys = ("manoeuvre_accuracy", "min_fde_6", "fde", "miss_rate_2m", "manoeuvre_top1", "brier_min_fde",
            "cv_manoeuvre_accuracy", "cv_min_fde_6", "track", "label", "standing")
    pool: dict[str, list] = {k: [] for k in keys}
    for i, m in enumerate(metrics_list):
        smp = ((m.get("decisions") or {}).get(tau) or {}).get("samples") or {}
        tp = "" if track_prefixes is None else f"{track_prefixes[i]}/"
        for k in keys:
            vals = smp.get(k, [])
            pool[k] += [f"{tp}{v}" for v in vals] if k == "track" else list(vals)

    def mean(k):
        v = np.array([np.nan if x is None else x for x in pool[k]], float)
        v = v[np.isfinite(v)]
        return float(v.mean()) if len(v) else float("nan")

    out = {prefix + k: float("nan") for k in DECISION_COLUMNS}
    out[prefix + "n"] = len(pool["track"])
    out[prefix + "n_tracks"] = len(set(pool["track"]))
    out.update({prefix + "man": mean("manoeuvre_accuracy"), prefix + "man_top1": mean("manoeuvre_top1"),
                prefix + "min_fde6": mean("min_fde_6"), prefix + "miss": mean("miss_rate_2m"),
                prefix + "fde": mean("fde"), prefix + "brier": mean("brier_min_fde")})
    still = np.array([bool(x) for x in pool["standing"]], bool)
    man = np.array([np.nan if x is None else x for x in pool["manoeuvre_accuracy"]], float)
    out[prefix + "moving_n"] = int((~still).sum())
    out[prefix + "moving_man"] = float(np.nanmean(man[~still])) if (~still).any() else float("nan")
    moving = [lab for lab, st in zip(pool["label"], pool["standing"]) if not st]
    if moving:
        _, counts = np.unique(moving, return_counts=True)
        out[prefix + "fixed_man"] = float(100.0 * counts.max() / len(moving))
    for name, k in (("d_man", "manoeuvre_accuracy"), ("d_min_fde6", "min_fde_6")):
        d = np.array([np.nan if a is None or b is None else a - b for a, b in zip(pool[k], pool["cv_" + k])], float)
        ok = np.isfinite(d)
        lo, hi = bootstrap_by_track(d[ok], np.asarray(pool["track"], dtype=str)[ok], seed=seed)
        out[prefix + name] = float(d[ok].mean()) if ok.any() else float("nan")
        out[prefix + name + "_lo"], out[prefix + name + "_hi"] = lo, hi
    return out
