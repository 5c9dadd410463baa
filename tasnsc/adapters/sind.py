"""SinD adapter: ``Ped_smoothed_tracks.csv``, ``Traffic_Lights.csv`` and the lanelet2 ``map.osm``
of one SinD intersection -> a scene in the common format.

Geometry. The map is OSM XML with lat/lon near (0, 0); it is projected with UTM zone 31 (WGS84,
EPSG:32631) relative to the projection of (0, 0), where the tracks line up with it. Ways tagged
``type=curbstone`` are joined into chains (at shared nodes, or ends within 0.5 m); the straight
runs of each chain are found by curvature (heading change per metre), the curbs are lines fitted
to the straight runs only, and two consecutive runs turning by 30-150 degrees make a corner,
its point where the lines meet (:mod:`tasnsc.adapters.kerbs`). Each corner is checked against
the map: curbs within 3 degrees of the lane markings beside them (warning; beyond 10 degrees
refused), the corner point no further from the kerb than a fillet between the runs allows, the
angle in 45-135 degrees (warning); the measures go to ``scene.json`` (``corner_checks``). The
zone reaches 2 m past the kerb's nearest point to the corner point [ours].

Crosswalks. Ways tagged ``type=zebra`` are paired into crosswalks (the two borders of one
crosswalk are parallel and close); without zebras (Changchun), a crosswalk is derived between
neighbouring corners across each road, 3 m out along their curbs, where the walkers cross.

Signals. The light file has two clocks: ``RawFrameID`` (frames of the 29.97 Hz video; the
README says track frame = raw frame / 3) and ``timestamp(ms)`` (negative where the log starts
before the video). On the sample data they disagree by 30 s (Changchun) and 90 s (Chongqing).
``clock="auto"`` (default) maps the signals under both and keeps the clock under which walkers
step onto crosswalks on green most consistently; the timestamps win on both samples (Chongqing's
four pedestrian lights, which switch together, then explain its crossings and its vehicle lights
do not, as a scramble phase should). The choice and the scores go to ``scene.json``
(``light_clock``). The state before the first row is unknown (no row is written for it).
States: 0 red, 1 green, 3 yellow. Which light governs which crosswalk is not in the data: each
crosswalk takes the light under which the largest share of walkers stepped onto it (walkers
wait at red), among lights with a share of at least 0.6; the chosen mapping and the shares are
written to ``scene.json`` (``signal_mapping``).
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd

from ..geometry import assign_crossings, fit_line, left_normal, strip_polygon
from ..scene import Corner, Crossing, Scene, SceneError
from ..validation import validate_tracks
from . import clean_tracks, kerbs

LIGHT_STATES = {0: "red", 1: "green", 3: "yellow"}
RAW_FPS = 29.97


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
    """Corners from the ``type=curbstone`` ways of a lanelet2 map (see :mod:`tasnsc.adapters.kerbs`):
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


def read_lights(path: Path, clock: str = "timestamp", dropped: dict | None = None) -> pd.DataFrame:
    """``Traffic_Lights.csv`` -> rows (t, signal, state); ``clock`` ``timestamp`` takes t from the
    ``timestamp(ms)`` column, ``frames`` from ``RawFrameID / 29.97``.

    Rows whose time is empty or not a number are dropped, and empty state cells skipped; both are
    counted in ``dropped`` (reason -> rows and first file lines) when given. A state other than
    0, 1 or 3 is refused with its row named.
    """
    from . import note_dropped

    if clock not in ("timestamp", "frames"):
        raise ValueError(f"clock: expected 'timestamp' or 'frames', got {clock!r}")
    try:
        df = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise SceneError(f"{path}: empty light file; expected a header RawFrameID, timestamp(ms), <lights...> "
                         f"and one row per state change") from None
    for col in ("RawFrameID", "timestamp(ms)"):
        if col not in df.columns:
            raise SceneError(f"{path}: missing column {col!r}; expected RawFrameID, timestamp(ms), <lights...>")
    lights = [c for c in df.columns if c not in ("RawFrameID", "timestamp(ms)")]
    if not lights:
        raise SceneError(f"{path}: no light columns after RawFrameID and timestamp(ms)")
    if len(df) == 0:
        raise SceneError(f"{path}: no rows; expected one row per state change")
    tcol = "timestamp(ms)" if clock == "timestamp" else "RawFrameID"
    raw_t = pd.to_numeric(df[tcol], errors="coerce").to_numpy(float)
    times = raw_t / 1000.0 if clock == "timestamp" else raw_t / RAW_FPS
    line = np.arange(len(df)) + 2
    ok_t = np.isfinite(times)
    dropped = {} if dropped is None else dropped
    note_dropped(dropped, f"empty or non-numeric {tcol}", ~ok_t, line)
    rows = []
    for col in lights:
        sid = col.strip().lower().replace("vehicle traffic light ", "veh").replace("pedestrian traffic light ", "ped")
        vals = df[col]
        empty = vals.isna().to_numpy() | (vals.astype(str).str.strip() == "").to_numpy()
        note_dropped(dropped, "empty light state", empty & ok_t, line)
        prev = None
        for i in np.flatnonzero(ok_t & ~empty):
            v = pd.to_numeric(vals.iloc[i], errors="coerce")
            if v not in LIGHT_STATES:
                raise SceneError(f"{path}: row {i} (line {i + 2}): column {col!r} has state {vals.iloc[i]!s}; "
                                 f"expected 0 (red), 1 (green) or 3 (yellow)")
            st = LIGHT_STATES[int(v)]
            if st != prev:
                rows.append((round(float(times[i]), 3), sid, st))
                prev = st
    if not rows:
        raise SceneError(f"{path}: no row with a numeric {tcol} and a light state")
    out = pd.DataFrame(rows, columns=["t", "signal", "state"])
    return out.sort_values(["t", "signal"], kind="stable").reset_index(drop=True)


def _entries(tracks: Scene, crossing: Crossing) -> list[float]:
    """Times (s) at which walkers stepped onto the crosswalk's middle part from outside it."""
    a, b = np.asarray(crossing.centreline)[[0, -1]]
    L = float(np.linalg.norm(b - a))
    u = (b - a) / L
    nrm = left_normal(u)
    half = 2.5
    if crossing.polygon is not None:
        poly = np.asarray(crossing.polygon)
        half = float(max(1.0, np.abs((poly - a) @ nrm).max()))
    times = []
    for tr in tracks.track_list:
        rel = tr.xy - a
        s, d = rel @ u, np.abs(rel @ nrm)
        on = (s > 0.15 * L) & (s < 0.85 * L) & (d < half)
        for i in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
            times.append(float(tr.t[i]))
    return times


def map_signals(scene: Scene, min_share: float = 0.6) -> tuple[list[Crossing], dict]:
    """Tie each crosswalk to the light under whose green most walkers stepped onto it; only
    pedestrian lights compete when the file has any.
    """
    mapping, crossings = {}, []
    lights = sorted(set(scene.signals["signal"])) if scene.signals is not None else []
    if any(s.startswith("ped") for s in lights):
        lights = [s for s in lights if s.startswith("ped")]
    for x in scene.crossings:
        times = _entries(scene, x)
        shares = {}
        for sid in lights:
            st = scene.signal_states(sid, times)
            known = st != None  # noqa: E711 - object array of str/None
            if known.sum() >= 3:
                shares[sid] = float(np.mean(st[known] == "green"))
        best = max(shares, key=shares.__getitem__) if shares else None
        chosen = best if best is not None and shares[best] >= min_share else None
        mapping[x.id] = {"signal": chosen, "entries": len(times),
                         "green_share": {k: round(v, 3) for k, v in shares.items()}}
        crossings.append(Crossing(x.id, x.centreline, chosen, x.polygon))
    return crossings, mapping


def import_sind(src, name: str | None = None, clock: str = "auto") -> Scene:
    """Read one SinD intersection folder into a :class:`Scene` (validated)."""
    src = Path(src)
    tpath, lpath, mpath = src / "Ped_smoothed_tracks.csv", src / "Traffic_Lights.csv", src / "map.osm"
    for p in (tpath, lpath, mpath):
        if not p.exists():
            raise SceneError(f"{p}: missing; a SinD folder holds Ped_smoothed_tracks.csv, Traffic_Lights.csv "
                             f"and map.osm")
    try:
        raw = pd.read_csv(tpath)
    except pd.errors.EmptyDataError:
        raise SceneError(f"{tpath}: empty file; expected a header track_id, frame_id, timestamp_ms, agent_type, "
                         f"x, y, ...") from None
    for col in ("track_id", "timestamp_ms", "x", "y"):
        if col not in raw.columns:
            raise SceneError(f"{tpath}: missing column {col!r}; expected track_id, frame_id, timestamp_ms, "
                             f"agent_type, x, y, ...")
    if "agent_type" in raw.columns:
        raw = raw[raw["agent_type"].astype(str).str.lower() == "pedestrian"]
    dropped: dict[str, dict] = {tpath.name: {}, lpath.name: {}}
    tracks, dropped[tpath.name] = clean_tracks(
        pd.DataFrame({"track_id": raw["track_id"], "t": pd.to_numeric(raw["timestamp_ms"], errors="coerce") / 1000.0,
                      "x": raw["x"], "y": raw["y"]}), str(tpath), line_no=raw.index.to_numpy() + 2)
    tracks = validate_tracks(tracks, str(tpath))
    nodes, ways = read_map(mpath)
    corners, corner_checks = corners_from_curbs(nodes, ways, str(mpath))
    crossings = crossings_from_zebras(nodes, ways) or crossings_between_corners(corners)
    scene = Scene(name or src.name, tracks, corners, crossings, None, 0.1, "sind",
                  {"source_folder": src.name, "projection": "EPSG:32631 relative to (0, 0)"})
    clocks = ("timestamp", "frames") if clock == "auto" else (clock,)
    fits = {}
    light_drops: dict[str, dict] = {}
    for ck in clocks:
        light_drops[ck] = {}
        scene.signals = read_lights(lpath, ck, light_drops[ck])
        scene.__dict__.pop("_signal_index", None)
        crossings, mapping = map_signals(scene)
        n = sum(m["entries"] for m in mapping.values() if m["green_share"])
        score = sum(m["entries"] * max(m["green_share"].values()) for m in mapping.values() if m["green_share"])
        fits[ck] = (score / n if n else 0.0, crossings, mapping, scene.signals)
    chosen = max(fits, key=lambda k: fits[k][0])
    _, crossings, mapping, signals = fits[chosen]
    dropped[lpath.name] = light_drops[chosen]
    scene.meta["dropped_rows"] = dropped
    scene.meta["light_clock"] = {"chosen": chosen, "mean_green_share": {k: round(v[0], 3) for k, v in fits.items()}}
    scene.crossings = crossings
    # crosswalks start behind wide fillets, up to several metres off the straight kerb lines
    scene.corners = assign_crossings(corners, crossings, near_m=10.0)
    scene.meta["signal_mapping"] = mapping
    scene.meta["corner_checks"] = corner_checks
    scene.meta["outline"] = [[tuple(np.asarray(nodes[n]).round(3)) for n in w["nodes"]]
                             for w in ways if w["tags"].get("type") == "curbstone"]
    used = {x.signal for x in crossings if x.signal}
    scene.signals = signals[signals["signal"].isin(used)].reset_index(drop=True) if used else None
    return scene
