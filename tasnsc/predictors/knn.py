"""``CurbsideKNN``: the simple peer of TASNSC. Match the observed window, in the curbside frame of
its corner, against training windows; return the neighbours' futures grouped into weighted paths.

Training windows are cut every ``stride_s`` along every training track, each in the frame of the
corner nearest its last point, kept where that point lies in the corner's region of interest.
A window is described by its positions every ``sample_s`` over the last ``obs_s`` (curbside
coordinates, m); futures are stored as displacements from the last observed point in the same
frame, so they transfer to other corner angles like TASNSC's patterns do. Neighbours
(scikit-learn ``NearestNeighbors``) are grouped greedily by where they end (``group_m``); each
group's mean future is a path, weighted by its share of the neighbours.
"""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike
from sklearn.neighbors import NearestNeighbors
from sklearn.utils._param_validation import Interval

from ..data.motion import MOVING_SPEED, observed_speed
from ..data.scene import Corner, nearest_corner
from ..learning.grouping import group_futures_batch
from ..learning.training import default_roi, window_features, window_offsets
from .base import ModelFileError, Prediction, Predictor, as_scene_list, check_roi
from .baselines import POSITIVE_S, fallback_prediction


class CurbsideKNN(Predictor):
    """Nearest training windows in the curbside frame; their futures as weighted paths.

    Parameters (keyword-only): ``n_neighbors`` windows described over the last ``obs_s`` every
    ``sample_s`` (s), training windows cut every ``stride_s`` (s), at most ``max_windows`` of
    them (a seeded sample, ``seed``); futures grouped within ``group_m`` (m) into at most
    ``max_paths`` paths; ``coverage`` fallback when the nearest window is more than ``coverage_m``
    (m, per point) away; ``horizon_s`` and ``dt`` (s); curbside region ``roi`` ``(lo, hi)`` (m,
    None: from the data).
    """

    name = "knn"
    _parameter_constraints: dict = {
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "obs_s": [POSITIVE_S],
        "sample_s": [POSITIVE_S],
        "stride_s": [POSITIVE_S],
        "group_m": [Interval(Real, 0, None, closed="left")],
        "max_paths": [Interval(Integral, 1, None, closed="left")],
        "coverage": ["boolean"],
        "coverage_m": [Interval(Real, 0, None, closed="neither")],
        "max_windows": [Interval(Integral, 1, None, closed="left")],
        "horizon_s": [POSITIVE_S],
        "dt": [POSITIVE_S],
        "roi": [None, "array-like"],
        "seed": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, *, n_neighbors: int = 10, obs_s: float = 2.5, sample_s: float = 0.5, stride_s: float = 0.5,
                 group_m: float = 1.5, max_paths: int = 6, coverage: bool = True, coverage_m: float = 3.0,
                 max_windows: int = 200_000, horizon_s: float = 5.0, dt: float = 0.1, roi=None, seed: int = 0):
        self.n_neighbors = n_neighbors
        self.obs_s = obs_s
        self.sample_s = sample_s
        self.stride_s = stride_s
        self.group_m = group_m
        self.max_paths = max_paths
        self.coverage = coverage
        self.coverage_m = coverage_m
        self.max_windows = max_windows
        self.horizon_s = horizon_s
        self.dt = dt
        self.roi = roi
        self.seed = seed

    def _offsets(self) -> np.ndarray:
        return window_offsets(self.obs_s, self.sample_s, self.dt)

    def fit(self, scenes) -> CurbsideKNN:
        """Cut and describe the training windows of one scene or a list of scenes; returns ``self``."""
        self._validate_params()
        check_roi(type(self).__name__, self.roi)
        scenes = as_scene_list(scenes)
        roi = default_roi(scenes) if self.roi is None else (float(self.roi[0]), float(self.roi[1]))
        H = int(round(self.horizon_s / self.dt))
        back = int(self._offsets()[0])
        stride = max(1, int(round(self.stride_s / self.dt)))
        feats, futs = [], []
        for sc in scenes:
            sc = sc.resampled(self.dt)
            for tr in sc.track_list:
                ends = np.arange(back, len(tr.t) - H, stride)
                if len(ends) == 0:
                    continue
                near = nearest_corner(tr.xy[ends], sc.corners)
                for k in np.unique(near):
                    e = ends[near == k]
                    q = sc.corners[k].frame.to_curb(tr.xy)
                    ok = ((q[e] >= roi[0]) & (q[e] <= roi[1])).all(axis=1)
                    e = e[ok]
                    if len(e) == 0:
                        continue
                    win = q[e[:, None] - back + np.arange(back + 1)[None, :]]  # (w, back + 1, 2)
                    feats.append(window_features(win, self._offsets()))
                    futs.append((q[e[:, None] + np.arange(1, H + 1)[None, :]] - q[e][:, None, :]).astype(np.float32))
        if not feats or sum(len(f) for f in feats) < self.n_neighbors:
            n = sum(len(f) for f in feats)
            raise ValueError(f"fit: {n} training windows in {[s.name for s in scenes]}; CurbsideKNN needs at least "
                             f"n_neighbors={self.n_neighbors} (tracks of at least {self.obs_s + self.horizon_s:g} s "
                             "near a corner)")
        X, F = np.concatenate(feats), np.concatenate(futs)
        if len(X) > self.max_windows:
            keep = np.sort(np.random.default_rng(self.seed).choice(len(X), self.max_windows, replace=False))
            X, F = X[keep], F[keep]
        self.roi_, self.X_, self.futures_ = roi, X, F
        self._build()
        self.fitted_ = True
        return self

    def _build(self):
        self.nn_ = NearestNeighbors(n_neighbors=min(self.n_neighbors, len(self.X_))).fit(self.X_)

    def predict_batch(self, obs_list: Sequence[ArrayLike], corners: Sequence[Corner | None] | None = None,
                      signals: Sequence[ArrayLike | None] | None = None) -> list[Prediction]:
        """Paths from the nearest training windows; every walker needs its corner (signals are unused)."""
        self._check_fitted()
        S = len(obs_list)
        if S == 0:
            return []
        if corners is None or any(c is None for c in corners):
            raise ValueError("CurbsideKNN.predict: a corner is required for every walker (curbside frames)")
        frames = [c.frame for c in corners if c is not None]  # none is None (checked above)
        qs = [f.to_curb(np.asarray(o, float)) for f, o in zip(frames, obs_list)]
        offsets = self._offsets()
        feats = np.concatenate([window_features(q[None], offsets) for q in qs])
        dist, idx = self.nn_.kneighbors(feats)
        n_pts = feats.shape[1] // 2
        # the neighbours' futures of every walker grouped in one pass (nearest first)
        group_paths, group_w = group_futures_batch(self.futures_[idx].astype(float), self.group_m, self.max_paths)
        out = []
        for s in range(S):
            obs = np.asarray(obs_list[s], float)
            last = qs[s][-1]
            if self.coverage and (observed_speed(obs, self.dt) < MOVING_SPEED
                                  or dist[s, 0] / np.sqrt(n_pts) > self.coverage_m
                                  or ((last < self.roi_[0]) | (last > self.roi_[1])).any()):
                out.append(fallback_prediction(obs, self.horizon_s, self.dt))
                continue
            used = group_w[s] > 0
            paths, weights = group_paths[s][used], group_w[s][used]
            world = frames[s].to_world((paths + last).reshape(-1, 2)).reshape(paths.shape)
            out.append(Prediction(world, weights))
        return out

    def _state(self):
        return {"roi": list(self.roi_)}, {"X": self.X_, "futures": self.futures_}

    def _set_state(self, meta, a):
        self.roi_ = tuple(meta["roi"])
        self.X_, self.futures_ = a["X"], a["futures"]
        self._build()

    @classmethod
    def check_state(cls, path, params: dict, meta, a: dict) -> None:
        """The kNN file's state: training descriptions ``X`` ``(n, d)`` and futures ``(n, H, 2)``."""
        missing = [k for k in ("X", "futures") if k not in a]
        if missing:
            raise ModelFileError(f"{path}: CurbsideKNN model file lacks array(s) {missing}; "
                                 "retrain with 'tasnsc train'")
        X, F = a["X"], a["futures"]
        if X.ndim != 2 or F.ndim != 3 or len(X) != len(F) or F.shape[2] != 2 or len(X) == 0:
            raise ModelFileError(f"{path}: arrays 'X' {X.shape} and 'futures' {F.shape} disagree; expected (n, d) and "
                                 "(n, H, 2) with n > 0 (the file is damaged or was edited)")
        if not (np.isfinite(X).all() and np.isfinite(F).all()):
            raise ModelFileError(f"{path}: CurbsideKNN arrays hold non-finite values")
