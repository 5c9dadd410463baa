"""Evaluate a fitted predictor on a scene with the shared protocol.

Corner entry events are the headline figures; sliding windows are reported beside them under
``windows``. Time per prediction is measured by single ``predict`` calls on corner events.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..data.scene import Scene
from .metrics import aggregate, bootstrap_interval, fixed_heading_accuracy, sample_metrics
from .protocol import ProtocolConfig, Sample, entry_events, sliding_windows

if TYPE_CHECKING:  # the evaluation needs only predict_batch (any predictor, plugins included)
    from ..predictors.base import Predictor


def score_samples(model: Predictor, scene: Scene, samples: list[Sample], *, timed: bool = False,
                  batch: int = 256, model_corners: dict | None = None) -> tuple[list[dict], list[float], list]:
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
            rows.append(sample_metrics(p.paths, p.weights, s.future, s.obs[-1], scene.dt))
            preds.append(p)
    return rows, lat, preds


def evaluate(model: Predictor, scene: Scene, cfg: ProtocolConfig | None = None, *,
             windows: bool = True, max_windows: int | None = 2000, seed: int = 0,
             keep_samples: bool = False, model_corners: dict | None = None) -> dict:
    """``metrics.json`` content for ``model`` on ``scene`` (already restricted to its test tracks).

    ``model_corners``: corners given to the model instead of the scene's (see :func:`score_samples`).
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
