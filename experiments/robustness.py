"""Curb-prior robustness: how much corner error a predictor tolerates.

At evaluation time each corner the *model* is given is perturbed, while the test samples (corner
entry events and sliding windows) stay those of the true corners:

- ``angle``: curb 2 turned by the error (deg) about the corner point, so the corner angle is off;
- ``rotation``: both curbs turned by the error (deg), a frame rotated as a whole;
- ``shift``: the corner point moved by the error (m) in a random direction.

Each error level is drawn ``draws`` times (seeded; the sign of a turn and the direction of a
shift are random per corner and draw). Constant velocity ignores corners: its line is flat.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

KINDS = {"angle": (0.0, 2.0, 5.0, 10.0, 15.0), "rotation": (0.0, 2.0, 5.0, 10.0, 15.0),
         "shift": (0.0, 0.5, 1.0, 2.0, 3.0)}
UNITS = {"angle": "deg", "rotation": "deg", "shift": "m"}


def _turn(v, deg: float) -> tuple[float, float]:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return (float(c * v[0] - s * v[1]), float(s * v[0] + c * v[1]))


def perturb_corners(corners, kind: str, error: float, rng: np.random.Generator) -> dict:
    """Corner id -> perturbed Corner (crosswalk labels and zone kept)."""
    from tasnsc import Corner

    out = {}
    for c in corners:
        sign = float(rng.choice([-1.0, 1.0]))
        point, c1, c2 = c.point, c.curb1, c.curb2
        if kind == "angle":
            c2 = _turn(c2, sign * error)
        elif kind == "rotation":
            c1, c2 = _turn(c1, sign * error), _turn(c2, sign * error)
        elif kind == "shift":
            th = rng.uniform(0, 2 * np.pi)
            point = (c.point[0] + error * np.cos(th), c.point[1] + error * np.sin(th))
        else:
            raise ValueError(f"kind: expected one of {sorted(KINDS)}, got {kind!r}")
        out[c.id] = Corner(c.id, tuple(map(float, point)), c1, c2, c.zone, c.crossing1, c.crossing2)
    return out


def robustness(models: dict, scene, out: Path, *, kinds=None, draws: int = 3, seed: int = 0,
               max_windows: int = 1000, progress: bool = True) -> pd.DataFrame:
    """``models``: name -> fitted predictor; ``scene``: the test scene (true corners).

    Writes ``robustness.csv`` (one row per model, kind, error, draw), ``robustness_summary.csv``
    (means over draws) and ``robustness.png``; returns the summary."""
    from tasnsc.evaluate import evaluate

    from .io import write_text_atomic
    from .plots import _mpl, save_figure

    kinds = kinds or KINDS
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(k, e, d) for k, levels in kinds.items() for e in levels for d in range(1 if e == 0 else draws)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs) * len(models), desc="robustness", unit="eval")
    rows = []
    for kind, error, draw in jobs:
        rng = np.random.default_rng([seed, list(KINDS).index(kind), int(round(error * 1000)), draw])
        pert = perturb_corners(scene.corners, kind, float(error), rng) if error > 0 else None
        for name, model in models.items():
            m = evaluate(model, scene, seed=seed, model_corners=pert, max_windows=max_windows)
            w = m.get("windows", {})
            rows.append({"model": name, "kind": kind, "error": float(error), "unit": UNITS[kind], "draw": draw,
                         "accuracy": m["accuracy"], "top1": m["top1"], "fde": m["fde"], "n_events": m["n_samples"],
                         "win_accuracy": w.get("accuracy"), "win_fde": w.get("fde"), "win_n": w.get("n_samples"),
                         "fallback_share": m.get("fallback_share"), "win_fallback_share": w.get("fallback_share")})
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    df = pd.DataFrame(rows)
    summary = df.groupby(["model", "kind", "error", "unit"], sort=False).mean(numeric_only=True).drop(columns="draw")
    summary = summary.reset_index()
    write_text_atomic(out / "robustness.csv", df.to_csv(index=False))
    write_text_atomic(out / "robustness_summary.csv", summary.to_csv(index=False))
    plt = _mpl()
    fig, axes = plt.subplots(2, len(kinds), figsize=(4.2 * len(kinds), 7), squeeze=False)
    for j, kind in enumerate(kinds):
        for i, (key, lab) in enumerate((("accuracy", "corner-event accuracy (%)"), ("win_fde", "window FDE (m)"))):
            ax = axes[i, j]
            for name, g in summary[summary.kind == kind].groupby("model", sort=False):
                ax.plot(g["error"], g[key], "o-", label=name)
            ax.set_xlabel(f"{kind} error ({UNITS[kind]})")
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"corner {kind} error")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Curb-prior robustness on {scene.name} ({draws} draws per error level; "
                 "samples from the true corners)")
    fig.tight_layout()
    save_figure(fig, out / "robustness.png")
    plt.close(fig)
    return summary


def crossover(summary: pd.DataFrame, model: str = "tasnsc", baseline: str = "cv", key: str = "accuracy") -> dict:
    """Per kind: the smallest error level at which ``model`` falls below ``baseline`` (None: never)."""
    out = {}
    for kind, g in summary.groupby("kind", sort=False):
        a = g[g.model == model].set_index("error")[key]
        b = g[g.model == baseline].set_index("error")[key]
        below = [e for e in a.index if e in b.index and a[e] < b[e]]
        out[kind] = min(below) if below else None
    return out
