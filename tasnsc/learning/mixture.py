"""The two-expert mixture of a pattern model and constant velocity [ours]: the experts' densities
of the true future positions and the maximum-likelihood (EM) mixing weight.

Used at fit time (:class:`tasnsc.TASNSC`'s ``cv_weight="auto"``) and by the calibration on a
target site (:func:`tasnsc.predictors.calibration.calibrate_cv_weight`).
"""

from __future__ import annotations

import numpy as np

from ..evaluation.metrics import NLL_TIMES_S, nll_sigma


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
    """Densities of the true positions 1, 3 and 5 s ahead (:data:`tasnsc.evaluation.metrics.NLL_TIMES_S`, the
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
