"""Reading and writing scene folders (layout: :mod:`tasnsc.data.scene`).

:func:`load_scene` parses and validates ``scene.json`` and the tables (:mod:`tasnsc.data.validation`);
:func:`save_scene` writes a folder atomically: the files go into a hidden sibling folder
(:func:`tasnsc.data.files.staged_dir`), which then takes the folder's place
(:func:`atomic_replace_dir`). A folder is replaced only if tasnsc wrote it
(:func:`check_output_dir`, :data:`OUTPUT_MARKER`) or with ``force``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ..curbside.geometry import assign_crossings, polygon_centreline
from .files import staged_dir, staging_prefix, sweep_stale
from .scene import DEFAULT_ZONE_M, LABEL_COLUMN, Corner, Crossing, Scene, SceneError
from .validation import check_tracks, validate_signals, validate_tracks


def _read_table(path: Path) -> pd.DataFrame:
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return read_csv_keeping_labels(path, LABEL_COLUMN)
    except Exception as e:  # pragma: no cover - pandas' own message is kept
        raise SceneError(f"{path}: cannot read table: {e}") from e


def read_csv_keeping_labels(path, label_col: str | None, id_col: str = "track_id") -> pd.DataFrame:
    """A CSV file as a table, its column ``label_col`` (when there is one) read as written:
    strings, without pandas turning ``NA``, ``None`` or ``null`` into NaN or ``01`` into 1
    (labels are names, not numbers). An empty cell stays an empty string.

    The track id column ``id_col`` is read as strings exactly as written, so ``1``, ``01`` and
    ``1.0`` stay three tracks and ``1`` does not become ``1.0`` (an empty cell or ``NaN`` is
    missing, and refused by the readers with its line named).
    """
    df = pd.read_csv(path, dtype={id_col: str})
    if label_col is not None and label_col in df.columns:
        df[label_col] = pd.read_csv(path, usecols=[label_col], dtype=str, keep_default_na=False)[label_col]
    return df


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
    """The ``corners`` field of ``scene.json`` as corners; SceneError naming the corner and field."""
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
    """The ``crossings`` field of ``scene.json`` (may be missing) as crosswalks; SceneError naming
    the crossing and field. A crosswalk given by its polygon only gets the polygon's centreline.
    """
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
            line = polygon_centreline(pts)
        out.append(Crossing(str(c["id"]), tuple(map(tuple, np.asarray(line, float).tolist())),
                            None if c.get("signal") is None else str(c["signal"]),
                            None if poly is None else tuple(map(tuple, np.asarray(poly, float).tolist()))))
    return out



def read_json(path: Path, missing: str):
    """The JSON value in ``path``; a :class:`SceneError` naming the file when it is absent
    (``missing``: what to say) or not JSON.
    """
    if not path.exists():
        raise SceneError(f"{path}: {missing}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SceneError(f"{path}: invalid JSON: {e}") from None


def load_scene(folder, *, bad_tracks: str = "refuse") -> Scene:
    """Load and validate a scene folder (``tracks.parquet|csv``, ``signals.csv``, ``scene.json``).

    The tracks are checked against the stated ``dt`` and for implausible jumps, gaps and far-away
    positions (:func:`check_tracks`); ``bad_tracks`` says what happens to a track that fails:
    ``"refuse"`` (a :class:`SceneError` listing them) or ``"split"`` (cut at jumps and gaps, far
    tracks dropped; reported in ``scene.meta["track_checks"]``).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise SceneError(f"{folder}: not a scene folder (expected a directory with scene.json and tracks)")
    meta_path = folder / "scene.json"
    meta = read_json(meta_path, "missing; expected scene.json with name, dt, corners")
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
    a file or a symbolic link in the way; tasnsc never renames a user's file aside, nor writes
    through a link.
    """
    dest = Path(dest)
    if dest.is_symlink():
        raise OutputExistsError(f"{dest}: is a symbolic link; tasnsc never writes through a link, even with "
                                "--force: give a folder path without links (nothing was written)")
    if dest.exists() and not dest.is_dir():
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

    An existing folder is replaced only if tasnsc wrote it (see :func:`check_output_dir`) or ``force``.
    """
    if fmt not in ("parquet", "csv"):
        raise ValueError(f"fmt: expected 'parquet' or 'csv', got {fmt!r}")
    folder = check_output_dir(folder, force=force)
    sweep_stale(folder)
    with staged_dir(folder, "tmp") as tmp:
        write_scene_files(scene, tmp, fmt=fmt)
        atomic_replace_dir(tmp, folder, force=force)
    return folder


def write_scene_files(scene: Scene, folder: Path, *, fmt: str = "parquet") -> None:
    """Write the scene's files (and the tasnsc marker) into the existing folder ``folder``; the
    tracks keep their optional columns (velocities, the label column).
    """
    cols = [c for c in ("track_id", "t", "x", "y", "vx", "vy", LABEL_COLUMN) if c in scene.tracks.columns]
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
    replaced, and then removed, so there is never a half-state (if the second rename fails, the
    old folder is left in its hidden sibling rather than lost).
    """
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
