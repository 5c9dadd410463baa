"""Constant velocity: the model-free baseline, and the fallback of the learned predictors."""

from __future__ import annotations

import numpy as np

from .predictor import Prediction, Predictor


class ConstantVelocity(Predictor):
    """Extrapolates the mean velocity of the last ``window_s`` of the observation."""

    name = "cv"
    _params = ("horizon_s", "dt", "window_s")

    def __init__(self, horizon_s: float = 5.0, dt: float = 0.1, window_s: float = 1.0):
        self.horizon_s, self.dt, self.window_s = horizon_s, dt, window_s

    def fit(self, scenes=None) -> "ConstantVelocity":
        self.fitted_ = True
        return self

    def _check_fitted(self):  # nothing to learn: usable without fit
        pass

    def predict_batch(self, obs_list, corners=None, signals=None) -> list[Prediction]:
        self._check_fitted()
        return [Prediction(extrapolate(np.asarray(obs, float), self.horizon_s, self.dt, self.window_s)[None],
                           np.ones(1)) for obs in obs_list]


def extrapolate(obs: np.ndarray, horizon_s: float, dt: float, window_s: float = 1.0) -> np.ndarray:
    """Constant-velocity path ``(H, 2)`` from an observed window ``(n, 2)`` at ``dt``."""
    H = int(round(horizon_s / dt))
    n = min(len(obs) - 1, max(1, int(round(window_s / dt))))
    v = (obs[-1] - obs[-1 - n]) / (n * dt) if n > 0 else np.zeros(2)
    return obs[-1] + (np.arange(1, H + 1)[:, None] * dt) * v


def fallback_prediction(obs: np.ndarray, horizon_s: float, dt: float) -> Prediction:
    """The coverage fallback: a constant-velocity path (a standing walker stays), marked as such."""
    return Prediction(extrapolate(np.asarray(obs, float), horizon_s, dt)[None], np.ones(1), fallback=True)
