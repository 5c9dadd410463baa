"""Study pictures: prediction examples like the paper's Figures 7 and 8, and the sweep plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tasnsc.data.manoeuvres import Manoeuvre

from .plots import _mpl, draw_scene_background, figure, save_figure


def _examples(scene, events, k: int = 2):
    """Up to ``k`` events with different manoeuvres, crossings first."""
    picked, seen = [], set()
    for lab in (Manoeuvre.CROSS2, Manoeuvre.CROSS1, Manoeuvre.NONE):
        for e in events:
            if e.label == lab and lab not in seen:
                picked.append(e)
                seen.add(lab)
                break
        if len(picked) >= k:
            break
    return picked


PATH_COLOURS = ("#d62728", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#17becf", "#bcbd22", "#7f7f7f")  # by rank


def draw_prediction(ax, scene, event, pred, title: str, *, min_half_m: float = 8.0, max_half_m: float = 60.0) -> None:
    """One prediction over the scene: observed path, ground truth, and the predicted paths (heaviest
    first, one colour each, width by weight, weights in the legend below the panel); the panel is a
    square that holds all of them (at least ``2 * min_half_m`` m wide), axes in metres."""
    draw_scene_background(ax, scene, frames=False)
    order = np.argsort(-np.asarray(pred.weights))
    tag = " (no pattern: constant velocity)" if getattr(pred, "fallback", False) else ""
    for rank, i in enumerate(order):
        path, w, col = pred.paths[i], float(pred.weights[i]), PATH_COLOURS[rank % len(PATH_COLOURS)]
        ax.plot(path[:, 0], path[:, 1], color=col, lw=1.0 + 2.5 * w, alpha=0.9, zorder=5,
                label=f"predicted {rank + 1}, weight {w:.2f}{tag if rank == 0 else ''}")
        ax.plot(path[-1, 0], path[-1, 1], "o", ms=3, color=col, zorder=5)
    ax.plot(event.obs[:, 0], event.obs[:, 1], color="#e377c2", lw=2.5, zorder=6, label="observed")
    ax.plot(event.future[:, 0], event.future[:, 1], color="#1f77b4", lw=2, ls=":", zorder=6, label="ground truth")
    ax.plot(*event.obs[-1], "k.", ms=5, zorder=7)
    pts = np.vstack([event.obs, event.future] + [np.asarray(p) for p in pred.paths])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, float(np.clip((hi - lo).max() / 2 + 2.0, min_half_m, max_half_m))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=5.5, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False)


def figure_columns(out: Path, models, test: str, other: str, seed: int = 0) -> list[tuple[str, str, str, Path]]:
    """The columns of a test scene's prediction picture, ``(model, trained on, title, model file)``:
    the paper's (ASNSC same-scene, TASNSC same-scene, TASNSC transfer) for those of them the study
    has, else up to three of the study's models trained on the test scene; only columns whose model
    file exists (a study of models that save no file has no picture)."""
    from experiments.models import model_label
    from experiments.study import safe_name

    def file(m, tr):
        return Path(out) / "models" / f"{safe_name(m)}-{tr}-s{seed}.npz"

    paper = [("asnsc", test, f"ASNSC trained on {test}"), ("tasnsc", test, f"TASNSC trained on {test}"),
             ("tasnsc", other, f"TASNSC trained on {other}")]
    cols = [c for c in paper if c[0] in models]
    if not cols:
        cols = [(m, test, f"{model_label(m)[0]} trained on {test}") for m in models]
    return [(m, tr, title, file(m, tr)) for m, tr, title in cols if file(m, tr).is_file()][:3]


def prediction_figures(out: Path, scenes: dict[str, str], seed: int = 0, models=("asnsc", "tasnsc")) -> list[Path]:
    """For each test scene, a row per example event and a column per :func:`figure_columns`
    (the paper's: ASNSC same-scene, TASNSC same-scene, TASNSC transfer)."""
    from experiments.models import split_scene
    from tasnsc import entry_events, load_model, load_scene

    plt = _mpl()
    written = []
    names = list(scenes)
    for test in names:
        other = [n for n in names if n != test][0]
        scene, _ = split_scene(load_scene(scenes[test]), "test", 0.15, 0, min_test=1)  # as study_tasks
        events, _ = entry_events(scene)
        ex = _examples(scene, events)
        if not ex:
            continue
        cols = figure_columns(out, models, test, other, seed)
        if not cols:
            continue
        loaded = {(m, tr): load_model(f) for m, tr, _, f in cols}
        fig, axes = figure(len(ex), len(cols), figsize=(11 * len(cols) / 3, 4.6 * len(ex)), squeeze=False)
        for i, e in enumerate(ex):
            corner = scene.corner(e.corner_id)
            for j, (m, tr, title, _) in enumerate(cols):
                pred = loaded[(m, tr)].predict(e.obs, corner, e.signal)
                draw_prediction(axes[i, j], scene, e, pred,
                                f"{title}\ntest {test}: {e.label} at corner {e.corner_id}, track {e.track_id}")
        written.append(save_figure(fig, Path(out) / f"predictions-{test}.png"))
        plt.close(fig)
    return written


def sweep_plot(df, path: Path, train_angle: float) -> Path:
    """Accuracy and MHD against the test angle, one colour per model (:mod:`experiments.palette`),
    each model's points dodged sideways by a degree or so so that the intervals do not hide
    each other; one legend below the panels."""
    from .palette import legend_label, model_colour
    from .plots import outside_legend

    plt = _mpl()
    fig, (a1, a2) = figure(1, 2, figsize=(11, 4.6))
    groups = list(df.groupby("model", sort=False))
    step = 0.6 * float(np.min(np.diff(np.unique(df["test_angle"])))) / max(1, len(groups)) \
        if df["test_angle"].nunique() > 1 else 0.0
    for k, (model, g) in enumerate(groups):
        g = g.sort_values("test_angle")
        x = g["test_angle"] + (k - (len(groups) - 1) / 2) * step
        for ax, key in ((a1, "accuracy"), (a2, "mhd")):
            lo, hi = g[f"{key}_ci_lo"], g[f"{key}_ci_hi"]
            ax.errorbar(x, g[key], yerr=[g[key] - lo, hi - g[key]], marker="o", ms=4, capsize=2,
                        label=legend_label(model), color=model_colour(model))
    trained = f"training angle ({train_angle:g} deg)"
    for ax, lab in ((a1, "classification accuracy (%)"), (a2, "MHD (m)")):
        ax.axvline(train_angle, color="0.7", ls="--", lw=1, label=trained)
        ax.set_xticks(np.unique(df["test_angle"]))  # the angles tested; each model's points beside them
        ax.set_xlabel("test crossing angle (deg)")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    outside_legend(fig, (a1, a2), last=(trained,))
    fig.suptitle("Curb-angle sweep: corner entry events, 95% intervals")
    p = save_figure(fig, path)
    plt.close(fig)
    return p


def corner_frame_figures(out: Path, scenes: dict[str, str]) -> list[Path]:
    """Tracks over the curbs with the extracted corner frames, one picture per scene."""
    from tasnsc import load_scene

    from .plots import plot_scene

    return [plot_scene(load_scene(p), Path(out) / f"frames-{name}.png") for name, p in scenes.items()]


def prediction_figures_real(out: Path, scenes: dict[str, str], seed: int = 0, folds: int = 5) -> list[Path]:
    """Prediction examples on each real scene: TASNSC on its own site (the cross-validation model
    that did not see the example's track), trained on another site, trained on SUMO-A, and
    constant velocity.

    Real recordings have few corner entry events, so the examples are sliding windows near a
    corner in which the walker turns."""
    from tasnsc import ConstantVelocity, load_model, load_scene, sliding_windows
    from tasnsc.curbside.geometry import angle_between
    from tasnsc.evaluation.protocol import kfold_tracks

    plt = _mpl()
    written = []
    names = list(scenes)
    cache = {}

    def model(path):
        if path not in cache:
            cache[path] = load_model(path) if Path(path).exists() else None
        return cache[path]

    for test in names:
        scene = load_scene(scenes[test])
        wins = sliding_windows(scene)
        turn = [w for w in wins if np.linalg.norm(w.future[-1] - w.obs[-1]) > 2.0
                and angle_between(w.obs[-1] - w.obs[-10], w.future[-1] - w.obs[-1]) > 30]
        ex, seen = [], set()
        for w in turn or wins:  # two walkers, not two windows of one
            if w.track_id not in seen:
                ex.append(w)
                seen.add(w.track_id)
            if len(ex) == 2:
                break
        if not ex:
            continue
        splits = kfold_tracks(scene.tracks["track_id"].unique(), folds, 0)
        fold_of = {t: f for f, (_, te) in enumerate(splits) for t in te}
        others = [o for o in names if o != test][:1] + ["SUMO-A"]
        cols = [("own", f"TASNSC trained on {test}\n({folds}-fold, track held out)")]
        cols += [(o, f"TASNSC trained on {o}") for o in others]
        cols.append(("cv", "constant velocity"))
        fig, axes = figure(len(ex), len(cols), figsize=(3.9 * len(cols), 4.8 * len(ex)), squeeze=False)
        for i, e in enumerate(ex):
            corner = scene.corner(e.corner_id)
            for j, (src, title) in enumerate(cols):
                if src == "cv":
                    m = ConstantVelocity()
                elif src == "own":
                    m = model(Path(out) / "models" / f"tasnsc-{test}-fold{fold_of[e.track_id]}of{folds}-s{seed}.npz")
                else:
                    m = model(Path(out) / "models" / f"tasnsc-{src}-all-s{seed}.npz")
                ax = axes[i, j]
                if m is None:
                    ax.set_axis_off()
                    ax.set_title(f"{title}: no model", fontsize=8)
                    continue
                pred = m.predict(e.obs, corner, e.signal)
                draw_prediction(ax, scene, e, pred, f"{title}\ntest {test}, track {e.track_id}, t = {e.t0:.1f} s")
        written.append(save_figure(fig, Path(out) / f"predictions-{test}.png"))
        plt.close(fig)
    return written
