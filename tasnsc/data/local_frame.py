"""A local frame for estimates from tracks in any metric frame (UTM-like coordinates too).

Grids and Hough spaces built from positions are sized by the positions' values, so tracks at
x about 5e5 m, y about 5e6 m asked for tens of GB; worked about a local origin near the walkers
they are sized by the data's extent. Used by :mod:`tasnsc.data.corners`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .scene import SceneError

#: The widest recording (m, x or y) ``estimate_corners`` takes: one junction, or a few, in view. The
#: Hough space of its walking lines grows with the extent (180 heading bins by 0.25 m offset bins
#: over at most 2 x 1.42 x the extent: about 10 million bins, 80 MB, at this width), never with the
#: coordinates' absolute values (a local origin is subtracted).
MAX_EXTENT_M = 5000.0


#: The local origin is the walkers' median position rounded to this (m): near the junction, where
#: the walking lines' Hough votes are sharpest (a sample's offset vote moves by its heading error
#: times its distance from the origin along its line: a junction 470 m from the origin gave no
#: line at all), and a shift of the frame by whole multiples of it changes no estimate.
ORIGIN_GRID_M = 10.0
#: A frame whose walkers' median is within this of 0 (m) is already centred on its junction (the
#: SUMO, synthetic and SinD scenes): it is used as given, so those estimates are unchanged. (The
#: votes' binning depends on the origin at the metre scale too: on the SinD Changchun sample the
#: corner points are 1.6-4.5 m off at its own origin, 6-9 m at origins 1-11 m away.)
CENTRED_M = 30.0


def local_origin(tracks: pd.DataFrame, where: str = "tracks") -> np.ndarray:
    """The local origin the estimate works from (m): 0 for a frame already centred on its junction
    (the walkers' median within :data:`CENTRED_M` of 0), else the median rounded to
    :data:`ORIGIN_GRID_M`; so grids are sized by the data's extent and not by its absolute values
    (UTM-like coordinates, x about 5e5 m, y about 5e6 m, asked for 54 GiB). Raises
    :class:`SceneError` when the tracks span more than :data:`MAX_EXTENT_M`, or hold no finite position.
    """
    xy = np.column_stack([pd.to_numeric(tracks["x"], errors="coerce"), pd.to_numeric(tracks["y"], errors="coerce")])
    xy = xy[np.isfinite(xy).all(axis=1)]
    if not len(xy):
        raise SceneError(f"{where}: no finite x, y position; expected coordinates in metres")
    span = xy.max(axis=0) - xy.min(axis=0)
    if span.max() > MAX_EXTENT_M:
        raise SceneError(f"{where}: the tracks span {span[0]:.0f} m in x and {span[1]:.0f} m in y; corners are "
                         f"estimated for one junction in view (expected at most {MAX_EXTENT_M:g} m across, and "
                         "positions in metres: use --time-scale/--x-col/--y-col as needed, or the tracks of one "
                         "intersection)")
    mid = np.median(xy, axis=0)
    if np.hypot(*mid) <= CENTRED_M:
        return np.zeros(2)
    return np.round(mid / ORIGIN_GRID_M) * ORIGIN_GRID_M


def shifted(tracks: pd.DataFrame, by: np.ndarray) -> pd.DataFrame:
    """``tracks`` with ``by`` (m) added to x and y."""
    out = tracks.copy()
    out["x"] = pd.to_numeric(out["x"], errors="coerce") + float(by[0])
    out["y"] = pd.to_numeric(out["y"], errors="coerce") + float(by[1])
    return out


__all__ = ["CENTRED_M", "MAX_EXTENT_M", "ORIGIN_GRID_M", "local_origin", "shifted"]
