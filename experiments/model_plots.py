"""Pictures of a learned pattern model (``tasnsc plot-model``): what it learned, and why a transfer
works or fails.

- ``primitives.png``: the ASNSC atoms as arrows over the learning grid (curbside coordinates for
  TASNSC, the scene frame for ASNSC), as in the paper's Figure 2, and the transition counts;
- ``patterns.png``: the GP mean flow of each motion pattern where it has support;
- ``frames.png`` (with a scene): the same walkers in the world frame and in one corner's
  curbside frame side by side (the paper's Figures 5-6).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import _mpl


def _axes_labels(ax, curbside: bool, adjustable: str = "datalim"):
    """Axis labels and equal scales; ``datalim`` (the grid panels) widens the shorter data range to
    fill the panel rather than shrinking the panel to a sliver, whose tick labels would collide."""
    if curbside:
        ax.axhline(0, color="#d62728", lw=1)
        ax.axvline(0, color="#1f77b4", lw=1)
        ax.set_xlabel("x' along curb 1 (m)")
        ax.set_ylabel("y' along curb 2 (m)")
    else:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable=adjustable)


def plot_primitives(model, path: Path, *, max_atoms: int = 16) -> Path:
    """The first ``max_atoms`` atoms as heading arrows coloured by the magnitude channel (one colour
    scale and bar for all of them), and the transition counts."""
    from matplotlib.colors import Normalize

    from .plots import figure, save_figure

    plt = _mpl()
    g = model.grid_
    G = g.nx * g.ny
    K = min(len(model.atoms_), max_atoms)
    cols = 4
    rows = int(np.ceil((K + 1) / cols))
    fig, axes = figure(rows, cols, figsize=(4 * cols, 3.8 * rows + 0.4), squeeze=False)
    xs = g.x0 + g.cell * (np.arange(g.nx) + 0.5)
    ys = g.y0 + g.cell * (np.arange(g.ny) + 0.5)
    X, Y = np.meshgrid(xs, ys)
    curb = model.learning_frame.curbside
    uses = model.transitions_.sum(axis=0) + model.transitions_.sum(axis=1)
    atoms = np.asarray(model.atoms_)[:K]
    norm = Normalize(0.0, max(float(np.max(atoms[:, 2 * G:3 * G], initial=0.0)), 1e-12))
    step = max(1, int(round(1.0 / g.cell)))
    # one arrow scale for all panels: the longest heading vector spans 2.5 arrow spacings
    longest = max(float(np.max(np.hypot(atoms[:, :G], atoms[:, G:2 * G]), initial=0.0)), 1e-12)
    quiver = None
    for k in range(K):
        ax = axes.flat[k]
        hx, hy, m = (atoms[k, i * G:(i + 1) * G].reshape(g.ny, g.nx) for i in range(3))
        show = m > 0.05 * max(m.max(), 1e-12)
        sel = show[::step, ::step]
        quiver = ax.quiver(X[::step, ::step][sel], Y[::step, ::step][sel], hx[::step, ::step][sel],
                           hy[::step, ::step][sel], m[::step, ::step][sel], cmap="viridis", norm=norm,
                           angles="xy", scale_units="xy", scale=longest / (2.5 * step * g.cell), width=0.004)
        ax.set_title(f"atom {k} ({int(uses[k])} transitions)", fontsize=9)
        _axes_labels(ax, curb)
    ax = axes.flat[K]
    im = ax.imshow(model.transitions_[:K, :K], cmap="Greys", origin="upper")
    ax.set_title("transitions: atom i (row) -> atom j (column)", fontsize=9)
    ax.set_xlabel("to atom j")
    ax.set_ylabel("from atom i")
    fig.colorbar(im, ax=ax, label="trajectories")
    for a in list(axes.flat)[K + 1:]:
        a.axis("off")
    if quiver is not None:
        fig.colorbar(quiver, ax=axes.ravel().tolist(), label="atom magnitude channel m (unitless)", shrink=0.6)
    fig.suptitle(f"{type(model).__name__}: {len(model.atoms_)} motion primitives (arrows: mean heading, colour: "
                 f"magnitude) over the {'curbside' if curb else 'scene'} grid", fontsize=11)
    out = save_figure(fig, path)
    plt.close(fig)
    return out


def plot_patterns(model, path: Path, *, max_patterns: int = 16, cell: float = 1.0) -> Path:
    """The GP mean flow of the ``max_patterns`` most common patterns where they have support, arrows
    coloured by speed (one colour scale and bar for all of them)."""
    from matplotlib.colors import Normalize

    from .plots import figure, save_figure

    plt = _mpl()
    g = model.grid_
    xs = g.x0 + cell * (np.arange(int(g.nx * g.cell / cell)) + 0.5)
    ys = g.y0 + cell * (np.arange(int(g.ny * g.cell / cell)) + 0.5)
    X, Y = np.meshgrid(xs, ys)
    q = np.stack([X.ravel(), Y.ravel()], axis=1)
    P = min(len(model.patterns_), max_patterns)
    order = np.argsort(-model.log_prior_)[:P]
    cols = 4
    rows = int(np.ceil(P / cols))
    fig, axes = figure(rows, cols, figsize=(4 * cols, 3.8 * rows + 0.4), squeeze=False)
    curb = model.learning_frame.curbside
    d = model.fields_.X.shape[2]
    flows = []
    for p in order:
        z = np.concatenate([q, np.zeros((len(q), d - 2))], axis=1) if d > 2 else q
        v, support = model.fields_.gather(np.full(len(q), p)).mean_and_support(z)
        ok = support >= model.support_threshold
        flows.append((q[ok], v[ok], np.hypot(v[ok, 0], v[ok, 1])))
    norm = Normalize(0.0, max([float(sp.max(initial=0.0)) for _, _, sp in flows] + [1e-12]))
    quiver = None
    for ax, p, (pts, v, sp) in zip(axes.flat, order, flows):
        # one arrow scale for all panels: the fastest flow spans 1.4 cells
        quiver = ax.quiver(pts[:, 0], pts[:, 1], v[:, 0], v[:, 1], sp, cmap="plasma", norm=norm, angles="xy",
                           scale_units="xy", scale=norm.vmax / (1.4 * cell), width=0.004)
        i, j = model.patterns_[p]
        ax.set_title(f"pattern {i} -> {j}, prior {np.exp(model.log_prior_[p]):.2f}", fontsize=9)
        _axes_labels(ax, curb)
    for a in list(axes.flat)[P:]:
        a.axis("off")
    if quiver is not None:
        fig.colorbar(quiver, ax=axes.ravel().tolist(), label="speed of the mean flow (m/s)", shrink=0.6)
    fig.suptitle(f"{type(model).__name__}: GP mean flow (m/s, colour: speed) of the {P} most common motion "
                 "patterns, where they have support", fontsize=11)
    out = save_figure(fig, path)
    plt.close(fig)
    return out


def plot_frames(scene, path: Path, *, corner_id: str | None = None, max_tracks: int = 150, seed: int = 0) -> Path:
    """The same walkers in the world frame (left) and in one corner's curbside frame (right)."""
    from .plots import figure, outside_legend, save_figure

    plt = _mpl()
    corner = scene.corner(corner_id) if corner_id else scene.corners[0]
    tracks = scene.track_list
    rng = np.random.default_rng(seed)
    if len(tracks) > max_tracks:
        tracks = [tracks[i] for i in sorted(rng.choice(len(tracks), max_tracks, replace=False))]
    fig, (a1, a2) = figure(1, 2, figsize=(12, 6.2))
    f = corner.frame
    for tr in tracks:
        q = f.to_curb(tr.xy)
        near = (np.abs(q) < 25).all(axis=1)
        if not near.any():
            continue
        a1.plot(tr.xy[near, 0], tr.xy[near, 1], lw=0.6, alpha=0.6)
        a2.plot(q[near, 0], q[near, 1], lw=0.6, alpha=0.6)
    p = np.asarray(corner.point)
    for vec, col, lab in ((corner.curb1, "#d62728", "curb 1"), (corner.curb2, "#1f77b4", "curb 2")):
        a1.plot(*np.stack([p, p + 15 * np.asarray(vec)]).T, color=col, lw=2.5, label=lab)
    a1.set_title(f"{scene.name}: walkers near corner {corner.id}\nin the world frame ({f.angle_deg:.0f} deg corner)")
    a1.set_xlabel("x (m)")
    a1.set_ylabel("y (m)")
    a1.set_aspect("equal")
    a2.set_title(f"the same walkers\nin corner {corner.id}'s curbside frame")
    _axes_labels(a2, True, adjustable="box")
    a2.set_xlim(-25, 25)
    a2.set_ylim(-25, 25)
    outside_legend(fig, [a1])
    out = save_figure(fig, path)
    plt.close(fig)
    return out


def plot_model(model, out: Path, scene=None, corner_id: str | None = None) -> list[Path]:
    if not hasattr(model, "atoms_"):
        raise ValueError(f"plot-model: a {type(model).__name__} has no motion primitives to draw; expected a "
                         "TASNSC or ASNSC model file")
    out = Path(out)
    written = [plot_primitives(model, out / "primitives.png"), plot_patterns(model, out / "patterns.png")]
    if scene is not None:
        written.append(plot_frames(scene, out / "frames.png", corner_id=corner_id))
    return written
