"""Study pictures: prediction examples like the paper's Figures 7 and 8, and the sweep plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import _mpl, draw_scene_background, save_figure


def _examples(scene, events, k: int = 2):
    """Up to ``k`` events with different manoeuvres, crossings first."""
    picked, seen = [], set()
    for lab in ("cross2", "cross1", "none"):
        for e in events:
            if e.label == lab and lab not in seen:
                picked.append(e)
                seen.add(lab)
                break
        if len(picked) >= k:
            break
    return picked


def draw_prediction(ax, scene, event, pred, title: str) -> None:
    draw_scene_background(ax, scene, frames=False)
    for path, w in sorted(zip(pred.paths, pred.weights), key=lambda t: t[1]):
        ax.plot(path[:, 0], path[:, 1], color="#d62728", lw=0.8 + 3 * w, alpha=0.25 + 0.75 * w, zorder=5)
        ax.text(path[-1, 0], path[-1, 1], f"{w:.2f}", fontsize=6, color="#d62728", zorder=6)
    ax.plot(event.obs[:, 0], event.obs[:, 1], color="#e377c2", lw=2.5, zorder=6, label="observed")
    ax.plot(event.future[:, 0], event.future[:, 1], color="#1f77b4", lw=2, ls=":", zorder=6, label="ground truth")
    c = np.asarray(scene.corner(event.corner_id).point)
    ax.set_xlim(c[0] - 16, c[0] + 16)
    ax.set_ylim(c[1] - 16, c[1] + 16)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)


def prediction_figures(out: Path, scenes: dict[str, str], seed: int = 0) -> list[Path]:
    """For each test scene: ASNSC same-scene, TASNSC same-scene, TASNSC transfer (rows: examples)."""
    from experiments.models import split_scene
    from tasnsc import entry_events, load_model, load_scene

    plt = _mpl()
    written = []
    names = list(scenes)
    for test in names:
        other = [n for n in names if n != test][0]
        scene, _ = split_scene(load_scene(scenes[test]), "test", 0.15, 0)
        events, _ = entry_events(scene)
        ex = _examples(scene, events)
        if not ex:
            continue
        cols = [("asnsc", test, f"ASNSC trained on {test}"), ("tasnsc", test, f"TASNSC trained on {test}"),
                ("tasnsc", other, f"TASNSC trained on {other}")]
        models = {(m, tr): load_model(out / "models" / f"{m}-{tr}-s{seed}.npz") for m, tr, _ in cols}
        fig, axes = plt.subplots(len(ex), 3, figsize=(11, 3.7 * len(ex)), squeeze=False)
        for i, e in enumerate(ex):
            corner = scene.corner(e.corner_id)
            for j, (m, tr, title) in enumerate(cols):
                pred = models[(m, tr)].predict(e.obs, corner, e.signal)
                draw_prediction(axes[i, j], scene, e, pred, f"{title}; test {test} ({e.label}, corner {e.corner_id})")
        axes[0, 0].legend(fontsize=6, loc="lower left")
        written.append(save_figure(fig, Path(out) / f"predictions-{test}.png"))
        plt.close(fig)
    return written


def sweep_plot(df, path: Path, train_angle: float) -> Path:
    plt = _mpl()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    styles = {"tasnsc": ("TASNSC", "#d62728"), "asnsc": ("ASNSC", "#1f77b4"), "cv": ("constant velocity", "0.4"),
              "tasnsc-signal": ("TASNSC + signal", "#ff7f0e"), "knn": ("curbside kNN", "#2ca02c"),
              "tasnsc-paper": ("TASNSC as published", "#9467bd")}
    for model, g in df.groupby("model"):
        g = g.sort_values("test_angle")
        label, col = styles.get(model, (model, None))
        for ax, key in ((a1, "accuracy"), (a2, "mhd")):
            lo, hi = g[f"{key}_ci_lo"], g[f"{key}_ci_hi"]
            ax.errorbar(g["test_angle"], g[key], yerr=[g[key] - lo, hi - g[key]], marker="o", capsize=3,
                        label=label, color=col)
    for ax, lab in ((a1, "classification accuracy (%)"), (a2, "MHD (m)")):
        ax.axvline(train_angle, color="0.7", ls="--", lw=1)
        ax.set_xlabel("test crossing angle (deg)")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    a1.legend(fontsize=8)
    fig.suptitle(f"Curb-angle sweep: trained at {train_angle:g} deg (dashed), corner entry events, 95% intervals")
    p = save_figure(fig, path)
    plt.close(fig)
    return p


def corner_frame_figures(out: Path, scenes: dict[str, str]) -> list[Path]:
    """Tracks over the curbs with the extracted corner frames, one picture per scene."""
    from tasnsc import load_scene

    from .plots import plot_scene

    return [plot_scene(load_scene(p), Path(out) / f"frames-{name}.png") for name, p in scenes.items()]


def prediction_figures_real(out: Path, scenes: dict[str, str], seed: int = 0) -> list[Path]:
    """Prediction examples on each real scene: TASNSC same-scene, TASNSC transfer, sim-to-real.

    Real recordings have few corner entry events, so the examples are sliding windows near a
    corner in which the walker turns."""
    from experiments.models import split_scene
    from tasnsc import load_model, load_scene, sliding_windows
    from tasnsc.metrics import angle_between

    plt = _mpl()
    written = []
    names = list(scenes)
    for test in names:
        other = [n for n in names if n != test]
        scene, _ = split_scene(load_scene(scenes[test]), "test", 0.15, 0)
        wins = sliding_windows(scene)
        turn = [w for w in wins if np.linalg.norm(w.future[-1] - w.obs[-1]) > 2.0
                and angle_between(w.obs[-1] - w.obs[-10], w.future[-1] - w.obs[-1]) > 30]
        ex = (turn or wins)[:2]
        if not ex:
            continue
        cols = [("tasnsc", test, f"TASNSC trained on {test}")]
        cols += [("tasnsc", o, f"TASNSC trained on {o}") for o in other[:1]]
        cols += [("tasnsc", "SUMO-A", "TASNSC trained on SUMO-A"), ("cv", None, "constant velocity")]
        models = {}
        for m, tr, _ in cols:
            if m == "cv":
                from tasnsc import ConstantVelocity

                models[(m, tr)] = ConstantVelocity()
            else:
                models[(m, tr)] = load_model(Path(out) / "models" / f"{m}-{tr}-s{seed}.npz")
        fig, axes = plt.subplots(len(ex), len(cols), figsize=(3.7 * len(cols), 3.7 * len(ex)), squeeze=False)
        for i, e in enumerate(ex):
            corner = scene.corner(e.corner_id)
            for j, (m, tr, title) in enumerate(cols):
                pred = models[(m, tr)].predict(e.obs, corner, e.signal)
                draw_prediction(axes[i, j], scene, e, pred, f"{title}; test {test}")
        written.append(save_figure(fig, Path(out) / f"predictions-{test}.png"))
        plt.close(fig)
    return written
