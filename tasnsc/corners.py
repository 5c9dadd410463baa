"""Corners estimated from tracks alone, for recordings that come without a map.

TASNSC needs each corner's point and its two curb directions. Without a map they are read off
the walkers:

1. **Walking lines.** Moving samples (speed above :data:`tasnsc.predictor.MOVING_SPEED`) vote in a
   Hough space of (heading mod 180 deg, perpendicular offset), weighted by the distance walked.
   The strongest line is taken, refined by a total-least-squares fit of its inliers, its inliers
   are removed, and so on. Each line is split into segments where the walkers leave gaps.
2. **Crosswalks.** Around the junction centre, crosswalks run *tangentially* (they ring the
   junction), sidewalks along the arms run *radially*; a diagonal crossing runs through the
   centre. The tangential segments walked by enough distinct walkers are the crosswalks.
3. **Corners.** Going round the centre, each pair of neighbouring crosswalks shares a corner.
   Each crosswalk crosses its road at a right angle (netconvert builds them so, and the SinD
   crosswalks are), so the road (and its curb) runs perpendicular to the crosswalk, away from the
   centre. The curb passes through the crosswalk's end on the corner's side (where the walkers'
   straight run over the road ends); the corner point is where the two curbs meet.

Stated assumptions, and where they fail: crosswalks perpendicular to their road (a skewed
zebra tilts the curb by its skew); a crosswalk end is where walkers stop walking straight (on
recordings where walkers cut the corner from one crosswalk to the next without a sidewalk
stretch, the end lands a few metres inside the block). ``tasnsc corners --scene`` reports the
errors against a scene's known corners.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter
from scipy.optimize import linear_sum_assignment

from .geometry import line_intersection
from .predictor import MOVING_SPEED
from .scene import Corner, Crossing, SceneError

#: Hough bins: heading (deg) and offset (m); inlier band around a line.
THETA_BIN_DEG = 1.0
RHO_BIN_M = 0.25
INLIER_DEG = 6.0
INLIER_M = 0.75
#: A segment ends where its walkers leave a gap longer than this along the line (m).
GAP_M = 2.5
#: A segment's ends: these percentiles of its walkers' positions along it.
END_PCT = 5.0
#: Arms: radial lines within this of each other (deg); sidewalk half-band (m); kerb percentile.
ARM_DEG = 20.0
SIDEWALK_M = 2.5
KERB_PCT = 0.5
#: Arms walked less than this share of the busiest arm are dropped (corner short-cuts).
MIN_ARM_SHARE = 0.2
#: Tangential: a segment's direction is within this of perpendicular to the centre's ray (deg).
TANGENTIAL_DEG = 40.0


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


def _moving_samples(tracks: pd.DataFrame, step_s: float):
    """Positions, unit headings, step lengths and track indices of moving samples every ``step_s``."""
    pos, head, w, tid = [], [], [], []
    for k, (_, g) in enumerate(tracks.sort_values(["track_id", "t"]).groupby("track_id", sort=False)):
        t = g["t"].to_numpy(float)
        p = g[["x", "y"]].to_numpy(float)
        if len(t) < 3 or t[-1] - t[0] < 2 * step_s:
            continue
        grid = np.arange(t[0], t[-1] + 1e-9, step_s)
        q = np.column_stack([np.interp(grid, t, p[:, 0]), np.interp(grid, t, p[:, 1])])
        d = np.diff(q, axis=0)
        step = np.hypot(d[:, 0], d[:, 1])
        ok = step / step_s > MOVING_SPEED
        if not ok.any():
            continue
        pos.append(0.5 * (q[:-1] + q[1:])[ok])
        head.append(d[ok] / step[ok, None])
        w.append(step[ok])
        tid.append(np.full(int(ok.sum()), k))
    if not pos:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty(0), np.empty(0, int)
    return np.concatenate(pos), np.concatenate(head), np.concatenate(w), np.concatenate(tid)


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
    left = np.ones(len(pos), bool)
    total = float(w.sum())
    n_th = int(round(180 / THETA_BIN_DEG))
    segments: list[Segment] = []
    for _ in range(max_lines):
        if left.sum() < 10:
            break
        th, p, ww = theta[left], pos[left], w[left]
        rho = -p[:, 0] * np.sin(th) + p[:, 1] * np.cos(th)
        lo, hi = float(rho.min()) - 1.0, float(rho.max()) + 1.0
        n_rho = max(2, int(np.ceil((hi - lo) / RHO_BIN_M)))
        h, _, _ = np.histogram2d(th, rho, bins=[n_th, n_rho], range=[[0, np.pi], [lo, hi]], weights=ww)
        h = gaussian_filter(h, sigma=(2.0, 2.0), mode=("wrap", "constant"))
        i, j = np.unravel_index(int(np.argmax(h)), h.shape)
        if h[i, j] <= 0 or ww.sum() < 0.01 * total:
            break
        th0: float = (i + 0.5) * np.pi / n_th
        rho0: float = lo + (j + 0.5) * (hi - lo) / n_rho
        idx = np.flatnonzero(left)
        inl = np.zeros(len(pos), bool)
        for _ in range(3):  # refit on the inliers of the current line
            nrm = np.array([-np.sin(th0), np.cos(th0)])
            dth = np.abs((theta[idx] - th0 + np.pi / 2) % np.pi - np.pi / 2)
            near = (dth < np.radians(INLIER_DEG)) & (np.abs(pos[idx] @ nrm - rho0) < INLIER_M)
            inl[:] = False
            inl[idx[near]] = True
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


def _turn_sign(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _meet(p, d, q, e) -> np.ndarray | None:
    """Where two lines meet; None when they are (nearly) parallel."""
    if abs(d[0] * e[1] - d[1] * e[0]) < 1e-6:
        return None
    return line_intersection(p, d, q, e)


def estimate_corners(tracks: pd.DataFrame, *, n_corners: int = 4, step_s: float = 0.3, min_tracks: int = 3,
                     where: str = "tracks", zone: float | None = None) -> tuple[list[Corner], list[Crossing], dict]:
    """Corners (and the crosswalks they were found from) estimated from ``tracks`` (track_id, t, x, y).

    Returns ``(corners, crossings, report)``; raises :class:`SceneError` naming what was found when
    the tracks do not show enough crosswalks.
    """
    for col in ("track_id", "t", "x", "y"):
        if col not in tracks.columns:
            raise SceneError(f"{where}: missing column {col!r}; expected track_id, t, x, y")
    if n_corners < 1:
        raise SceneError(f"{where}: n_corners is {n_corners}; expected >= 1")
    n_walkers = int(tracks["track_id"].nunique())
    pos, head, w, tid = _moving_samples(tracks, step_s)
    need = max(n_corners, 2)
    if len(pos) < 50:
        raise SceneError(f"{where}: found {n_walkers} walkers with {len(pos)} moving samples; "
                         f"too few to estimate corners (expected walkers crossing at least {need} crosswalks)")
    centre = np.median(pos, axis=0)
    tang: list[Segment] = []
    for _ in range(2):  # the centre of the crosswalk ring, then the ring again around it
        keep = _tangential_samples(pos, head, centre)
        segs = walking_segments(pos[keep], head[keep], w[keep], tid[keep], min_tracks=min_tracks)
        tang = _dedupe(sorted((s for s in segs if _is_tangential(s, centre)), key=lambda s: -s.weight))
        if len(tang) < 2:
            break
        top = tang[:max(n_corners, 2)]
        centre = np.average([s.centre for s in top], axis=0, weights=[s.weight for s in top])
    kw = {} if zone is None else {"zone": zone}
    c_arm = np.median(pos, axis=0)
    for _ in range(3):  # the point the arms' sidewalks converge on, then the arms around it
        radial = ~_tangential_samples(pos, head, c_arm) & (np.hypot(*(pos - c_arm).T) > 2.0)
        found, c_next = _corners_from_sidewalks(pos[radial], head[radial], w[radial], tid[radial], c_arm, min_tracks)
        if c_next is None or np.hypot(*(c_next - c_arm)) < 0.05:
            break
        c_arm = c_next
    if len(found) >= n_corners:
        found.sort(key=lambda c: -c[3])
        corners = [Corner.from_curbs(f"c{k}", tuple(pt), tuple(u1), tuple(u2), **kw)
                   for k, (pt, u1, u2, _s) in enumerate(found[:n_corners])]
        report = {"method": "sidewalks", "walkers": n_walkers, "moving_samples": int(len(pos)),
                  "centre": [float(v) for v in c_arm]}
        return corners, [], report
    ring_n = n_corners if n_corners > 2 else n_corners + 1
    if len(tang) < min(ring_n, need):
        raise SceneError(f"{where}: found {n_walkers} walkers and {len(tang)} crosswalk lines walked by at least "
                         f"{min_tracks} of them; need {need} crosswalks for {n_corners} corners")
    xw = sorted(tang[:ring_n], key=lambda s: np.arctan2(*(s.centre - centre)[::-1]))
    candidates = []
    for k in range(len(xw)):
        a, b = xw[k], xw[(k + 1) % len(xw)]
        if a is b:
            continue
        c = _corner_between(a, b, centre)
        if c is not None:
            candidates.append(c)
    if len(candidates) < n_corners:
        raise SceneError(f"{where}: found {len(xw)} crosswalks but only {len(candidates)} corners between "
                         f"neighbouring ones; expected {n_corners}")
    reach = 2.0 * max(float(np.hypot(*(s.centre - centre))) for s in xw)
    # not where the lines merely meet far off
    candidates = [c for c in candidates if np.hypot(*(c[0] - centre)) <= reach]
    if len(candidates) < n_corners:
        raise SceneError(f"{where}: found {n_walkers} walkers and {len(xw)} crosswalks but only {len(candidates)} "
                         f"plausible corners between neighbouring ones (within {reach:.0f} m of their centre); "
                         f"expected {n_corners}")
    candidates.sort(key=lambda c: -c[3])
    corners, crossings = [], []
    for k, (pt, u1, u2, _support) in enumerate(candidates[:n_corners]):
        corners.append(Corner.from_curbs(f"c{k}", tuple(pt), tuple(u1), tuple(u2), **kw))
    for k, s in enumerate(xw):
        (x0, y0), (x1, y1) = s.end(0), s.end(1)
        crossings.append(Crossing(f"x{k}", ((float(x0), float(y0)), (float(x1), float(y1)))))
    report = {"method": "crosswalks", "walkers": n_walkers, "moving_samples": int(len(pos)), "lines": len(segs),
              "crosswalks": [{"id": f"x{k}", "walkers": s.n_tracks, "length_m": round(s.length, 2)}
                             for k, s in enumerate(xw)],
              "centre": [float(v) for v in centre]}
    return corners, crossings, report


def _corners_from_sidewalks(pos, head, w, tid, centre, min_tracks):
    """Corners where the road-side edges of neighbouring arms' sidewalks meet.

    An arm is a bundle of radial walking lines; its sidewalks are the lines left and right of the
    arm's axis. The curb is the sidewalk walkers' edge towards the road (the
    :data:`KERB_PCT` percentile of their lateral offsets).
    """
    segs = walking_segments(pos, head, w, tid, min_tracks=min_tracks, min_length=8.0)
    lines = []
    for sg in segs:
        d = sg.direction if sg.direction @ (sg.centre - centre) > 0 else -sg.direction
        lines.append((float(np.arctan2(d[1], d[0])), d, sg))
    arms: list[list] = []
    for ang, d, sg in sorted(lines, key=lambda x: -x[2].weight):
        for arm in arms:
            if abs((ang - arm[0][0] + np.pi) % (2 * np.pi) - np.pi) < np.radians(ARM_DEG):
                arm.append((ang, d, sg))
                break
        else:
            arms.append([(ang, d, sg)])
    if not arms:
        return [], None
    heaviest = max(sum(sg.weight for _, _, sg in arm) for arm in arms)
    arms = [arm for arm in arms if sum(sg.weight for _, _, sg in arm) >= MIN_ARM_SHARE * heaviest]
    strong = [sg for arm in arms for _, _, sg in arm]
    A = np.zeros((2, 2))
    rhs = np.zeros(2)
    for sg in strong:  # least-squares point nearest all the arms' lines
        n = np.array([-sg.direction[1], sg.direction[0]])
        A += sg.weight * np.outer(n, n)
        rhs += sg.weight * n * (n @ sg.centre)
    new_centre = np.linalg.solve(A, rhs) if abs(np.linalg.det(A)) > 1e-6 * np.trace(A) ** 2 else None
    info = []
    theta = np.arctan2(head[:, 1], head[:, 0])
    for arm in arms:
        z = sum(sg.weight * np.exp(1j * a) for a, _, sg in arm)
        ang = float(np.angle(z))
        d = np.array([np.cos(ang), np.sin(ang)])
        nrm = np.array([-d[1], d[0]])
        sides = {}
        for _, _, sg in arm:
            side = 1 if nrm @ (sg.centre - centre) > 0 else -1
            if side in sides and sides[side].weight >= sg.weight:
                continue
            sides[side] = sg
        edges = {}
        for side, sg in sides.items():
            off = (pos - sg.centre) @ np.array([-sg.direction[1], sg.direction[0]])
            dth = np.abs((theta - np.arctan2(sg.direction[1], sg.direction[0]) + np.pi / 2) % np.pi - np.pi / 2)
            along = (pos - centre) @ d
            near = (np.abs(off) < SIDEWALK_M) & (dth < np.radians(15.0)) & (along > 0)
            if near.sum() < 20:
                continue
            lat = (pos[near] - centre) @ nrm  # left of the arm's axis > 0
            edges[side] = float(np.percentile(lat, KERB_PCT if side > 0 else 100 - KERB_PCT))
        info.append((ang, d, nrm, edges, sum(sg.n_tracks for _, _, sg in arm)))
    info.sort(key=lambda a: a[0])
    out = []
    for k in range(len(info)):
        a, b = info[k], info[(k + 1) % len(info)]
        if a is b or 1 not in a[3] or -1 not in b[3]:
            continue
        gap = (b[0] - a[0]) % (2 * np.pi)
        if not np.radians(15) < gap < np.radians(165):
            continue
        pa = centre + a[3][1] * a[2]
        pb = centre + b[3][-1] * b[2]
        pt = _meet(pa, a[1], pb, b[1])
        if pt is not None:
            out.append((pt, a[1], b[1], min(a[4], b[4])))
    return out, new_centre


def _tangential_samples(pos: np.ndarray, head: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Samples walking round the centre rather than towards or away from it."""
    ray = pos - centre
    r = np.hypot(ray[:, 0], ray[:, 1])
    cos = np.abs(np.einsum("ij,ij->i", ray, head)) / np.maximum(r, 1e-9)
    return (r > 2.0) & (cos < np.sin(np.radians(TANGENTIAL_DEG)))


def _is_tangential(s: Segment, centre: np.ndarray) -> bool:
    ray = s.centre - centre
    r = float(np.hypot(*ray))
    if r < 1.0:
        return False  # through the centre: a diagonal crossing
    cos = abs(float(ray @ s.direction)) / r
    return cos < np.sin(np.radians(TANGENTIAL_DEG))


def _dedupe(segs: list[Segment]) -> list[Segment]:
    """Drop weaker segments that overlap a stronger one (the same crosswalk found twice)."""
    out: list[Segment] = []
    for s in segs:
        if any(abs(float(s.direction @ o.direction)) > np.cos(np.radians(15))
               and abs(_turn_sign(o.direction, s.centre - o.centre)) < 3.0
               and abs(float((s.centre - o.centre) @ o.direction)) < 0.5 * (s.length + o.length) for o in out):
            continue
        out.append(s)
    return out


def _corner_between(a: Segment, b: Segment, centre: np.ndarray):
    """The corner shared by neighbouring crosswalks ``a`` and ``b``: point, curb directions, support."""
    ra = np.array([-a.direction[1], a.direction[0]])
    rb = np.array([-b.direction[1], b.direction[0]])
    if ra @ (a.centre - centre) < 0:
        ra = -ra
    if rb @ (b.centre - centre) < 0:
        rb = -rb
    ea = min((a.end(0), a.end(1)), key=lambda p: np.hypot(*(p - b.centre)))
    eb = min((b.end(0), b.end(1)), key=lambda p: np.hypot(*(p - a.centre)))
    pt = _meet(ea, ra, eb, rb)
    if pt is None:
        return None
    angle = np.degrees(np.arccos(np.clip(ra @ rb, -1, 1)))
    if not 15.0 < angle < 165.0:
        return None
    return pt, ra, rb, min(a.n_tracks, b.n_tracks)


def corner_errors(estimated: list[Corner], truth: list[Corner]) -> pd.DataFrame:
    """Match estimated to true corners (nearest points, one to one) and measure the errors.

    Columns: corner (true id), estimate (id), point_m, angle_deg (corner angle), curb_deg (the
    larger direction error of the two curbs).
    """
    if not estimated or not truth:
        return pd.DataFrame(columns=["corner", "estimate", "point_m", "angle_deg", "curb_deg"])
    d = np.array([[np.hypot(*(np.subtract(e.point, t.point))) for e in estimated] for t in truth])
    rows = []
    for i, j in zip(*linear_sum_assignment(d)):
        t, e = truth[i], estimated[j]
        curb = max(_angle_between(t.curb1, e.curb1), _angle_between(t.curb2, e.curb2))
        rows.append({"corner": t.id, "estimate": e.id, "point_m": float(d[i, j]),
                     "angle_deg": abs(t.frame.angle_deg - e.frame.angle_deg), "curb_deg": curb})
    return pd.DataFrame(rows)


def _angle_between(u, v) -> float:
    u, v = np.asarray(u, float), np.asarray(v, float)
    return float(np.degrees(np.arccos(np.clip(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)), -1, 1))))


def corners_json(corners: list[Corner], crossings: list[Crossing], report: dict, *, dt: float | None = None) -> dict:
    """The corners file ``import-csv`` reads, with the estimation report under ``estimated_from_tracks``."""
    out: dict = {"corners": [c.to_dict() for c in corners],
                 "crossings": [x.to_dict() for x in crossings],
                 "estimated_from_tracks": report}
    if dt is not None:
        out["dt"] = dt
    return out


__all__ = ["Segment", "walking_segments", "estimate_corners", "corner_errors", "corners_json"]
