"""The real sites' view, laid over a simulated scene: the realism report's observation model.

A drone records a walker only while it is in view: the SinD tracks begin and end a few metres
from a crosswalk (median 4-6 m from the nearest crosswalk's centre line, 20-33 s long), where a
simulated walker is recorded from its spawn point to its exit, 45 m up and down the arms (77 s).
Features computed over whole simulated tracks then compare other parts of the walk: long straight
approaches dilute the turning near the corners, and the decisions a walker makes after it has
crossed (which the drone rarely sees) are half of the simulated decision events.

:func:`through_view` records the simulated walkers as the real views would: each simulated track
is cut to begin at its first sample within a start distance of a crosswalk and to end at its last
sample within an end distance, the two drawn (seeded, one pair per track in track order) from the
real tracks' own start and end distances, all real sites pooled (:func:`real_view`). The
simulated start and end distances then follow the real ones (for walkers who come from farther
away); what the walkers do in view is untouched. Distances are to the nearest crosswalk centre
line (shapely), so the view carries over between intersections of different sizes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from tasnsc.data.scene import Scene

VIEWS = ("full", "real")  # the realism report's --view: whole simulated tracks, or through the real view
VIEW_SEED = 0  # the draws of the cut distances
MIN_SEEN_S = 1.0  # a cut track shorter than this is dropped (the real tracks are 10 s and longer)


class ViewError(ValueError):
    """A view that cannot be measured or laid over a scene (no crosswalks, no tracks)."""


def crosswalk_distance(scene: Scene, xy: np.ndarray) -> np.ndarray:
    """Distance (m) of positions ``xy`` ``(n, 2)`` from the nearest crosswalk centre line of ``scene``."""
    from shapely import MultiLineString, distance, points

    if not scene.crossings:
        raise ViewError(f"scene {scene.name!r}: no crosswalks, so no view to measure or lay over it; "
                        "expected crossings in its scene.json (or use the view 'full')")
    lines = MultiLineString([np.asarray(x.centreline, float) for x in scene.crossings])
    return np.asarray(distance(lines, points(np.asarray(xy, float))), float)


@dataclass(frozen=True)
class RealView:
    """The real tracks' start and end distances from the nearest crosswalk (m), all sites pooled."""

    starts: np.ndarray
    ends: np.ndarray
    sites: tuple[str, ...]

    def summary(self) -> dict:
        """Percentiles 10/50/90 of the start and end distances, and the sites measured (for the report)."""
        def pct(v):
            return {f"p{q}": float(np.percentile(v, q)) for q in (10, 50, 90)}
        return {"start_m": pct(self.starts), "end_m": pct(self.ends), "n_tracks": int(len(self.starts)),
                "sites": list(self.sites)}


def real_view(reals: list[Scene]) -> RealView:
    """The view of the real scenes ``reals`` (their tracks' first and last samples, pooled)."""
    starts, ends, sites = [], [], []
    for r in reals:
        tracks = r.track_list
        if not tracks:
            continue
        starts.append(crosswalk_distance(r, np.array([tr.xy[0] for tr in tracks])))
        ends.append(crosswalk_distance(r, np.array([tr.xy[-1] for tr in tracks])))
        sites.append(r.name)
    if not starts:
        raise ViewError("no real tracks to measure a view from: " + ", ".join(repr(r.name) for r in reals))
    return RealView(np.concatenate(starts), np.concatenate(ends), tuple(sites))


def through_view(scene: Scene, view: RealView, seed: int = VIEW_SEED, min_seen_s: float = MIN_SEEN_S) -> Scene:
    """``scene`` with each track cut to the part a real view would have recorded (see the module's
    docstring); tracks never within their drawn distances, or seen for less than ``min_seen_s``,
    are dropped. Same scene, view and seed -> the same cut."""
    rng = np.random.default_rng(seed)
    keep = []
    bounds = np.cumsum([0] + [len(tr.t) for tr in scene.track_list])
    xy = np.vstack([tr.xy for tr in scene.track_list]) if scene.track_list else np.zeros((0, 2))
    d_all = crosswalk_distance(scene, xy)
    for k, tr in enumerate(scene.track_list):
        d = d_all[bounds[k]:bounds[k + 1]]
        r_start, r_end = rng.choice(view.starts), rng.choice(view.ends)
        near_start, near_end = np.flatnonzero(d <= r_start), np.flatnonzero(d <= r_end)
        if not len(near_start) or not len(near_end):
            continue
        i, j = int(near_start[0]), int(near_end[-1])
        if j <= i or tr.t[j] - tr.t[i] < min_seen_s:
            continue
        keep.append((tr.id, float(tr.t[i]), float(tr.t[j])))
    tracks = scene.tracks
    if keep:
        lim = pd.DataFrame(keep, columns=["track_id", "_t0", "_t1"])
        merged = tracks.assign(track_id=tracks["track_id"].astype(str)).merge(lim, on="track_id", how="inner")
        seen = merged[(merged["t"] >= merged["_t0"] - 1e-9) & (merged["t"] <= merged["_t1"] + 1e-9)]
        tracks = seen.drop(columns=["_t0", "_t1"]).reset_index(drop=True)
    else:
        tracks = tracks.iloc[:0]
    meta = {**scene.meta, "view": "real"}
    return Scene(scene.name, tracks, scene.corners, scene.crossings, scene.signals, scene.dt, scene.source, meta)
