"""``fidelity.png``: each model's simulated score against its real one, intervals as bars, the diagonal."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _short(name: str) -> str:
    """A legend name: a plugin (``module.path:Class`` or ``path/file.py:Class``) by its class."""
    return f"{name.rpartition(':')[2]} (plugin)" if ":" in name else name


def fidelity_figure(res: dict, path: Path) -> Path:
    """The picture of a fidelity result (``fidelity.json`` content), written atomically to ``path``."""
    import matplotlib.pyplot as plt

    from tasnsc.data.files import atomic_path

    fig = build_figure(res)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png", bbox_inches="tight")
    plt.close(fig)
    return path


def build_figure(res: dict):
    """The matplotlib figure of :func:`fidelity_figure`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .fidelity_stats import MEASURES
    from .palette import model_colour

    label, higher = MEASURES[res["measure"]]
    fig, ax = plt.subplots(figsize=(8.4, 5.0), layout="constrained")
    lo_hi: list[float] = []
    for name, m in res["models"].items():
        if m["sim"] is None or m["real"] is None:
            continue
        xe = np.array([[m["sim"] - (m["sim_ci"][0] if m["sim_ci"][0] is not None else m["sim"])],
                       [(m["sim_ci"][1] if m["sim_ci"][1] is not None else m["sim"]) - m["sim"]]])
        ye = np.array([[m["real"] - (m["real_ci"][0] if m["real_ci"][0] is not None else m["real"])],
                       [(m["real_ci"][1] if m["real_ci"][1] is not None else m["real"]) - m["real"]]])
        ax.errorbar(m["sim"], m["real"], xerr=xe, yerr=ye, fmt="o", ms=7, capsize=3, color=model_colour(name),
                    label=f"{_short(name)} (sim #{m['sim_rank']:g}, real #{m['real_rank']:g})")
        lo_hi += [m["sim"] - xe[0, 0], m["sim"] + xe[1, 0], m["real"] - ye[0, 0], m["real"] + ye[1, 0]]
    if lo_hi:
        lo, hi = min(lo_hi), max(lo_hi)
        pad = 0.05 * (hi - lo or 1.0)
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.6", ls="--", lw=1, label="sim = real")
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"simulation: {label}")
    ax.set_ylabel(f"real sites: {label}")

    def f(v):
        return "–" if v is None else f"{v:+.2f}"

    ax.set_title(f"tau = {res['tau']:g} s ({'higher' if higher else 'lower'} is better): Spearman {f(res['spearman'])} "
                 f"[{f(res['spearman_ci'][0])}, {f(res['spearman_ci'][1])}]", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.03, 1.0), fontsize=8, frameon=False, borderaxespad=0.0)
    return fig
