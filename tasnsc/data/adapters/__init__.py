"""Adapters from other data sources to the common scene format.

Shared by the importers: :func:`clean_tracks` drops the source rows a scene cannot hold (and
counts them, naming the first lines), :func:`save_imported` writes a scene and loads it back
with the scene loader before it takes the output folder's place.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..files import staged_dir
from ..io import atomic_replace_dir, check_output_dir, load_scene, write_scene_files
from ..scene import LABEL_COLUMN, Scene, SceneError


def note_dropped(dropped: dict, reason: str, mask, line_no) -> None:
    """Add the rows in ``mask`` to ``dropped`` under ``reason``: their count and first file lines."""
    mask = np.asarray(mask, bool)
    n = int(mask.sum())
    if n == 0:
        return
    sel = np.asarray(line_no)[mask]
    prev = dropped.get(reason)
    if prev is not None:
        prev["rows"] += n
        return
    first = ", ".join(map(str, sel[:3])) + (", ..." if n > 3 else "")
    dropped[reason] = {"rows": n, "first": ("line " if n == 1 else "lines ") + first}


def clean_tracks(df: pd.DataFrame, where: str, *, line_no=None) -> tuple[pd.DataFrame, dict]:
    """Rows ``track_id, t, x, y`` (and an optional label column, kept row by row) -> the rows a
    scene can hold, and what was dropped and why.

    Dropped (each counted, first file lines named): an empty or non-numeric time or position,
    a repeated time within a track (the first row is kept), and tracks left with one sample.
    Rows are then sorted by track and time. ``line_no``: the file line of each row (default:
    row index + 2, one header line).
    """
    df = df.reset_index(drop=True)
    lines = np.arange(len(df)) + 2 if line_no is None else np.asarray(line_no)
    dropped: dict = {}
    out = pd.DataFrame({"track_id": df["track_id"]})
    bad = np.zeros(len(df), bool)
    tid_missing = df["track_id"].isna().to_numpy() | (df["track_id"].astype(str).str.strip() == "").to_numpy()
    note_dropped(dropped, "empty track id", tid_missing, lines)
    bad |= tid_missing
    for col in ("t", "x", "y"):
        vals = pd.to_numeric(df[col], errors="coerce").to_numpy(float)
        b = ~np.isfinite(vals) & ~bad
        note_dropped(dropped, f"empty or non-numeric {col}", b, lines)
        bad |= b
        out[col] = vals
    out["track_id"] = out["track_id"].astype(str)
    if LABEL_COLUMN in df.columns:  # the per-sample labels ride along with their rows
        out[LABEL_COLUMN] = df[LABEL_COLUMN].to_numpy(object)
    out["_line"] = lines
    out = out[~bad].sort_values(["track_id", "t"], kind="stable")
    dup = out.duplicated(["track_id", "t"], keep="first").to_numpy()
    note_dropped(dropped, "repeated time within a track", dup, out["_line"].to_numpy())
    out = out[~dup]
    n = out.groupby("track_id")["t"].transform("size").to_numpy()
    note_dropped(dropped, "track with a single sample", n < 2, out["_line"].to_numpy())
    out = out[n >= 2]
    if len(out) == 0:
        raise SceneError(f"{where}: no usable rows (" + "; ".join(f"{k}: {v['rows']}" for k, v in dropped.items())
                         + "); expected rows with a track id and numeric time and position")
    return out.drop(columns="_line").reset_index(drop=True), dropped


def dropped_summary(dropped: dict) -> str:
    """One line: ``file: n rows (reason, first lines); ...`` or an empty string."""
    parts = []
    for fname, reasons in dropped.items():
        if reasons:
            parts.append(f"{fname}: " + ", ".join(f"{v['rows']} {k} ({v['first']})" for k, v in reasons.items()))
    return "; ".join(parts)


def save_imported(scene: Scene, folder, *, fmt: str = "parquet", force: bool = False,
                  bad_tracks: str = "refuse") -> Scene:
    """Write an imported scene like :func:`tasnsc.save_scene`, but load the written files back
    with :func:`tasnsc.load_scene` before they take ``folder``'s place: a scene the loader
    refuses is never written (SceneError naming the file, row and field). Returns the loaded scene.

    ``bad_tracks="split"`` first cuts implausible tracks at their jumps and gaps and drops the far
    ones (:func:`tasnsc.data.validation.check_tracks`), so the folder written loads as it is.
    """
    if fmt not in ("parquet", "csv"):
        raise ValueError(f"fmt: expected 'parquet' or 'csv', got {fmt!r}")
    if bad_tracks != "refuse":
        from ..validation import check_tracks

        scene.tracks, report = check_tracks(scene.tracks, scene.dt, scene.corners, scene.name, bad_tracks=bad_tracks)
        if report:
            scene.meta["track_checks"] = report
        scene.__dict__.pop("track_list", None)  # the cached tracks are those before the cut
    folder = check_output_dir(folder, force=force)
    with staged_dir(folder, "tmp") as tmp:
        write_scene_files(scene, tmp, fmt=fmt)
        try:
            loaded = load_scene(tmp)
        except SceneError as e:
            msg = str(e).replace(str(tmp), str(folder))
            raise SceneError(f"the imported scene does not load, so {folder} was not written: {msg}") from None
        atomic_replace_dir(tmp, folder, force=force)
    return loaded
