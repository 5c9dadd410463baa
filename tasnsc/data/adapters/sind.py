"""SinD adapter: ``Ped_smoothed_tracks.csv``, ``Traffic_Lights.csv`` and the lanelet2 ``map.osm``
of one SinD intersection -> a scene in the common format.

Geometry. The map is OSM XML with lat/lon near (0, 0); it is projected with UTM zone 31 (WGS84,
EPSG:32631) relative to the projection of (0, 0), where the tracks line up with it. Ways tagged
``type=curbstone`` are joined into chains (at shared nodes, or ends within 0.5 m); the straight
runs of each chain are found by curvature (heading change per metre), the curbs are lines fitted
to the straight runs only, and two consecutive runs turning by 30-150 degrees make a corner,
its point where the lines meet (:mod:`tasnsc.data.adapters.kerbs`). Each corner is checked against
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
The log is read leniently where recordings are untidy (:func:`read_lights`): rows with an empty
time and exact repeats are dropped and counted, rows are sorted by time; two different states of
one light at one time are refused.
States: 0 red, 1 green, 3 yellow. Which light governs which crosswalk is not in the data: each
crosswalk takes the light under which the largest share of walkers stepped onto it (walkers
wait at red), among lights with a share of at least 0.6; the chosen mapping and the shares are
written to ``scene.json`` (``signal_mapping``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from ...curbside.geometry import assign_crossings, left_normal
from ..scene import Crossing, Scene, SceneError
from ..validation import validate_tracks
from . import clean_tracks
from .lanelet import (
    LANE_LINE_TYPES,
    CornerWarning,
    corners_from_curbs,
    crossings_between_corners,
    crossings_from_zebras,
    kerb_polylines,
    read_map,
)

__all__ = ["LANE_LINE_TYPES", "CornerWarning", "corners_from_curbs", "crossings_between_corners",
           "crossings_from_zebras", "import_sind", "kerb_polylines", "light_id", "map_signals", "read_lights",
           "read_map"]

LIGHT_STATES = {0: "red", 1: "green", 3: "yellow"}
RAW_FPS = 29.97


_LIGHT_HEADER = re.compile(r"(?:(vehicle|veh|pedestrian|ped)[ _]*)?traffic[ _]*light[ _]*(\d+)", re.IGNORECASE)


def light_id(header) -> str:
    """A light column's header -> its signal id: ``Vehicle Traffic light 1`` -> ``veh1``,
    ``Pedestrian Traffic light 1`` -> ``ped1``, ``Traffic light 1`` (which does not say what it
    governs) -> ``light1``; case, spaces and underscores do not matter. Any other header is kept,
    lower-cased.
    """
    text = " ".join(str(header).split())
    m = _LIGHT_HEADER.fullmatch(text)
    if m is None:
        return text.lower()
    kind = (m.group(1) or "").lower()
    return ("veh" if kind.startswith("veh") else "ped" if kind.startswith("ped") else "light") + str(int(m.group(2)))


def _light_columns(path: Path, columns) -> tuple[str, str, list[tuple[str, str]]]:
    """The frame and timestamp columns (matched without case and spaces) and the light columns
    as (header, signal id); two headers naming one light are refused.
    """
    key = {"".join(str(c).split()).lower(): c for c in columns}
    found = []
    for col in ("RawFrameID", "timestamp(ms)"):
        if col.lower() not in key:
            raise SceneError(f"{path}: missing column {col!r}; expected RawFrameID, timestamp(ms), <lights...> "
                             f"(found {[str(c) for c in columns]})")
        found.append(key[col.lower()])
    lights = [(str(c), light_id(c)) for c in columns if c not in found]
    if not lights:
        raise SceneError(f"{path}: no light columns after RawFrameID and timestamp(ms)")
    seen: dict[str, str] = {}
    for col, sid in lights:
        if sid in seen:
            raise SceneError(f"{path}: columns {seen[sid]!r} and {col!r} both name light {sid!r}; "
                             f"expected one column per light")
        seen[sid] = col
    return found[0], found[1], lights


def read_lights(path: Path, clock: str = "timestamp", dropped: dict | None = None) -> pd.DataFrame:
    """``Traffic_Lights.csv`` -> rows (t, signal, state) sorted by time; ``clock`` ``timestamp``
    takes t from the ``timestamp(ms)`` column, ``frames`` from ``RawFrameID / 29.97``. Light
    headers: see :func:`light_id`.

    Dropped and counted in ``dropped`` (reason -> rows and first file lines) when given, which the
    importers report (``meta["dropped_rows"]``; ``tasnsc import-sind`` prints it): rows whose time
    is empty or not a number (the first row included), rows repeating an earlier row exactly, and
    empty state cells. The rest are sorted by time (file order within one time); a light's state
    written again at the same time (several lights on one line) or unchanged is no new row. A
    state other than 0, 1 or 3 is refused with its row named, and so is a light with two
    different states at one time (both file lines and states named).
    """
    from . import note_dropped

    if clock not in ("timestamp", "frames"):
        raise ValueError(f"clock: expected 'timestamp' or 'frames', got {clock!r}")
    try:
        df = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise SceneError(f"{path}: empty light file; expected a header RawFrameID, timestamp(ms), <lights...> "
                         f"and one row per state change") from None
    fcol, tscol, lights = _light_columns(path, df.columns)
    if len(df) == 0:
        raise SceneError(f"{path}: no rows; expected one row per state change")
    tcol = tscol if clock == "timestamp" else fcol
    raw_t = pd.to_numeric(df[tcol], errors="coerce").to_numpy(float)
    scaled = raw_t / 1000.0 if clock == "timestamp" else raw_t / RAW_FPS
    times = np.array([round(float(v), 3) for v in scaled])  # Python's rounding, as the scenes always had
    line = np.arange(len(df)) + 2
    ok_t = np.isfinite(times)
    dropped = {} if dropped is None else dropped
    note_dropped(dropped, f"empty or non-numeric {tcol}", ~ok_t, line)
    repeat = df.duplicated(keep="first").to_numpy() & ok_t
    note_dropped(dropped, "repeated row", repeat, line)
    keep = ok_t & ~repeat
    order = np.flatnonzero(keep)[np.argsort(times[keep], kind="stable")]
    parts = []
    for col, sid in lights:
        vals = df[col]
        empty = vals.isna().to_numpy() | (vals.astype(str).str.strip() == "").to_numpy()
        note_dropped(dropped, "empty light state", empty & keep, line)
        num = pd.to_numeric(vals, errors="coerce")
        bad = keep & ~empty & ~num.isin(list(LIGHT_STATES)).to_numpy()
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise SceneError(f"{path}: row {i} (line {i + 2}): column {col!r} has state {vals.iloc[i]!s}; "
                             f"expected 0 (red), 1 (green) or 3 (yellow)")
        idx = order[~empty[order]]
        states = [LIGHT_STATES[int(v)] for v in num.iloc[idx]]
        parts.append(pd.DataFrame({"t": times[idx], "signal": sid, "state": states, "_line": line[idx], "_col": col}))
    rows = pd.concat(parts, ignore_index=True).sort_values("t", kind="stable")
    if len(rows) == 0:
        raise SceneError(f"{path}: no row with a numeric {tcol} and a light state")
    rows = rows[~rows.duplicated(["t", "signal", "state"])]
    clash = rows.duplicated(["t", "signal"], keep=False).to_numpy()
    if clash.any():
        a = rows.iloc[int(np.flatnonzero(clash)[0])]
        b = rows[(rows["t"] == a["t"]) & (rows["signal"] == a["signal"])].iloc[1]
        raise SceneError(f"{path}: lines {a['_line']} and {b['_line']}: light {a['_col']!r} is {a['state']!r} on "
                         f"line {a['_line']} and {b['state']!r} on line {b['_line']} at the same time ({tcol} "
                         f"{raw_t[a['_line'] - 2]:g}, t = {a['t']:g} s); expected one state per light and time")
    changed = rows["state"] != rows.groupby("signal", sort=False)["state"].shift()
    out = rows[changed.to_numpy()][["t", "signal", "state"]]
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
        raw = pd.read_csv(tpath, dtype={"track_id": str})  # ids as written: 1 and 1.0 are two tracks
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
