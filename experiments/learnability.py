"""How hard is a scene? Learnability numbers for its decision events (at each tau) and its corner
entry events (the paper's protocol).

For decision events (``decisions[tau]``): the manoeuvre mix, the commonest manoeuvre over moving
walkers (the best fixed manoeuvre), constant velocity's manoeuvre accuracy, and the classifier's
cross-validated accuracy of the manoeuvre from the observed window with its lift over the
commonest answer among the events it classifies (a manoeuvre with a single event is left out, as
it cannot be cross-validated) and its skill (:func:`skill`: the lift as a share of the largest the
manoeuvre mix allows): how readable the manoeuvre is tau seconds before the walker commits. A
classifier fitted on a few dozen events reads less than one fitted on hundreds: compare scenes of
very different sizes at matched sizes (:func:`experiments.realism_readability.readability_distance`).

``tasnsc learnability SCENE`` prints, for the corner entry events of the shared protocol:
the share of events arriving along each curb, the manoeuvre mix, constant velocity's accuracy,
the accuracy of the best single fixed heading (one turn angle from the approach heading, chosen
in hindsight over all events: a floor that a hedging predictor must beat), the commonest-answer
rate, and a simple classifier's cross-validated accuracy of the manoeuvre from the observed window
(logistic regression on the window's curbside positions and velocity). A scene whose classifier
accuracy is close to the commonest answer cannot rank predictors on direction.
"""

from __future__ import annotations

import math

import numpy as np

from tasnsc.data.manoeuvres import MANOEUVRES, Manoeuvre
from tasnsc.data.scene import Scene
from tasnsc.evaluation.metrics import correct_paths
from tasnsc.evaluation.protocol import DECISION_TAUS_S, ProtocolConfig, Sample, decision_events, entry_events

SWAP = {Manoeuvre.CROSS1: Manoeuvre.CROSS2, Manoeuvre.CROSS2: Manoeuvre.CROSS1, Manoeuvre.NONE: Manoeuvre.NONE}


def skill(accuracy: float, commonest: float) -> float | None:
    """The classifier's skill over the commonest answer, %: its lift as a share of the largest lift
    the manoeuvre mix allows, ``100 (accuracy - commonest) / (100 - commonest)`` (100: every event
    read right; 0: no better than always answering the commonest manoeuvre; negative: worse). The
    lift in points is capped by ``100 - commonest``, so lifts of scenes with different mixes are not
    comparable (a site whose events are 89% one manoeuvre lifts 11 points at most); the skill is.
    None when an input is missing or every event is the commonest manoeuvre."""
    if not (math.isfinite(accuracy) and math.isfinite(commonest)) or commonest >= 100.0:
        return None
    return round(100.0 * (accuracy - commonest) / (100.0 - commonest), 9) + 0.0  # no -0.0 from rounding


def approach_curb(scene: Scene, s: Sample) -> int:
    """1 when the walker entered the corner zone over its curb-1 edge (it came along curb 1), else 2."""
    c = scene.corner(s.corner_id)
    q = c.frame.to_curb(s.obs[-2:])
    return 1 if q[0, 0] > c.zone or q[0, 0] - q[1, 0] > q[0, 1] - q[1, 1] else 2


WINDOW_POINTS = 6  # positions of an observed window in the classifier's features
#: the classifier's features by cue (columns of :func:`canonical_window`): the path's shape (its
#: positions relative to the last one), the last position, and the velocity over the last second
CUES = {"shape": slice(0, 2 * WINDOW_POINTS), "position": slice(2 * WINDOW_POINTS, 2 * WINDOW_POINTS + 2),
        "velocity": slice(2 * WINDOW_POINTS + 2, 2 * WINDOW_POINTS + 4)}


def canonical_window(scene: Scene, s: Sample, curb: int, n_points: int = WINDOW_POINTS) -> np.ndarray:
    """Features of an observed window in the corner's curbside frame, mirrored so that every walker
    approaches along curb 1: ``n_points`` positions relative to the last one, the last position and
    the mean velocity over the last second."""
    c = scene.corner(s.corner_id)
    q = c.frame.to_curb(s.obs)
    if curb == 2:
        q = q[:, ::-1]
    idx = np.linspace(0, len(q) - 1, n_points).round().astype(int)
    k = max(1, int(round(1.0 / scene.dt)))
    v = (q[-1] - q[-1 - min(k, len(q) - 1)]) / (min(k, len(q) - 1) * scene.dt)
    return np.concatenate([(q[idx] - q[-1]).ravel(), q[-1], v])


def _turned(s: Sample, th_deg: float) -> np.ndarray:
    v = (s.obs[-1] - s.obs[-11]) / 10 if len(s.obs) > 10 else s.obs[-1] - s.obs[0]
    c, sn = np.cos(np.radians(th_deg)), np.sin(np.radians(th_deg))
    v = np.array([c * v[0] - sn * v[1], sn * v[0] + c * v[1]])
    n = len(s.future)
    return s.obs[-1] + np.arange(1, n + 1)[:, None] * v[None]


def _classifier(scene: Scene, events: list[Sample], curbs: np.ndarray, canon: np.ndarray, folds: int,
                seed: int, cues: bool = False) -> dict:
    """:func:`classify` of the events' observed windows (:func:`canonical_window`)."""
    return classify(window_design(scene, events, curbs), canon, folds, seed, cues=cues)


def window_design(scene: Scene, events: list[Sample], curbs: np.ndarray) -> np.ndarray:
    """The classifier's features of each event, ``(n, 4 + 2 * WINDOW_POINTS)``: :func:`canonical_window`."""
    if not events:
        return np.zeros((0, 2 * WINDOW_POINTS + 4))
    return np.array([canonical_window(scene, e, c) for e, c in zip(events, curbs)])


def classify(X: np.ndarray, canon: np.ndarray, folds: int = 5, seed: int = 0, cues: bool = False) -> dict:
    """Cross-validated accuracy (%) of a logistic regression of the (mirrored) manoeuvre ``canon``
    from the windows' features ``X`` (:func:`window_design`), with the commonest answer among the
    events it classifies (``classifier_commonest``, %). A manoeuvre with a single event cannot be
    cross-validated: its events are left out (``classifier_left_out``: {manoeuvre: events}) and the
    others classified. NaN when fewer than 2 manoeuvres, or fewer than 2 events of one, are left.
    ``cues``: also the accuracy of the same classifier on each cue of :data:`CUES` alone
    (``cue_accuracy``, %; the same folds), which tells what gives the manoeuvre away."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    classes, counts = np.unique(canon, return_counts=True)
    rare = classes[counts < 2]
    keep = ~np.isin(canon, rare)
    out: dict = {"classifier_left_out": {str(m): int(np.sum(canon == m)) for m in rare}}
    classes, counts = np.unique(canon[keep], return_counts=True)
    k = int(min(folds, counts.min())) if len(classes) > 1 else 0
    if k < 2:
        return {**out, "classifier_accuracy": float("nan"), "classifier_commonest": float("nan")}
    X = X[keep]
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
    cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)
    scores = cross_val_score(clf, X, canon[keep], cv=cv)
    if cues:
        out["cue_accuracy"] = {name: float(100.0 * cross_val_score(clf, X[:, cols], canon[keep], cv=cv).mean())
                               for name, cols in CUES.items()}
    return {**out, "classifier_accuracy": float(100.0 * scores.mean()),
            "classifier_accuracy_sd": float(100.0 * scores.std()), "classifier_folds": k,
            "classifier_commonest": float(100.0 * counts.max() / counts.sum())}


def protocol_scene(scene: Scene, dt: float = 0.1) -> Scene:
    """The scene as the evaluation sees it: resampled at ``dt`` (always, as ``evaluate`` resamples at
    the model's step), so that both count the same events."""
    return scene.resampled(dt)


def decision_learnability(scene: Scene, cfg: ProtocolConfig, tau: float, *, folds: int = 5, seed: int = 0,
                          cues: bool = False, design: bool = False) -> dict:
    """The learnability numbers of ``scene``'s decision events at ``tau`` s (``scene`` already at the
    protocol's step); ``cues``: also the classifier's accuracy on each cue alone (``cue_accuracy``);
    ``design``: also the classifier's inputs, ``(features, mirrored manoeuvres)`` (``design``; arrays,
    not for JSON)."""
    from tasnsc import ConstantVelocity
    from tasnsc.evaluation.evaluate import score_samples

    events, skipped = decision_events(scene, cfg, tau)
    out: dict = {"n_events": len(events), "n_tracks": len({e.track_id for e in events}),
                 "n_standing": sum(e.standing for e in events), "skipped": skipped}
    if not events:
        return out
    labels = np.array([e.label for e in events])
    out["manoeuvre_mix"] = {m: float(np.mean(labels == m)) for m in MANOEUVRES}
    moving = np.array([not e.standing for e in events])
    out["fixed_manoeuvre_accuracy"] = (float(100.0 * max(np.mean(labels[moving] == m) for m in MANOEUVRES))
                                       if moving.any() else float("nan"))
    rows, _, _ = score_samples(ConstantVelocity(), scene, events, zone=cfg.zone_m)
    out["cv_manoeuvre_accuracy"] = float(np.mean([r["manoeuvre_accuracy"] for r in rows]))
    curbs = np.array([approach_curb(scene, e) for e in events])
    canon = np.array([lab if c == 1 else SWAP[lab] for lab, c in zip(labels, curbs)])
    out["commonest_answer"] = float(100.0 * max(np.mean(canon == m) for m in MANOEUVRES))
    X = window_design(scene, events, curbs)
    out.update(classify(X, canon, folds, seed, cues=cues))
    out["classifier_lift"] = out["classifier_accuracy"] - out["classifier_commonest"]
    out["classifier_skill"] = skill(out["classifier_accuracy"], out["classifier_commonest"])
    if design:
        out["design"] = (X, canon)
    return out


def learnability(scene: Scene, cfg: ProtocolConfig | None = None, *, folds: int = 5, seed: int = 0,
                 taus=DECISION_TAUS_S) -> dict:
    """The learnability numbers of ``scene`` as a dict (percentages, counts): corner entry events at
    the top level (the paper's protocol), decision events under ``decisions`` keyed by tau (s)."""
    from tasnsc import ConstantVelocity
    from tasnsc.evaluation.evaluate import score_samples

    cfg = cfg or ProtocolConfig()
    scene = protocol_scene(scene)
    events, skipped = entry_events(scene, cfg)
    n = len(events)
    out = {"scene": scene.name, "n_events": n, "n_tracks": len({e.track_id for e in events}), "skipped": skipped}
    out["decisions"] = {f"{float(t):g}": decision_learnability(scene, cfg, float(t), folds=folds, seed=seed)
                        for t in taus}
    if n == 0:
        return out
    curbs = np.array([approach_curb(scene, e) for e in events])
    labels = np.array([e.label for e in events])
    out["curb_share"] = {f"curb{c}": float(np.mean(curbs == c)) for c in (1, 2)}
    out["manoeuvre_mix"] = {m: float(np.mean(labels == m)) for m in MANOEUVRES}
    rows, _, _ = score_samples(ConstantVelocity(), scene, events)
    out["cv_accuracy"] = float(np.mean([r["accuracy"] for r in rows]))
    # fixed heading: mirror curb-2 approaches so that one turn angle means the same manoeuvre
    fh, th = _fixed_heading_mirrored(scene, events, curbs)
    out["fixed_heading_accuracy"], out["fixed_heading_turn_deg"] = fh, th
    canon = np.array([lab if c == 1 else SWAP[lab] for lab, c in zip(labels, curbs)])
    out["commonest_answer"] = float(100.0 * max(np.mean(canon == m) for m in MANOEUVRES))
    out.update(_classifier(scene, events, curbs, canon, folds, seed))
    return out


def _fixed_heading_mirrored(scene: Scene, events: list[Sample], curbs: np.ndarray,
                            turns_deg=None) -> tuple[float, float]:
    """Best fixed turn (deg, from ``turns_deg``) with the turn's sign flipped for curb-2 approaches,
    so that "toward the road" means the same at both curbs (the curbside frames are right-handed for
    curb 1). One ``correct_paths`` call per event scores every turn at once. ``turns_deg`` defaults
    to every 5 deg from -180."""
    turns_deg = np.arange(-180, 180, 5) if turns_deg is None else np.asarray(turns_deg)
    ok = np.zeros((len(events), len(turns_deg)), bool)
    for i, (s, c) in enumerate(zip(events, curbs)):
        paths = np.stack([_turned(s, th if c == 1 else -th) for th in turns_deg])
        ok[i] = correct_paths(paths, s.future, s.obs[-1])
    acc = 100.0 * ok.mean(axis=0)
    j = int(np.argmax(acc))
    return float(acc[j]), float(turns_deg[j])


def _format_decisions(r: dict) -> str:
    lines = []
    for tau, d in r.get("decisions", {}).items():
        if not d.get("n_events"):
            lines.append(f"  tau {tau} s: no decision events")
            continue
        mix = ", ".join(f"{k} {100 * v:.0f}%" for k, v in d["manoeuvre_mix"].items())
        lift = d["classifier_lift"]
        lines.append(f"  tau {tau} s: {d['n_events']} decision events ({d['n_tracks']} tracks, {d['n_standing']} "
                     f"standing); {mix}; best fixed manoeuvre {d['fixed_manoeuvre_accuracy']:.1f}%; constant "
                     f"velocity {d['cv_manoeuvre_accuracy']:.1f}%; classifier {_clf(d)}"
                     + (f", lift {lift:+.1f} points" if np.isfinite(lift) else "")
                     + (f", skill {d['classifier_skill']:.0f}%" if d.get("classifier_skill") is not None else ""))
    return "\n".join(lines)


def format_learnability(r: dict) -> str:
    dec = _format_decisions(r)
    if r.get("n_events", 0) == 0:
        return f"{r['scene']}: decision events\n{dec}\n  no corner entry events"
    cs = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["curb_share"].items())
    mix = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["manoeuvre_mix"].items())
    return (f"{r['scene']}: decision events\n{dec}\n  corner entry events (the paper's protocol): "
            f"{r['n_events']} ({r['n_tracks']} tracks)\n"
            f"  approach: {cs}\n  manoeuvres: {mix}\n"
            f"  constant velocity accuracy: {r['cv_accuracy']:.1f}%\n"
            f"  best fixed heading: {r['fixed_heading_accuracy']:.1f}% (turn {r['fixed_heading_turn_deg']:+.0f} deg)\n"
            f"  commonest manoeuvre: {r['commonest_answer']:.1f}%\n"
            f"  classifier of the manoeuvre from the observed window (logistic regression, k-fold CV): {_clf(r)}")


def decision_learnability_markdown(results: dict[str, dict]) -> str:
    """One table row per scene and tau (``{label: learnability(...)}``): the decision events."""
    lines = ["| scene | tau s | events | standing | cross1 / cross2 / none | best fixed manoeuvre | CV manoeuvre | "
             "commonest | classifier (CV folds) | lift | skill |", "|" + "|".join(["---"] * 11) + "|"]
    for label, r in results.items():
        for tau, d in r.get("decisions", {}).items():
            if not d.get("n_events"):
                lines.append(f"| {label} | {tau} | 0 | – | – | – | – | – | – | – | – |")
                continue
            mx = d["manoeuvre_mix"]
            lift = d["classifier_lift"]
            lines.append(f"| {label} | {tau} | {d['n_events']} | {d['n_standing']} | {100 * mx['cross1']:.0f} / "
                         f"{100 * mx['cross2']:.0f} / {100 * mx['none']:.0f}% | {d['fixed_manoeuvre_accuracy']:.1f}% | "
                         f"{d['cv_manoeuvre_accuracy']:.1f}% | {d['commonest_answer']:.1f}% | {_clf(d)} | "
                         + (f"{lift:+.1f} |" if np.isfinite(lift) else "– |")
                         + (f" {d['classifier_skill']:.0f}% |" if d.get("classifier_skill") is not None else " – |"))
    return "\n".join(lines) + "\n"


def learnability_markdown(results: dict[str, dict]) -> str:
    """Decision events per tau, then one row per scene for corner entry events (``{label: learnability(...)}``)."""
    lines = ["Decision events:", "", decision_learnability_markdown(results).rstrip("\n"), "",
             "Corner entry events (the paper's protocol):", "",
             "| scene | events | curb 1 / curb 2 | cross1 / cross2 / none | CV | best fixed heading | commonest | "
             "classifier (CV folds) |", "|" + "|".join(["---"] * 8) + "|"]
    for label, r in results.items():
        if not r.get("n_events"):
            lines.append(f"| {label} | 0 | – | – | – | – | – | – |")
            continue
        cs, mx = r["curb_share"], r["manoeuvre_mix"]
        lines.append(f"| {label} | {r['n_events']} | {100 * cs['curb1']:.0f} / {100 * cs['curb2']:.0f}% | "
                     f"{100 * mx['cross1']:.0f} / {100 * mx['cross2']:.0f} / {100 * mx['none']:.0f}% | "
                     f"{r['cv_accuracy']:.1f}% | {r['fixed_heading_accuracy']:.1f}% | {r['commonest_answer']:.1f}% | "
                     f"{_clf(r)} |")
    return "\n".join(lines) + "\n"


def _clf(r: dict) -> str:
    left = ", ".join(f"{m} {n}" for m, n in r.get("classifier_left_out", {}).items())
    if not np.isfinite(r.get("classifier_accuracy", float("nan"))):
        return "– (too few events of some manoeuvre for 2 folds)"
    return (f"{r['classifier_accuracy']:.1f}% ({r['classifier_folds']} folds"
            + (f"; left out, a single event: {left})" if left else ")"))
