"""Training data of the pattern predictors: trajectories in the learning frame, and the samples
of each transition pattern. Plain functions on scenes and arrays.
"""

from __future__ import annotations

import numpy as np

from ..data.scene import Scene
from .segments import label_runs


def default_roi(scenes: list[Scene]) -> tuple[float, float]:
    """Region of interest in curbside coordinates (m): from 12 m past the curbs (or the longest
    crosswalk plus 2 m, up to 25 m) to 30 m along them [ours].
    """
    spans = [float(np.linalg.norm(np.subtract(x.centreline[-1], x.centreline[0])))
             for sc in scenes for x in sc.crossings]
    lo = min(25.0, max(12.0, max(spans, default=0.0) + 2.0))
    return -lo, 30.0


def corner_visits(scene: Scene, roi: tuple[float, float], min_len: int, tracks=None):
    """Each visit of a track to a corner's region of interest: ``(track, corner, a, b, q)``, with
    ``q`` the whole track in that corner's curbside frame and ``a:b`` the visit. Only visits that
    come near the corner count, so other corners' walkers stay out [ours].

    ``tracks``: the tracks to use (any iterable, e.g. :meth:`Scene.resampled_tracks`), else the scene's.
    """
    for tr in scene.track_list if tracks is None else tracks:
        for corner in scene.corners:
            q = corner.frame.to_curb(tr.xy)
            inside = ((q >= roi[0]) & (q <= roi[1])).all(axis=1)
            if not inside.any():
                continue
            edges = np.flatnonzero(np.diff(np.r_[0, inside.astype(int), 0]))
            near = np.all((q > -1.0) & (q < corner.zone + 2.0), axis=1)
            for a, b in zip(edges[::2], edges[1::2]):
                if b - a >= min_len and near[a:b].any():
                    yield tr, corner, int(a), int(b), q


def transition_samples(trajs, labels, dt: float) -> dict[tuple[int, int], list[tuple[np.ndarray, np.ndarray]]]:
    """Inputs and velocities of each transition pattern (i -> j): the i run followed by the j run;
    a trajectory with one run gives a self pattern (i -> i).
    """
    samples: dict[tuple[int, int], list[tuple[np.ndarray, np.ndarray]]] = {}
    for (q, z), lab in zip(trajs, labels):
        v = np.gradient(q, dt, axis=0)
        runs = [r for r in label_runs(lab) if r[0] >= 0]
        if len(runs) == 1:
            r = runs[0]
            samples.setdefault((r[0], r[0]), []).append((z[r[1]:r[1] + r[2]], v[r[1]:r[1] + r[2]]))
        for r1, r2 in zip(runs[:-1], runs[1:]):
            sl = slice(r1[1], r2[1] + r2[2])
            samples.setdefault((r1[0], r2[0]), []).append((z[sl], v[sl]))
    return samples


def window_pattern_labels(lab: np.ndarray, key_index: dict[tuple[int, int], int]) -> np.ndarray:
    """The motion pattern each sample of a segmented trajectory is in: ``(a -> b)`` for a sample in
    a run of atom ``a`` followed by a run of ``b``; in the last run, the transition into it; a
    single run, ``(a -> a)``. -1 where that pattern was not kept.
    """
    runs = [r for r in label_runs(lab) if r[0] >= 0]
    out = np.full(len(lab), -1)
    for n, (a, start, length) in enumerate(runs):
        if n + 1 < len(runs):
            key = (a, runs[n + 1][0])
        elif n > 0:
            key = (runs[n - 1][0], a)
        else:
            key = (a, a)
        out[start:start + length] = key_index.get(key, -1)
    return out


def window_offsets(obs_s: float, sample_s: float, dt: float) -> np.ndarray:
    """Sample offsets (steps back from a window's last point, oldest first) that describe a window:
    every ``sample_s`` over the last ``obs_s``.
    """
    step = max(1, int(round(sample_s / dt)))
    return np.arange(int(round(obs_s / sample_s)), -1, -1) * step


def window_features(q: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Feature rows ``(s, 2 * m)`` of windows ``q`` ``(s, n, 2)``: the positions ``offsets`` steps
    back from each window's last point (a shorter window repeats its first point).
    """
    idx = np.maximum(q.shape[1] - 1 - np.asarray(offsets), 0)
    return q[:, idx].reshape(len(q), -1)


def with_tail(q: np.ndarray, tail: np.ndarray) -> np.ndarray:
    """A visit's positions followed by what came after it (no copy without a tail)."""
    return q if len(tail) == 0 else np.concatenate([q, tail])


def exemplar_windows(trajs, labels, key_index, offsets: np.ndarray, H: int, stride: int, *,
                     max_per_pattern: int | None = None, seed: int = 0, tails=None):
    """Training windows of the pattern predictors' exemplar paths: positions at ``offsets`` samples
    back from each window end ``(w, m * 2)``, futures as displacements ``(w, H, 2)``, the pattern
    of each window end, its trajectory and its end sample ``(w,)``; windows end every ``stride``
    samples of each trajectory.

    ``max_per_pattern``: keep at most this many windows of a pattern (a seeded random subset,
    chosen before any window is built, so memory stays bounded on large training sets).
    ``tails``: per trajectory, the positions that followed it (``(t_i, 2)``, may be empty): a
    window's future may run into them, so windows near the region's edge are not only those of
    walkers who turned back.
    """
    back = int(offsets[0])
    tails = [np.zeros((0, 2))] * len(trajs) if tails is None else tails
    picks = []  # (trajectory, window ends, their patterns): small integer arrays first
    for i, ((q, _), lab, tail) in enumerate(zip(trajs, labels, tails)):
        ends = np.arange(back, min(len(q), len(q) + len(tail) - H), stride)
        if len(ends) == 0:
            continue
        p = window_pattern_labels(lab, key_index)[ends]
        if (p >= 0).any():
            picks.append((i, ends[p >= 0], p[p >= 0]))
    if not picks:
        return (np.zeros((0, 2 * len(offsets))), np.zeros((0, H, 2), np.float32), np.zeros(0, int),
                np.zeros(0, int), np.zeros(0, int))
    if max_per_pattern is not None:
        all_p = np.concatenate([p for _, _, p in picks])
        keep = np.ones(len(all_p), bool)
        rng = np.random.default_rng(seed)
        for pat in np.unique(all_p):
            idx = np.flatnonzero(all_p == pat)
            if len(idx) > max_per_pattern:
                keep[idx] = False
                keep[rng.choice(idx, size=max_per_pattern, replace=False)] = True
        split = np.cumsum([len(p) for _, _, p in picks])[:-1]
        picks = [(i, e[k], p[k]) for (i, e, p), k in zip(picks, np.split(keep, split)) if k.any()]
    # the outputs are allocated once and filled per trajectory: no list of pieces beside them
    total = sum(len(e) for _, e, _ in picks)
    feats = np.empty((total, 2 * len(offsets)))
    futs = np.empty((total, H, 2), np.float32)
    steps = np.arange(1, H + 1)[None, :]
    pos = 0
    for i, ends, _ in picks:
        q = with_tail(trajs[i][0], tails[i])
        k = len(ends)
        feats[pos:pos + k] = q[ends[:, None] - offsets[None, :]].reshape(k, -1)
        futs[pos:pos + k] = q[ends[:, None] + steps] - q[ends][:, None, :]  # cast to float32 on assignment
        pos += k
    pats = np.concatenate([p for _, _, p in picks])
    traj = np.concatenate([np.full(len(e), i) for i, e, _ in picks])
    ends = np.concatenate([e for _, e, _ in picks])
    return feats, futs, pats, traj, ends


def gp_inputs(q: np.ndarray, sin_a, signal: np.ndarray | None, use_signal: bool,
              use_curb_distance: bool) -> np.ndarray:
    """GP inputs ``(..., d)`` of positions ``q`` ``(..., 2)`` (learning frame, m): the positions, then
    the walk signals (2, with ``use_signal``; None: red), then the curb distances (2, with
    ``use_curb_distance``: ``|y'| sin a`` and ``|x'| sin a``). ``sin_a`` (sine of the corner
    angle) and ``signal`` broadcast against ``q[..., :1]``. Without context: ``q`` itself.
    """
    if not (use_signal or use_curb_distance):
        return q
    parts = [q]
    if use_signal:
        s = np.zeros(q.shape[:-1] + (2,)) if signal is None else np.broadcast_to(signal, q.shape[:-1] + (2,))
        parts.append(s)
    if use_curb_distance:
        sa = np.asarray(sin_a, float)
        sa = sa[..., None] if sa.ndim == q.ndim - 1 else sa
        parts.append(np.abs(q[..., ::-1]) * sa)
    return np.concatenate(parts, axis=-1)
