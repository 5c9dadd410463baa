"""Readability in the realism report (:mod:`experiments.realism`): how well a classifier reads the
manoeuvre from the observed window tau seconds before each decision, as a skill over the commonest
answer (:func:`skill`), compared between two scenes at matched numbers of decision events
(:func:`readability_distance`), with each cue's own skill (what gives the route away).
"""

from __future__ import annotations

import math

import numpy as np

from tasnsc.data.scene import Scene
from tasnsc.evaluation.protocol import ProtocolConfig

from .learnability import CUES, classify, decision_learnability, protocol_scene, skill

READABILITY_TAUS_S = (1.0, 2.0, 3.0)
MATCH_DRAWS = 20  # readability of the scene with more events: random subsets of the other's size
MATCH_SEED = 0


def readability(scene: Scene) -> dict[str, tuple[float | None, int, dict]]:
    """``readability_tau{t}``: (classifier skill in %, number of decision events, detail) at each tau
    of ``READABILITY_TAUS_S``; detail: the classifier's ``accuracy``, the ``commonest`` answer (%), the
    ``lift`` (points) of :func:`experiments.learnability.decision_learnability`, ``cues``: the
    skill of the classifier on each cue alone (:data:`experiments.learnability.CUES`: the path's
    shape, the last position, the velocity), which says what gives the route away, and ``_design``:
    the classifier's inputs (for :func:`readability_distance`; not for JSON). The skill is None
    when there are too few events (no events, or some manoeuvre with fewer than 2: no accuracy)."""
    ps, cfg = protocol_scene(scene), ProtocolConfig()
    out: dict[str, tuple[float | None, int, dict]] = {}
    for t in READABILITY_TAUS_S:
        r = decision_learnability(ps, cfg, t, cues=True, design=True)
        acc, common = (float(r.get(k, math.nan)) for k in ("classifier_accuracy", "classifier_commonest"))
        value = skill(acc, common)
        detail = {} if value is None else {
            "accuracy": acc, "commonest": common, "lift": acc - common,
            "cues": {k: skill(a, common) for k, a in r.get("cue_accuracy", {}).items()}, "_design": r["design"]}
        out[f"readability_tau{t:g}"] = (value, int(r.get("n_events", 0)), detail)
    return out


def subsampled_skill(design: tuple[np.ndarray, np.ndarray], n: int, draws: int = MATCH_DRAWS,
                     seed: int = MATCH_SEED) -> tuple[float | None, float | None]:
    """Mean and sd of the classifier's skill over ``draws`` seeded random subsets of ``n`` of the
    events of ``design`` (features, mirrored manoeuvres); a subset that cannot be classified (fewer
    than 2 manoeuvres with 2 events each) is skipped; (None, None) when none can."""
    X, y = design
    rng = np.random.default_rng(seed)
    vals = []
    for _ in range(draws):
        idx = np.sort(rng.choice(len(y), n, replace=False))
        r = classify(X[idx], y[idx])
        v = skill(r["classifier_accuracy"], r["classifier_commonest"])
        if v is not None:
            vals.append(v)
    return (float(np.mean(vals)), float(np.std(vals))) if vals else (None, None)


def readability_distance(a: tuple[float | None, dict], b: tuple[float | None, dict]) -> tuple[float | None, dict]:
    """The distance between two scenes' readabilities, each ``(skill, detail)`` (:func:`readability`),
    compared at the smaller one's number of decision events: the scene with more is subsampled to it
    (the mean skill of :func:`subsampled_skill`). A classifier fitted on a few dozen events reads less
    than one fitted on hundreds (the simulated walkers of the results scene: skill 95% at tau = 3 s on
    498 events, 70% on 23), so skills from samples of different sizes compare the sizes as much as
    the walkers. Also what was compared (``n``, the subsampled scene ``"a"`` or ``"b"``, its mean
    ``skill`` and ``sd``; empty when the counts are equal). None when either has no skill."""
    (va, da), (vb, db) = a, b
    if va is None or vb is None or "_design" not in da or "_design" not in db:
        return None, {}
    na, nb = len(da["_design"][1]), len(db["_design"][1])
    if na == nb:
        return abs(va - vb), {}
    which, small, big, n = ("a", vb, da, nb) if na > nb else ("b", va, db, na)
    mean, sd = subsampled_skill(big["_design"], n)
    info = {"n": n, "subsampled": which, "skill": mean, "sd": sd, "draws": MATCH_DRAWS}
    return (None if mean is None else abs(mean - small)), info


def matched_markdown(rep: dict) -> str:
    """Which readabilities were compared at a matched event count, and what the subsampled scene read."""
    lines = []
    for k, row in rep["features"].items():
        for m in row.get("matched", {}).values():
            a, b = m["scenes"]
            big = a if m["subsampled"] == "a" else b
            got = "–" if m["skill"] is None else f"{m['skill']:.0f}% (sd {m['sd']:.0f})"
            lines.append(f"`{k}` {a}-{b}: {big} at {m['n']} events {got}")
    if not lines:
        return ""
    return ("\nReadability distances compare two scenes at the smaller one's number of decision events: the "
            f"other is read on random subsets of that many (the mean of {MATCH_DRAWS} seeded draws), as a "
            "classifier fitted on a few dozen events reads less than one fitted on hundreds. "
            + "; ".join(lines) + ".\n")


def cues_markdown(rep: dict) -> str:
    """What gives the route away: each scene's readability skill from all cues and from each alone."""
    rows = {k: row for k, row in rep["features"].items() if row.get("detail")}
    scenes = ["sim", *rep["real"]]
    if not any(row["detail"].get(n) for row in rows.values() for n in scenes):
        return ""
    cues = list(CUES)
    lines = ["", "Readability by cue (skill %: all cues / " + " / ".join(cues) + " alone; the classifier on the "
             "path's shape, the last position or the velocity over the last second alone):", "",
             "| feature | " + " | ".join(f"sim {rep['sim']}" if n == "sim" else n for n in scenes) + " |",
             "|" + "|".join(["---"] * (len(scenes) + 1)) + "|"]
    for k, row in rows.items():
        cells = []
        for n in scenes:
            d = row["detail"].get(n) or {}
            vals = [row["sim"] if n == "sim" else row["real"].get(n)] + [d.get("cues", {}).get(c) for c in cues]
            cells.append(" / ".join("–" if x is None else f"{x:.0f}" for x in vals) if d else "–")
        lines.append(f"| `{k}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
