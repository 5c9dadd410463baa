"""The constant-velocity expert's weight [ours]: its maximum-likelihood estimate, at fit time on
the training windows (:meth:`tasnsc.patterns.TASNSC.fit`) and afterwards on another site's tracks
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

from .baselines import extrapolate_batch
from .metrics import NLL_TIMES_S, nll_sigma
from .protocol import ProtocolConfig, sliding_windows


def em_mixing_weight(p_model: np.ndarray, p_cv: np.ndarray, *, tol: float = 1e-6, max_iter: int = 200) -> float:
    """Maximum-likelihood weight ``w`` of the two-expert mixture ``w p_cv + (1 - w) p_model`` (EM),
    from the experts' densities of the same observations (1-D arrays); 0 when there are none.
    """
    p_model = np.maximum(np.asarray(p_model, float), 1e-300)
    p_cv = np.maximum(np.asarray(p_cv, float), 1e-300)
    if len(p_model) == 0:
        return 0.0
    w = w_new = 0.5
    for _ in range(max_iter):
        r = w * p_cv / (w * p_cv + (1 - w) * p_model)
        w_new = float(r.mean())
        if abs(w_new - w) < tol:
            break
        w = w_new
    return float(np.clip(w_new, 0.0, 1.0))


def expert_densities(paths: np.ndarray, weights: np.ndarray, owner: np.ndarray, cv: np.ndarray,
                     truth: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Densities of the true positions 1, 3 and 5 s ahead (:data:`tasnsc.metrics.NLL_TIMES_S`, the
    NLL's spreads) under the model's mixture and under the constant-velocity path.

    ``paths`` ``(m, H, 2)`` and ``weights`` ``(m,)`` are the model's paths of all walkers, walker
    ``owner[i]`` for path ``i``, weights summing to one per walker; ``cv`` and ``truth``
    ``(n, H, 2)`` per walker. Returns two arrays ``(len(steps) * n,)``, time-major.
    """
    n, H = len(truth), truth.shape[1]
    pm, pc = [], []
    for t in NLL_TIMES_S:
        st = int(round(t / dt)) - 1
        if st >= H:
            continue
        s2 = nll_sigma((st + 1) * dt) ** 2
        d2 = ((paths[:, st] - truth[owner, st]) ** 2).sum(-1)
        pm.append(np.bincount(owner, weights * np.exp(-0.5 * d2 / s2) / (2 * np.pi * s2), minlength=n))
        pc.append(np.exp(-0.5 * ((cv[:, st] - truth[:, st]) ** 2).sum(-1) / s2) / (2 * np.pi * s2))
    if not pm:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(pm), np.concatenate(pc)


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
            preds = model.predict_batch([w.obs for _, w in chunk], [sc.corner(w.corner_id) for sc, w in chunk],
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
