"""The lanelet2 map of a SinD intersection: nodes projected to metres, curbstone chains, corners
fitted to their straight runs (:mod:`tasnsc.data.adapters.kerbs`) and checked against the lane
markings, crosswalks from zebra borders or between neighbouring corners. Used by
:mod:`tasnsc.data.adapters.sind`, which documents the conventions.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ...curbside.geometry import fit_line, left_normal, strip_polygon
from ..scene import Corner, Crossing, SceneError
from . import kerbs


def read_map(path: Path) -> tuple[dict, list[dict]]:
    """Projected nodes ``{id: (x, y)}`` and ways ``[{id, nodes, tags}]`` of a lanelet2 OSM file."""
    from pyproj import Transformer

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise SceneError(f"{path}: cannot read the map: {e}") from None
    tr = Transformer.from_crs("EPSG:4326", "EPSG:32631", always_xy=True)
    e0, n0 = tr.transform(0.0, 0.0)
    ids, lon, lat = [], [], []
    for n in root.iter("node"):
        try:
            ids.append(n.get("id"))
            lon.append(float(n.get("lon", "")))  # a missing attribute is refused like a non-number
            lat.append(float(n.get("lat", "")))
        except ValueError:
            raise SceneError(f"{path}: node {n.get('id')!r}: expected numeric lat and lon") from None
    east, north = tr.transform(np.array(lon), np.array(lat))
    nodes = {i: (float(a - e0), float(b - n0)) for i, a, b in zip(ids, east, north)}
    ways = []
    for w in root.iter("way"):
        tags = {t.get("k"): t.get("v") for t in w.iter("tag")}
        refs = [nd.get("ref") for nd in w.iter("nd")]
        missing = [r for r in refs if r not in nodes]
        if missing:
            raise SceneError(f"{path}: way {w.get('id')!r} refers to missing node {missing[0]!r}")
        ways.append({"id": w.get("id"), "nodes": refs, "tags": tags})
    return nodes, ways


def _chains(ways: list[dict]) -> list[list[dict]]:
    """Join ways that share end nodes into chains (lists of ways in order, reversed as needed)."""
    left = [dict(w) for w in ways]
    chains = []
    while left:
        chain = [left.pop(0)]
        grown = True
        while grown:
            grown = False
            for w in list(left):
                a, b = chain[0]["nodes"][0], chain[-1]["nodes"][-1]
                s, e = w["nodes"][0], w["nodes"][-1]
                if s == b:
                    chain.append(w)
                elif e == b:
                    chain.append({**w, "nodes": w["nodes"][::-1]})
                elif e == a:
                    chain.insert(0, w)
                elif s == a:
                    chain.insert(0, {**w, "nodes": w["nodes"][::-1]})
                else:
                    continue
                left.remove(w)
                grown = True
        chains.append(chain)
    return chains


def kerb_polylines(nodes: dict, curbs: list[dict], join_m: float = 0.5) -> list[tuple[list[str], np.ndarray]]:
    """Curb ways joined into chains, at shared nodes and then at ends closer than ``join_m``:
    ``[(way ids, points (n, 2)), ...]``.
    """
    lines = []
    for chain in _chains(curbs):
        ids = [n for k, w in enumerate(chain) for n in (w["nodes"] if k == 0 else w["nodes"][1:])]
        pts = np.array([nodes[n] for n in ids])
        keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6]
        lines.append(([w["id"] for w in chain], pts[keep]))
    joined = True
    while joined:  # ways split without a shared node
        joined = False
        for i in range(len(lines)):
            for j in range(i + 1, len(lines)):
                (wi, a), (wj, b) = lines[i], lines[j]
                for pa, pb in ((a, b), (a, b[::-1]), (a[::-1], b), (a[::-1], b[::-1])):
                    if np.linalg.norm(pa[-1] - pb[0]) < join_m:
                        lines[i] = (wi + wj, np.vstack([pa, pb[1:]]))
                        del lines[j]
                        joined = True
                        break
                if joined:
                    break
            if joined:
                break
    return [(w, p) for w, p in lines if len(p) >= 2]


class CornerWarning(UserWarning):
    """A corner extracted from the map failed a soft check (it is kept; see scene.json corner_checks)."""


LANE_LINE_TYPES = ("line_thin", "line_thick", "virtual")


def corners_from_curbs(nodes: dict, ways: list[dict], where: str, min_run_m: float = 8.0,
                       **kw) -> tuple[list[Corner], dict]:
    """Corners from the ``type=curbstone`` ways of a lanelet2 map (see :mod:`tasnsc.data.adapters.kerbs`):
    the corners, ids counter-clockwise around their centroid from east, and per corner the
    checks' measures and warnings. A corner that fails a hard check is refused (SceneError
    naming it); soft failures warn (:class:`CornerWarning`).
    """
    curbs = [w for w in ways if w["tags"].get("type") == "curbstone"]
    if not curbs:
        raise SceneError(f"{where}: no ways tagged type=curbstone; expected the curbs of the intersection")
    lines = [np.array([nodes[n] for n in w["nodes"]]) for w in ways
             if w["tags"].get("type") in LANE_LINE_TYPES and len(w["nodes"]) >= 2]
    found = []
    for way_ids, pts in kerb_polylines(nodes, curbs):
        for kc in kerbs.corners_of_chain(pts, min_run_m=min_run_m, **kw):
            found.append((kc, way_ids, pts))
    if not found:
        raise SceneError(f"{where}: the curbstone ways form no corner (two straight runs of at least "
                         f"{min_run_m:g} m, by curvature, meeting at 30-150 degrees)")
    # stable ids: counter-clockwise around the centroid, starting east
    cen = np.mean([kc.point for kc, _, _ in found], axis=0)
    found.sort(key=lambda f: np.arctan2(*(f[0].point - cen)[::-1]) % (2 * np.pi))
    corners, report, refused = [], {}, []
    for k, (kc, way_ids, pts) in enumerate(found):
        cid = f"c{k}"
        corner0 = Corner.from_curbs(cid, kc.point, kc.curbs[0], kc.curbs[1])
        labels = (1, 2) if np.allclose(corner0.curb1, kc.curbs[0]) else (2, 1)
        meas, warns, refuse = kerbs.check_corner(kc, pts, lines, labels=labels)
        meas["ways"] = way_ids
        name = (f"{where}: corner {cid} at ({kc.point[0]:.1f}, {kc.point[1]:.1f}) "
                f"from curbstone ways {', '.join(way_ids)}")
        refused += [f"{name}: {m}" for m in refuse]
        for m in warns:
            warnings.warn(f"{name}: {m}", CornerWarning, stacklevel=2)
        meas["warnings"] = warns
        report[cid] = meas
        # [ours] the zone reaches 2 m past the kerb's nearest point (the middle of the fillet) onto
        # the sidewalk; reaching to the fillet's ends (14-24 m out on the samples) covers the
        # crosswalks too and leaves no entries to detect
        zone = float(max(4.0, np.ceil(2 * (meas["distance_from_kerb_m"] + 2.0)) / 2))
        corners.append(Corner.from_curbs(cid, kc.point, kc.curbs[0], kc.curbs[1], zone=zone))
    if refused:
        raise SceneError("; ".join(refused) + ". The corner was not written: check those curbstone ways in the map")
    return corners, report


def crossings_from_zebras(nodes: dict, ways: list[dict]) -> list[Crossing]:
    """Crosswalks from the ``type=zebra`` ways of a lanelet2 map: the two parallel, close borders
    of one crosswalk paired; the centreline runs midway between them, the polygon joins their ends.
    """
    zebras = []
    for w in ways:
        if w["tags"].get("type") == "zebra":
            pts = np.array([nodes[n] for n in w["nodes"]])
            c, d = fit_line(pts)
            zebras.append((pts[[0, -1]], c, d))
    used: set[int] = set()
    out: list[Crossing] = []
    for i, (ends_i, ci, di) in enumerate(zebras):
        if i in used:
            continue
        best, best_j = np.inf, None
        for j, (_, cj, dj) in enumerate(zebras):
            if j == i or j in used or abs(di @ dj) < 0.95:
                continue
            off = abs((cj - ci) @ left_normal(di))  # perpendicular spacing
            along = abs((cj - ci) @ di)
            if off < 12.0 and along < 10.0 and off < best:
                best, best_j = off, j
        if best_j is None:
            continue
        used |= {i, best_j}
        ej = zebras[best_j][0]
        if np.linalg.norm(ej[0] - ends_i[0]) > np.linalg.norm(ej[1] - ends_i[0]):
            ej = ej[::-1]
        centre = 0.5 * (ends_i + ej)
        poly = np.array([ends_i[0], ends_i[1], ej[1], ej[0]])
        out.append(Crossing(f"x{len(out)}", tuple(map(tuple, np.round(centre, 3).tolist())), None,
                            tuple(map(tuple, np.round(poly, 3).tolist()))))
    return out


def crossings_between_corners(corners: list[Corner], offset: float = 3.0, half_width: float = 3.0) -> list[Crossing]:
    """One crosswalk per road where the map has none: from ``offset`` m along a corner's curb 1 to
    ``offset`` m along the curb 2 of the neighbouring corner across that road (on the SinD samples
    walkers cross close to the corners), ``2 * half_width`` m wide.
    """
    out: list[Crossing] = []
    for ci in corners:
        best, best_j = np.inf, None
        for cj in corners:
            if cj.id == ci.id or np.asarray(cj.curb2) @ np.asarray(ci.curb1) < np.cos(np.radians(25)):
                continue
            q = ci.frame.to_curb(np.asarray(cj.point))
            d = float(np.linalg.norm(np.asarray(cj.point) - np.asarray(ci.point)))
            if q[1] < -2.0 and d < best:
                best, best_j = d, cj
        if best_j is None:
            continue
        a = np.asarray(ci.point) + offset * np.asarray(ci.curb1)
        b = np.asarray(best_j.point) + offset * np.asarray(best_j.curb2)
        poly = strip_polygon(a, b, half_width)
        out.append(Crossing(f"x{len(out)}", (tuple(np.round(a, 3)), tuple(np.round(b, 3))), None,
                            tuple(map(tuple, np.round(poly, 3).tolist()))))
    return out
