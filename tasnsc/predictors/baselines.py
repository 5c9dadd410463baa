"""Constant velocity: the model-free baseline, and the fallback of the learned predictors."""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike
from sklearn.utils._param_validation import Interval

from ..data.motion import extrapolate
from ..data.scene import Corner
from .base import Prediction, Predictor

#: a duration or step in seconds: a number > 0
POSITIVE_S = Interval(Real, 0, None, closed="neither")


class ConstantVelocity(Predictor):
    """Extrapolates the mean velocity of the last ``window_s`` of the observation.

    Parameters
    ----------
    horizon_s : float
        Prediction horizon, s.
    dt : float
        Step of the predicted paths, s.
    window_s : float
        Length of the observation's end over which the velocity is averaged, s.
    """

    name = "cv"
    _parameter_constraints: dict = {"horizon_s": [POSITIVE_S], "dt": [POSITIVE_S], "window_s": [POSITIVE_S]}

    def __init__(self, *, horizon_s: float = 5.0, dt: float = 0.1, window_s: float = 1.0):
        self.horizon_s = horizon_s
        self.dt = dt
        self.window_s = window_s

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False  # nothing to learn: usable without fit
        return tags

    def fit(self, scenes=None) -> ConstantVelocity:
        """Check the parameters (there is nothing to learn); returns ``self``."""
        self._validate_params()
        self.fitted_ = True
        return self

    def predict_batch(self, obs_list: Sequence[ArrayLike], corners: Sequence[Corner | None] | None = None,
                      signals: Sequence[ArrayLike | None] | None = None) -> list[Prediction]:
        """One constant-velocity path per window ``(n_obs, 2)``; corners and signals are unused."""
        self._check_fitted()
        return [Prediction(extrapolate(np.asarray(obs, float), self.horizon_s, self.dt, self.window_s)[None],
                           np.ones(1)) for obs in obs_list]


def fallback_prediction(obs: np.ndarray, horizon_s: float, dt: float) -> Prediction:
    """The coverage fallback: a constant-velocity path (a standing walker stays), marked as such."""
    return Prediction(extrapolate(np.asarray(obs, float), horizon_s, dt)[None], np.ones(1), fallback=True)
