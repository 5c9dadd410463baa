"""Choosing model parameters by validation prediction accuracy, not reconstruction error.

The training tracks of each scene are split again (seeded): models are fitted on the rest and
scored on the held-out tracks' corner entry events (sliding windows where a scene has too few
events); the grid and the best combination are returned. The defaults tune K and lambda; any
other parameter (``density_bandwidth``, ``likelihood_weight``, ...) can be added to the grid.
"""

from __future__ import annotations

import itertools

import pandas as pd

from .models import TUNABLE_MODELS


def tune(scenes, *, model: str = "tasnsc", grid: dict | None = None, atoms=(8, 12, 16), lams=(0.02, 0.05, 0.1),
         val_frac: float = 0.2, seed: int = 0, progress: bool = True) -> pd.DataFrame:
    """Validation accuracy for each combination of ``grid`` ``{name: [values]}`` (default: K x lambda)."""
    from experiments.models import make_model
    from tasnsc import split_tracks
    from tasnsc.evaluation.evaluate import evaluate

    if model not in TUNABLE_MODELS:
        raise ValueError(f"--model: expected one of {', '.join(TUNABLE_MODELS)} (cv has nothing to tune), "
                         f"got {model!r}")
    grid = dict(grid) if grid else {"n_atoms": [int(k) for k in atoms], "lam": [float(v) for v in lams]}
    for i in range(max(len(v) for v in grid.values())):  # unknown names and bad values fail here, before any fit
        make_model(model, seed, {k: v[min(i, len(v) - 1)] for k, v in grid.items()})
    fit, val = [], []
    for sc in scenes:
        a, b = split_tracks(sc.tracks["track_id"].unique(), val_frac, seed)
        fit.append(sc.subset(a))
        val.append(sc.subset(b))
    rows = []
    combos = [dict(zip(grid, vals)) for vals in itertools.product(*grid.values())]
    it = combos
    if progress:
        from tqdm import tqdm

        it = tqdm(combos, desc="tune", unit="fit")
    for params in it:
        m = make_model(model, seed, params).fit(fit)
        res = [evaluate(m, v, seed=seed) for v in val]
        n = sum(r["n_samples"] for r in res)
        acc = sum(r["accuracy"] * r["n_samples"] for r in res) / n if n else float("nan")
        top1 = sum(r["top1"] * r["n_samples"] for r in res) / n if n else float("nan")
        wn = sum(r["windows"]["n_samples"] for r in res)
        wacc = sum(r["windows"]["accuracy"] * r["windows"]["n_samples"] for r in res) / wn if wn else float("nan")
        rows.append({**params, "val_accuracy": acc, "val_top1": top1, "val_events": n, "val_window_accuracy": wacc,
                     "val_windows": wn, "score": acc if n >= 20 else wacc})
    return pd.DataFrame(rows).sort_values("score", ascending=False, kind="stable").reset_index(drop=True)
