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


def figure(*args, **kw):
    """``plt.subplots`` with constrained layout (titles, colour bars and legends placed outside the
    axes get room of their own; ``tight_layout`` ignores the last two)."""
    plt = _mpl()
    return plt.subplots(*args, layout="constrained", **kw)


def outside_legend(fig, axes, *, last=(), fontsize: float = 8, **kw):
    """One legend for the whole figure, below the axes, of the labelled artists of ``axes``: each
    label once, in the order matplotlib lists them, those in ``last`` (reference lines) at the end;
    one row of up to six entries, else two or more rows. None when nothing is labelled."""
    handles: dict[str, object] = {}
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    if not handles:
        return None
    order = [lab for lab in handles if lab not in last] + [lab for lab in handles if lab in last]
    ncol = len(order) if len(order) <= 6 else -(-len(order) // (2 if len(order) <= 10 else 3))
    return fig.legend([handles[lab] for lab in order], order, loc="outside lower center", fontsize=fontsize,
                      ncol=ncol, frameon=False, **kw)


def layout_problems(fig) -> list[str]:
    """What keeps a figure from reading at a glance, one sentence each: a legend over an axes' data
    area, two texts whose boxes overlap or touch, an axis of a visible axes with tick labels but no label, a
    colouring (a collection or image coloured by values) without a colour bar. Draws the figure (on
    a new Agg canvas if it was closed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import Collection
    from matplotlib.image import AxesImage
    from matplotlib.text import Text

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    r = canvas.get_renderer()
    problems = []
    axes = [a for a in fig.axes if a.get_visible() and a.axison]
    ticks, texts = set(), []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            tol = 1e-9 * max(1.0, abs(hi - lo))
            for t in axis.get_major_ticks() + axis.get_minor_ticks():
                ticks.update((id(t.label1), id(t.label2)))
                if ax in axes and axis.get_visible() and lo - tol <= t.get_loc() <= hi + tol:
                    texts += [(f"tick label {lab.get_text()!r}", lab) for lab in (t.label1, t.label2)
                              if lab.get_visible() and lab.get_text()]
    for t in fig.findobj(Text):
        if id(t) in ticks or not t.get_visible() or not t.get_text().strip():
            continue
        if t.axes is not None and not t.axes.get_visible():
            continue
        texts.append((repr(t.get_text()[:40]), t))
    boxes = [(name, t.get_window_extent(r)) for name, t in texts]
    for i, (n1, b1) in enumerate(boxes):
        for n2, b2 in boxes[i + 1:]:
            if min(b1.x1, b2.x1) - max(b1.x0, b2.x0) > -1 and min(b1.y1, b2.y1) - max(b1.y0, b2.y0) > -1:
                problems.append(f"text {n1} overlaps text {n2}")  # or touches it: less than a pixel apart
    legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    for leg in legends:
        lb = leg.get_window_extent(r)
        for ax in axes:
            if not hasattr(ax, "_colorbar") and lb.overlaps(ax.get_window_extent(r)):
                problems.append(f"a legend lies over the data area of the axes titled {ax.get_title()!r}")
    barred = {id(m.norm) for a in fig.axes for m in a.collections + a.images if m.colorbar is not None}
    for ax in axes:
        if hasattr(ax, "_colorbar"):
            if not (ax.get_xlabel() or ax.get_ylabel()):
                problems.append("a colour bar has no label")
            continue
        for axis, label in ((ax.xaxis, ax.get_xlabel()), (ax.yaxis, ax.get_ylabel())):
            if not label and any(lab.get_text() for lab in axis.get_ticklabels()):
                problems.append(f"the {axis.axis_name} axis of the axes titled {ax.get_title()!r} has no label")
        for m in ax.collections + ax.images:
            if isinstance(m, (Collection, AxesImage)) and m.get_array() is not None and id(m.norm) not in barred:
                problems.append(f"a colouring in the axes titled {ax.get_title()!r} has no colour bar")
    return problems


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

    fig, ax = figure(figsize=(8, 8.3))
    draw_scene_background(ax, scene)
    for tr in scene.track_list[:max_tracks]:
        ax.plot(tr.xy[:, 0], tr.xy[:, 1], lw=0.4, alpha=0.35, color="#2a6f97", zorder=3)
    if events:
        ev, _ = entry_events(scene)
        if ev:
            pts = np.array([e.obs[-1] for e in ev])
            ax.scatter(pts[:, 0], pts[:, 1], s=6, color="#e76f51", zorder=6, label=f"corner entries ({len(ev)})")
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), fontsize=8, frameon=False)  # below x label
    ax.set_aspect("equal")
    ax.set_title(f"{scene.name}: {scene.tracks['track_id'].nunique()} tracks")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    out = save_figure(fig, out)
    plt.close(fig)
    return out
