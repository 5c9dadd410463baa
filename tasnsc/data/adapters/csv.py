"""Generic CSV adapter: a user's own tracks CSV plus a corners JSON -> a scene.

Tracks: one row per sample with a track id, a time (s), a position (m) and optionally a label
(a situation such as moving, starting, stopping, waiting; kept as the scene's ``label`` column,
see :data:`tasnsc.data.scene.LABEL_COLUMN`); the column names are configurable. Corners JSON:
either a list of corners or an object with ``corners`` (and optionally ``crossings``, ``name``,
``dt``), each corner ``{id, point, curb1, curb2[, zone]}``.
Rows are sorted by track and time on the way in; rows with an empty or non-numeric time or
position, repeated times and single-sample tracks are dropped and counted (``meta["dropped_rows"]``,
first file lines named); everything else is validated exactly as a scene folder is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ...curbside.geometry import assign_crossings
from ..io import parse_corners, parse_crossings, read_csv_keeping_labels, read_json
from ..scene import LABEL_COLUMN, Scene, SceneError
from ..validation import check_tracks, validate_labels, validate_tracks
from . import clean_tracks


def read_tracks_csv(tracks_csv, *, track_col: str = "track_id", t_col: str = "t", x_col: str = "x",
                    y_col: str = "y", time_scale: float = 1.0,
                    label_col: str | None = None) -> tuple[pd.DataFrame, dict]:
    """A tracks CSV as the common track table (track_id, t, x, y, and ``label`` from ``label_col``
    when given), and the rows dropped: reason -> their count and first file lines (see
    :func:`tasnsc.data.adapters.clean_tracks`).
    """
    tracks_csv = Path(tracks_csv)
    if not tracks_csv.exists():
        raise SceneError(f"{tracks_csv}: no such tracks file")
    expected = f"a CSV text file with a header naming the columns {track_col}, {t_col}, {x_col}, {y_col}"
    if tracks_csv.is_dir():
        raise SceneError(f"{tracks_csv}: a folder, not a tracks file; expected {expected}")
    try:
        raw = read_csv_keeping_labels(tracks_csv, label_col, id_col=track_col)
    except pd.errors.EmptyDataError:
        raise SceneError(f"{tracks_csv}: empty file; expected a header with columns "
                         f"{track_col}, {t_col}, {x_col}, {y_col}") from None
    except UnicodeDecodeError:
        raise SceneError(f"{tracks_csv}: not a CSV text file ({_kind_of(tracks_csv)}); expected {expected}") from None
    except pd.errors.ParserError as e:
        raise SceneError(f"{tracks_csv}: not a readable CSV ({str(e).strip()}); expected {expected}") from None
    roles = [("track id", track_col, "--track-col"), ("time", t_col, "--t-col"), ("x", x_col, "--x-col"),
             ("y", y_col, "--y-col")]
    if label_col is not None:
        roles.append(("label", label_col, "--label-col"))
    for role, col, opt in roles:
        if col not in raw.columns:
            raise SceneError(f"{tracks_csv}: missing {role} column {col!r} (found {list(raw.columns)}); "
                             f"name the column with {opt}")
    missing_id = raw[track_col].isna().to_numpy() | (raw[track_col].astype(str).str.strip() == "").to_numpy()
    if missing_id.any():
        i = int(missing_id.argmax())
        raise SceneError(f"{tracks_csv}: line {i + 2} (data row {i}): column {track_col!r} is empty or NaN "
                         f"({int(missing_id.sum())} such rows); expected a track id on every row")
    df = pd.DataFrame({"track_id": raw[track_col].astype(str),
                       "t": pd.to_numeric(raw[t_col], errors="coerce") * time_scale,
                       "x": raw[x_col], "y": raw[y_col]})
    if label_col is not None:
        df[LABEL_COLUMN] = validate_labels(raw[label_col], str(tracks_csv), label_col, line_offset=2)
    df, dropped = clean_tracks(df, str(tracks_csv))
    tracks = validate_tracks(df, str(tracks_csv))
    return tracks, dropped


def _kind_of(path: Path) -> str:
    """What a file that is not a CSV looks like, from its first bytes (the common binary track formats)."""
    with open(path, "rb") as f:
        head = f.read(8)
    for magic, kind in ((b"PAR1", "a parquet file"), (b"\x89HDF", "an HDF5 file"), (b"PK", "a zip archive"),
                        (b"\x93NUMPY", "a NumPy array"), (b"\x1f\x8b", "a gzip file")):
        if head.startswith(magic):
            return kind
    return "binary, or text not in UTF-8"


def read_corners_file(path) -> tuple[list, list, dict]:
    """A corners file (a list of corners, or an object with ``corners`` and optional ``crossings``,
    ``dt``, ``name``): its corners, crossings and the whole object.
    """
    path = Path(path)
    meta = read_json(path, "no such corners file")
    if isinstance(meta, list):
        meta = {"corners": meta}
    if not isinstance(meta, dict):
        raise SceneError(f"{path}: expected a list of corners or an object with 'corners'")
    return parse_corners(meta.get("corners"), str(path)), parse_crossings(meta.get("crossings"), str(path)), meta


def import_csv(tracks_csv, corners_json, *, track_col: str = "track_id", t_col: str = "t", x_col: str = "x",
               y_col: str = "y", time_scale: float = 1.0, name: str | None = None,
               bad_tracks: str = "refuse", label_col: str | None = None) -> Scene:
    """Read ``tracks_csv`` and ``corners_json``; ``time_scale`` converts the time column to s (0.001 for ms);
    ``label_col``: a column of per-sample labels to keep (the scene's ``label`` column; None: none).

    The tracks are checked as a scene folder's are (:func:`tasnsc.data.validation.check_tracks`, ``bad_tracks``).
    """
    tracks_csv, corners_json = Path(tracks_csv), Path(corners_json)
    if not tracks_csv.exists():
        raise SceneError(f"{tracks_csv}: no such tracks file")
    if not corners_json.exists():
        raise SceneError(f"{corners_json}: no such corners file")
    tracks, dropped = read_tracks_csv(tracks_csv, track_col=track_col, t_col=t_col, x_col=x_col, y_col=y_col,
                                      time_scale=time_scale, label_col=label_col)
    corners, crossings, meta = read_corners_file(corners_json)
    try:
        dt = float(meta.get("dt", 0.1))
    except (TypeError, ValueError):
        raise SceneError(f"{corners_json}: field 'dt' is {meta.get('dt')!r}; expected a number of seconds") from None
    if not (dt > 0 and np.isfinite(dt)):
        raise SceneError(f"{corners_json}: field 'dt' is {dt}; expected > 0 s")
    where = f"{tracks_csv} (time x {time_scale:g}, dt {dt:g} s from {corners_json.name})"
    tracks, report = check_tracks(tracks, dt, corners, where, bad_tracks=bad_tracks)
    extra = {"track_checks": report} if report else {}
    return Scene(name or meta.get("name", tracks_csv.stem), tracks, assign_crossings(corners, crossings), crossings,
                 None, dt, "csv", {"tracks_file": tracks_csv.name, "dropped_rows": {tracks_csv.name: dropped}, **extra})
