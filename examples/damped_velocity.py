"""A predictor plugin to copy: the walker's velocity, damped towards its typical speed.

Try it from the project's folder:
         tasnsc check-predictor examples.damped_velocity:DampedVelocity
         tasnsc evaluate --model examples.damped_velocity:DampedVelocity --scene SCENE --out runs/DIR
or from any folder, naming this file:
         tasnsc check-predictor path/to/examples/damped_velocity.py:DampedVelocity
"""

from numbers import Real

import numpy as np
from sklearn.utils._param_validation import Interval

from tasnsc import Prediction, Predictor


class DampedVelocity(Predictor):
    """Walk on, the velocity damped towards the typical training speed at rate ``damping`` (1/s)."""

    name = "damped-velocity"
    # valid parameter values, checked by fit (the parameters themselves come from __init__'s signature)
    _parameter_constraints = {"damping": [Interval(Real, 0, None, closed="left")],
                              "horizon_s": [Interval(Real, 0, None, closed="neither")],
                              "dt": [Interval(Real, 0, None, closed="neither")]}

    def __init__(self, *, damping: float = 0.3, horizon_s: float = 5.0, dt: float = 0.1):
        # keyword-only and stored unchanged: get_params, set_params, clone and the model file use them
        self.damping = damping
        self.horizon_s = horizon_s
        self.dt = dt

    def fit(self, scenes):  # learn the typical walking speed of the training scenes
        self._validate_params()
        v = np.concatenate([np.hypot(*np.diff(t.xy, axis=0).T) / self.dt for s in scenes for t in s.track_list])
        self.speed_ = float(np.median(v[v > 0.3]))
        self.fitted_ = True
        return self

    def predict_batch(self, obs_list, corners=None, signals=None):
        self._check_fitted()
        H, out = int(round(self.horizon_s / self.dt)), []
        for obs in obs_list:
            v = (obs[-1] - obs[-11]) / (10 * self.dt)  # velocity over the last second
            s = np.hypot(*v)
            target = v * (self.speed_ / s if s > 0.3 else 1.0)
            k = 1 - np.exp(-self.damping * self.dt * np.arange(1, H + 1))[:, None]  # 0 -> 1 over the horizon
            out.append(Prediction((obs[-1] + np.cumsum((1 - k) * v + k * target, axis=0) * self.dt)[None], np.ones(1)))
        return out

    def _state(self):  # learned state for the model file: JSON metadata and arrays
        return {"speed": self.speed_}, {}

    def _set_state(self, meta, arrays):
        self.speed_ = meta["speed"]
