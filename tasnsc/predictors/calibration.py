"""The constant-velocity expert's weight [ours]: its maximum-likelihood estimate, at fit time on
the training windows (:meth:`tasnsc.predictors.patterns.TASNSC.fit`) and afterwards on another site's tracks
(:func:`calibrate_cv_weight`, ``tasnsc calibrate``).

A fitted TASNSC mixes its own paths with the constant-velocity path, weight ``cv_weight_``. The
fit chooses that weight on the training scene, so it cannot know how far the learned futures carry
over to a site of another geometry (measured on the SUMO scenes: weight 0.06 when trained on A,
while on B the model's paths are worse than constant velocity's). Calibration refits only that one
number on tracks recorded at the target site (for example its train split), by the same
likelihood, and leaves everything learned untouched.
"""

from __future__ import annotations

import numpy as np

from ..data.motion import extrapolate_batch
from ..evaluation.gate import gated_predict_batch
from ..evaluation.protocol import ProtocolConfig, sliding_windows
from ..learning.mixture import em_mixing_weight, expert_densities


def calibrate_cv_weight(model, scenes, *, max_windows: int = 2000, seed: int = 0, batch: int = 256) -> dict:
    """Refit ``model.cv_weight_`` on the sliding windows of ``scenes`` (tracks of the target site,
    never its test tracks) and return what was done: ``{"cv_weight", "before", "windows",
    "tracks", "scenes"}``. Windows the model answers with its constant-velocity fallback carry no
    information on the weight and are left out. The model is changed in place.

    Raises ValueError for a model without a constant-velocity weight (one that was not fitted, or
    not a TASNSC / ASNSC model) and for scenes with no window the model predicts itself.
    """
    if not hasattr(model, "cv_weight_") or not getattr(model, "fitted_", False):
        raise ValueError(f"{type(model).__name__}: not a fitted TASNSC or ASNSC model (it has no constant-velocity "
                         "weight to calibrate); expected a model file written by 'tasnsc train'")
    H = int(round(model.horizon_s / model.dt))
    cfg = ProtocolConfig(fut_s=model.horizon_s)
    samples, n_tracks, names = [], 0, []
    for sc in scenes:
        sc = sc.resampled(model.dt)
        samples += [(sc, w) for w in sliding_windows(sc, cfg)]
        n_tracks += int(sc.tracks["track_id"].nunique())
        names.append(sc.name)
    rng = np.random.default_rng(seed)
    if len(samples) > max_windows:
        samples = [samples[i] for i in np.sort(rng.choice(len(samples), max_windows, replace=False))]
    before = float(model.cv_weight_)
    paths: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    owner: list[np.ndarray] = []
    cv: list[np.ndarray] = []
    truth: list[np.ndarray] = []
    model.cv_weight_ = 0.0  # the model's own mixture, without the constant-velocity path
    try:
        for start in range(0, len(samples), batch):
            chunk = samples[start:start + batch]
            preds = gated_predict_batch(model, [w.obs for _, w in chunk], [sc.corner(w.corner_id) for sc, w in chunk],
                                        [w.signal for _, w in chunk])
            for (_, w), p in zip(chunk, preds):
                if p.fallback or len(w.future) < H:
                    continue
                k = len(truth)
                paths.append(p.paths[:, :H])
                weights.append(np.asarray(p.weights, float) / np.sum(p.weights))
                owner.append(np.full(len(p.weights), k))
                cv.append(extrapolate_batch(np.asarray(w.obs, float)[None], model.horizon_s, model.dt)[0, :H])
                truth.append(w.future[:H])
    finally:
        model.cv_weight_ = before
    if not truth:
        raise ValueError(f"{', '.join(names)}: no sliding window of {model.horizon_s:g} s that the model predicts "
                         f"itself (all {len(samples)} fell back to constant velocity or were too short); nothing "
                         "to calibrate the constant-velocity weight on")
    pm, pc = expert_densities(np.concatenate(paths), np.concatenate(weights), np.concatenate(owner),
                              np.stack(cv), np.stack(truth), model.dt)
    model.cv_weight_ = em_mixing_weight(pm, pc)
    model.calibration_ = {"cv_weight": model.cv_weight_, "before": before, "windows": len(truth),
                          "tracks": n_tracks, "scenes": names}
    return dict(model.calibration_)
