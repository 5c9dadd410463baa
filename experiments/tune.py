"""Choosing K (atoms) and lambda by validation prediction accuracy, not reconstruction error.

The training tracks of each scene are split again (seeded): models are fitted on the rest and
scored on the held-out tracks' corner entry events; the grid and the best pair are returned.
"""

from __future__ import annotations

import itertools

import pandas as pd


def tune(scenes, *, model: str = "tasnsc", atoms=(8, 12, 16), lams=(0.02, 0.05, 0.1), val_frac: float = 0.2,
         seed: int = 0, progress: bool = True) -> pd.DataFrame:
    """Validation accuracy (corner events; sliding windows beside it) for each (K, lambda)."""
    from tasnsc import ASNSC, TASNSC, split_tracks
    from tasnsc.evaluate import evaluate

    if model not in ("tasnsc", "tasnsc-signal", "asnsc"):
        raise ValueError(f"--model: expected tasnsc, tasnsc-signal or asnsc (cv has nothing to tune), got {model!r}")
    fit, val = [], []
    for sc in scenes:
        a, b = split_tracks(sc.tracks["track_id"].unique(), val_frac, seed)
        fit.append(sc.subset(a))
        val.append(sc.subset(b))
    rows = []
    grid = list(itertools.product(atoms, lams))
    it = grid
    if progress:
        from tqdm import tqdm

        it = tqdm(grid, desc="tune", unit="fit")
    for k, lam in it:
        cls = ASNSC if model == "asnsc" else TASNSC
        kw = {"use_signal": True} if model == "tasnsc-signal" else {}
        m = cls(n_atoms=int(k), lam=float(lam), seed=seed, **kw).fit(fit)
        res = [evaluate(m, v, seed=seed) for v in val]
        n = sum(r["n_samples"] for r in res)
        acc = sum(r["accuracy"] * r["n_samples"] for r in res) / n if n else float("nan")
        wn = sum(r["windows"]["n_samples"] for r in res)
        wacc = sum(r["windows"]["accuracy"] * r["windows"]["n_samples"] for r in res) / wn if wn else float("nan")
        rows.append({"n_atoms": int(k), "lam": float(lam), "val_accuracy": acc, "val_events": n,
                     "val_window_accuracy": wacc, "atoms_kept": len(m.atoms_), "patterns": len(m.patterns_)})
    return pd.DataFrame(rows).sort_values("val_accuracy", ascending=False, kind="stable").reset_index(drop=True)
