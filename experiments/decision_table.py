"""The decision-event tables of the studies: one row per model and train/test case at one tau,
with the paired difference to constant velocity (95% bootstrap by track), the field's metrics,
the floors (best fixed manoeuvre and best fixed heading, over moving walkers) and n; below the
table, the smallest difference it can detect (the median half-width of the paired interval).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from tasnsc.evaluation.protocol import DECISION_TAUS_S

#: the taus (s) of the tables, as the keys of ``metrics.json`` ``decisions``
TAUS = tuple(f"{t:g}" for t in DECISION_TAUS_S)


def _f(v, fmt: str, scale: float = 1.0) -> str:
    ok = v is not None and not (isinstance(v, float) and not np.isfinite(v))
    return format(scale * v, fmt) if ok else "–"


def _delta(r, name: str, fmt: str) -> str:
    d, lo, hi = r[name], r[name + "_lo"], r[name + "_hi"]
    if not all(isinstance(v, (int, float)) and np.isfinite(v) for v in (d, lo, hi)):
        return "–"
    return f"{d:+{fmt}} [{lo:+{fmt}}, {hi:+{fmt}}]"


def decision_markdown(df: pd.DataFrame, tau: str, *, cases=("algorithm", "train", "test", "tr")) -> str:
    """The decision events at ``tau`` (s) of the table ``df`` (columns ``dec{tau}_*``, see
    :func:`experiments.results.decision_flat`) as markdown; per test scene the floors last."""
    p = f"dec{tau}_"
    head = (f"Decision events, tau = {tau} s (observation ends {tau} s before the walker commits; "
            "vs CV: paired difference to constant velocity on the same events, 95% bootstrap by track):\n\n"
            "| " + " | ".join(cases) + " | manoeuvre % | vs CV, points | top-1 % | moving: manoeuvre % (n) | "
            "minFDE6 m | vs CV, m | miss % | brier-minFDE | FDE m | n |")
    lines = [head, "|" + "|".join(["---"] * (len(cases) + 10)) + "|"]
    for i, (_, r) in enumerate(df.iterrows()):
        lines.append("| " + " | ".join(str(r[c]) for c in cases) + " | "
                     f"{_f(r[p + 'man'], '.1f')} | {_delta(r, p + 'd_man', '.1f')} | {_f(r[p + 'man_top1'], '.1f')} | "
                     f"{_f(r[p + 'moving_man'], '.1f')} ({int(r[p + 'moving_n'])}) | "
                     f"{_f(r[p + 'min_fde6'], '.2f')} | {_delta(r, p + 'd_min_fde6', '.2f')} | "
                     f"{_f(r[p + 'miss'], '.0f', 100)} | {_f(r[p + 'brier'], '.2f')} | {_f(r[p + 'fde'], '.2f')} | "
                     f"{int(r[p + 'n'])} |")
        if "test" in cases and (i + 1 == len(df) or df.iloc[i + 1]["test"] != r["test"]):
            head = r[p + "fixed_head"]
            label = "*best fixed manoeuvre*" + (f" (best fixed heading {head:.1f}% at 40 deg)"
                                                if isinstance(head, float) and np.isfinite(head) else "")
            cells = [label] + [str(r[c]) if c == "test" else "–" for c in cases[1:]]
            lines.append("| " + " | ".join(cells) + f" | – | – | – | {_f(r[p + 'fixed_man'], '.1f')} "
                         f"({int(r[p + 'moving_n'])}) | – | – | – | – | – | {int(r[p + 'n'])} |")
    half = [(r[p + "d_man_hi"] - r[p + "d_man_lo"]) / 2 for _, r in df.iterrows()
            if np.isfinite(r[p + "d_man_hi"] - r[p + "d_man_lo"]) and r[p + "d_man_hi"] > r[p + "d_man_lo"]]
    half_m = [(r[p + "d_min_fde6_hi"] - r[p + "d_min_fde6_lo"]) / 2 for _, r in df.iterrows()
              if np.isfinite(r[p + "d_min_fde6_hi"] - r[p + "d_min_fde6_lo"])
              and r[p + "d_min_fde6_hi"] > r[p + "d_min_fde6_lo"]]
    if half:
        lines.append("")
        lines.append(f"Smallest detectable difference to constant velocity (median half-width of the paired 95% "
                     f"interval): {np.median(half):.1f} points of manoeuvre accuracy"
                     + (f", {np.median(half_m):.2f} m of minFDE6" if half_m else "") + ".")
    return "\n".join(lines) + "\n"
