"""Scenes in the common dataset format: one folder per intersection recording.

Folder layout (see ``docs``/README):

- ``tracks.parquet`` or ``tracks.csv``: ``track_id`` (str), ``t`` (s), ``x``, ``y`` (m), and
  optionally ``label`` (str): a per-sample situation (e.g. moving, starting, stopping, waiting;
  ``tasnsc import-csv --label-col``) that the evaluation reports its blocks by.
- ``signals.csv`` (optional): ``t`` (s), ``signal`` (id), ``state`` in ``red|yellow|green``;
  a state holds until the next row of the same signal (an exact repeat of a row is dropped with a
  warning; two states of one signal at one time are refused). Pedestrian walk = green,
  flashing don't-walk = yellow, don't-walk = red.
- ``scene.json``: ``name``, ``source``, ``dt``, ``corners`` and ``crossings``.

Loading validates everything and raises :class:`SceneError` naming the file, the row or field,
what was expected and what was found.

This module holds the types (and which corner a point is nearest). Beside it: :mod:`.io`
(``load_scene``, ``save_scene``, output-folder safety), :mod:`.validation` (tracks and signals),
:mod:`.files` (atomic writes), :mod:`tasnsc.curbside.geometry` (``assign_crossings``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pandas as pd

from ..curbside.frame import CurbsideFrame

SIGNAL_STATES = ("red", "yellow", "green")
#: walk indicator of a pedestrian signal state: walk 1, flashing 0.5, don't walk or unknown 0
WALK_VALUE = {"green": 1.0, "yellow": 0.5, "red": 0.0}
DEFAULT_ZONE_M = 4.0
#: the optional per-sample label column of a tracks table (a string per row)
LABEL_COLUMN = "label"


def walk_value(state: str | None) -> float:
    """The walk indicator of a pedestrian signal state: walk (green) 1, flashing (yellow) 0.5,
    don't walk (red) or unknown 0.
    """
    return WALK_VALUE.get(state, 0.0) if state is not None else 0.0


def corner_walk_signal(corner: Corner, states, n: int = 1) -> np.ndarray:
    """``(n, 2)`` walk indicators of ``corner``'s two crossings (``crossing1``, ``crossing2``; 0 where
    a corner has none), from ``states(crossing_id)``: that crossing's signal states at ``n`` times
    (a sequence, or None for a crossing without a signal). The one definition of a corner's walk
    signal: the recorded scenes (:meth:`Scene.walk_signal`) and the live environment use it.
    """
    out = np.zeros((n, 2))
    for k, cid in enumerate((corner.crossing1, corner.crossing2)):
        if cid is None:
            continue
        st = states(cid)
        if st is not None:
            out[:, k] = [walk_value(x) for x in st]
    return out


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
    def from_curbs(cls, id, point, curb1, curb2, **kw) -> Corner:
        """A corner at ``point`` with curbs along ``curb1`` and ``curb2`` (any length; normalised and
        relabelled by the handedness rule, see :meth:`CurbsideFrame.from_curbs`); ``kw``: the other fields.
        """
        f = CurbsideFrame.from_curbs(point, curb1, curb2, name=f"corner {id!r}")
        return cls(str(id), f.point, f.curb1, f.curb2, **kw)

    @cached_property
    def frame(self) -> CurbsideFrame:
        """The corner's curbside frame (origin at the point, axes along the curbs)."""
        return CurbsideFrame.from_curbs(self.point, self.curb1, self.curb2, name=f"corner {self.id!r}")

    def to_dict(self) -> dict:
        """The corner as written to ``scene.json`` (crossings only when set)."""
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
        """The crosswalk as written to ``scene.json`` (the polygon only when set)."""
        d = {"id": self.id, "centreline": [list(p) for p in self.centreline], "signal": self.signal}
        if self.polygon is not None:
            d["polygon"] = [list(p) for p in self.polygon]
        return d


@dataclass(frozen=True)
class Track:
    """One walker's track: sample times, positions and, when the scene has a label column, the
    label of each sample.
    """

    id: str
    t: np.ndarray  # (n,) s
    xy: np.ndarray  # (n, 2) m
    labels: np.ndarray | None = None  # (n,) str, or None: the scene has no label column

    def label_at(self, i: int) -> str | None:
        """The label of sample ``i`` (None when the scene has no label column)."""
        return None if self.labels is None else str(self.labels[i])


@dataclass
class Scene:
    """One intersection recording in memory. ``tracks`` has columns track_id, t, x, y (and
    optionally :data:`LABEL_COLUMN`).
    """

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
        """The tracks one per walker, in the order they first appear in ``tracks``."""
        return list(self._build_tracks())

    def _build_tracks(self) -> Iterator[Track]:
        """The tracks of :attr:`track_list` (its cached list when there is one), built without caching it.

        One stable sort of the rows by walker (in order of first appearance, rows kept in order; a
        NaN id is left out, as ``groupby`` does), the times and positions of each walker then views
        into one copy of the columns: no per-walker sub-tables.
        """
        if "track_list" in self.__dict__:
            yield from self.__dict__["track_list"]
            return
        codes, uniques = pd.factorize(self.tracks["track_id"], sort=False)
        order = np.argsort(codes, kind="stable")
        order = order[codes[order] >= 0]
        t = self.tracks["t"].to_numpy(float)[order]
        xy = self.tracks[["x", "y"]].to_numpy(float)[order]
        labels = self.tracks[LABEL_COLUMN].to_numpy(object)[order] if self.has_labels else None
        bounds = np.searchsorted(codes[order], np.arange(len(uniques) + 1))
        del order, codes
        for k, tid in enumerate(uniques):
            a, b = bounds[k], bounds[k + 1]
            yield Track(str(tid), t[a:b], xy[a:b], None if labels is None else labels[a:b])

    @property
    def has_labels(self) -> bool:
        """Whether the tracks carry a per-sample label column (:data:`LABEL_COLUMN`)."""
        return LABEL_COLUMN in self.tracks.columns

    def corner(self, corner_id: str) -> Corner:
        """Corner ``corner_id`` of this scene; KeyError naming the known ids."""
        for c in self.corners:
            if c.id == corner_id:
                return c
        raise KeyError(f"scene {self.name!r}: no corner {corner_id!r}; "
                       f"corners are {[c.id for c in self.corners]}")

    def crossing(self, crossing_id: str) -> Crossing:
        """Crossing ``crossing_id`` of this scene; KeyError when there is none."""
        for c in self.crossings:
            if c.id == crossing_id:
                return c
        raise KeyError(f"scene {self.name!r}: no crossing {crossing_id!r}")

    @cached_property
    def _signal_index(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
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
        out = np.full(t.shape, None, dtype=object)
        known = i >= 0
        out[known] = states[i[known]]
        return out

    def signal_state(self, signal: str, t: float) -> str | None:
        """State of ``signal`` at time ``t`` (s); None before the first row."""
        return self.signal_states(signal, [t])[0]

    def walk_signal(self, corner: Corner, t) -> np.ndarray:
        """``(n, 2)`` walk indicators (1 green, 0.5 yellow, 0 red or unknown) of the corner's two
        crossings at times ``t`` (s), from the scene's signal log (:func:`corner_walk_signal`).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))

        def states(cid: str):
            sig = self.crossing(cid).signal
            return None if sig is None else self.signal_states(sig, t)

        return corner_walk_signal(corner, states, len(t))

    # -- transforms --------------------------------------------------------------------------
    def resampled_tracks(self, dt: float) -> Iterator[Track]:
        """The tracks of :meth:`resampled`, one at a time (no table built, the tracks not cached).

        A label holds from its sample until the next one: each grid time takes the label of the
        last sample at or before it (as a signal state holds until its next row).
        """
        if not dt > 0:
            raise ValueError(f"dt: expected > 0 s, got {dt}")
        for tr in self._build_tracks():
            t0 = np.ceil(tr.t[0] / dt - 1e-9) * dt
            grid = np.round(np.arange(t0, tr.t[-1] + 1e-9, dt), 9)
            if len(grid) < 2:
                continue
            xy = np.empty((len(grid), 2))
            xy[:, 0] = np.interp(grid, tr.t, tr.xy[:, 0])
            xy[:, 1] = np.interp(grid, tr.t, tr.xy[:, 1])
            labels = None
            if tr.labels is not None:
                at = np.clip(np.searchsorted(tr.t, grid + 1e-9, side="right") - 1, 0, len(tr.t) - 1)
                labels = tr.labels[at]
            yield Track(tr.id, grid, xy, labels)

    def resampled(self, dt: float) -> Scene:
        """Tracks linearly interpolated onto a fixed step ``dt`` (s), grid at multiples of dt."""
        ids, lens, ts, xys, labs = [], [], [], [], []
        for tr in self.resampled_tracks(dt):
            ids.append(tr.id)
            lens.append(len(tr.t))
            ts.append(tr.t)
            xys.append(tr.xy)
            labs.append(tr.labels)
        cols = ["track_id", "t", "x", "y"] + ([LABEL_COLUMN] if self.has_labels else [])
        if ids:
            xy = np.concatenate(xys)
            del xys
            tracks = pd.DataFrame({"track_id": np.repeat(np.array(ids, dtype=object), lens), "t": np.concatenate(ts),
                                   "x": xy[:, 0], "y": xy[:, 1]})
            if self.has_labels:
                tracks[LABEL_COLUMN] = np.concatenate([lab for lab in labs if lab is not None])
        else:
            tracks = self.tracks.iloc[:0][cols]
        return Scene(self.name, tracks, self.corners, self.crossings, self.signals, dt, self.source, dict(self.meta))

    def subset(self, track_ids) -> Scene:
        """The scene with only the tracks ``track_ids`` (compared as strings)."""
        keep = set(map(str, track_ids))
        tracks = self.tracks[self.tracks["track_id"].isin(keep)].reset_index(drop=True)
        return Scene(self.name, tracks, self.corners, self.crossings, self.signals, self.dt, self.source,
                     dict(self.meta))

    def to_json_dict(self) -> dict:
        """The contents of ``scene.json``: ``meta`` plus name, source, dt, corners and crossings."""
        d = dict(self.meta)
        d.update({"name": self.name, "source": self.source, "dt": self.dt,
                  "corners": [c.to_dict() for c in self.corners],
                  "crossings": [c.to_dict() for c in self.crossings]})
        return d


def nearest_corner(xy: np.ndarray, corners: list[Corner]) -> np.ndarray:
    """Index of the nearest corner point for each position ``(n, 2)`` -> ``(n,)``."""
    pts = np.array([c.point for c in corners])
    d = np.linalg.norm(xy[:, None, :] - pts[None], axis=-1)
    return np.argmin(d, axis=1)


def assign_track_corner(xy: np.ndarray, corners: list[Corner]) -> str:
    """The corner a track spends most samples nearest to."""
    idx = nearest_corner(xy, corners)
    return corners[int(np.bincount(idx, minlength=len(corners)).argmax())].id
