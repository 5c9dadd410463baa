"""Prediction of the pattern models, as plain functions: which walkers stand, the pattern weights
and the coverage fallback, the paths in the learning frame (exemplar paths where a pattern has
them, else the integrated GP mean flow), and the weighted mixture per walker.

:class:`tasnsc.TASNSC` and :class:`tasnsc.ASNSC` call them with their settings
(:class:`~tasnsc.learning.state.PredictSettings`) and learned state
(:class:`~tasnsc.learning.state.PatternModel`); the fit calls them too, to weigh the
constant-velocity path (:func:`tasnsc.learning.fitting.fit_cv_weight`).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from ..data.motion import MOVING_SPEED, extrapolate_batch, observed_speeds
from .flow_grid import FlowGrid
from .gp import FlowFieldStack
from .rollout import concat, integrate
from .scoring import PositionDensity, pattern_log_weights, window_points
from .state import PatternModel, PredictSettings
from .training import gp_inputs, window_features


def length_groups(windows: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Windows ``(n_i, 2)`` grouped by length, in order of first appearance: ``[(indices, (s, n, 2)), ...]``."""
    by_len: dict[int, list[int]] = {}
    for s, q in enumerate(windows):
        by_len.setdefault(len(q), []).append(s)
    if len(by_len) == 1:
        return [(np.arange(len(windows)), np.stack(windows))]
    return [(np.array(m), np.stack([windows[s] for s in m])) for m in by_len.values()]


@lru_cache(maxsize=64)
def _density_index(n: int, stride: int) -> np.ndarray:
    """Samples of a window of ``n`` scored by the position density: every ``stride`` back from the last."""
    return np.arange(n - 1, -1, -stride)[::-1]


def standing_and_cv(groups: list[tuple[np.ndarray, np.ndarray]], S: int, dt: float,
                    horizon_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Which of ``S`` walkers stand (under ``MOVING_SPEED``) and their constant-velocity paths
    ``(S, H, 2)``, from their windows grouped by length (:func:`length_groups`; any frame, the
    map between frames being affine).
    """
    standing = np.empty(S, bool)
    cv = np.empty((S, int(round(horizon_s / dt)), 2))
    for members, q in groups:
        standing[members] = observed_speeds(q, dt) < MOVING_SPEED
        cv[members] = extrapolate_batch(q, horizon_s, dt)
    return standing, cv


def coverage_levels(density: PositionDensity | None, coverage_mass: float,
                    coverage_log_density: float) -> np.ndarray | float:
    """The log density ``(P,)`` a pattern needs at a walker's last position to cover it: at least
    ``coverage_log_density``, and inside the pattern's highest-density region holding
    ``coverage_mass`` of its training positions [ours].
    """
    if density is None:
        return coverage_log_density
    return np.maximum(density.levels(coverage_mass), coverage_log_density)


def _pace(wins, S: int, s: PredictSettings) -> np.ndarray | None:
    """Each walker's speed (m/s) in the learning frame, for the pace of its flow paths (``keep_speed``)."""
    if not s.keep_speed:
        return None
    speed = np.empty(S)
    for members, q in wins:
        speed[members] = observed_speeds(q, s.dt)
    return speed


def predict_in_frame(m: PatternModel, s: PredictSettings, wins: list[tuple[np.ndarray, np.ndarray]],
                     sin_a: np.ndarray, sig: np.ndarray | None, standing: np.ndarray, *,
                     exclude: np.ndarray | None = None):
    """Prediction in the learning frame: paths ``(n, H, 2)``, weights and owners (walker index) of
    the windows ``wins`` (learning frame, :func:`length_groups`: walker indices and their windows
    of one length, stacked), and which walkers fall back (their paths are unused).

    ``sin_a`` ``(S,)``: sines of the walkers' corner angles; ``sig`` ``(S, 2)``: walk signals (or
    None); ``standing`` ``(S,)``; ``exclude``: per walker, a training trajectory not to take
    exemplar futures from.
    """
    S = len(sin_a)
    stride = max(1, int(round(s.lik_stride_s / s.dt)))
    dstride = max(1, int(round(s.density_stride_s / s.dt)))
    ps, pcounts = [], []
    zs, vs, counts = [], [], []
    last_q = np.empty((S, 2))
    for members, q in wins:  # walkers with equal windows are scored together
        last_q[members] = q[:, -1]
        pts, vel = window_points(q, stride, s.dt)
        z = gp_inputs(pts, sin_a[members][:, None], None if sig is None else sig[members][:, None, :],
                      s.use_signal, s.use_curb_distance)
        zs.append(z.reshape(-1, z.shape[-1]))
        vs.append(vel.reshape(-1, 2))
        counts.append(np.full(len(members), pts.shape[1]))
        didx = _density_index(q.shape[1], dstride)
        ps.append(q[:, didx].reshape(-1, 2))
        pcounts.append(np.full(len(members), len(didx)))
    rows = np.concatenate([mm for mm, _ in wins])
    w = np.empty((S, len(m.log_prior)))
    support = np.empty(S)
    w[rows], support[rows] = pattern_log_weights(m.fields, m.density, m.log_prior, concat(zs), concat(vs),
                                                 concat(counts), s.likelihood_weight, concat(ps), concat(pcounts),
                                                 coverage_levels(m.density, s.coverage_mass,
                                                                 s.coverage_log_density))
    fallback = np.zeros(S, bool)
    if s.coverage:
        fallback = standing | (support < 0.0)
        if m.roi is not None:
            fallback |= ((last_q < m.roi[0]) | (last_q > m.roi[1])).any(axis=1)
    k = min(s.max_paths, w.shape[1])
    top = np.argsort(-w, axis=1)[:, :k]  # (S, k)
    wk = w[np.arange(S)[:, None], top]
    keep = wk >= s.min_weight
    keep[:, 0] = True
    keep &= ~fallback[:, None]
    wk = np.where(keep, wk, 0.0)
    wk /= np.maximum(wk.sum(axis=1, keepdims=True), 1e-300)
    owner = np.nonzero(keep)[0]
    paths, weights, owner = pattern_paths(m, s, top[keep], wk[keep], owner, wins, last_q, sin_a, sig, exclude)
    return paths, weights, owner, fallback


def pattern_paths(m: PatternModel, s: PredictSettings, pat, w, owner, wins, last_q, sin_a, sig, exclude=None):
    """Paths in the learning frame for (pattern, weight, owner) triples: exemplar paths where the
    pattern has exemplars, else (and without exemplars) the integrated GP mean flow.
    """
    bank = m.exemplars
    if bank is None or len(pat) == 0:
        return integrate(m, s, pat, w, owner, last_q, sin_a, sig, _pace(wins, len(last_q), s))
    feats = np.empty((len(last_q), bank.X.shape[1]))
    for members, q in wins:
        feats[members] = window_features(q, bank.offsets)
    got, missing = bank.paths(pat, w, owner, feats, last_q, exclude)
    if not len(missing):
        assert got is not None  # every pattern had exemplars
        return got
    parts = [] if got is None else [got]
    parts.append(integrate(m, s, pat[missing], w[missing], owner[missing], last_q, sin_a, sig,
                           _pace(wins, len(last_q), s)))
    return tuple(np.concatenate(x) for x in zip(*parts))


def mixture(paths: np.ndarray, weights: np.ndarray, owner: np.ndarray, cv: np.ndarray, S: int, max_paths: int,
            cv_weight: float, to_world) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each walker's mixture: its ``max_paths`` heaviest paths (in order), mapped by
    ``to_world(paths, owner)``, renormalised, and [ours] its constant-velocity path ``cv`` with
    weight ``cv_weight`` where that is above 0.

    Returns all paths ``(n, H, 2)`` and weights ``(n,)`` stacked, each walker's slice
    ``starts[s]:ends[s]``, and whether a walker has a path of its own (``has`` ``(S,)``).
    """
    H = cv.shape[1]
    srt = np.lexsort((-weights, owner))
    owner = owner[srt]
    bounds = np.searchsorted(owner, np.arange(S + 1))
    rank = np.arange(len(owner)) - bounds[owner]
    top = rank < max_paths
    srt, owner, rank = srt[top], owner[top], rank[top]
    world = to_world(paths[srt], owner)
    weights = weights[srt]
    n_paths = np.minimum(bounds[1:] - bounds[:-1], max_paths)
    has = n_paths > 0  # walkers that do not fall back (each has a path)
    padded = np.zeros((S, max_paths))  # row sums of the zero-padded weights: bit for bit each slice's sum
    padded[owner, rank] = weights
    total = padded.sum(axis=1)
    weights = weights / total[owner]
    extra = int(cv_weight > 0)  # [ours] constant velocity as one more expert of the mixture
    size = n_paths + extra * has
    ends = np.cumsum(size)
    starts = ends - size
    all_p = np.empty((int(ends[-1]), H, 2))
    all_w = np.empty(int(ends[-1]))
    dest = starts[owner] + rank
    all_p[dest] = world
    if extra:
        all_w[dest] = weights * (1.0 - cv_weight)
        cv_rows = ends[has] - 1
        all_p[cv_rows] = cv[has]
        all_w[cv_rows] = cv_weight
    else:
        all_w[dest] = weights
    return all_p, all_w, starts, ends, has


def flow_table(fields: FlowFieldStack, cell: float, use_signal: bool, prebuild: bool = True) -> FlowGrid:
    """The mean flow of ``fields`` tabulated on ``cell`` m (see :class:`~tasnsc.learning.flow_grid.FlowGrid`).

    ``prebuild``: tabulate every pattern now (with signals, at the steady signal states); else
    each (pattern, context) table is built when a path first needs it.
    """
    table = FlowGrid(fields, cell)
    if not prebuild:
        return table
    if use_signal:  # tabulate the steady signal states up front
        combos = np.array([[a, b] for a in (0.0, 0.5, 1.0) for b in (0.0, 0.5, 1.0)])
        pats = np.repeat(np.arange(len(fields)), len(combos))
        table.ids(pats, np.tile(combos, (len(fields), 1)))
    else:
        table.ids(np.arange(len(fields)), None)
    return table
