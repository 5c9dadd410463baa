"""The corner-finding methods of :mod:`tasnsc.data.corners` (sidewalks, crosswalk ring, crosswalk
pair; described there), and the samples, candidates and results they share.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..curbside.geometry import angle_between, line_intersection
from .walking_lines import SIDEWALK_M, Segment, Waits, kerb_edge, track_samples, walking_segments

#: Arms: radial lines within this of each other (deg). The sidewalk band and kerb percentile:
#: :data:`tasnsc.data.walking_lines.SIDEWALK_M`, :data:`~tasnsc.data.walking_lines.KERB_PCT`.
ARM_DEG = 20.0
#: Arms walked less than this share of the busiest arm are dropped (corner short-cuts).
MIN_ARM_SHARE = 0.2
#: Tangential: a segment's direction is within this of perpendicular to the centre's ray (deg).
TANGENTIAL_DEG = 40.0
#: Crosswalk pair: waiting places within this of a crosswalk's line (m), leaving along it (deg).
WAIT_BAND_M = 2.0
WAIT_ALIGN_DEG = 15.0
#: Waiting walkers that place a curb (fewer: the end of the straight run places it).
MIN_WAITERS = 2
#: Plausible corners: angle between the curbs (deg); distance from where the walkers' lines meet (m).
ANGLE_OK_DEG = (45.0, 135.0)
MEET_OK_M = 10.0


def _turn_sign(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _meet(p, d, q, e) -> np.ndarray | None:
    """Where two lines meet; None when they are (nearly) parallel."""
    if abs(d[0] * e[1] - d[1] * e[0]) < 1e-6:
        return None
    return line_intersection(p, d, q, e)


@dataclass(frozen=True)
class _Samples:
    """The walkers' moving samples and waiting places, kept by track so walkers can be resampled."""

    pos: np.ndarray
    head: np.ndarray
    w: np.ndarray
    tid: np.ndarray
    waits: Waits
    n_walkers: int

    @classmethod
    def of(cls, tracks: pd.DataFrame, step_s: float) -> _Samples:
        """The samples of ``tracks`` every ``step_s`` (s)."""
        pos, head, w, tid, waits = track_samples(tracks, step_s)
        return cls(pos, head, w, tid, waits, int(tracks["track_id"].nunique()))

    def resample(self, rng: np.random.Generator) -> _Samples:
        """As many walkers drawn with replacement; a walker drawn twice counts as two walkers."""
        picks = rng.integers(self.n_walkers, size=self.n_walkers)
        cols: dict[str, list] = {k: [] for k in ("pos", "head", "w", "tid", "wpos", "wdir", "wtid")}
        by_m, by_w = _rows_by_track(self.tid, self.n_walkers), _rows_by_track(self.waits.tid, self.n_walkers)
        for new, old in enumerate(picks):
            m, q = by_m[old], by_w[old]
            cols["pos"].append(self.pos[m])
            cols["head"].append(self.head[m])
            cols["w"].append(self.w[m])
            cols["tid"].append(np.full(len(m), new))
            cols["wpos"].append(self.waits.pos[q])
            cols["wdir"].append(self.waits.direction[q])
            cols["wtid"].append(np.full(len(q), new))
        c = {k: np.concatenate(v) for k, v in cols.items()}
        return _Samples(c["pos"].reshape(-1, 2), c["head"].reshape(-1, 2), c["w"], c["tid"].astype(int),
                        Waits(c["wpos"].reshape(-1, 2), c["wdir"].reshape(-1, 2), c["wtid"].astype(int)),
                        self.n_walkers)


def _rows_by_track(tid: np.ndarray, n: int) -> list[np.ndarray]:
    """Row indices of each track ``0..n-1``."""
    order = np.argsort(tid, kind="stable")
    cuts = np.searchsorted(tid[order], np.arange(n + 1))
    return [order[cuts[k]:cuts[k + 1]] for k in range(n)]


@dataclass
class _Found:
    """A corner candidate: point, curb directions, support, where its walkers' lines meet.

    Support: the walkers on the lines it was found from (one on two lines counts twice); for a
    crosswalk pair, the walkers waiting on the corner's side of its two crosswalks.
    """

    point: np.ndarray
    curb1: np.ndarray
    curb2: np.ndarray
    support: int
    meet: np.ndarray
    crosswalks: tuple = ()  # the crosswalk pair it was found from (crosswalk-pair method)


@dataclass
class _Result:
    """What one method found: corners (best first), the crosswalks used, report fields, or why not."""

    method: str
    found: list[_Found] = field(default_factory=list)
    crosswalks: list[Segment] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    why: str = ""


def _by_sidewalks(smp: _Samples, min_tracks: int, start: np.ndarray | None = None) -> _Result:
    """Method 1: neighbouring arms' sidewalk curbs (see the module docstring)."""
    pos, head, w, tid = smp.pos, smp.head, smp.w, smp.tid
    c_arm = np.median(pos, axis=0) if start is None else start
    found: list[_Found] = []
    for _ in range(3 if start is None else 1):  # the point the arms' sidewalks converge on, then the arms around it
        radial = ~_tangential_samples(pos, head, c_arm) & (np.hypot(*(pos - c_arm).T) > 2.0)
        found, c_next = _corners_from_sidewalks(pos[radial], head[radial], w[radial], tid[radial], c_arm, min_tracks)
        if c_next is None or np.hypot(*(c_next - c_arm)) < 0.05:
            break
        c_arm = c_next
    found.sort(key=lambda f: -f.support)
    why = "" if found else f"no two neighbouring sidewalk arms walked by at least {min_tracks} walkers each"
    return _Result("sidewalks", found, [], {"centre": [float(v) for v in c_arm]}, why)


def _by_ring(smp: _Samples, n_corners: int, min_tracks: int, start: np.ndarray | None = None) -> _Result:
    """Method 2: neighbouring crosswalks of the ring round the junction (see the module docstring)."""
    pos, head, w, tid = smp.pos, smp.head, smp.w, smp.tid
    centre = np.median(pos, axis=0) if start is None else start
    tang: list[Segment] = []
    segs: list[Segment] = []
    for _ in range(2 if start is None else 1):  # the centre of the crosswalk ring, then the ring again around it
        keep = _tangential_samples(pos, head, centre)
        segs = walking_segments(pos[keep], head[keep], w[keep], tid[keep], min_tracks=min_tracks)
        tang = _dedupe(sorted((s for s in segs if _is_tangential(s, centre)), key=lambda s: -s.weight))
        if len(tang) < 2:
            break
        top = tang[:max(n_corners, 2)]
        centre = np.average([s.centre for s in top], axis=0, weights=[s.weight for s in top])
    ring_n = n_corners if n_corners > 2 else n_corners + 1
    need = min(ring_n, max(n_corners, 2))
    if len(tang) < need:
        return _Result("ring", why=f"{len(tang)} crosswalk lines round a centre walked by at least {min_tracks} "
                                   f"walkers; need {need}")
    xw = sorted(tang[:ring_n], key=lambda s: np.arctan2(*(s.centre - centre)[::-1]))
    reach = 2.0 * max(float(np.hypot(*(s.centre - centre))) for s in xw)
    found = []
    for k in range(len(xw)):
        a, b = xw[k], xw[(k + 1) % len(xw)]
        c = None if a is b else _corner_between(a, b, centre, smp.waits)
        if c is not None and np.hypot(*(c.point - centre)) <= reach:  # not where the lines merely meet far off
            found.append(c)
    found.sort(key=lambda f: -f.support)
    info = {"lines": len(segs), "centre": [float(v) for v in centre],
            "crosswalks": [{"id": f"x{k}", "walkers": s.n_tracks, "length_m": round(s.length, 2)}
                           for k, s in enumerate(xw)]}
    why = "" if len(found) >= n_corners else (f"{len(xw)} crosswalks but {len(found)} plausible corners between "
                                              f"neighbouring ones (within {reach:.0f} m of their centre)")
    return _Result("ring", found, xw, info, why)


def _waiters(s: Segment, waits: Waits) -> np.ndarray:
    """Which waiting places lie on crosswalk ``s`` (within :data:`WAIT_BAND_M`, inside its extent
    +- 3 m) and leave along it (within :data:`WAIT_ALIGN_DEG`).
    """
    rel = waits.pos - s.centre
    along = rel @ s.direction
    off = np.abs(rel @ np.array([-s.direction[1], s.direction[0]]))
    aligned = np.abs(waits.direction @ s.direction) > np.cos(np.radians(WAIT_ALIGN_DEG))
    return (off < WAIT_BAND_M) & aligned & (along > s.s0 - 3.0) & (along < s.s1 + 3.0)


def _curb_point(s: Segment, meet: np.ndarray, waits: Waits,
                fallback: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
    """Where crosswalk ``s`` crosses the corner's curb, how many waiting walkers placed it, and the
    crosswalk's direction from the corner into the road.

    The corner's side of the road is the side of ``meet`` (where the corner's two crosswalks'
    lines meet, inside the block): its waiters leave away from ``meet``. Their median place along
    the crosswalk marks the curb; with fewer than :data:`MIN_WAITERS` of them, ``fallback`` (the end
    of the walkers' straight run).
    """
    on = _waiters(s, waits)
    away = np.einsum("ij,ij->i", waits.pos - meet, waits.direction) > 0
    mine = on & away
    n = len(np.unique(waits.tid[mine]))
    if n < MIN_WAITERS:
        return fallback, n, s.direction
    rel = waits.pos[mine] - meet
    along = float(np.median(rel @ s.direction))
    into_road = s.direction if float(np.sum(waits.direction[mine] @ s.direction)) > 0 else -s.direction
    return meet + along * s.direction, n, into_road


def _by_pair(smp: _Samples, min_tracks: int) -> _Result:
    """Method 3: corners of pairs of crosswalks that walkers wait at (see the module docstring).

    Every pair at 30-150 degrees whose curbs are both placed by corner-side waiting walkers, and
    whose corner lies within :data:`MEET_OK_M` of where the two crosswalks' lines meet, gives a
    corner; corners within :data:`SIDEWALK_M` of a better-supported one are the same corner. They
    are ranked by distance from the middle of the recorded area (a camera at one corner has its
    corner in the middle of its view), corners at an angle within :data:`ANGLE_OK_DEG` first.
    """
    segs = _dedupe(walking_segments(smp.pos, smp.head, smp.w, smp.tid, min_tracks=min_tracks))
    xw = [s for s in segs if len(np.unique(smp.waits.tid[_waiters(s, smp.waits)])) >= MIN_WAITERS]
    pairs = []
    for i, a in enumerate(xw):
        for b in xw[i + 1:]:
            if 30.0 <= angle_between(a.direction, b.direction) <= 150.0:
                f = _pair_corner(a, b, smp.waits)
                if f is not None:
                    f.crosswalks = (a, b)
                    pairs.append((f, a, b))
    pairs.sort(key=lambda p: -p[0].support)
    kept: list[tuple[_Found, Segment, Segment]] = []
    for p in pairs:
        if all(np.hypot(*(p[0].point - k[0].point)) > SIDEWALK_M for k in kept):
            kept.append(p)
    lo, hi = np.percentile(smp.pos, [2, 98], axis=0)
    middle = 0.5 * (lo + hi)
    kept.sort(key=lambda p: (not _plausible_angle(p[0]), float(np.hypot(*(p[0].point - middle)))))
    info = {"lines": len(segs), "middle": [float(v) for v in middle],
            "crosswalk_lines": [{"walkers": s.n_tracks, "length_m": round(s.length, 2),
                                 "waiting_walkers": int(len(np.unique(smp.waits.tid[_waiters(s, smp.waits)])))}
                                for s in xw]}
    why = "" if kept else (f"{len(segs)} walking lines, {len(xw)} of them crosswalks (at least {MIN_WAITERS} walkers "
                           f"waiting at them, then walking along), {len(pairs)} pairs at 30-150 deg to each other "
                           f"with at least {MIN_WAITERS} walkers waiting on the corner's side of both")
    return _Result("pair", [k[0] for k in kept], [], info, why)


def _plausible_angle(f: _Found) -> bool:
    """Whether the angle between the corner's curbs is within :data:`ANGLE_OK_DEG`."""
    angle = float(angle_between(f.curb1, f.curb2))
    return ANGLE_OK_DEG[0] <= angle <= ANGLE_OK_DEG[1]


def _pair_corner(a: Segment, b: Segment, waits: Waits) -> _Found | None:
    """The corner of crosswalks ``a`` and ``b``: curbs perpendicular to them through their corner-side
    waiting places; None without :data:`MIN_WAITERS` there on both, or far from where their lines meet.
    """
    meet = _meet(a.centre, a.direction, b.centre, b.direction)
    if meet is None:
        return None
    qa, na, ua = _curb_point(a, meet, waits, a.centre)
    qb, nb, ub = _curb_point(b, meet, waits, b.centre)
    if min(na, nb) < MIN_WAITERS:
        return None
    ra = np.array([-a.direction[1], a.direction[0]])
    rb = np.array([-b.direction[1], b.direction[0]])
    pt = _meet(qa, ra, qb, rb)
    if pt is None or np.hypot(*(pt - meet)) > MEET_OK_M:
        return None
    # each curb points away from the other road, which the other crosswalk's waiters walk into
    # (holds however close a crosswalk runs to the corner)
    ra = ra if ra @ ub < 0 else -ra
    rb = rb if rb @ ua < 0 else -rb
    return _Found(pt, ra, rb, na + nb, meet)


def _corners_from_sidewalks(pos, head, w, tid, centre, min_tracks) -> tuple[list[_Found], np.ndarray | None]:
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
        sides: dict[int, Segment] = {}
        for _, _, sg in arm:
            side = 1 if nrm @ (sg.centre - centre) > 0 else -1
            if side in sides and sides[side].weight >= sg.weight:
                continue
            sides[side] = sg
        edges = {}
        for side, sg in sides.items():
            edge = kerb_edge(pos, theta, centre, d, nrm, side, sg)
            if edge is not None:
                edges[side] = edge
        info.append((ang, d, nrm, edges, sum(sg.n_tracks for _, _, sg in arm), sides))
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
            sa, sb = a[5][1], b[5][-1]  # the two sidewalks' walking lines
            meet = _meet(sa.centre, sa.direction, sb.centre, sb.direction)
            out.append(_Found(pt, a[1], b[1], min(a[4], b[4]), pt if meet is None else meet))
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


def _corner_between(a: Segment, b: Segment, centre: np.ndarray, waits: Waits) -> _Found | None:
    """The corner shared by neighbouring crosswalks ``a`` and ``b`` of the ring round ``centre``.

    Each curb runs perpendicular to its crosswalk, away from the centre, through the corner-side
    waiting places (:func:`_curb_point`), else through the crosswalk's end nearest the other one.
    """
    ra = np.array([-a.direction[1], a.direction[0]])
    rb = np.array([-b.direction[1], b.direction[0]])
    if ra @ (a.centre - centre) < 0:
        ra = -ra
    if rb @ (b.centre - centre) < 0:
        rb = -rb
    angle = np.degrees(np.arccos(np.clip(ra @ rb, -1, 1)))
    if not 15.0 < angle < 165.0:
        return None
    ea = min((a.end(0), a.end(1)), key=lambda p: np.hypot(*(p - b.centre)))
    eb = min((b.end(0), b.end(1)), key=lambda p: np.hypot(*(p - a.centre)))
    meet = _meet(a.centre, a.direction, b.centre, b.direction)
    if meet is not None:
        ea = _curb_point(a, meet, waits, ea)[0]
        eb = _curb_point(b, meet, waits, eb)[0]
    pt = _meet(ea, ra, eb, rb)
    if pt is None:
        return None
    return _Found(pt, ra, rb, min(a.n_tracks, b.n_tracks), pt if meet is None else meet)
