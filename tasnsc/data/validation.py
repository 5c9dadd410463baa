"""Checks of a scene's tables: the tracks (columns, types, order; then plausibility: time step,
jumps, gaps, far-away tracks) and the signal rows. Every refusal is a :class:`SceneError` naming
the file, the row or field, what was expected and what was found.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from .scene import LABEL_COLUMN, SIGNAL_STATES, Corner, SceneError


def validate_labels(values: pd.Series, where: str, column: str = LABEL_COLUMN, *, line_offset: int | None = None
                    ) -> np.ndarray:
    """A per-sample label column as stripped strings; a :class:`SceneError` naming ``where``, the
    column and the first row (or file line, ``line_offset`` + row) with an empty or NaN label,
    since a sample without a label would silently drop out of the evaluation's ``per_label`` blocks.
    """
    missing = values.isna().to_numpy() | (values.astype(str).str.strip() == "").to_numpy()
    if missing.any():
        i = int(missing.argmax())
        at = f"row {i}" if line_offset is None else f"line {i + line_offset} (data row {i})"
        raise SceneError(f"{where}: {at}: label column {column!r} is empty or NaN ({int(missing.sum())} such rows); "
                         "expected a label on every row (e.g. moving, starting, stopping, waiting)")
    return values.astype(str).str.strip().to_numpy(object)


#: positions farther than this from the data's centre (the tracks' median position) are refused, m
MAX_EXTENT_M = 1e6


def _check_extent(xy: np.ndarray, where: str) -> None:
    """Refuse a row farther than :data:`MAX_EXTENT_M` from the tracks' median position: no junction
    is that large, so it is a unit or parsing error (1e300 once passed with overflow warnings only).
    """
    if not len(xy):
        return
    centre = np.median(xy, axis=0)
    off = np.abs(xy - centre).max(axis=1)
    if (off > MAX_EXTENT_M).any():
        i = int(np.argmax(off > MAX_EXTENT_M))
        raise SceneError(f"{where}: row {i}: position ({xy[i, 0]:.6g}, {xy[i, 1]:.6g}) is {off[i]:.3g} m from the "
                         f"data's centre ({centre[0]:.6g}, {centre[1]:.6g}); expected every position within "
                         f"{MAX_EXTENT_M:g} m of it ({int((off > MAX_EXTENT_M).sum())} such rows)")


def check_corner_extent(corners: list[Corner], xy: np.ndarray, where: str) -> None:
    """Refuse a corner whose point is farther than :data:`MAX_EXTENT_M` from the tracks' centre
    while other corners are near it (when every corner is far, the tracks and corners are in
    different frames, which :func:`check_tracks` says); and any corner coordinate beyond 1e12.
    """
    for c in corners:
        vals = np.concatenate([np.ravel(np.asarray(getattr(c, k), float)) for k in ("point", "curb1", "curb2")
                               if getattr(c, k, None) is not None])
        if (np.abs(vals) > 1e12).any():
            raise SceneError(f"{where}: corner {c.id!r}: coordinate {float(vals[np.argmax(np.abs(vals))]):.6g}; "
                             "expected metres of a junction (at most 1e12 in absolute value)")
    if not len(xy) or not corners:
        return
    centre = np.median(xy, axis=0)
    off = np.array([np.abs(np.asarray(c.point, float) - centre).max() for c in corners])
    if (off > MAX_EXTENT_M).any() and not (off > MAX_EXTENT_M).all():
        c = corners[int(np.argmax(off))]
        raise SceneError(f"{where}: corner {c.id!r} at ({c.point[0]:.6g}, {c.point[1]:.6g}) is {off.max():.3g} m from "
                         f"the tracks' centre ({centre[0]:.6g}, {centre[1]:.6g}); expected every corner within "
                         f"{MAX_EXTENT_M:g} m of it")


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
    _check_extent(out[["x", "y"]].to_numpy(float), where)
    for opt in ("vx", "vy"):
        if opt in df.columns:
            out[opt] = pd.to_numeric(df[opt], errors="coerce").to_numpy(float)
    if LABEL_COLUMN in df.columns:
        out[LABEL_COLUMN] = validate_labels(df[LABEL_COLUMN].reset_index(drop=True), where)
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


class SignalWarning(UserWarning):
    """A signals table was accepted with rows dropped (exact repeats)."""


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
    table and a report (empty when every track passed).
    """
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
    check_corner_extent(corners, xy, where)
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
    bad: dict[str, list[str]] = {}
    for k in np.flatnonzero(far_track):
        bad.setdefault(str(tid[starts[k]]), []).append(f"never nearer than {track_near[k]:.3g} m to a corner "
                                                         f"(limit {limit:g} m)")
    for kind, mask in (("jump", jump), ("gap", gap)):
        for i in np.flatnonzero(mask):
            k = row_track[i]
            if far_track[k]:
                continue
            desc = (f"jump of {d[i]:.3g} m in {dtt[i]:g} s ({speed[i]:.3g} m/s) at t = {t[i]:g}..{t[i + 1]:g} s"
                    if kind == "jump" else f"gap of {dtt[i]:g} s at t = {t[i]:g} s")
            bad.setdefault(str(tid[i]), []).append(desc)
    if not bad:
        return tracks, {}
    listed = "; ".join(f"track {k!r}: {', '.join(v[:2])}{' ...' if len(v) > 2 else ''}"
                       for k, v in list(bad.items())[:5])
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
    """Check and normalise a signals table (t, signal, state); ``where`` names it in errors,
    ``known``: the signals the crossings name, if any other is to be refused. Returns a clean copy.

    A row repeating an earlier one exactly (same t, signal and state, the state compared without
    case and spaces) is dropped with a :class:`SignalWarning` naming the rows, as the importers
    drop repeated rows of a light log; two different states of one signal at one time are
    refused, naming both rows and states.
    """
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
    keys = pd.DataFrame({"t": t, "s": sig.to_numpy(), "state": state.to_numpy()})
    repeat = keys.duplicated(keep="first").to_numpy()
    if repeat.any():
        rows = np.flatnonzero(repeat)
        listed = ", ".join(map(str, rows[:5])) + (", ..." if len(rows) > 5 else "")
        warnings.warn(f"{where}: {len(rows)} row(s) repeating an earlier row exactly (same t, signal and state) "
                      f"dropped: row(s) {listed}", SignalWarning, stacklevel=2)
    pair = np.zeros(len(keys), bool)
    pair[~repeat] = keys[~repeat][["t", "s"]].duplicated(keep=False).to_numpy()
    if pair.any():
        i = int(np.flatnonzero(pair)[0])
        j = int(np.flatnonzero(pair & (t == t[i]) & (sig == sig.iloc[i]).to_numpy())[1])
        raise SceneError(f"{where}: rows {i} and {j}: signal {sig.iloc[i]!r} has two states at t = {t[i]:g} s "
                         f"({df['state'].iloc[i]!r} and {df['state'].iloc[j]!r}); "
                         f"expected one state per signal and time")
    if known is not None:
        unk = ~sig.isin(known)
        if unk.any():
            i = int(np.flatnonzero(unk.to_numpy())[0])
            raise SceneError(f"{where}: row {i}: signal {sig.iloc[i]!r} governs no crossing in scene.json; "
                             f"expected one of {sorted(known)}")
    keep = ~repeat
    return pd.DataFrame({"t": t[keep], "signal": sig.to_numpy()[keep], "state": state.to_numpy()[keep]})
