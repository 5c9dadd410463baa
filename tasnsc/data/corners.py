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
3. **A crosswalk pair** (one camera at one corner, or ``n_corners=1``). The two crosswalks are the
   walking lines walkers wait at (:class:`tasnsc.data.walking_lines.Waits`) and then walk along,
   at 30-150 degrees to each other; each curb runs perpendicular to its crosswalk through the
   median waiting place on the corner's side (walkers who leave it away from where the two
   crosswalks' lines meet), pointing away from the other road. No ring round a junction is
   needed; of several corners in view, the one nearest the middle of the recorded area comes
   first (a camera looks at its corner), and one further than :data:`MIDDLE_OK_M` warns.
   ``n_corners=1`` uses this method alone (in one camera's view the sidewalk and ring methods
   placed the corner 9-10 m off on the SUMO scenes), ``n_corners`` > 1 tries it last.

In the crosswalk methods a curb passes through the corner-side waiting places when at least
:data:`MIN_WAITERS` walkers waited there, else through the end of the walkers' straight run.
Corners at an angle outside :data:`ANGLE_OK_DEG`, or further than :data:`MEET_OK_M` from where
their walkers' lines meet, warn (:class:`CornerWarning`); so does a result with fewer corners
than asked for (the ones found are returned). ``bootstrap`` resamples the walkers (track ids,
with replacement, seeded), reruns the same method and matches each resample's corners to the
estimate by nearest point (one to one, within :data:`SAME_CORNER_M`): the spread of the point
(m) and of the angle (deg) is each corner's uncertainty. Spread wider than :data:`SD_OK_M` /
:data:`SD_OK_DEG` warns; found in fewer than :data:`MIN_FOUND_SHARE` of the resamples, or spread
wider than :data:`SD_DROP_M` / :data:`SD_DROP_DEG`, the corner is dropped (with a warning), and
with none left the estimate is refused. The spread is the walkers' sampling spread, not the
method's bias (walkers wait a little behind the kerb; on SinD they cut corners).

Coordinates may be in any metric frame (UTM-like values, x about 5e5 m and y about 5e6 m, too):
the estimate subtracts a local origin (the walkers' median position rounded to 10 m,
:func:`tasnsc.data.local_frame.local_origin`; none for a frame already centred on its junction), so its grids and Hough
spaces are sized by the data's extent, and adds it back to every point it returns; the report
records it (``local_origin``). Tracks spanning more than
:data:`tasnsc.data.local_frame.MAX_EXTENT_M` are refused.

Stated assumptions, and where they fail: arms straight near the junction; for the crosswalk
method, crosswalks perpendicular to their road (a skewed zebra tilts the curb by its skew) and a
crosswalk end where the walkers stop walking straight (where walkers cut from one crosswalk to
the next, the end lands a few metres inside the block). ``tasnsc corners --scene`` reports the
errors against a scene's known corners.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from ..curbside.geometry import angle_between, line_intersection
from .adapters.lanelet import CornerWarning
from .local_frame import local_origin, shifted
from .scene import Corner, Crossing, SceneError
from .walking_lines import Segment, Waits, track_samples, walking_segments

#: Arms: radial lines within this of each other (deg); sidewalk half-band (m); kerb percentile.
ARM_DEG = 20.0
SIDEWALK_M = 2.5
KERB_PCT = 0.5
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
#: Bootstrap: a corner whose point or angle spreads wider than this (sd, m / deg) warns.
SD_OK_M = 1.0
SD_OK_DEG = 5.0
#: A one-corner estimate further than this (m) from the middle of the recorded area warns: a
#: camera's own corner is near the middle of its view, so this may be a neighbouring corner.
MIDDLE_OK_M = 5.0
#: Corners closer than this (m) are one corner found twice (no road is that narrow).
SAME_CORNER_M = 4.0
#: Bootstrap: a corner found in fewer than this share of the resamples, or spread wider than
#: these (sd, m / deg), is not placed by the data: dropped.
MIN_FOUND_SHARE = 0.5
SD_DROP_M = 2.0
SD_DROP_DEG = 10.0
#: Fewest moving samples worth estimating from.
MIN_SAMPLES = 50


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


def estimate_corners(tracks: pd.DataFrame, *, n_corners: int = 4, step_s: float = 0.3, min_tracks: int = 3,
                     where: str = "tracks", zone: float | None = None, bootstrap: int = 0,
                     seed: int = 0) -> tuple[list[Corner], list[Crossing], dict]:
    """Corners (and the crosswalks they were found from) estimated from ``tracks`` (track_id, t, x, y).

    Returns ``(corners, crossings, report)``. Fewer corners than ``n_corners`` (the ones the data
    supports), implausible corners and, with ``bootstrap`` resamples, uncertain ones warn
    (:class:`CornerWarning`; the messages also in ``report["warnings"]``); per corner,
    ``report["corners"]`` has its support, its distance from where its walkers' lines meet and,
    with ``bootstrap``, its spread (``point_sd_m``, ``angle_sd_deg``, ``found_share``); corners the
    resamples do not place are dropped. Raises :class:`SceneError` naming what was found when the
    tracks show no corner at all, or the bootstrap places none.
    """
    for col in ("track_id", "t", "x", "y"):
        if col not in tracks.columns:
            raise SceneError(f"{where}: missing column {col!r}; expected track_id, t, x, y")
    if n_corners < 1:
        raise SceneError(f"{where}: n_corners is {n_corners}; expected >= 1")
    if bootstrap < 0 or bootstrap == 1:
        raise SceneError(f"{where}: bootstrap is {bootstrap}; expected 0 (none) or at least 2 resamples")
    origin = local_origin(tracks, where)
    smp = _Samples.of(shifted(tracks, -origin), step_s)
    if len(smp.pos) < MIN_SAMPLES:
        raise SceneError(f"{where}: found {smp.n_walkers} walkers with {len(smp.pos)} moving samples; "
                         f"too few to estimate corners (expected walkers crossing at least "
                         f"{max(n_corners, 2)} crosswalks)")
    # one corner: the crosswalk pair only (in one camera's view the other methods place it metres off)
    order = ("pair",) if n_corners == 1 else ("sidewalks", "ring", "pair")
    res, tried = _best(smp, n_corners, min_tracks, order)
    if res is None:
        hint = "; for a recording of the whole junction, ask for more corners" if n_corners == 1 else ""
        raise SceneError(f"{where}: found {smp.n_walkers} walkers but no corner: "
                         + "; ".join(f"{_METHOD_NAMES[r.method]}: {r.why}" for r in tried) + hint)
    kw = {} if zone is None else {"zone": zone}
    found = res.found[:n_corners]
    corners = [Corner.from_curbs(f"c{k}", tuple(f.point), tuple(f.curb1), tuple(f.curb2), **kw)
               for k, f in enumerate(found)]
    rows = [{"id": c.id, "support": f.support, "from_lines_meet_m": round(float(np.hypot(*(f.point - f.meet))), 2)}
            for c, f in zip(corners, found)]
    notes: list[str] = []
    if bootstrap:
        start = np.asarray(res.info["centre"]) if "centre" in res.info else None
        for row, spread in zip(rows, _bootstrap(smp, corners, res.method, n_corners, min_tracks, bootstrap, seed,
                                                start)):
            row.update(spread)
    corners, found, res = _to_world(corners, found, res, origin)  # from here on, the data's own frame
    if bootstrap:
        corners, rows, notes = _supported(corners, rows, where, smp.n_walkers)
    used = res.crosswalks if res.method != "pair" else _crosswalks_of(found, corners)
    crossings = [Crossing(f"x{k}", (_xy(s.end(0) + origin), _xy(s.end(1) + origin))) for k, s in enumerate(used)]
    notes += _checks(corners, rows, n_corners, res, tried)
    report = {"method": _METHOD_NAMES[res.method], "walkers": smp.n_walkers, "moving_samples": int(len(smp.pos)),
              "waiting_places": int(len(smp.waits.pos)), **res.info, "corners": rows,
              "bootstrap": {"resamples": bootstrap, "seed": seed}, "local_origin": [float(v) for v in origin],
              "warnings": notes}
    for m in notes:
        warnings.warn(f"{where}: {m}", CornerWarning, stacklevel=2)
    return corners, crossings, report


def _to_world(corners: list[Corner], found: list[_Found], res: _Result, origin: np.ndarray):
    """Corners, candidates and the method's centre / middle moved from the local frame back by ``origin``."""
    moved = [dataclasses.replace(c, point=_xy(np.asarray(c.point) + origin)) for c in corners]
    found = [dataclasses.replace(f, point=f.point + origin, meet=f.meet + origin) for f in found]
    info = {k: ([float(a + b) for a, b in zip(v, origin)] if k in ("centre", "middle") else v)
            for k, v in res.info.items()}
    return moved, found, dataclasses.replace(res, info=info)


def _xy(p: np.ndarray) -> tuple[float, float]:
    """A point as the plain float pair a :class:`Crossing` holds."""
    return float(p[0]), float(p[1])


def _crosswalks_of(found: list[_Found], corners: list[Corner]) -> list[Segment]:
    """The crosswalks the corners kept (of ``found``, matched by point) were found from, each once."""
    used: list[Segment] = []
    for f in found:
        if any(np.allclose(f.point, c.point, rtol=0.0, atol=1e-6) for c in corners):  # not relative: UTM
            used += [x for x in f.crosswalks if all(x is not u for u in used)]
    return used


_METHOD_NAMES = {"sidewalks": "sidewalks", "ring": "crosswalks", "pair": "crosswalk pair"}


def _run(smp: _Samples, method: str, n_corners: int, min_tracks: int, start: np.ndarray | None = None) -> _Result:
    """One method on ``smp``; ``start``: a junction centre found before, taken in one pass (default: from
    the samples' median, iterated).
    """
    if method == "sidewalks":
        res = _by_sidewalks(smp, min_tracks, start)
    elif method == "ring":
        res = _by_ring(smp, n_corners, min_tracks, start)
    else:
        res = _by_pair(smp, min_tracks)
    res.found = _distinct(res.found)
    return res


def _distinct(found: list[_Found]) -> list[_Found]:
    """``found`` (best first) without the corners within :data:`SAME_CORNER_M` of a better one."""
    out: list[_Found] = []
    for f in found:
        if all(np.hypot(*(f.point - o.point)) >= SAME_CORNER_M for o in out):
            out.append(f)
    return out


def _best(smp: _Samples, n_corners: int, min_tracks: int, order) -> tuple[_Result | None, list[_Result]]:
    """The first method in ``order`` finding ``n_corners`` corners, else the one finding most (None: none)."""
    tried = []
    for method in order:
        r = _run(smp, method, n_corners, min_tracks)
        tried.append(r)
        if len(r.found) >= n_corners:
            return r, tried
    best = max(tried, key=lambda r: len(r.found))
    return (best if best.found else None), tried


def _checks(corners: list[Corner], rows: list[dict], n_corners: int, res: _Result, tried: list[_Result]) -> list[str]:
    """Warnings: fewer corners than asked, implausible angles and points, uncertain corners."""
    notes = []
    if len(corners) < n_corners:
        others = "; ".join(f"{_METHOD_NAMES[r.method]}: {r.why}" for r in tried if r is not res and r.why)
        notes.append(f"found {len(corners)} of the {n_corners} corners asked for ({_METHOD_NAMES[res.method]}"
                     f"{': ' + res.why if res.why else ''}{'; ' + others if others else ''})")
    if n_corners == 1 and corners and "middle" in res.info:
        off = float(np.hypot(*(np.asarray(corners[0].point) - res.info["middle"])))
        if off > MIDDLE_OK_M:
            notes.append(f"corner {corners[0].id} is {off:.1f} m from the middle of the recorded area (expected within "
                         f"{MIDDLE_OK_M:g} m for one camera at one corner): it may be a neighbouring corner, the "
                         f"camera's own having too few walkers waiting at its crosswalks")
    lo, hi = ANGLE_OK_DEG
    for c, row in zip(corners, rows):
        name = f"corner {c.id} at ({c.point[0]:.1f}, {c.point[1]:.1f})"
        if not lo <= c.frame.angle_deg <= hi:
            notes.append(f"{name}: angle {c.frame.angle_deg:.1f} deg; expected {lo:g}-{hi:g} deg")
        if row["from_lines_meet_m"] > MEET_OK_M:
            notes.append(f"{name}: {row['from_lines_meet_m']:.1f} m from where its walkers' lines meet; "
                         f"expected within {MEET_OK_M:g} m")
        if (row.get("point_sd_m") or 0.0) > SD_OK_M or (row.get("angle_sd_deg") or 0.0) > SD_OK_DEG:
            notes.append(f"{name}: uncertain, sd of the point {row['point_sd_m']:.2f} m (expected <= {SD_OK_M:g}), "
                         f"of the angle {row['angle_sd_deg']:.1f} deg (expected <= {SD_OK_DEG:g})")
    return notes


def _supported(corners: list[Corner], rows: list[dict], where: str, n_walkers: int):
    """The corners the bootstrap places: found in at least :data:`MIN_FOUND_SHARE` of the resamples
    and spread no wider than :data:`SD_DROP_M` / :data:`SD_DROP_DEG`. Returns them, their rows and
    a note per corner dropped; SceneError naming the spreads when none is left.
    """
    keep, dropped = [], []
    for k, (c, row) in enumerate(zip(corners, rows)):
        spread = f"found in {row['found_share']:.0%} of the bootstrap resamples of the {n_walkers} walkers"
        if row["point_sd_m"] is not None:
            spread += f", sd of the point {row['point_sd_m']:.2f} m, of the angle {row['angle_sd_deg']:.1f} deg"
        if (row["found_share"] >= MIN_FOUND_SHARE and row["point_sd_m"] is not None
                and row["point_sd_m"] <= SD_DROP_M and row["angle_sd_deg"] <= SD_DROP_DEG):
            keep.append(k)
        else:
            dropped.append(f"corner {c.id} at ({c.point[0]:.1f}, {c.point[1]:.1f}) dropped: {spread} (expected "
                           f">= {MIN_FOUND_SHARE:.0%}, <= {SD_DROP_M:g} m, <= {SD_DROP_DEG:g} deg)")
    if not keep:
        raise SceneError(f"{where}: no corner placed by the walkers: " + "; ".join(dropped)
                         + ". More walkers crossing each corner's two crosswalks are needed (bootstrap 0 keeps "
                         "the estimate regardless)")
    return [corners[k] for k in keep], [rows[k] for k in keep], dropped


def _bootstrap(smp: _Samples, corners: list[Corner], method: str, n_corners: int, min_tracks: int,
               n: int, seed: int, start: np.ndarray | None = None) -> list[dict]:
    """Per corner: sd of its point (m, radial) and angle (deg) over ``n`` walker resamples, and the
    share of resamples that found it (matched one to one by nearest point, within
    :data:`SAME_CORNER_M`); ``start``: the estimate's
    junction centre, which each resample takes in one pass rather than iterating to its own.
    """
    rng = np.random.default_rng(seed)
    pts: list[list] = [[] for _ in corners]
    angs: list[list] = [[] for _ in corners]
    for _ in range(n):
        found = _run(smp.resample(rng), method, n_corners, min_tracks, start).found[:n_corners]
        if not found:
            continue
        d = np.array([[np.hypot(*(f.point - np.asarray(c.point))) for f in found] for c in corners])
        for i, j in zip(*linear_sum_assignment(d)):
            if d[i, j] >= SAME_CORNER_M:
                continue  # another corner: this one was not found
            f = found[j]
            pts[i].append(f.point)
            angs[i].append(Corner.from_curbs("b", tuple(f.point), tuple(f.curb1), tuple(f.curb2)).frame.angle_deg)
    out = []
    for p, a in zip(pts, angs):
        if len(p) < 2:
            out.append({"point_sd_m": None, "angle_sd_deg": None, "found_share": round(len(p) / n, 3)})
            continue
        sd = float(np.sqrt(np.var(np.asarray(p), axis=0, ddof=1).sum()))
        out.append({"point_sd_m": round(sd, 3), "angle_sd_deg": round(float(np.std(a, ddof=1)), 3),
                    "found_share": round(len(p) / n, 3)})
    return out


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
            off = (pos - sg.centre) @ np.array([-sg.direction[1], sg.direction[0]])
            dth = np.abs((theta - np.arctan2(sg.direction[1], sg.direction[0]) + np.pi / 2) % np.pi - np.pi / 2)
            along = (pos - centre) @ d
            near = (np.abs(off) < SIDEWALK_M) & (dth < np.radians(15.0)) & (along > 0)
            if near.sum() < 20:
                continue
            lat = (pos[near] - centre) @ nrm  # left of the arm's axis > 0
            edges[side] = float(np.percentile(lat, KERB_PCT if side > 0 else 100 - KERB_PCT))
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
    """The corners file ``import-csv`` reads, with the estimation report under ``estimated_from_tracks``.

    Each corner also carries its uncertainty when the report has one (``point_sd_m``,
    ``angle_sd_deg``, ``found_share`` of the bootstrap resamples); ``import-csv`` ignores those keys.
    """
    spread = {row["id"]: {k: row[k] for k in ("point_sd_m", "angle_sd_deg", "found_share") if k in row}
              for row in report.get("corners", [])}
    out: dict = {"corners": [{**c.to_dict(), **spread.get(c.id, {})} for c in corners],
                 "crossings": [x.to_dict() for x in crossings],
                 "estimated_from_tracks": report}
    if dt is not None:
        out["dt"] = dt
    return out


__all__ = ["estimate_corners", "corner_errors", "corners_json"]
