"""Scenes in the common dataset format: one folder per intersection recording.

Folder layout (see ``docs``/README):

- ``tracks.parquet`` or ``tracks.csv``: ``track_id`` (str), ``t`` (s), ``x``, ``y`` (m).
- ``signals.csv`` (optional): ``t`` (s), ``signal`` (id), ``state`` in ``red|yellow|green``;
  a state holds until the next row of the same signal. Pedestrian walk = green,
  flashing don't-walk = yellow, don't-walk = red.
- ``scene.json``: ``name``, ``source``, ``dt``, ``corners`` and ``crossings``.

Loading validates everything and raises :class:`SceneError` naming the file, the row or field,
what was expected and what was found.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from .frame import CurbsideFrame

SIGNAL_STATES = ("red", "yellow", "green")
#: walk indicator of a pedestrian signal state: walk 1, flashing 0.5, don't walk or unknown 0
WALK_VALUE = {"green": 1.0, "yellow": 0.5, "red": 0.0}
DEFAULT_ZONE_M = 4.0


class SceneError(ValueError):
    """A scene folder or file does not match the common format."""


@dataclass(frozen=True)
class Corner:
    """A corner: point (m), unit curb directions (handedness rule applied), zone size (m).

    ``crossing1`` is the crosswalk over the road beside curb 1 (it leaves the block towards
    ``y' < 0``); ``crossing2`` the one beside curb 2 (towards ``x' < 0``). Either may be None.
    """

    id: str
    point: tuple[float, float]
    curb1: tuple[float, float]
    curb2: tuple[float, float]
    zone: float = DEFAULT_ZONE_M
    crossing1: str | None = None
    crossing2: str | None = None

    @classmethod
    def from_curbs(cls, id, point, curb1, curb2, **kw) -> "Corner":
        f = CurbsideFrame.from_curbs(point, curb1, curb2, name=f"corner {id!r}")
        return cls(str(id), f.point, f.curb1, f.curb2, **kw)

    @cached_property
    def frame(self) -> CurbsideFrame:
        return CurbsideFrame.from_curbs(self.point, self.curb1, self.curb2, name=f"corner {self.id!r}")

    def to_dict(self) -> dict:
        d = {"id": self.id, "point": list(self.point), "curb1": list(self.curb1),
             "curb2": list(self.curb2), "zone": self.zone}
        if self.crossing1 is not None:
            d["crossing1"] = self.crossing1
        if self.crossing2 is not None:
            d["crossing2"] = self.crossing2
        return d


@dataclass(frozen=True)
class Crossing:
    """A crosswalk: its centreline ``(n, 2)`` in m (or polygon) and the signal that governs it."""

    id: str
    centreline: tuple[tuple[float, float], ...]
    signal: str | None = None
    polygon: tuple[tuple[float, float], ...] | None = None

    def to_dict(self) -> dict:
        d = {"id": self.id, "centreline": [list(p) for p in self.centreline], "signal": self.signal}
        if self.polygon is not None:
            d["polygon"] = [list(p) for p in self.polygon]
        return d


@dataclass(frozen=True)
class Track:
    id: str
    t: np.ndarray  # (n,) s
    xy: np.ndarray  # (n, 2) m


@dataclass
class Scene:
    """One intersection recording in memory. ``tracks`` has columns track_id, t, x, y."""

    name: str
    tracks: pd.DataFrame
    corners: list[Corner]
    crossings: list[Crossing] = field(default_factory=list)
    signals: pd.DataFrame | None = None
    dt: float = 0.1
    source: str = "unknown"
    meta: dict = field(default_factory=dict)

    # -- access ------------------------------------------------------------------------------
    @cached_property
    def track_list(self) -> list[Track]:
        out = []
        for tid, g in self.tracks.groupby("track_id", sort=False):
            out.append(Track(str(tid), g["t"].to_numpy(float), g[["x", "y"]].to_numpy(float)))
        return out

    def corner(self, corner_id: str) -> Corner:
        for c in self.corners:
            if c.id == corner_id:
                return c
        raise KeyError(f"scene {self.name!r}: no corner {corner_id!r}; corners are {[c.id for c in self.corners]}")

    def crossing(self, crossing_id: str) -> Crossing:
        for c in self.crossings:
            if c.id == crossing_id:
                return c
        raise KeyError(f"scene {self.name!r}: no crossing {crossing_id!r}")

    @cached_property
    def _signal_index(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out = {}
        if self.signals is None or len(self.signals) == 0:
            return out
        for sid, g in self.signals.groupby("signal", sort=False):
            g = g.sort_values("t", kind="stable")
            out[str(sid)] = (g["t"].to_numpy(float), g["state"].to_numpy(object))
        return out

    def signal_states(self, signal: str, t) -> np.ndarray:
        """States of ``signal`` at times ``t`` (s), as an object array; None before the first row."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if signal not in self._signal_index:
            return np.full(t.shape, None, dtype=object)
        ts, states = self._signal_index[signal]
        i = np.searchsorted(ts, t, side="right") - 1
        out = np.where(i >= 0, states[np.clip(i, 0, None)], None)
        return out.astype(object)

    def signal_state(self, signal: str, t: float) -> str | None:
        return self.signal_states(signal, [t])[0]

    def walk_signal(self, corner: Corner, t) -> np.ndarray:
        """``(n, 2)`` walk indicators (1 green, 0.5 yellow, 0 red or unknown) of the corner's two crossings."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((len(t), 2))
        for k, cid in enumerate((corner.crossing1, corner.crossing2)):
            if cid is None:
                continue
            sig = self.crossing(cid).signal
            if sig is None:
                continue
            st = self.signal_states(sig, t)
            out[:, k] = [WALK_VALUE.get(x, 0.0) for x in st]
        return out

    # -- transforms --------------------------------------------------------------------------
    def resampled(self, dt: float) -> "Scene":
        """Tracks linearly interpolated onto a fixed step ``dt`` (s), grid at multiples of dt."""
        if not dt > 0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        parts = []
        for tr in self.track_list:
            t0 = np.ceil(tr.t[0] / dt - 1e-9) * dt
            grid = np.round(np.arange(t0, tr.t[-1] + 1e-9, dt), 9)
            if len(grid) < 2:
                continue
            parts.append(pd.DataFrame({
                "track_id": tr.id, "t": grid,
                "x": np.interp(grid, tr.t, tr.xy[:, 0]), "y": np.interp(grid, tr.t, tr.xy[:, 1]),
            }))
        tracks = pd.concat(parts, ignore_index=True) if parts else self.tracks.iloc[:0][["track_id", "t", "x", "y"]]
        return Scene(self.name, tracks, self.corners, self.crossings, self.signals, dt, self.source, dict(self.meta))

    def subset(self, track_ids) -> "Scene":
        keep = set(map(str, track_ids))
        tracks = self.tracks[self.tracks["track_id"].isin(keep)].reset_index(drop=True)
        return Scene(self.name, tracks, self.corners, self.crossings, self.signals, self.dt, self.source, dict(self.meta))

    def to_json_dict(self) -> dict:
        d = dict(self.meta)
        d.update({"name": self.name, "source": self.source, "dt": self.dt,
                  "corners": [c.to_dict() for c in self.corners],
                  "crossings": [c.to_dict() for c in self.crossings]})
        return d


# ---------------------------------------------------------------------------------------------
# loading and validation


def _read_table(path: Path) -> pd.DataFrame:
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path)
    except Exception as e:  # pragma: no cover - pandas' own message is kept
        raise SceneError(f"{path}: cannot read table: {e}") from e


def validate_tracks(df: pd.DataFrame, where: str) -> pd.DataFrame:
    """Check and normalise a tracks table; ``where`` names it in errors. Returns a clean copy."""
    for col in ("track_id", "t", "x", "y"):
        if col not in df.columns:
            raise SceneError(f"{where}: missing column {col!r}; expected columns track_id, t, x, y "
                             f"(found {list(df.columns)})")
    if len(df) == 0:
        raise SceneError(f"{where}: no rows (a header only); expected at least one track of 2 or more samples")
    ids = df["track_id"]
    bad_id = ids.isna().to_numpy() | (ids.astype(str).str.strip() == "").to_numpy()
    if bad_id.any():
        i = int(np.flatnonzero(bad_id)[0])
        raise SceneError(f"{where}: row {i}: field 'track_id' is empty or NaN ({int(bad_id.sum())} such rows); "
                         f"expected an id on every row")
    out = pd.DataFrame({"track_id": ids.astype(str)})
    for col in ("t", "x", "y"):
        vals = pd.to_numeric(df[col], errors="coerce").to_numpy(float)
        bad = ~np.isfinite(vals)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise SceneError(f"{where}: row {i}: field {col!r} is {df[col].iloc[i]!r}; expected a finite number")
        out[col] = vals
    for opt in ("vx", "vy"):
        if opt in df.columns:
            out[opt] = pd.to_numeric(df[opt], errors="coerce").to_numpy(float)
    # rows of one track must be contiguous and strictly increasing in time
    tid = out["track_id"].to_numpy()
    t = out["t"].to_numpy()
    same = tid[1:] == tid[:-1]
    nonincr = same & (np.diff(t) <= 0)
    if nonincr.any():
        i = int(np.flatnonzero(nonincr)[0]) + 1
        raise SceneError(f"{where}: row {i}: time {t[i]} s of track {tid[i]!r} does not increase "
                         f"(previous {t[i - 1]} s); expected rows sorted by track, then strictly increasing t")
    starts = np.flatnonzero(np.r_[True, ~same])
    seen = tid[starts]
    if len(set(seen)) != len(seen):
        dup = pd.Series(seen).value_counts().index[0]
        raise SceneError(f"{where}: track {dup!r} appears in more than one block of rows; "
                         f"expected rows sorted by track, then time")
    counts = np.diff(np.r_[starts, len(tid)])
    if (counts < 2).any():
        k = int(np.flatnonzero(counts < 2)[0])
        raise SceneError(f"{where}: track {seen[k]!r} has {counts[k]} sample; expected at least 2")
    return out


#: a walker faster than this over one step is a tracking error (m/s) ...
MAX_SPEED_MS = 10.0
#: ... with steps shorter than this counted as this long (s): SUMO moves a walker up to 2.5 m in one
#: 0.1 s step when it changes lanes at a walking area, and trackers jitter; 5 m in a step is no walker
MIN_JUMP_WINDOW_S = 0.5
#: a time step longer than this many dt is a gap in the track
MAX_GAP_STEPS = 5.0
BAD_TRACKS = ("refuse", "split")


def _far_limit(corners: list[Corner]) -> tuple[np.ndarray, float]:
    pts = np.array([c.point for c in corners], float)
    centre = pts.mean(axis=0)
    spread = float(np.max(np.linalg.norm(pts - centre, axis=1))) if len(pts) else 0.0
    return pts, max(500.0, 10.0 * spread)


def check_tracks(tracks: pd.DataFrame, dt: float, corners: list[Corner], where: str, *,
                 bad_tracks: str = "refuse", max_speed: float = MAX_SPEED_MS,
                 max_gap_steps: float = MAX_GAP_STEPS) -> tuple[pd.DataFrame, dict]:
    """Plausibility of a validated tracks table (rows by track, then time).

    Refused whatever ``bad_tracks`` says: a measured time step (median) that disagrees with the
    stated ``dt`` by more than a factor 1.5 (with a hint when the times look like milliseconds),
    and tracks that are all far (``> max(500 m, 10x the corners' spread)``) from every corner.
    Per track: steps faster than ``max_speed`` m/s (jumps; a step counts as at least
    ``MIN_JUMP_WINDOW_S`` long, so a jump is over 5 m at the defaults), steps longer than ``max_gap_steps * dt``
    (gaps), and tracks wholly far from every corner. ``bad_tracks="refuse"`` raises a
    :class:`SceneError` naming them; ``"split"`` cuts tracks at jumps and gaps (pieces
    ``ID~1``, ``ID~2``, ...; pieces of one sample dropped) and drops the far ones. Returns the
    table and a report (empty when every track passed)."""
    if bad_tracks not in BAD_TRACKS:
        raise ValueError(f"bad_tracks: expected one of {', '.join(BAD_TRACKS)}, got {bad_tracks!r}")
    if len(tracks) == 0:
        return tracks, {}
    tid = tracks["track_id"].to_numpy()
    t = tracks["t"].to_numpy(float)
    xy = tracks[["x", "y"]].to_numpy(float)
    same = tid[1:] == tid[:-1]
    step = np.diff(t)[same]
    measured = float(np.median(step)) if len(step) else dt
    if not (dt / 1.5 <= measured <= dt * 1.5):
        hint = ""
        if measured >= 10.0 or (dt / 1.5 <= measured / 1000.0 <= dt * 1.5):
            hint = ("; the times look like milliseconds: convert them to seconds "
                    "(tasnsc import-csv --time-scale 0.001)")
        raise SceneError(f"{where}: the tracks' median time step is {measured:g} s but dt is {dt:g} s; expected "
                         f"them to agree within a factor 1.5 (fix 'dt' in scene.json or the time column){hint}")
    pts, limit = _far_limit(corners)
    # distance of each row to its nearest corner, in chunks (a million rows x a few corners is fine)
    near = np.min(np.linalg.norm(xy[:, None, :] - pts[None], axis=-1), axis=1)
    starts = np.flatnonzero(np.r_[True, ~same])
    track_near = np.minimum.reduceat(near, starts)  # each track's closest approach to a corner
    far_track = track_near > limit
    if far_track.all():
        raise SceneError(f"{where}: every track is farther than {limit:g} m from every corner (nearest "
                         f"{near.min():.3g} m); expected tracks and corners in the same coordinates and units")
    d = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    dtt = np.diff(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = d / dtt
    jump = same & (d > max_speed * np.maximum(dtt, MIN_JUMP_WINDOW_S))
    gap = same & (dtt > max_gap_steps * dt)
    row_track = np.cumsum(np.r_[True, ~same]) - 1  # track index of each row
    bad = {}
    for k in np.flatnonzero(far_track):
        bad.setdefault(str(tid[starts[k]]), []).append(f"never nearer than {track_near[k]:.3g} m to a corner "
                                                         f"(limit {limit:g} m)")
    for kind, mask in (("jump", jump), ("gap", gap)):
        for i in np.flatnonzero(mask):
            k = row_track[i]
            if far_track[k]:
                continue
            desc = (f"jump of {d[i]:.3g} m in {dtt[i]:g} s ({speed[i]:.3g} m/s) at t = {t[i]:g}..{t[i + 1]:g} s" if kind == "jump"
                    else f"gap of {dtt[i]:g} s at t = {t[i]:g} s")
            bad.setdefault(str(tid[i]), []).append(desc)
    if not bad:
        return tracks, {}
    listed = "; ".join(f"track {k!r}: {', '.join(v[:2])}{' ...' if len(v) > 2 else ''}" for k, v in list(bad.items())[:5])
    more = f" (and {len(bad) - 5} more tracks)" if len(bad) > 5 else ""
    if bad_tracks == "refuse":
        raise SceneError(f"{where}: {len(bad)} track(s) with implausible data (a step faster than {max_speed:g} m/s, "
                         f"steps under {MIN_JUMP_WINDOW_S:g} s counted as {MIN_JUMP_WINDOW_S:g} s; a gap longer than "
                         f"{max_gap_steps:g} dt; or far from every corner): {listed}{more}; fix "
                         "the data, or load with bad_tracks='split' (command line: --bad-tracks split) to cut "
                         "tracks there and drop the far ones")
    cut = np.r_[False, (jump | gap)]  # a row that starts a new piece of its track
    piece = np.cumsum(cut) - np.cumsum(cut)[starts][row_track]  # 0, 1, ... within each track
    has_cut = np.bincount(row_track, weights=cut, minlength=len(starts))[row_track] > 0
    ids = tid.astype(str)
    out = tracks.copy()
    out["track_id"] = np.where(has_cut, [f"{a}~{b + 1}" for a, b in zip(ids, piece)], ids)
    out = out[~far_track[row_track]]
    counts = out.groupby("track_id", sort=False)["t"].transform("size")
    out = out[counts >= 2].reset_index(drop=True)
    report = {"bad_tracks": "split", "tracks_with_problems": len(bad), "jumps": int(jump.sum()),
              "gaps": int(gap.sum()), "far_tracks_dropped": int(far_track.sum()),
              "tracks_after": int(out["track_id"].nunique()), "examples": listed}
    if len(out) == 0:
        raise SceneError(f"{where}: no track is left after splitting at jumps and gaps ({listed}{more})")
    return out, report


def validate_signals(df: pd.DataFrame, where: str, known: set[str] | None = None) -> pd.DataFrame:
    for col in ("t", "signal", "state"):
        if col not in df.columns:
            raise SceneError(f"{where}: missing column {col!r}; expected columns t, signal, state")
    t = pd.to_numeric(df["t"], errors="coerce").to_numpy(float)
    if (~np.isfinite(t)).any():
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise SceneError(f"{where}: row {i}: field 't' is {df['t'].iloc[i]!r}; expected a finite number")
    state = df["state"].astype(str).str.strip().str.lower()
    bad = ~state.isin(SIGNAL_STATES)
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise SceneError(f"{where}: row {i}: unknown signal state {df['state'].iloc[i]!r}; "
                         f"expected one of {', '.join(SIGNAL_STATES)}")
    sig = df["signal"].astype(str)
    dup = pd.DataFrame({"t": t, "s": sig.to_numpy()}).duplicated(keep=False).to_numpy()
    if dup.any():
        i, j = (int(k) for k in np.flatnonzero(dup)[:2])
        raise SceneError(f"{where}: rows {i} and {j}: signal {sig.iloc[i]!r} has two states at t = {t[i]:g} s "
                         f"({df['state'].iloc[i]!r} and {df['state'].iloc[j]!r}); expected one state per signal and time")
    if known is not None:
        unk = ~sig.isin(known)
        if unk.any():
            i = int(np.flatnonzero(unk.to_numpy())[0])
            raise SceneError(f"{where}: row {i}: signal {sig.iloc[i]!r} governs no crossing in scene.json; "
                             f"expected one of {sorted(known)}")
    return pd.DataFrame({"t": t, "signal": sig.to_numpy(), "state": state.to_numpy()})


def _vec(d: dict, key: str, where: str):
    if key not in d:
        raise SceneError(f"{where}: missing field {key!r}")
    v = d[key]
    if not (isinstance(v, (list, tuple)) and len(v) == 2):
        raise SceneError(f"{where}: field {key!r} is {v!r}; expected [x, y]")
    try:
        return [float(v[0]), float(v[1])]
    except (TypeError, ValueError):
        raise SceneError(f"{where}: field {key!r} is {v!r}; expected two numbers") from None


def parse_corners(items, where: str) -> list[Corner]:
    if not isinstance(items, list) or not items:
        raise SceneError(f"{where}: field 'corners' must be a non-empty list")
    out = []
    for k, c in enumerate(items):
        w = f"{where}: corners[{k}]"
        if not isinstance(c, dict) or "id" not in c:
            raise SceneError(f"{w}: expected an object with id, point, curb1, curb2")
        w = f"{where}: corner {c['id']!r}"
        zone = c.get("zone", DEFAULT_ZONE_M)
        if isinstance(zone, bool) or not isinstance(zone, (int, float)) or not np.isfinite(zone):
            raise SceneError(f"{w}: field 'zone' is {zone!r}; expected a number of metres > 0")
        try:
            corner = Corner.from_curbs(
                str(c["id"]), _vec(c, "point", w), _vec(c, "curb1", w), _vec(c, "curb2", w),
                zone=float(zone),
                crossing1=c.get("crossing1"), crossing2=c.get("crossing2"))
        except SceneError:
            raise
        except ValueError as e:
            raise SceneError(f"{where}: {e}") from None
        if not corner.zone > 0:
            raise SceneError(f"{w}: field 'zone' is {corner.zone}; expected > 0 m")
        out.append(corner)
    ids = [c.id for c in out]
    if len(set(ids)) != len(ids):
        raise SceneError(f"{where}: corner ids are not unique: {ids}")
    return out


def parse_crossings(items, where: str) -> list[Crossing]:
    out = []
    for k, c in enumerate(items or []):
        w = f"{where}: crossings[{k}]"
        if not isinstance(c, dict) or "id" not in c:
            raise SceneError(f"{w}: expected an object with id, centreline or polygon, signal")
        line = c.get("centreline")
        poly = c.get("polygon")
        if line is None and poly is None:
            raise SceneError(f"{w}: expected field 'centreline' or 'polygon'")
        pts = np.asarray(line if line is not None else poly, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
            raise SceneError(f"{w}: expected a list of at least 2 finite [x, y] points")
        if line is None:  # centreline of a polygon: its two longest-apart midpoints, roughly
            line = _polygon_centreline(pts)
        out.append(Crossing(str(c["id"]), tuple(map(tuple, np.asarray(line, float).tolist())),
                            None if c.get("signal") is None else str(c["signal"]),
                            None if poly is None else tuple(map(tuple, np.asarray(poly, float).tolist()))))
    return out


def _polygon_centreline(pts: np.ndarray) -> np.ndarray:
    c = pts.mean(axis=0)
    u, s, vt = np.linalg.svd(pts - c)
    d = vt[0]
    proj = (pts - c) @ d
    return np.array([c + proj.min() * d, c + proj.max() * d])


def assign_crossings(corners: list[Corner], crossings: list[Crossing], max_dist: float = 40.0,
                     near_m: float = 5.0) -> list[Corner]:
    """Fill in each corner's ``crossing1`` / ``crossing2`` from the crossings' geometry.

    ``crossing1`` is the crossing with an end near the curb-1 line (within ``near_m`` m of it, on
    the block side ``x' > -1``) and the other end across it (``y' < -1``), nearest the corner;
    ``crossing2`` likewise for curb 2. Ends farther
    than ``max_dist`` m from the corner point do not count.
    """
    out = []
    for c in corners:
        f = c.frame
        sin_a = np.sin(f.alpha)
        best = {1: (np.inf, None), 2: (np.inf, None)}
        for x in crossings:
            ends = np.asarray(x.centreline)[[0, -1]]
            q = f.to_curb(ends)
            span = np.abs(q[1] - q[0])  # a crossing over curb k's road runs mostly across that curb
            for qe, pe, qo in zip(q, ends, q[::-1]):  # qo: the crossing's other end
                if np.linalg.norm(pe - np.asarray(c.point)) > max_dist:
                    continue
                if (abs(qe[1]) * sin_a < near_m and qe[0] > -1 and qo[1] < -1 and span[1] > span[0]
                        and qe[0] < best[1][0]):
                    best[1] = (qe[0], x.id)
                if (abs(qe[0]) * sin_a < near_m and qe[1] > -1 and qo[0] < -1 and span[0] > span[1]
                        and qe[1] < best[2][0]):
                    best[2] = (qe[1], x.id)
        out.append(Corner(c.id, c.point, c.curb1, c.curb2, c.zone,
                          c.crossing1 or best[1][1], c.crossing2 or best[2][1]))
    return out


def load_scene(folder, *, bad_tracks: str = "refuse") -> Scene:
    """Load and validate a scene folder (``tracks.parquet|csv``, ``signals.csv``, ``scene.json``).

    The tracks are checked against the stated ``dt`` and for implausible jumps, gaps and far-away
    positions (:func:`check_tracks`); ``bad_tracks`` says what happens to a track that fails:
    ``"refuse"`` (a :class:`SceneError` listing them) or ``"split"`` (cut at jumps and gaps, far
    tracks dropped; reported in ``scene.meta["track_checks"]``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SceneError(f"{folder}: not a scene folder (expected a directory with scene.json and tracks)")
    meta_path = folder / "scene.json"
    if not meta_path.exists():
        raise SceneError(f"{meta_path}: missing; expected scene.json with name, dt, corners")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as e:
        raise SceneError(f"{meta_path}: invalid JSON: {e}") from None
    if not isinstance(meta, dict):
        raise SceneError(f"{meta_path}: expected a JSON object")
    corners = parse_corners(meta.get("corners"), str(meta_path))
    crossings = parse_crossings(meta.get("crossings"), str(meta_path))
    known_x = {x.id for x in crossings}
    for c in corners:
        for k in (c.crossing1, c.crossing2):
            if k is not None and k not in known_x:
                raise SceneError(f"{meta_path}: corner {c.id!r} names crossing {k!r}, which is not in 'crossings'")
    corners = assign_crossings(corners, crossings)
    try:
        dt = float(meta.get("dt", 0.1))
    except (TypeError, ValueError):
        raise SceneError(f"{meta_path}: field 'dt' is {meta.get('dt')!r}; expected a number of seconds") from None
    if not dt > 0:
        raise SceneError(f"{meta_path}: field 'dt' is {dt}; expected > 0 s")
    tpath = folder / "tracks.parquet"
    if not tpath.exists():
        tpath = folder / "tracks.csv"
    if not tpath.exists():
        raise SceneError(f"{folder}: missing tracks.parquet or tracks.csv")
    tracks = validate_tracks(_read_table(tpath), str(tpath))
    tracks, report = check_tracks(tracks, dt, corners, f"{tpath} (scene.json dt {dt:g} s)", bad_tracks=bad_tracks)
    signals = None
    spath = folder / "signals.csv"
    if spath.exists():
        known = {x.signal for x in crossings if x.signal is not None} or None
        signals = validate_signals(_read_table(spath), str(spath), known)
    rest = {k: v for k, v in meta.items() if k not in ("name", "source", "dt", "corners", "crossings")}
    if report:
        rest["track_checks"] = report
    return Scene(str(meta.get("name", folder.name)), tracks, corners, crossings, signals, dt,
                 str(meta.get("source", "unknown")), rest)


#: written into every scene folder tasnsc saves; a folder with it may be replaced by a later save
OUTPUT_MARKER = ".tasnsc-scene"
#: files a scene folder of earlier versions (before the marker) holds; such a folder counts as ours
_SCENE_FILES = {"scene.json", "tracks.parquet", "tracks.csv", "signals.csv", "net.net.xml", "routes.rou.xml",
                "scene.png", OUTPUT_MARKER}


class OutputExistsError(ValueError):
    """The output path holds something tasnsc did not write (replace it only with ``force``)."""


def check_output_dir(dest, *, force: bool = False) -> Path:
    """Refuse ``dest`` when replacing it could lose something of the user's.

    Fine: a missing path, an empty folder, or a folder holding only the files a scene save writes
    (the marker, scene.json, tracks, signals, SUMO net and routes, scene.png). Refused unless
    ``force``: a folder with anything else in it, even one tasnsc wrote first. Always refused:
    a file (or link) in the way; tasnsc never renames a user's file aside."""
    dest = Path(dest)
    if dest.is_symlink() or (dest.exists() and not dest.is_dir()):
        raise OutputExistsError(f"{dest}: is a file, not a folder; choose another output folder (nothing was written)")
    if not dest.exists() or force:
        return dest
    names = {p.name for p in dest.iterdir()}
    if names <= _SCENE_FILES:  # empty, or only what a scene save writes
        return dest
    other = sorted(names - _SCENE_FILES)
    shown = ", ".join(other[:3]) + (", ..." if len(other) > 3 else "")
    raise OutputExistsError(f"{dest}: folder exists and holds files tasnsc did not write ({shown}); "
                            "choose another output folder, or pass --force to replace it (nothing was written)")


def save_scene(scene: Scene, folder, *, fmt: str = "parquet", force: bool = False) -> Path:
    """Write ``scene`` to ``folder`` atomically: a temporary sibling folder, then a rename.

    An existing folder is replaced only if tasnsc wrote it (see :func:`check_output_dir`) or ``force``."""
    if fmt not in ("parquet", "csv"):
        raise ValueError(f"fmt: expected 'parquet' or 'csv', got {fmt!r}")
    folder = check_output_dir(folder, force=force)
    folder.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(folder)
    tmp = Path(tempfile.mkdtemp(prefix=staging_prefix(folder, "tmp"), dir=folder.parent))
    try:
        write_scene_files(scene, tmp, fmt=fmt)
        atomic_replace_dir(tmp, folder, force=force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def write_scene_files(scene: Scene, folder: Path, *, fmt: str = "parquet") -> None:
    """Write the scene's files (and the tasnsc marker) into the existing folder ``folder``."""
    cols = [c for c in ("track_id", "t", "x", "y", "vx", "vy") if c in scene.tracks.columns]
    tracks = scene.tracks[cols]
    if fmt == "parquet":
        tracks.to_parquet(folder / "tracks.parquet", index=False)
    else:
        tracks.to_csv(folder / "tracks.csv", index=False)
    if scene.signals is not None:
        scene.signals[["t", "signal", "state"]].to_csv(folder / "signals.csv", index=False)
    (folder / "scene.json").write_text(json.dumps(scene.to_json_dict(), indent=2))
    (folder / OUTPUT_MARKER).write_text("written by tasnsc; a later save may replace this folder\n")
    os.chmod(folder, 0o755)  # mkdtemp makes the folder private


def atomic_replace_dir(tmp: Path, dest: Path, *, force: bool = False) -> None:
    """Move the finished folder ``tmp`` to ``dest``.

    An existing ``dest`` is checked again (:func:`check_output_dir`), moved to a hidden sibling,
    replaced, and then removed, so there is never a half-state."""
    dest = Path(dest)
    check_output_dir(dest, force=force)
    if dest.exists():
        old = Path(tempfile.mkdtemp(prefix=staging_prefix(dest, "old"), dir=dest.parent))
        old.rmdir()
        os.replace(dest, old)
        os.replace(tmp, dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, dest)


def staging_prefix(dest, kind: str) -> str:
    """Name prefix of a hidden sibling of ``dest`` used while writing it: ``.NAME.KIND-PID-``.

    The process id lets a later run tell a folder left by a killed run from one still in use."""
    return f".{Path(dest).name}.{kind}-{os.getpid()}-"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True


def sweep_stale(dest) -> list[Path]:
    """Remove the hidden staging siblings of ``dest`` (see :func:`staging_prefix`) whose process is
    gone, i.e. left by a run that was killed; returns what was removed. Nothing else is touched."""
    dest = Path(dest)
    parent = dest.parent
    if not parent.is_dir():
        return []
    pat = re.compile(rf"^\.{re.escape(dest.name)}\.(work|tmp|old)-(\d+)-[^/]+$")
    removed = []
    for p in parent.iterdir():
        m = pat.match(p.name)
        if m and p.is_dir() and not p.is_symlink() and not _pid_alive(int(m.group(2))):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed
