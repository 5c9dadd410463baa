"""The environment's predictions: ask the predictor for the selected walkers, score them later.

Each prediction's best path is kept until its horizon has passed, then compared with what the
walker did (ADE and FDE, m).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

from tasnsc.data.scene import corner_walk_signal, nearest_corner
from tasnsc.evaluation.gate import gated_predict_batch
from tasnsc.evaluation.metrics import ade, fde


def tail(history, n: int) -> np.ndarray:
    """The last ``n`` positions (fewer when there are fewer) of a walker's ``history`` (a deque of
    (x, y)) as an ``(m, 2)`` array, read from its end: not the whole history converted each step."""
    m = min(n, len(history))
    return np.array([history[i] for i in range(-m, 0)], dtype=float).reshape(m, 2)


def load_predictor(arg):
    """The env's ``predictor`` argument as a predictor: None, ``"cv"`` (constant velocity), a model
    file (str or Path) or a fitted predictor object."""
    if arg is None:
        return None
    if isinstance(arg, str) and arg == "cv":
        from tasnsc.predictors.baselines import ConstantVelocity

        return ConstantVelocity()
    if isinstance(arg, (str, Path)):
        from tasnsc.predictors.persist import read_model

        return read_model(arg)
    return arg


class PredictionLog:
    """Predictions of ``predictor`` on the corners of ``net``; ``obs_steps`` samples observed
    (a young track is padded by holding its first position), ``horizon_s`` predicted."""

    def __init__(self, predictor, net, obs_steps: int, horizon_s: float):
        self.predictor, self.net, self.obs_steps, self.horizon_s = predictor, net, obs_steps, horizon_s
        self.pending: deque = deque()  # (t due, walker id, best path (H, 2))

    def predict(self, hist: dict, sel: list[str], signals: dict[str, str], t: float, info: dict):
        """Predictions (one per walker id in ``sel``) from the histories ``hist`` at time ``t`` (s);
        None without a predictor or walkers. Sets ``info["prediction_latency_s"]``."""
        if self.predictor is None or not sel:
            return None
        obs_list = []
        for pid in sel:
            h = tail(hist[pid], self.obs_steps)
            if len(h) < self.obs_steps:
                h = np.vstack([np.repeat(h[:1], self.obs_steps - len(h), axis=0), h])
            obs_list.append(h)
        corners = [self.net.corners[i] for i in nearest_corner(np.stack([h[-1] for h in obs_list]),
                                                                  self.net.corners).tolist()]
        walk = [corner_walk_signal(c, lambda cid: [signals.get(f"ped_{cid}", "red")])[0] for c in corners]
        lat: list[float] = []
        preds = gated_predict_batch(self.predictor, obs_list, corners, walk, timings=lat,
                                    describe=lambda i: f"walker {sel[i]!r} at t={t:g} s in the env")
        info["prediction_latency_s"] = lat[0]
        for pid, p in zip(sel, preds):
            self.pending.append((t + self.horizon_s, pid, p.paths[int(np.argmax(p.weights))]))
        return preds

    def score(self, hist: dict, t: float, info: dict) -> None:
        """``info["prediction_ade_m"]`` / ``["prediction_fde_m"]`` of predictions whose horizon ended at ``t``."""
        ades, fdes = [], []
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, pid, best = self.pending.popleft()
            h = hist.get(pid)
            if h is None:
                continue
            if len(h) < len(best):
                continue
            actual = tail(h, len(best))
            ades.append(ade(best, actual))
            fdes.append(fde(best, actual))
        if ades:
            info["prediction_ade_m"] = float(np.mean(ades))
            info["prediction_fde_m"] = float(np.mean(fdes))
