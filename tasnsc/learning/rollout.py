"""Path generation of the pattern predictors: Euler integration of each chosen pattern's GP mean
flow, switching to successor patterns when a path leaves its pattern's support.

With ``speed`` given [ours], each path's flow is scaled by one factor per path, the walker's
observed speed over the pattern's speed where the walker is (clipped to ``speed_clip``): the
path keeps the pattern's shape and its slowing down and speeding up, at the walker's own pace.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..data.motion import HEADING_MIN_SPEED
from .grouping import group_futures_batch
from .state import PatternModel, PredictSettings
from .training import gp_inputs
from .workspace import Workspace, thread_workspace


def integrate(m: PatternModel, s: PredictSettings, pat, w, owner, last_q, sin_a, sig, speed=None,
              speed_clip=(0.5, 2.0)):
    """Paths ``(n, H, 2)`` in the learning frame, their weights and owners (walker index), for
    (pattern ``pat``, weight ``w``, walker ``owner``) triples from the walkers' last positions
    ``last_q`` ``(S, 2)``, corner-angle sines ``sin_a`` ``(S,)`` and walk signals ``sig`` ``(S, 2)``
    or None: the GP mean flow of ``m`` (tabulated where ``m.table`` is set) integrated over
    ``s.horizon_s`` at ``s.dt``, at the walker's pace ``speed`` ``(S,)`` (m/s) if given.
    """
    H = s.steps
    n = len(pat)
    q = last_q[owner].copy()
    hist = np.zeros((n, H, 2))
    sig = None if sig is None else sig[owner]
    sa = sin_a[owner]
    table = m.table
    exact = table is None
    contextual = s.use_signal or s.use_curb_distance

    def flow(pat, q, sa, sig, state):
        if exact:
            if state is None:
                state = m.fields.gather(pat)
            v, support = state.mean_and_support(gp_inputs(q, sa, sig, s.use_signal, s.use_curb_distance)
                                                if contextual else q)
        else:
            if state is None:
                state = table.prepare(table.ids(pat, sig))
            v, support = table.lookup(state, q)
        return v, support, state

    v, support, state = flow(pat, q, sa, sig, None)
    scale = np.ones(n)
    if speed is not None:
        pace = np.linalg.norm(v, axis=1)
        scale = np.clip(speed[owner] / np.maximum(pace, 1e-6), *speed_clip)
    entered = np.zeros(n, bool)
    switched = np.zeros(n, bool)
    for h in range(H):
        if h > 0:
            v, support, _ = flow(pat, q, sa, sig, state)
        inside = support >= s.support_threshold
        leaving = entered & ~inside & ~switched
        entered |= inside
        if leaving.any():
            new = branch(m.successors, leaving, pat, w, owner)
            switched |= leaving
            if new is not None:
                pat, w, owner, rows = new  # one switch per path: successors do not branch again
                q, hist, sa = q[rows], hist[rows], sa[rows]
                entered, switched, scale = entered[rows], switched[rows], scale[rows]
                sig = None if sig is None else sig[rows]
                v, _, state = flow(pat, q, sa, sig, None)
        q = q + v * (scale[:, None] * s.dt)
        hist[:, h] = q
    return hist, w, owner


def branch(successors, leaving, pat, w, owner):
    """Replace each leaving path that has successor patterns by one path per successor
    (weights split by the transition counts; branches under 1e-3 are pruned).
    """
    n_succ = np.array([len(successors[p][0]) if leaves else 0 for p, leaves in zip(pat, leaving)])
    if not n_succ.any():
        return None
    rows, new_pat, new_w = [], [], []
    for r in range(len(pat)):
        if n_succ[r] == 0:
            rows.append(r), new_pat.append(pat[r]), new_w.append(w[r])
            continue
        succ, prob = successors[pat[r]]
        ok = w[r] * prob >= 1e-3
        if not ok.any():
            ok = prob == prob.max()
        for b, p in zip(succ[ok], prob[ok] / prob[ok].sum()):
            rows.append(r), new_pat.append(b), new_w.append(w[r] * p)
    rows = np.array(rows)
    return np.array(new_pat), np.array(new_w), owner[rows], rows


ALIGN_MODES = ("none", "pace", "heading")
#: largest turn (rad) by which ``align="heading"`` rotates a neighbour's future
MAX_ALIGN_TURN = np.radians(30.0)
#: speed (m/s) below which a heading is not trusted for alignment (the library's one such speed)
ALIGN_MIN_SPEED = HEADING_MIN_SPEED


def align_futures(fut: np.ndarray, X_nb: np.ndarray, feats: np.ndarray, offsets: np.ndarray, mode: str,
                  dt: float) -> np.ndarray:
    """Neighbours' futures ``(r, k, H, 2)`` brought to each walker's own motion [ours].

    ``X_nb`` ``(r, k, 2m)`` are the neighbours' window descriptions, ``feats`` ``(r, 2m)`` the
    walkers' (positions ``offsets`` steps of ``dt`` s back); velocities are taken over the last
    three sample points (the last second with the default description, :func:`window_motion`).
    ``"pace"``: each future is scaled by the walker's speed over the neighbour's (clipped to
    0.5..2); ``"heading"``: also rotated by the turn from the neighbour's heading to the walker's
    (at most ``MAX_ALIGN_TURN``; none where either is slower than ``ALIGN_MIN_SPEED``), so a future
    is used as a change relative to the walker's own motion. ``"none"``: unchanged.
    """
    if mode == "none" or len(offsets) < 3:
        return fut
    sw, hw = window_motion(feats, offsets, dt)
    return align_to_motion(fut, window_motion(X_nb, offsets, dt), (sw[:, None], hw[:, None]), mode)


def window_motion(X: np.ndarray, offsets: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Speeds (m/s) and headings (rad) ``(...)`` of window descriptions ``X`` ``(..., 2m)`` (positions
    ``offsets`` steps of ``dt`` s back): over the last three sample points (needs three or more).
    """
    m = len(offsets)
    span_s = float(offsets[-3] - offsets[-1]) * dt
    x = X.reshape(*X.shape[:-1], m, 2)
    v = (x[..., -1, :] - x[..., -3, :]) / span_s
    return _norm2(v), np.arctan2(v[..., 1], v[..., 0])


def align_to_motion(fut: np.ndarray, neighbours: tuple[np.ndarray, np.ndarray],
                    walkers: tuple[np.ndarray, np.ndarray], mode: str, work: Workspace | None = None) -> np.ndarray:
    """:func:`align_futures` from the speeds and headings (:func:`window_motion`) of the neighbours
    ``(r, k)`` and of the walkers (broadcasting against them, e.g. ``(r, 1)``).

    ``work``: where to take the result's memory from (the result is then
    overwritten by the next call with the same workspace).
    """
    (sn, hn), (sw, hw) = neighbours, walkers
    scale = np.minimum(np.maximum(sw / np.maximum(sn, 1e-9), 0.5), 2.0)
    fut = np.ascontiguousarray(fut, dtype=np.float64)
    out = None if work is None else work.get("aligned", fut.shape, np.float64)
    if mode != "heading":
        return np.multiply(fut, scale[..., None, None], out=out)
    turn = np.minimum(np.maximum((hw - hn + np.pi) % (2 * np.pi) - np.pi, -MAX_ALIGN_TURN), MAX_ALIGN_TURN)
    turn = np.where((sn < ALIGN_MIN_SPEED) | (sw < ALIGN_MIN_SPEED), 0.0, turn)
    factor = np.empty(turn.shape, np.complex128)  # scale * exp(i turn): one complex product per point
    np.multiply(scale, np.cos(turn), out=factor.real)
    np.multiply(scale, np.sin(turn), out=factor.imag)
    out = np.empty_like(fut) if out is None else out
    np.multiply(fut.view(np.complex128), factor[..., None, None], out=out.view(np.complex128))
    return out


def _norm2(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)`` of 2-vectors ``(..., 2)``, the same numbers with fewer calls."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


#: squared distances closer than this times the squared norms involved count as a tie when the
#: k-d tree's exact distances stand in for :meth:`ExemplarBank.nearest`'s expanded ones
#: (``|x|^2 - 2 f.x``, correct to about 1e-15 of those norms)
TIE_RTOL = 1e-12


class ExemplarBank:
    """Exemplar paths [ours]: for a walker and a chosen motion pattern, the futures of the nearest
    training windows *of that pattern* (positions every ``offsets`` samples back, in the learning
    frame), grouped by where they end. Keeps the walker's own offset, pace, stops and waits,
    which the GP mean flow averages away; the pattern weights still come from the scoring.
    ``align`` (see :func:`align_futures`) fits each future to the walker's pace and heading;
    ``traj`` (training trajectory of each window, fit only) lets a fit predict its own windows
    without their own futures (``exclude``).

    Neighbours are found with one k-d tree (:class:`scipy.spatial.cKDTree`) over every pattern's
    windows, each pattern displaced along one more axis by more than the windows' extent, so that
    one query asks for the nearest windows of each row's own pattern (:meth:`neighbours`).
    """

    def __init__(self, X: np.ndarray, F: np.ndarray, pat: np.ndarray, offsets: np.ndarray, n_patterns: int,
                 k: int = 8, group_m: float = 1.5, max_groups: int = 3, align: str = "none", dt: float = 0.1,
                 traj: np.ndarray | None = None):
        self.X, self.F, self.pat, self.offsets = X, F, pat, np.asarray(offsets, int)
        self.k, self.group_m, self.max_groups, self.align, self.dt = k, group_m, max_groups, align, dt
        self.members = [np.flatnonzero(pat == p) for p in range(n_patterns)]
        self._sizes = np.array([len(m) for m in self.members], int)
        # brute-force search per pattern, for patterns under k windows and for fit-time exclusions
        self._Xp = [X[m] for m in self.members]
        self._Xp2 = [(x * x).sum(1)[None, :] for x in self._Xp]
        self._Xp_2T = [(2.0 * x).T for x in self._Xp]  # 2 x^T: exactly twice the products, one step less
        self._traj = None if traj is None else [traj[m] for m in self.members]
        self._apart = 1.0 + 2.0 * np.sqrt(X.shape[1]) * float(np.ptp(X)) if len(X) else 1.0
        self._tree = cKDTree(np.concatenate([X, (pat * self._apart)[:, None]], axis=1)) if len(X) else None
        self._X2_max = float(max((x.max(initial=0.0) for x in self._Xp2), default=0.0))
        # each window's own speed and heading, for aligning its future to a walker's
        self._motion = window_motion(X, self.offsets, dt) if len(self.offsets) >= 3 else None

    def nearest(self, p: int, feats: np.ndarray, exclude: np.ndarray | None = None) -> np.ndarray:
        """Indices (into the pattern's members) of the ``k`` nearest exemplars of each feature row
        by brute force (``exclude``: per row, a training trajectory whose windows are not candidates).
        """
        X, X2 = self._Xp[p], self._Xp2[p]
        k = min(self.k, len(X))
        d2 = X2 - feats @ self._Xp_2T[p]  # |x|^2 - 2 f.x
        if exclude is not None and self._traj is not None:
            d2 = np.where(self._traj[p][None, :] == exclude[:, None], np.inf, d2)
        if k < len(X):
            nb = np.argpartition(d2, k - 1, axis=1)[:, :k]
        else:
            nb = np.broadcast_to(np.arange(len(X)), (len(feats), len(X)))
        r = np.arange(len(feats))[:, None]
        return nb[r, np.argsort(d2[r, nb], axis=1)]

    def neighbours(self, pat: np.ndarray, feats: np.ndarray, exclude: np.ndarray | None = None):
        """The nearest exemplars (bank rows, nearest first) of each row's pattern ``pat`` for feature
        rows ``feats``: batches ``[(rows, idx (r, k')), ...]`` (first every row whose pattern has
        ``k`` windows or more, then one batch per pattern with fewer, rows in pattern order), and
        the rows whose pattern has none. ``exclude``: per row, a training trajectory not to use.
        """
        order = np.argsort(pat, kind="stable")  # the rows of each pattern together, patterns in order
        size = self._sizes[pat[order]]
        batches = []
        full = order[size >= self.k]
        if len(full):
            if exclude is None:
                idx = self._query(pat[full], feats[full])
            else:
                idx = concat([self.members[p][self.nearest(p, feats[r], exclude[r])] for p, r in _runs(pat, full)])
            batches.append((full, idx))
        for p, rows in _runs(pat, order[(size > 0) & (size < self.k)]):
            batches.append((rows, self.members[p][self.nearest(p, feats[rows], None if exclude is None
                                                                else exclude[rows])]))
        return batches, order[size == 0]

    def _query(self, pat: np.ndarray, feats: np.ndarray) -> np.ndarray:
        """The ``k`` nearest windows (bank rows) of each row's pattern ``pat`` (rows in pattern order,
        each pattern with ``k`` windows or more) to feature rows ``feats``: those of :meth:`nearest`.

        The tree's exact distances rank the windows as :meth:`nearest`'s expanded ones do except
        where two are (nearly) equally far: the rows of a pattern where one row has such a tie
        among its ``k + 1`` nearest, or is farther from its pattern than the patterns are apart,
        are searched by :meth:`nearest` (the same ties broken the same way).
        """
        assert self._tree is not None  # there are windows
        z = np.concatenate([feats, (pat * self._apart)[:, None]], axis=1)
        dist, idx = self._tree.query(z, self.k + 1)
        d2 = dist * dist
        tol = TIE_RTOL * (self._X2_max + (feats * feats).sum(1))
        idx = idx[:, :self.k]
        doubtful = (((d2[:, 1:] - d2[:, :-1]) <= tol[:, None]).any(axis=1)
                    | (self.pat[idx] != pat[:, None]).any(axis=1))
        if doubtful.any():
            for p in np.unique(pat[doubtful]).tolist():
                mine = np.flatnonzero(pat == p)
                idx[mine] = self.members[p][self.nearest(p, feats[mine])]
        return idx

    def paths(self, pat, w, owner, feats, last_q, exclude=None):
        """Paths ``(m', H, 2)`` (learning frame), weights and owners for (pattern, weight, owner)
        triples; a pattern without exemplars returns None in its slot of ``missing``.
        ``exclude``: per walker, a training trajectory not to take futures from.
        """
        batches, missing = self.neighbours(pat, feats[owner], None if exclude is None else exclude[owner])
        walker = None
        if self.align != "none" and self._motion is not None:
            walker = window_motion(feats, self.offsets, self.dt)
        out_p, out_w, out_o = [], [], []
        for rows, idx in batches:  # idx: the neighbours (bank rows) of each row, nearest first
            fut = self.F[idx]
            if walker is not None and self._motion is not None:
                who = owner[rows]
                fut = align_to_motion(fut, (self._motion[0][idx], self._motion[1][idx]),
                                      (walker[0][who][:, None], walker[1][who][:, None]), self.align,
                                      work=thread_workspace())  # consumed below, before the next batch
            paths, share = group_futures_batch(np.asarray(fut, float), self.group_m, self.max_groups)
            keep = share > 0
            who = owner[rows[np.nonzero(keep)[0]]]
            out_p.append(paths[keep] + last_q[who][:, None, :])
            out_w.append((w[rows][:, None] * share)[keep])
            out_o.append(who)
        if not out_p:
            return None, missing
        return (concat(out_p), concat(out_w), concat(out_o)), missing


def _runs(pat: np.ndarray, rows: np.ndarray):
    """``(pattern, rows)`` for each run of one pattern in ``rows`` (ordered by pattern)."""
    if len(rows) == 0:
        return []
    p = pat[rows]
    cut = np.flatnonzero(p[1:] != p[:-1]) + 1
    return zip(p[np.r_[0, cut]].tolist(), np.split(rows, cut))


def concat(parts: list[np.ndarray]) -> np.ndarray:
    """``np.concatenate(parts)``, without a copy when there is one part."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)
