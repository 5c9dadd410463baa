"""A predictor plugin to copy: the walker's velocity, damped towards its typical speed.

Try it:  tasnsc check-predictor examples.damped_velocity:DampedVelocity
         tasnsc evaluate --model examples.damped_velocity:DampedVelocity --scene SCENE --out DIR
"""

import numpy as np

from tasnsc import Prediction, Predictor


class DampedVelocity(Predictor):
    name = "damped-velocity"
    _params = ("damping", "horizon_s", "dt")  # what get_params / the model file carry

    def __init__(self, damping: float = 0.3, horizon_s: float = 5.0, dt: float = 0.1):
        self.damping, self.horizon_s, self.dt = damping, horizon_s, dt

    def fit(self, scenes):  # learn the typical walking speed of the training scenes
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
