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
#: Fewer corner events than this: the picture and the crossover use the sliding windows instead.
MIN_EVENTS = 20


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


def matched_corners(estimated, truth) -> tuple[dict, pd.DataFrame]:
    """Estimated corners under the ids of the true corners they match (for ``model_corners``) and the errors."""
    from tasnsc import Corner
    from tasnsc.data.corners import corner_errors

    err = corner_errors(estimated, truth)
    by_id = {c.id: c for c in estimated}
    out = {}
    for row in err.itertuples():
        t = next(c for c in truth if c.id == row.corner)
        e = by_id[row.estimate]
        out[t.id] = Corner(t.id, e.point, e.curb1, e.curb2, t.zone, t.crossing1, t.crossing2)
    return out, err


def robustness(models: dict, scene, out: Path, *, kinds=None, draws: int = 3, seed: int = 0,
               max_windows: int = 1000, progress: bool = True, estimated=None) -> pd.DataFrame:
    """``models``: name -> fitted predictor; ``scene``: the test scene (true corners).

    ``estimated``: corners estimated for this scene (``tasnsc corners``); the models are also
    evaluated with them (rows of kind ``estimated``, error = the largest point error, m) and their
    errors are marked on the picture.

    Writes ``robustness.csv`` (one row per model, kind, error, draw), ``robustness_summary.csv``
    (means over draws) and ``robustness.png``; returns the summary."""
    from tasnsc.evaluation.evaluate import evaluate

    from .io import write_text_atomic

    kinds = kinds or KINDS
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(k, e, d) for k, levels in kinds.items() for e in levels for d in range(1 if e == 0 else draws)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs) * len(models), desc="robustness", unit="eval")
    rows = []
    est_err = None
    if estimated is not None:
        est_corners, est_err = matched_corners(estimated, scene.corners)
        if len(est_corners) < len(scene.corners):
            raise ValueError(f"estimated corners: {len(est_corners)} match the scene's {len(scene.corners)} corners; "
                             "expected one estimate per corner")
        jobs.append(("estimated", float(est_err.point_m.max()), 0))
    for kind, error, draw in jobs:
        if kind == "estimated":
            pert = est_corners
        else:
            rng = np.random.default_rng([seed, list(KINDS).index(kind), int(round(error * 1000)), draw])
            pert = perturb_corners(scene.corners, kind, float(error), rng) if error > 0 else None
        for name, model in models.items():
            m = evaluate(model, scene, seed=seed, model_corners=pert, max_windows=max_windows, taus=(2.0,))
            w = m.get("windows", {})
            dec = m["decisions"]["2"]
            rows.append({"model": name, "kind": kind, "error": float(error), "unit": UNITS.get(kind, "m"), "draw": draw,
                         "accuracy": m["accuracy"], "top1": m["top1"], "fde": m["fde"], "n_events": m["n_samples"],
                         "win_accuracy": w.get("accuracy"), "win_fde": w.get("fde"), "win_n": w.get("n_samples"),
                         "fallback_share": m.get("fallback_share"), "win_fallback_share": w.get("fallback_share"),
                         "dec_manoeuvre_accuracy": dec.get("manoeuvre_accuracy"), "dec_min_fde": dec.get("min_fde_6"),
                         "dec_n": dec.get("n_samples")})
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    df = pd.DataFrame(rows)
    summary = df.groupby(["model", "kind", "error", "unit"], sort=False).mean(numeric_only=True).drop(columns="draw")
    summary = summary.reset_index()
    write_text_atomic(out / "robustness.csv", df.to_csv(index=False))
    write_text_atomic(out / "robustness_summary.csv", summary.to_csv(index=False))
    if est_err is not None:
        write_text_atomic(out / "robustness_corners.csv", est_err.to_csv(index=False))
    plot_robustness(summary, out / "robustness.png", kinds=list(kinds), title=f"Curb-prior robustness on {scene.name} "
                    f"({draws} draws per error level; samples from the true corners)", corner_errors=est_err)
    return summary


def plot_robustness(summary: pd.DataFrame, out: Path, *, kinds, title: str, corner_errors=None) -> Path:
    """Accuracy (corner events, or windows where there are few events) and window FDE against each
    kind of error; with ``corner_errors`` (of corners from tracks) their largest angle and point
    errors are marked, and the models' results with those corners drawn on the shift panel."""
    from .palette import model_colour, model_key
    from .plots import _mpl, figure, outside_legend, save_figure

    plt = _mpl()
    fig, axes = figure(2, len(kinds), figsize=(4.2 * len(kinds), 7.6), squeeze=False)
    top = ("accuracy", "corner-event accuracy (%)") if summary["n_events"].min() >= MIN_EVENTS \
        else ("win_accuracy", "window accuracy (%)")
    est = summary[summary.kind == "estimated"]
    for j, kind in enumerate(kinds):
        for i, (key, lab) in enumerate((top, ("win_fde", "window FDE (m)"))):
            ax = axes[i, j]
            for name, g in summary[summary.kind == kind].groupby("model", sort=False):
                # the baseline wide, pale and underneath: a model that falls back to it stays visible on it
                base = model_key(name) == "cv"
                ax.plot(g["error"], g[key], "o-", color=model_colour(name), label=name, lw=4 if base else 1.5,
                        alpha=0.45 if base else 1.0, zorder=1.5 if base else 2.5)
                if kind == "shift" and len(est[est.model == name]):
                    e = est[est.model == name].iloc[0]
                    ax.plot([e["error"]], [e[key]], "*", ms=12, color=model_colour(name), mec="k", zorder=5)
                    ax.plot([], [], "*", ms=12, color="w", mec="k", label="the model given the corners from tracks")
            if corner_errors is not None and kind in ("angle", "shift"):
                x = float(corner_errors["angle_deg" if kind == "angle" else "point_m"].max())
                ax.axvline(x, color="0.4", ls="--", lw=1, label="corners from tracks (largest error)")
            ax.set_xlabel(f"{kind} error ({UNITS[kind]})")
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"corner {kind} error")
    outside_legend(fig, axes, last=("the model given the corners from tracks", "corners from tracks (largest error)"))
    fig.suptitle(title)
    save_figure(fig, out)
    plt.close(fig)
    return out


def crossover(summary: pd.DataFrame, model: str = "tasnsc", baseline: str = "cv", key: str = "accuracy") -> dict:
    """Per perturbation kind: the smallest error level at which ``model`` is worse than ``baseline``
    in ``key`` (lower accuracy, or higher FDE for keys ending in ``fde``); None: never.

    The ``estimated`` rows (corners from tracks) are not a sweep and are left out."""
    worse = (lambda a, b: a > b) if key.endswith("fde") else (lambda a, b: a < b)
    out = {}
    for kind, g in summary.groupby("kind", sort=False):
        if kind == "estimated":
            continue
        a = g[g.model == model].set_index("error")[key]
        b = g[g.model == baseline].set_index("error")[key]
        below = [e for e in a.index if e in b.index and worse(a[e], b[e])]
        out[kind] = min(below) if below else None
    return out


def crossover_lines(summary: pd.DataFrame, kinds: dict, baseline: str = "cv",
                    min_events: int = MIN_EVENTS) -> list[str]:
    """One sentence per model and measure: the error at which it becomes worse than ``baseline``.

    Decision events (tau = 2 s) and corner events are used only where there are at least
    ``min_events`` of them; sliding windows always."""
    lines = []
    measures = [("win_accuracy", "window accuracy"), ("win_fde", "window FDE")]
    if summary["n_events"].min() >= min_events:
        measures.insert(0, ("accuracy", "corner-event accuracy"))
    if "dec_n" in summary and summary["dec_n"].min() >= min_events:
        measures[:0] = [("dec_manoeuvre_accuracy", "decision manoeuvre accuracy"),
                        ("dec_min_fde", "decision minFDE (6 paths)")]
    for name in summary["model"].unique():
        if name == baseline:
            continue
        for key, label in measures:
            cross = crossover(summary, name, baseline, key)
            parts = [f"{k} {v:g} {UNITS[k]}" if v is not None else f"{k}: never (up to {max(kinds[k]):g} {UNITS[k]})"
                     for k, v in cross.items()]
            lines.append(f"{name} is worse than {baseline} in {label} from: " + ", ".join(parts))
        est = summary[(summary.kind == "estimated") & (summary.model == name)]
        ref = summary[(summary.kind == "estimated") & (summary.model == baseline)]
        if len(est) and len(ref):
            e, r = est.iloc[0], ref.iloc[0]
            lines.append(f"{name} with corners from tracks (largest point error {e['error']:.2f} m): window accuracy "
                         f"{e['win_accuracy']:.1f}% / FDE {e['win_fde']:.2f} m ({baseline}: {r['win_accuracy']:.1f}% / "
                         f"{r['win_fde']:.2f} m)")
    return lines
