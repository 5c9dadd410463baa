"""How hard is a scene? Learnability numbers for its corner entry events.

``tasnsc learnability SCENE`` prints, for the corner entry events of the shared protocol:
the share of events arriving along each curb, the manoeuvre mix, constant velocity's accuracy,
the accuracy of the best single fixed heading (one turn angle from the approach heading, chosen
in hindsight over all events: a floor that a hedging predictor must beat), the commonest-answer
rate, and a simple classifier's cross-validated accuracy of the manoeuvre from the observed window
(logistic regression on the window's curbside positions and velocity). A scene whose classifier
accuracy is close to the commonest answer cannot rank predictors on direction.
"""

from __future__ import annotations

import numpy as np

from tasnsc.data.manoeuvres import MANOEUVRES, Manoeuvre
from tasnsc.data.scene import Scene
from tasnsc.evaluation.metrics import correct_paths
from tasnsc.evaluation.protocol import ProtocolConfig, Sample, entry_events

SWAP = {Manoeuvre.CROSS1: Manoeuvre.CROSS2, Manoeuvre.CROSS2: Manoeuvre.CROSS1, Manoeuvre.NONE: Manoeuvre.NONE}


def approach_curb(scene: Scene, s: Sample) -> int:
    """1 when the walker entered the corner zone over its curb-1 edge (it came along curb 1), else 2."""
    c = scene.corner(s.corner_id)
    q = c.frame.to_curb(s.obs[-2:])
    return 1 if q[0, 0] > c.zone or q[0, 0] - q[1, 0] > q[0, 1] - q[1, 1] else 2


def canonical_window(scene: Scene, s: Sample, curb: int, n_points: int = 6) -> np.ndarray:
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


def learnability(scene: Scene, cfg: ProtocolConfig | None = None, *, folds: int = 5, seed: int = 0) -> dict:
    """The learnability numbers of ``scene`` as a dict (percentages, counts)."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from tasnsc import ConstantVelocity
    from tasnsc.evaluation.evaluate import score_samples

    cfg = cfg or ProtocolConfig()
    scene = scene.resampled(0.1) if abs(scene.dt - 0.1) > 1e-9 else scene
    events, skipped = entry_events(scene, cfg)
    n = len(events)
    out = {"scene": scene.name, "n_events": n, "n_tracks": len({e.track_id for e in events}), "skipped": skipped}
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
    X = np.array([canonical_window(scene, e, c) for e, c in zip(events, curbs)])
    classes, counts = np.unique(canon, return_counts=True)
    k = int(min(folds, counts.min())) if len(classes) > 1 else 0
    if k >= 2:
        clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
        cv = StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)
        scores = cross_val_score(clf, X, canon, cv=cv)
        out["classifier_accuracy"] = float(100.0 * scores.mean())
        out["classifier_accuracy_sd"] = float(100.0 * scores.std())
        out["classifier_folds"] = k
    else:
        out["classifier_accuracy"] = float("nan")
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


def format_learnability(r: dict) -> str:
    if r.get("n_events", 0) == 0:
        return f"{r['scene']}: no corner entry events"
    cs = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["curb_share"].items())
    mix = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["manoeuvre_mix"].items())
    return (f"{r['scene']}: {r['n_events']} corner entry events ({r['n_tracks']} tracks)\n"
            f"  approach: {cs}\n  manoeuvres: {mix}\n"
            f"  constant velocity accuracy: {r['cv_accuracy']:.1f}%\n"
            f"  best fixed heading: {r['fixed_heading_accuracy']:.1f}% (turn {r['fixed_heading_turn_deg']:+.0f} deg)\n"
            f"  commonest manoeuvre: {r['commonest_answer']:.1f}%\n"
            f"  classifier of the manoeuvre from the observed window (logistic regression, k-fold CV): {_clf(r)}")


def learnability_markdown(results: dict[str, dict]) -> str:
    """One table row per scene (``{label: learnability(...)}``)."""
    lines = ["| scene | events | curb 1 / curb 2 | cross1 / cross2 / none | CV | best fixed heading | commonest | "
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
    if not np.isfinite(r.get("classifier_accuracy", float("nan"))):
        return "– (too few events of some manoeuvre for 2 folds)"
    return f"{r['classifier_accuracy']:.1f}% ({r['classifier_folds']} folds)"
