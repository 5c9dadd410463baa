"""The environment's predictions: ask the predictor for the selected walkers, score them later.

Each prediction's best path is kept until its horizon has passed, then compared with what the
walker did (ADE and FDE, m).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from tasnsc.data.scene import corner_walk_signal, nearest_corner
from tasnsc.evaluation.gate import gated_predict_batch
from tasnsc.evaluation.metrics import ade, fde


def tail(history, n: int) -> np.ndarray:
    """The last ``n`` positions (fewer when there are fewer) of a walker's ``history`` (a deque of
    (x, y)) as an ``(m, 2)`` array, read from its end: not the whole history converted each step."""
    m = min(n, len(history))
    return np.array([history[i] for i in range(-m, 0)], dtype=float).reshape(m, 2)


class WalkerHistory(Mapping):
    """The last ``keep`` positions of every walker present, in one ring buffer ``(keep, slots, 2)``
    (time, walker slot): a step writes every walker's position with one assignment, and the
    observed windows of many walkers are read with one gather (:meth:`windows`), instead of a
    deque per walker converted walker by walker.

    As a mapping: walker id -> its positions ``(m, 2)``, oldest first (``m`` up to ``keep``), the
    walkers in order of arrival (a walker that leaves is forgotten; one that comes back starts anew).
    """

    def __init__(self, keep: int):
        self.keep = int(keep)
        self._slot: dict[str, int] = {}  # walker id -> slot, in order of arrival
        self._free: list[int] = []
        self._buf = np.zeros((self.keep, 8, 2))
        self._first = np.zeros(8, np.int64)  # the step of each slot's first position
        self._n = 0  # steps appended
        self._ids: tuple = ()  # the ids of the last step, and their slots
        self._id_slots = np.zeros(0, np.int64)
        self._order: np.ndarray | None = np.zeros(0, np.int64)  # the slots in mapping order (None: stale)

    def append(self, ids, positions) -> None:
        """One step: ``positions`` ``(x, y)`` of the walkers ``ids`` (those absent are dropped)."""
        ids = tuple(ids)
        if ids != self._ids:
            slot, present = self._slot, set(ids)
            for pid in [p for p in slot if p not in present]:
                self._free.append(slot.pop(pid))
            for pid in ids:
                if pid not in slot:
                    slot[pid] = s = self._free.pop() if self._free else len(slot) + len(self._free)
                    if s >= self._buf.shape[1]:
                        self._grow(s + 1)
                    self._first[s] = self._n
            self._ids = ids
            self._id_slots = np.fromiter((slot[p] for p in ids), np.int64, len(ids))
            self._order = None
        if ids:
            self._buf[self._n % self.keep, self._id_slots] = np.asarray(positions, float).reshape(len(ids), 2)
        self._n += 1

    def _grow(self, need: int) -> None:
        n = max(need, 2 * self._buf.shape[1])
        buf = np.zeros((self.keep, n, 2))
        buf[:, :self._buf.shape[1]] = self._buf
        first = np.zeros(n, np.int64)
        first[:len(self._first)] = self._first
        self._buf, self._first = buf, first

    def slots(self, pids=None) -> np.ndarray:
        """The slots of ``pids`` (all walkers, in mapping order, by default)."""
        if pids is None:
            if self._order is None:
                self._order = np.fromiter(self._slot.values(), np.int64, len(self._slot))
            return self._order
        return np.fromiter((self._slot[p] for p in pids), np.int64, len(pids))

    def lengths(self, slots: np.ndarray) -> np.ndarray:
        """Positions kept of the walkers in ``slots``."""
        return np.minimum(self._n - self._first[slots], self.keep)

    def last(self, slots: np.ndarray | None = None) -> np.ndarray:
        """The latest positions ``(n, 2)`` of the walkers in ``slots`` (all, in mapping order, by default)."""
        s = self.slots() if slots is None else slots
        return self._buf[(self._n - 1) % self.keep, s]

    def back(self, slots: np.ndarray, m: np.ndarray) -> np.ndarray:
        """Each walker's position ``m`` steps before its latest (``m >= 1``; 1 is the latest), ``(n, 2)``."""
        return self._buf[(self._n - m) % self.keep, slots]

    def windows(self, slots: np.ndarray, n: int) -> np.ndarray:
        """The last ``n`` positions ``(len(slots), n, 2)`` of each walker in ``slots`` (``n <= keep``),
        a young walker's padded at the front by holding its first position."""
        t = np.maximum(np.arange(self._n - n, self._n)[None, :], self._first[slots][:, None])
        return self._buf[t % self.keep, slots[:, None]]

    def __getitem__(self, pid) -> np.ndarray:
        s = self._slot[pid]
        m = int(min(self._n - self._first[s], self.keep))
        return self._buf[np.arange(self._n - m, self._n) % self.keep, s]

    def __contains__(self, pid) -> bool:
        return pid in self._slot

    def __iter__(self):
        return iter(self._slot)

    def __len__(self) -> int:
        return len(self._slot)


def load_predictor(arg):
    """The env's ``predictor`` argument as a predictor: None, ``"cv"`` (constant velocity), a model
    file (str or Path) or a fitted predictor object."""
    if arg is None:
        return None
    if isinstance(arg, str) and arg == "cv":
        from tasnsc.predictors.baselines import ConstantVelocity

        return ConstantVelocity()
    if isinstance(arg, (str, Path)):
        from tasnsc.predictors.persist import read_model

        return read_model(arg)
    return arg


class PredictionLog:
    """Predictions of ``predictor`` on the corners of ``net``; ``obs_steps`` samples observed
    (a young track is padded by holding its first position), ``horizon_s`` predicted."""

    def __init__(self, predictor, net, obs_steps: int, horizon_s: float):
        self.predictor, self.net, self.obs_steps, self.horizon_s = predictor, net, obs_steps, horizon_s
        self.pending: deque = deque()  # (t due, walker id, best path (H, 2))

    def predict(self, hist: Mapping, sel: list[str], signals: dict[str, str], t: float, info: dict):
        """Predictions (one per walker id in ``sel``) from the histories ``hist`` at time ``t`` (s);
        None without a predictor or walkers. Sets ``info["prediction_latency_s"]``."""
        if self.predictor is None or not sel:
            return None
        if isinstance(hist, WalkerHistory):
            obs = hist.windows(hist.slots(sel), self.obs_steps)
            obs_list, last = list(obs), obs[:, -1]
        else:
            obs_list = []
            for pid in sel:
                h = tail(hist[pid], self.obs_steps)
                if len(h) < self.obs_steps:
                    h = np.vstack([np.repeat(h[:1], self.obs_steps - len(h), axis=0), h])
                obs_list.append(h)
            last = np.stack([h[-1] for h in obs_list])
        corners = [self.net.corners[i] for i in self._nearest_corner(last).tolist()]
        by_corner: dict = {}  # one walk signal per corner (the walkers share it; the gate checks it unchanged)
        walk = []
        for c in corners:
            w = by_corner.get(c.id)
            if w is None:
                w = by_corner[c.id] = corner_walk_signal(c, lambda cid: [signals.get(f"ped_{cid}", "red")])[0]
            walk.append(w)
        lat: list[float] = []
        preds = gated_predict_batch(self.predictor, obs_list, corners, walk, timings=lat,
                                    describe=lambda i: f"walker {sel[i]!r} at t={t:g} s in the env")
        info["prediction_latency_s"] = lat[0]
        for pid, p in zip(sel, preds):
            self.pending.append((t + self.horizon_s, pid, p.paths[int(np.argmax(p.weights))]))
        return preds

    def _nearest_corner(self, xy: np.ndarray) -> np.ndarray:
        """:func:`tasnsc.data.scene.nearest_corner` of positions ``xy`` ``(n, 2)``, the corner points kept."""
        corners = self.net.corners
        if getattr(self, "_corner_pts_of", None) is not corners or len(self._corner_pts) != len(corners):
            self._corner_pts = np.array([c.point for c in corners])
            self._corner_pts_of = corners
        if not len(self._corner_pts):
            return nearest_corner(xy, corners)
        return np.argmin(np.linalg.norm(xy[:, None, :] - self._corner_pts[None], axis=-1), axis=1)

    def score(self, hist: Mapping, t: float, info: dict) -> None:
        """``info["prediction_ade_m"]`` / ``["prediction_fde_m"]`` of predictions whose horizon ended at ``t``."""
        if isinstance(hist, WalkerHistory):
            self._score_all(hist, t, info)
            return
        ades, fdes = [], []
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, pid, best = self.pending.popleft()
            h = hist.get(pid)
            if h is None:
                continue
            if len(h) < len(best):
                continue
            actual = h[len(h) - len(best):] if isinstance(hist, WalkerHistory) else tail(h, len(best))
            ades.append(ade(best, actual))
            fdes.append(fde(best, actual))
        if ades:
            info["prediction_ade_m"] = float(np.mean(ades))
            info["prediction_fde_m"] = float(np.mean(fdes))

    def _score_all(self, hist: WalkerHistory, t: float, info: dict) -> None:
        """:meth:`score` of the predictions due, read from ``hist`` at once (the numbers of
        :func:`~tasnsc.evaluation.metrics.ade` and :func:`~tasnsc.evaluation.metrics.fde`)."""
        due = []
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, pid, best = self.pending.popleft()
            if pid in hist:
                due.append((pid, best))
        if not due:
            return
        slots = hist.slots([pid for pid, _ in due])
        n = hist.lengths(slots)
        due = [(s, best) for (_, best), s, m in zip(due, slots.tolist(), n.tolist()) if m >= len(best)]
        if not due:
            return
        if len({len(best) for _, best in due}) != 1:  # paths of unequal lengths: one by one
            pairs = [(best, hist.windows(np.array([s]), len(best))[0]) for s, best in due]
            ades = [ade(b, a) for b, a in pairs]
            fdes = [fde(b, a) for b, a in pairs]
        else:
            best = np.stack([b for _, b in due])
            diff = best - hist.windows(np.array([s for s, _ in due]), best.shape[1])
            ades = np.linalg.norm(diff, axis=-1).mean(axis=1).tolist()
            fdes = [float(np.linalg.norm(d)) for d in diff[:, -1]]  # fde's norm of one vector
        info["prediction_ade_m"] = float(np.mean(ades))
        info["prediction_fde_m"] = float(np.mean(fdes))
