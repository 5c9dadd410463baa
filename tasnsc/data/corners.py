"""Corners estimated from tracks alone, for recordings that come without a map.

TASNSC needs each corner's point and its two curb directions. Without a map they are read off
the walkers' straight walking lines (:mod:`tasnsc.data.walking_lines`), classified around the
junction centre:

1. **Sidewalks** (first choice). Lines pointing away from the centre (*radial*) are bundled into
   arms (lines within :data:`ARM_DEG`; arms walked less than :data:`MIN_ARM_SHARE` of the busiest
   are corner short-cuts and dropped); the centre is the least-squares point of the arms' lines.
   The curb of a sidewalk is its walkers' edge towards the road (the :data:`KERB_PCT` percentile
   of their lateral offsets); the curbs of neighbouring arms meet at the corner, and the curbs
   point along the arms.
2. **Crosswalks** (when the walkers keep to the crosswalks and few walk along the arms, as on the
   SinD samples). Lines running round the centre (*tangential*) ring the junction; each pair of
   neighbouring crosswalks shares a corner. Each crosswalk crosses its road at a right angle
   (netconvert builds them so, and the SinD crosswalks are), so the curb runs perpendicular to the
   crosswalk, away from the centre, through the crosswalk's end on the corner's side (where the
   walkers' straight run ends); the corner point is where the two curbs meet.

Stated assumptions, and where they fail: arms straight near the junction; for the crosswalk
method, crosswalks perpendicular to their road (a skewed zebra tilts the curb by its skew) and a
crosswalk end where the walkers stop walking straight (where walkers cut from one crosswalk to
the next, the end lands a few metres inside the block). ``tasnsc corners --scene`` reports the
errors against a scene's known corners.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from ..curbside.geometry import angle_between, line_intersection
from .scene import Corner, Crossing, SceneError
from .walking_lines import Segment, moving_samples, walking_segments

#: Arms: radial lines within this of each other (deg); sidewalk half-band (m); kerb percentile.
ARM_DEG = 20.0
SIDEWALK_M = 2.5
KERB_PCT = 0.5
#: Arms walked less than this share of the busiest arm are dropped (corner short-cuts).
MIN_ARM_SHARE = 0.2
#: Tangential: a segment's direction is within this of perpendicular to the centre's ray (deg).
TANGENTIAL_DEG = 40.0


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
    pos, head, w, tid = moving_samples(tracks, step_s)
    need = max(n_corners, 2)
    if len(pos) < 50:
        raise SceneError(f"{where}: found {n_walkers} walkers with {len(pos)} moving samples; "
                         f"too few to estimate corners (expected walkers crossing at least {need} crosswalks)")
    kw = {} if zone is None else {"zone": zone}
    start = np.median(pos, axis=0)
    c_arm = start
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
    # too few walkers along the arms: the crosswalk ring around the junction
    centre = start
    tang: list[Segment] = []
    for _ in range(2):  # the centre of the crosswalk ring, then the ring again around it
        keep = _tangential_samples(pos, head, centre)
        segs = walking_segments(pos[keep], head[keep], w[keep], tid[keep], min_tracks=min_tracks)
        tang = _dedupe(sorted((s for s in segs if _is_tangential(s, centre)), key=lambda s: -s.weight))
        if len(tang) < 2:
            break
        top = tang[:max(n_corners, 2)]
        centre = np.average([s.centre for s in top], axis=0, weights=[s.weight for s in top])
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
        curb = float(max(angle_between(np.asarray(t.curb1), np.asarray(e.curb1)),
                         angle_between(np.asarray(t.curb2), np.asarray(e.curb2))))
        rows.append({"corner": t.id, "estimate": e.id, "point_m": float(d[i, j]),
                     "angle_deg": abs(t.frame.angle_deg - e.frame.angle_deg), "curb_deg": curb})
    return pd.DataFrame(rows)


def corners_json(corners: list[Corner], crossings: list[Crossing], report: dict, *, dt: float | None = None) -> dict:
    """The corners file ``import-csv`` reads, with the estimation report under ``estimated_from_tracks``."""
    out: dict = {"corners": [c.to_dict() for c in corners],
                 "crossings": [x.to_dict() for x in crossings],
                 "estimated_from_tracks": report}
    if dt is not None:
        out["dt"] = dt
    return out


__all__ = ["estimate_corners", "corner_errors", "corners_json"]
