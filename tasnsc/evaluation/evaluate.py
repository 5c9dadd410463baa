"""Evaluate a fitted predictor on a scene with the shared protocol.

Decision events are the headline figures, under ``decisions`` keyed by tau in seconds (``"1"``,
``"2"``, ``"3"``), each block with its paired difference to constant velocity on the same samples
(``delta_vs_cv``: ``[d, lo, hi]``, a 95% bootstrap by track) and again without standing walkers
(``moving``). Corner entry events (the paper's protocol) stay at the top level, sliding windows
under ``windows``. Time per prediction is measured by single ``predict`` calls on corner events.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..data.motion import extrapolate
from ..data.scene import Scene
from .intervals import bootstrap_by_track
from .metrics import aggregate, bootstrap_interval, fixed_heading_accuracy, fixed_manoeuvre_accuracy, sample_metrics
from .protocol import DECISION_TAUS_S, ProtocolConfig, Sample, decision_events, entry_events, sliding_windows

if TYPE_CHECKING:  # the evaluation needs only predict_batch (any predictor, plugins included)
    from ..predictors.base import Predictor


def _manoeuvre_context(scene: Scene, s: Sample, zone: float | None) -> dict:
    """What the manoeuvre metrics need of a decision event (its true corner, label and zone);
    nothing for other samples, whose labels follow the paper's protocol (NaN manoeuvre metrics).
    """
    if s.kind != "decision":
        return {}
    return {"corner": scene.corner(s.corner_id), "label": s.label, "zone": zone}


def score_samples(model: Predictor, scene: Scene, samples: list[Sample], *, timed: bool = False,
                  batch: int = 256, model_corners: dict | None = None,
                  zone: float | None = None) -> tuple[list[dict], list[float], list]:
    """Per-sample metric rows, per-call latencies (s) when ``timed``, and the predictions.

    ``model_corners`` (corner id -> Corner) replaces the corners the *model* is given, while the
    samples stay those of the true corners: how a curb-prior error alone moves the numbers.
    """
    rows, lat, preds = [], [], []
    for start in range(0, len(samples), 1 if timed else batch):
        chunk = samples[start:start + (1 if timed else batch)]
        corners = [model_corners[s.corner_id] if model_corners else scene.corner(s.corner_id) for s in chunk]
        t0 = time.perf_counter()
        out = model.predict_batch([s.obs for s in chunk], corners, [s.signal for s in chunk])
        lat.append(time.perf_counter() - t0)
        for s, p in zip(chunk, out):
            rows.append(sample_metrics(p.paths, p.weights, s.future, s.obs[-1], scene.dt,
                                       **_manoeuvre_context(scene, s, zone)))
            preds.append(p)
    return rows, lat, preds


#: the fields of a decision block, in order (``metrics.json`` ``decisions[tau]``)
DECISION_FIELDS = ("n_samples", "n_tracks", "manoeuvre_accuracy", "manoeuvre_top1", "accuracy", "ade", "fde",
                   "min_ade_6", "min_fde_6", "miss_rate_2m", "brier_min_fde", "nll_5s", "fallback_share",
                   "fixed_manoeuvre_accuracy", "fixed_heading_accuracy")
#: the metrics whose paired difference to constant velocity every decision block states
DELTA_METRICS = ("manoeuvre_accuracy", "min_fde_6", "fde")


def _decision_block(rows: list[dict], cv_rows: list[dict], samples: list[Sample], preds: list, *,
                    seed: int) -> dict:
    """One decision block over ``samples``: the metrics, the floors over moving walkers, and the
    paired difference to constant velocity by track (``delta_vs_cv``).
    """
    agg = aggregate(rows, [s.label for s in samples])
    out: dict = {k: agg.get(k) for k in DECISION_FIELDS if k in agg}
    out["n_samples"] = len(samples)
    out["n_tracks"] = len({s.track_id for s in samples})
    out["fallback_share"] = float(np.mean([p.fallback for p in preds])) if preds else 0.0
    moving = [s for s in samples if not s.standing]
    out["fixed_manoeuvre_accuracy"] = fixed_manoeuvre_accuracy([s.label for s in moving])[0]
    out["fixed_heading_accuracy"] = fixed_heading_accuracy([s.obs for s in moving], [s.future for s in moving])[0]
    out["n_standing"] = len(samples) - len(moving)
    out["per_manoeuvre"] = agg.get("per_manoeuvre", {})
    tracks = [s.track_id for s in samples]
    delta = {}
    for k in DELTA_METRICS:
        d = np.array([r[k] - c[k] for r, c in zip(rows, cv_rows)], float)
        ok = np.isfinite(d)
        lo, hi = bootstrap_by_track(d[ok], np.asarray(tracks)[ok], seed=seed)
        delta[k] = [float(d[ok].mean()) if ok.any() else float("nan"), lo, hi]
    out["delta_vs_cv"] = delta
    return out


def evaluate_decisions(model, scene: Scene, cfg: ProtocolConfig, taus=DECISION_TAUS_S, *, seed: int = 0,
                       model_corners: dict | None = None, keep_samples: bool = False) -> dict:
    """The ``decisions`` blocks of ``metrics.json``: for each tau (s) the decision events of
    ``scene`` (resampled at the model's dt), all of them and those whose walker moves (``moving``),
    each with its paired difference to constant velocity on the same samples.
    """
    horizon_s = getattr(model, "horizon_s", cfg.fut_s)
    out = {}
    for tau in taus:
        events, skipped = decision_events(scene, cfg, float(tau))
        rows, _, preds = score_samples(model, scene, events, model_corners=model_corners, zone=cfg.zone_m)
        cv_rows = [sample_metrics(extrapolate(s.obs, horizon_s, scene.dt)[None], np.ones(1), s.future, s.obs[-1],
                                  scene.dt, **_manoeuvre_context(scene, s, cfg.zone_m)) for s in events]
        block = _decision_block(rows, cv_rows, events, preds, seed=seed)
        moving = [i for i, s in enumerate(events) if not s.standing]
        block["moving"] = _decision_block([rows[i] for i in moving], [cv_rows[i] for i in moving],
                                          [events[i] for i in moving], [preds[i] for i in moving], seed=seed)
        block["skipped"] = skipped
        if keep_samples:
            block["samples"] = {k: [r[k] for r in rows]
                                for k in DELTA_METRICS + ("miss_rate_2m", "manoeuvre_top1", "brier_min_fde")}
            block["samples"].update({f"cv_{k}": [r[k] for r in cv_rows] for k in DELTA_METRICS})
            block["samples"].update({"track": [s.track_id for s in events], "label": [s.label for s in events],
                                     "standing": [bool(s.standing) for s in events]})
        out[f"{float(tau):g}"] = block
    return out


def evaluate(model: Predictor, scene: Scene, cfg: ProtocolConfig | None = None, *,
             windows: bool = True, max_windows: int | None = 2000, seed: int = 0,
             keep_samples: bool = False, model_corners: dict | None = None, taus=DECISION_TAUS_S) -> dict:
    """``metrics.json`` content for ``model`` on ``scene`` (already restricted to its test tracks).

    ``model_corners``: corners given to the model instead of the scene's (see :func:`score_samples`);
    ``taus``: the decision events' times before the decision (s; empty: none).
    """
    cfg = cfg or ProtocolConfig()
    scene = scene.resampled(getattr(model, "dt", scene.dt))
    events, skipped = entry_events(scene, cfg)
    rows, lat, preds = score_samples(model, scene, events, timed=True, model_corners=model_corners)
    out = aggregate(rows, [s.label for s in events])
    out["fallback_share"] = float(np.mean([p.fallback for p in preds])) if preds else 0.0
    out["fixed_heading_accuracy"], out["fixed_heading_deg"] = fixed_heading_accuracy(
        [s.obs for s in events], [s.future for s in events])
    out["accuracy_ci95"] = list(bootstrap_interval([r["accuracy"] for r in rows], seed=seed))
    out["median_predict_s"] = float(np.median(lat)) if lat else float("nan")
    out["skipped"] = skipped
    out["decisions"] = evaluate_decisions(model, scene, cfg, taus, seed=seed, model_corners=model_corners,
                                          keep_samples=keep_samples)
    if keep_samples:  # per-event rows, for pooled intervals across seeds
        out["samples"] = {"accuracy": [r["accuracy"] for r in rows], "mhd": [r["mhd"] for r in rows],
                          "ade": [r["ade"] for r in rows], "fde": [r["fde"] for r in rows],
                          "label": [s.label for s in events], "corner": [s.corner_id for s in events],
                          "track": [s.track_id for s in events]}
    if windows:
        win = sliding_windows(scene, cfg)
        if max_windows is not None and len(win) > max_windows:
            rng = np.random.default_rng(seed)
            win = [win[i] for i in sorted(rng.choice(len(win), max_windows, replace=False))]
        wrows, _, wpreds = score_samples(model, scene, win, model_corners=model_corners)
        out["windows"] = aggregate(wrows, [s.label for s in win])
        out["windows"]["fallback_share"] = float(np.mean([p.fallback for p in wpreds])) if wpreds else 0.0
        out["windows"]["fixed_heading_accuracy"], out["windows"]["fixed_heading_deg"] = fixed_heading_accuracy(
            [s.obs for s in win], [s.future for s in win])
        out["windows"]["n_tracks"] = len({s.track_id for s in win})
        if keep_samples:  # per-window rows with their tracks, for intervals by track (tasnsc.evaluation.intervals)
            out["windows"]["samples"] = {k: [r[k] for r in wrows]
                                         for k in ("accuracy", "top1", "mhd", "ade", "fde", "nll_5s")}
            out["windows"]["samples"].update({"track": [s.track_id for s in win], "label": [s.label for s in win],
                                              "fallback": [bool(p.fallback) for p in wpreds]})
    return out
