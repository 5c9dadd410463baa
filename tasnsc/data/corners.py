"""Corners estimated from tracks alone, for recordings that come without a map.

TASNSC needs each corner's point and its two curb directions. Without a map they are read off
the walkers' straight walking lines (:mod:`tasnsc.data.walking_lines`), classified around the
junction centre:

1. **Sidewalks** (first choice). Lines pointing away from the centre (*radial*) are bundled into
   arms (lines within :data:`ARM_DEG`; arms walked less than :data:`MIN_ARM_SHARE` of the busiest
   are corner short-cuts and dropped); the centre is the least-squares point of the arms' lines.
   The curb of a sidewalk is its walkers' edge towards the road (the :data:`KERB_PCT` percentile
   of their lateral offsets, within :data:`SIDEWALK_M` of its walking line and as far toward the
   road as its walkers reach: :func:`tasnsc.data.walking_lines.kerb_edge`); the curbs of
   neighbouring arms meet at the corner, and the curbs point along the arms.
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

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from ..curbside.geometry import angle_between
from .adapters.lanelet import CornerWarning
from .corner_methods import (  # noqa: F401 - the methods' constants, documented here
    ANGLE_OK_DEG,
    ARM_DEG,
    MEET_OK_M,
    MIN_ARM_SHARE,
    MIN_WAITERS,
    TANGENTIAL_DEG,
    WAIT_ALIGN_DEG,
    WAIT_BAND_M,
    _by_pair,
    _by_ring,
    _by_sidewalks,
    _Found,
    _Result,
    _Samples,
)
from .local_frame import local_origin, shifted
from .scene import Corner, Crossing, SceneError
from .walking_lines import KERB_PCT, SIDEWALK_M, Segment  # noqa: F401 - documented here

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
