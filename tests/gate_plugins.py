"""Misbehaving plugins for the prediction gate's tests: each breaks one rule of the contract."""

import os
import sys
import time

import numpy as np

from tasnsc import Prediction, Predictor


class Walker(Predictor):
    """A well-behaved plugin: walk on at 1.2 m/s along the last step's heading."""

    name = "walker"

    def __init__(self, horizon_s: float = 5.0, dt: float = 0.1):
        self.horizon_s, self.dt = horizon_s, dt

    def fit(self, scenes):
        self.fitted_ = True
        return self

    def paths(self, o):
        H = int(round(self.horizon_s / self.dt))
        d = o[-1] - o[-2]
        d = d / max(float(np.hypot(*d)), 1e-9)
        return (o[-1] + np.arange(1, H + 1)[:, None] * self.dt * 1.2 * d)[None]

    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(self.paths(np.asarray(o, float)), np.ones(1)) for o in obs_list]


class ExitsWhenMade(Walker):
    def __init__(self, horizon_s: float = 5.0, dt: float = 0.1):
        os._exit(3)


class NaNPaths(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        out = super().predict_batch(obs_list, corners, signals)
        out[-1].paths[0, 3] = np.nan
        return out


class NegativeWeights(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(np.concatenate([p.paths, p.paths]), np.array([1.5, -0.5]))
                for p in super().predict_batch(obs_list, corners, signals)]


class UnnormalisedWeights(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(np.concatenate([p.paths, p.paths]), np.array([0.7, 0.7]))
                for p in super().predict_batch(obs_list, corners, signals)]


class WrongShape(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(p.paths[:, :-1], p.weights) for p in super().predict_batch(obs_list, corners, signals)]


class NoPaths(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(p.paths[:0], p.weights[:0]) for p in super().predict_batch(obs_list, corners, signals)]


class WrongCount(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return super().predict_batch(obs_list, corners, signals)[:-1]


class Exits(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        sys.exit(0)


class HardExits(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        os._exit(0)


class Crashes(Walker):
    """Kills its own process (a segfault's effect): only ever run in a worker process."""

    def predict_batch(self, obs_list, corners=None, signals=None):
        import signal

        os.kill(os.getpid(), signal.SIGKILL)


class Sleeps(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        time.sleep(60)
        return super().predict_batch(obs_list, corners, signals)


class Mutates(Walker):
    def predict_batch(self, obs_list, corners=None, signals=None):
        out = super().predict_batch(obs_list, corners, signals)
        obs_list[0][...] = obs_list[0] + 1.0
        return out


class MutatesCorner(Walker):
    """Writes into the geometry of the corner it was given (read-only: the write itself fails)."""

    def predict_batch(self, obs_list, corners=None, signals=None):
        out = super().predict_batch(obs_list, corners, signals)
        corners[0].frame.linear[0, 0] += 1.0
        return out


#: each misbehaving plugin and the rule its error must name
CASES = {
    "NaNPaths": "non-finite path values",
    "NegativeWeights": "negative",
    "UnnormalisedWeights": "weights sum to 1.4",
    "WrongShape": "expected (k, 50, 2)",
    "NoPaths": "expected k >= 1",
    "WrongCount": "expected a list of one Prediction per input",
    "Exits": "called sys.exit(0)",
    "HardExits": "called os._exit(0)",
    "Sleeps": "ran longer than the time limit of 1 s",
    "Mutates": "changed its input (observed window",
    "MutatesCorner": "raised ValueError: assignment destination is read-only",
}
