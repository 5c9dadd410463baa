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

from .baselines import POSITIVE_S, fallback_prediction
from .predictor import MOVING_SPEED, Prediction, Predictor, as_scene_list, check_roi, observed_speed
from .protocol import nearest_corner
from .scene import Corner
from .training import default_roi, window_features, window_offsets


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


#: sets of futures up to which :func:`group_futures_batch` groups in plain Python (fewer, cheaper steps)
SMALL_BATCH = 16


def _greedy_groups(near: np.ndarray) -> np.ndarray:
    """Group labels ``(R, k)`` of :func:`group_futures`'s greedy pass for ``R`` sets at once, one step
    per group: in each set the first ungrouped future opens group g and takes every ungrouped one
    near it (``near`` ``(R, k, k)``).
    """
    R, k = near.shape[:2]
    group = np.full((R, k), -1)
    free = np.ones((R, k), bool)
    rows = np.arange(R)
    g = 0
    while True:
        i = free.argmax(axis=1)  # first ungrouped future of each set (0 in a set with none)
        if not free[rows, i].any():
            break
        take = free & near[rows, i]  # nothing in a set with no ungrouped future
        group[take] = g
        free &= ~take
        free[rows, i] = False  # opened, even if it is not near itself (NaN end)
        g += 1
    return group


def _greedy_groups_one(near: list[list[bool]]) -> list[int]:
    """:func:`_greedy_groups` of one set, ``near`` as nested lists ``k x k``."""
    group = [-1] * len(near)
    g = 0
    for i, row in enumerate(near):
        if group[i] >= 0:
            continue
        for j, close in enumerate(row):
            if close and group[j] < 0:
                group[j] = g
        g += 1
    return group


def group_futures_batch(fut: np.ndarray, radius: float, max_paths: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`group_futures` for ``R`` sets at once: futures ``(R, k, H, 2)`` (nearest first) ->
    paths ``(R, G, H, 2)`` and weights ``(R, G)`` (``G = min(k, max_paths)``; unused slots weigh 0).
    """
    R, k = fut.shape[:2]
    ex, ey = fut[:, :, -1, 0], fut[:, :, -1, 1]  # end points (R, k)
    dx, dy = ex[:, :, None] - ex[:, None, :], ey[:, :, None] - ey[:, None, :]
    near = np.sqrt(dx * dx + dy * dy) <= radius  # (R, k, k); the numbers of np.linalg.norm, fewer calls
    rows = np.arange(R)
    group = _greedy_groups(near) if R > SMALL_BATCH else np.array(
        [_greedy_groups_one(nr) for nr in near.tolist()], int).reshape(R, k)
    grouped = group >= 0
    counts = np.bincount((rows[:, None] * k + group)[grouped], minlength=R * k).reshape(R, k).astype(float)
    G = min(k, max_paths)
    order = np.argsort(-counts, axis=1, kind="stable")[:, :G]
    w = counts[rows[:, None], order]
    onehot = group[:, None, :] == order[:, :, None]  # (R, G, k): the kept groups only
    sums = np.matmul(onehot.astype(fut.dtype), fut.reshape(R, k, -1))  # (R, G, H * 2)
    paths = sums.reshape(R, G, *fut.shape[2:]) / np.maximum(w, 1)[:, :, None, None]
    return paths, w / w.sum(axis=1, keepdims=True)


def group_futures(fut: np.ndarray, radius: float, max_paths: int) -> tuple[np.ndarray, np.ndarray]:
    """Greedy grouping of futures ``(k, H, 2)`` (nearest neighbour first) by their end points: each
    ungrouped future opens a group that takes every other one ending within ``radius`` m. Paths are
    the group means, weights the groups' shares (the ``max_paths`` largest, renormalised).
    """
    ends = fut[:, -1]
    group = np.full(len(fut), -1)
    g = 0
    for i in range(len(fut)):
        if group[i] >= 0:
            continue
        near = (group < 0) & (np.linalg.norm(ends - ends[i], axis=1) <= radius)
        group[near] = g
        g += 1
    counts = np.bincount(group, minlength=g).astype(float)
    order = np.argsort(-counts, kind="stable")[:max_paths]
    paths = np.stack([fut[group == j].mean(axis=0) for j in order])
    w = counts[order]
    return paths, w / w.sum()
