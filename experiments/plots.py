"""Pictures: a scene's tracks over its outline and crosswalks, and prediction examples."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_scene_background(ax, scene, *, frames: bool = True) -> None:
    """Curbs, crosswalks and corner frames of ``scene`` on ``ax``."""
    for line in scene.meta.get("outline", []):
        pts = np.asarray(line)
        ax.plot(pts[:, 0], pts[:, 1], color="0.25", lw=1.2, zorder=2)
    for x in scene.crossings:
        if x.polygon is not None:
            poly = np.asarray(x.polygon)
            ax.fill(poly[:, 0], poly[:, 1], color="#f2c14e", alpha=0.45, zorder=1)
        c = np.asarray(x.centreline)
        ax.plot(c[:, 0], c[:, 1], color="#b8860b", lw=0.8, ls="--", zorder=1)
    for c in scene.corners:
        p = np.asarray(c.point)
        if not scene.meta.get("outline"):
            for u in (c.curb1, c.curb2):
                q = p + 12 * np.asarray(u)
                ax.plot([p[0], q[0]], [p[1], q[1]], color="0.25", lw=1.2, zorder=2)
        if frames:
            for u, col in ((c.curb1, "#d62728"), (c.curb2, "#1f77b4")):
                ax.annotate("", xy=p + 4 * np.asarray(u), xytext=p,
                            arrowprops=dict(arrowstyle="->", color=col, lw=1.5), zorder=4)
            ax.text(*(p + 1.5 * (np.asarray(c.curb1) + np.asarray(c.curb2))), f"{c.id}\n{c.frame.angle_deg:.0f}°",
                    fontsize=7, zorder=5)


def save_figure(fig, out: Path, dpi: int = 110) -> Path:
    """Write a figure atomically (temporary name, then rename)."""
    from tasnsc.data.files import atomic_path

    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    return out


def plot_scene(scene, out: Path, *, max_tracks: int = 400, events: bool = True) -> Path:
    """Tracks over the outline, crosswalks and corner frames; corner entry points marked."""
    plt = _mpl()
    from tasnsc import entry_events

    fig, ax = plt.subplots(figsize=(8, 8))
    draw_scene_background(ax, scene)
    for tr in scene.track_list[:max_tracks]:
        ax.plot(tr.xy[:, 0], tr.xy[:, 1], lw=0.4, alpha=0.35, color="#2a6f97", zorder=3)
    if events:
        ev, _ = entry_events(scene)
        if ev:
            pts = np.array([e.obs[-1] for e in ev])
            ax.scatter(pts[:, 0], pts[:, 1], s=6, color="#e76f51", zorder=6, label=f"corner entries ({len(ev)})")
            ax.legend(loc="upper right", fontsize=8)
    ax.set_aspect("equal")
    ax.set_title(f"{scene.name}: {scene.tracks['track_id'].nunique()} tracks")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    out = save_figure(fig, out)
    plt.close(fig)
    return out
