"""Straight walking stretches found in tracks: a Hough transform over the walkers' moving samples.

Used by :mod:`tasnsc.data.corners`. Moving samples (speed above :data:`tasnsc.data.motion.MOVING_SPEED`)
vote in a space of (heading mod 180 deg, perpendicular offset), weighted by the distance walked;
the strongest line is taken, refined (axial mean heading, weighted-median offset), its inliers
are removed, and so on. Each line is split into segments where its walkers leave gaps.
:func:`track_samples` also returns the walkers' waiting places (:class:`Waits`: standing at least
:data:`WAIT_S`, then walking off), which mark the kerbs of signalised crosswalks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter

from .motion import MOVING_SPEED

#: Hough bins: heading (deg) and offset (m); inlier band around a line.
THETA_BIN_DEG = 1.0
RHO_BIN_M = 0.25
INLIER_DEG = 6.0
INLIER_M = 0.75
#: A segment ends where its walkers leave a gap longer than this along the line (m).
GAP_M = 2.5
#: A segment's ends: these percentiles of its walkers' positions along it.
END_PCT = 5.0
#: A sidewalk's band around its walking line (m), and the percentile of its walkers' lateral
#: offsets that places its kerb-side edge (:func:`kerb_edge`).
SIDEWALK_M = 2.5
KERB_PCT = 0.5
#: The band reaches further toward the road, a step at a time up to the most, while walkers
#: still walk at its road-side limit (a wide sidewalk's kerb-side walkers are not cut off).
SIDEWALK_STEP_M = 0.5
SIDEWALK_MAX_M = 6.0
RIM_DENSITY = 0.5  # the band grows while its outermost step holds this share of the band's mean density


@dataclass(frozen=True)
class Segment:
    """A straight stretch walked by several walkers: centre, unit direction, extent, support."""

    centre: np.ndarray
    direction: np.ndarray
    s0: float  # along-line extent of the inliers, m (centre at 0)
    s1: float
    n_tracks: int
    weight: float  # metres walked along it

    def end(self, k: int) -> np.ndarray:
        """End ``k`` of the segment ``(2,)``: 0 at ``s0``, 1 at ``s1`` along its direction."""
        return self.centre + (self.s0 if k == 0 else self.s1) * self.direction

    @property
    def length(self) -> float:
        """Along-line extent of the segment (m)."""
        return self.s1 - self.s0


#: A waiting place: a walker standing (slower than MOVING_SPEED) for at least this long (s) ...
WAIT_S = 2.0
#: ... and then walking off; its departure direction is towards where it is this far on (m).
DEPART_M = 2.0


@dataclass(frozen=True)
class Waits:
    """Waiting places: where walkers stood before walking off, and which way they went.

    Walkers wait at the kerb of a crosswalk for the signal, so waiting places mark the curbs.
    """

    pos: np.ndarray  # (k, 2) mean position while standing, m
    direction: np.ndarray  # (k, 2) unit direction of departure
    tid: np.ndarray  # (k,) track index (as in :func:`moving_samples`)


def _track_arrays(tracks: pd.DataFrame):
    """Per track, its times and positions, sorted by time: pandas' groupby without its per-group cost."""
    tid_codes, _ = pd.factorize(tracks["track_id"], sort=True)
    t_all = tracks["t"].to_numpy(float)
    xy_all = tracks[["x", "y"]].to_numpy(float)
    order = np.lexsort((t_all, tid_codes))
    codes = tid_codes[order]
    bounds = np.flatnonzero(np.diff(codes)) + 1
    for a, b in zip(np.r_[0, bounds], np.r_[bounds, len(order)]):
        yield t_all[order[a:b]], xy_all[order[a:b]]


def _resampled(t: np.ndarray, p: np.ndarray, step_s: float) -> np.ndarray | None:
    """One track's positions every ``step_s`` (linear interpolation); None when too short."""
    if len(t) < 3 or t[-1] - t[0] < 2 * step_s:
        return None
    grid = np.arange(t[0], t[-1] + 1e-9, step_s)
    return np.column_stack([np.interp(grid, t, p[:, 0]), np.interp(grid, t, p[:, 1])])


def _track_waits(q: np.ndarray, still: np.ndarray, step_s: float):
    """Waiting places of one resampled track ``q``: (position, unit departure direction) pairs."""
    out = []
    edges = np.diff(np.r_[0, still.astype(int), 0])
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        if (b - a) * step_s < WAIT_S:
            continue
        here = q[a:b + 1].mean(axis=0)
        later = q[b + 1:]
        far = np.flatnonzero(np.hypot(*(later - here).T) >= DEPART_M)
        if not len(far):
            continue  # stood until the end of the track: no departure
        d = later[far[0]] - here
        out.append((here, d / np.hypot(*d)))
    return out


def track_samples(tracks: pd.DataFrame, step_s: float):
    """Moving samples (as :func:`moving_samples`) and the waiting places (:class:`Waits`) of ``tracks``."""
    pos, head, w, tid, waits = [], [], [], [], []
    for k, (t, p) in enumerate(_track_arrays(tracks)):
        q = _resampled(t, p, step_s)
        if q is None:
            continue
        d = np.diff(q, axis=0)
        step = np.hypot(d[:, 0], d[:, 1])
        ok = step / step_s > MOVING_SPEED
        waits += [(here, dep, k) for here, dep in _track_waits(q, ~ok, step_s)]
        if not ok.any():
            continue
        pos.append(0.5 * (q[:-1] + q[1:])[ok])
        head.append(d[ok] / step[ok, None])
        w.append(step[ok])
        tid.append(np.full(int(ok.sum()), k))
    wt = Waits(np.array([x[0] for x in waits]).reshape(-1, 2), np.array([x[1] for x in waits]).reshape(-1, 2),
               np.array([x[2] for x in waits], int))
    if not pos:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty(0), np.empty(0, int), wt
    return np.concatenate(pos), np.concatenate(head), np.concatenate(w), np.concatenate(tid), wt


def moving_samples(tracks: pd.DataFrame, step_s: float):
    """Positions, unit headings, step lengths and track indices of moving samples every ``step_s``."""
    return track_samples(tracks, step_s)[:4]


def _axial_mean(theta: np.ndarray, weights: np.ndarray) -> float:
    """Mean of headings modulo 180 deg (doubled-angle average)."""
    z = np.sum(weights * np.exp(2j * theta))
    return float(np.mod(np.angle(z) / 2, np.pi))


def _weighted_median(v: np.ndarray, weights: np.ndarray) -> float:
    o = np.argsort(v)
    c = np.cumsum(weights[o])
    return float(v[o][np.searchsorted(c, 0.5 * c[-1])])


def walking_segments(pos, head, w, tid, *, max_lines: int = 24, min_tracks: int = 3,
                     min_length: float = 4.0) -> list[Segment]:
    """Hough-detected straight walking stretches, strongest first."""
    theta = np.mod(np.arctan2(head[:, 1], head[:, 0]), np.pi)
    rho_all = -pos[:, 0] * np.sin(theta) + pos[:, 1] * np.cos(theta)
    left = np.ones(len(pos), bool)
    total = float(w.sum())
    n_th = int(round(180 / THETA_BIN_DEG))
    th_bin = np.minimum((theta / np.pi * n_th).astype(int), n_th - 1)
    segments: list[Segment] = []
    for _ in range(max_lines):
        if left.sum() < 10:
            break
        rho, ww = rho_all[left], w[left]
        lo, hi = float(rho.min()) - 1.0, float(rho.max()) + 1.0
        n_rho = max(2, int(np.ceil((hi - lo) / RHO_BIN_M)))
        r_bin = np.minimum(((rho - lo) / (hi - lo) * n_rho).astype(int), n_rho - 1)
        h = np.bincount(th_bin[left] * n_rho + r_bin, weights=ww, minlength=n_th * n_rho).reshape(n_th, n_rho)
        h = gaussian_filter(h, sigma=(2.0, 2.0), mode=("wrap", "constant"))
        i, j = np.unravel_index(int(np.argmax(h)), h.shape)
        if h[i, j] <= 0 or ww.sum() < 0.01 * total:
            break
        th0: float = (i + 0.5) * np.pi / n_th
        rho0: float = lo + (j + 0.5) * (hi - lo) / n_rho
        idx = np.flatnonzero(left)
        # the refits move the line by about a bin: only samples in a loose band round it can be inliers
        nrm = np.array([-np.sin(th0), np.cos(th0)])
        dth = np.abs((theta[idx] - th0 + np.pi / 2) % np.pi - np.pi / 2)
        cand = idx[(dth < np.radians(INLIER_DEG + 10.0)) & (np.abs(pos[idx] @ nrm - rho0) < INLIER_M + 2.0)]
        inl = np.zeros(len(pos), bool)
        for _ in range(3):  # refit on the inliers of the current line
            nrm = np.array([-np.sin(th0), np.cos(th0)])
            dth = np.abs((theta[cand] - th0 + np.pi / 2) % np.pi - np.pi / 2)
            near = (dth < np.radians(INLIER_DEG)) & (np.abs(pos[cand] @ nrm - rho0) < INLIER_M)
            inl[:] = False
            inl[cand[near]] = True
            if near.sum() < 5:
                break
            th0 = _axial_mean(theta[inl], w[inl])
            rho0 = _weighted_median(pos[inl] @ np.array([-np.sin(th0), np.cos(th0)]), w[inl])
        if inl.sum() < 5:
            left[idx[np.abs(pos[idx] @ np.array([-np.sin(th0), np.cos(th0)]) - rho0) < INLIER_M]] = False
            continue
        left &= ~inl
        d = np.array([np.cos(th0), np.sin(th0)])
        base = rho0 * np.array([-np.sin(th0), np.cos(th0)])
        s = (pos[inl] - base) @ d
        order = np.argsort(s)
        s_sorted, t_sorted, w_sorted = s[order], tid[inl][order], w[inl][order]
        cuts = np.flatnonzero(np.diff(s_sorted) > GAP_M) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(s_sorted)]):
            ss = s_sorted[a:b]
            n_tr = len(np.unique(t_sorted[a:b]))
            lo_s, hi_s = (float(v) for v in np.percentile(ss, [END_PCT, 100 - END_PCT]))
            if n_tr < min_tracks or hi_s - lo_s < min_length:
                continue
            mid = 0.5 * (lo_s + hi_s)
            segments.append(Segment(base + mid * d, d, lo_s - mid, hi_s - mid, n_tr, float(w_sorted[a:b].sum())))
    return segments


def kerb_edge(pos, theta, centre, d, nrm, side: int, sg: Segment) -> float | None:
    """The road-side edge (lateral offset from the arm's axis ``d``, ``nrm`` its left) of the
    sidewalk whose walking line is ``sg``, on ``side`` of the axis: the :data:`KERB_PCT` percentile
    of the lateral offsets of the samples walking along it, within :data:`SIDEWALK_M` of the line
    away from the road and, toward it, as far as the sidewalk's walkers reach: the band grows by
    :data:`SIDEWALK_STEP_M` while its road-side step holds at least :data:`RIM_DENSITY` of the
    band's mean density of samples, up to :data:`SIDEWALK_MAX_M`. None with fewer than 20 samples.
    """
    n_sg = np.array([-sg.direction[1], sg.direction[0]])
    out = (pos - sg.centre) @ n_sg * (side * np.sign(n_sg @ nrm) or 1.0)  # > 0: away from the road
    dth = np.abs((theta - np.arctan2(sg.direction[1], sg.direction[0]) + np.pi / 2) % np.pi - np.pi / 2)
    base = (out < SIDEWALK_M) & (dth < np.radians(15.0)) & ((pos - centre) @ d > 0)
    reach = SIDEWALK_M
    while True:
        near = base & (out > -reach)
        n = int(near.sum())
        if n < 20:
            return None
        # walkers still as dense at the band's road-side limit as across the band: the sidewalk goes on
        rim = int((near & (out < SIDEWALK_STEP_M - reach)).sum())
        if rim < RIM_DENSITY * n * SIDEWALK_STEP_M / (reach + SIDEWALK_M) or reach >= SIDEWALK_MAX_M:
            break
        reach += SIDEWALK_STEP_M
    lat = (pos[near] - centre) @ nrm  # left of the arm's axis > 0
    return float(np.percentile(lat, KERB_PCT if side > 0 else 100 - KERB_PCT))
