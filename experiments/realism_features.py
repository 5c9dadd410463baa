"""The walker features of the realism report (:mod:`experiments.realism`), computed per scene.

Each feature is a distribution over walkers or events (an array of values), a share (an array of
0/1 values, one per walker or event) or a scene-level scalar (readability). The definitions are in
the docstring of :mod:`experiments.realism`; :data:`FEATURES` lists them with their kind, unit,
label and histogram range.
"""

from __future__ import annotations

import math

import numpy as np

from tasnsc.data.motion import MOVING_SPEED
from tasnsc.data.scene import Scene
from tasnsc.evaluation.protocol import entry_events

from .realism_readability import READABILITY_TAUS_S, readability

MOVING_MPS = MOVING_SPEED  # below this a walker stands still (the predictors' threshold)
STOP_S = 1.0  # a stop lasts at least this long
SPEED_WINDOW_S = 1.0  # speeds, headings and their rates of change are differences over this window
MIN_MOVING = 5  # a track needs this many moving samples for its speed, acceleration and heading rate
WAIT_NEAR_M = 6.0  # a walker waits for the signal within this distance of where it steps onto the crosswalk
REENTRY_S = 3.0  # stays on one crosswalk apart by less than this are one crossing
CROSSED_SHARE = 0.5  # a crossing gets at least this share of the way across
SIDEWALK_REACH_M = 25.0
SIDEWALK_MAX_M = 6.0

DIST, SHARE, SCALAR = "distribution", "share", "scalar"
FEATURES = {  # name: (kind, unit, label, histogram range)
    "speed": (DIST, "m/s", "walking speed (track median)", (0.0, 2.5)),
    "acceleration": (DIST, "m/s^2", "absolute acceleration (track median, moving)", (0.0, 1.0)),
    "heading_rate": (DIST, "deg/s", "absolute heading rate (track median, moving)", (0.0, 45.0)),
    "curb_distance": (DIST, "m", "distance from the curb on the sidewalk", (0.0, SIDEWALK_MAX_M)),
    "crosswalk_entry_offset": (DIST, "m", "crosswalk entry: distance from its centre line", (0.0, 5.0)),
    "corner_heading_change": (DIST, "deg", "heading change through the corner (5 s)", (-180.0, 180.0)),
    "wait_at_dont_walk": (DIST, "s", "waiting time at don't-walk", (0.0, 60.0)),
    "red_crossing_share": (SHARE, "share", "crosswalk entries on red", (0.0, 1.0)),
    "stop_share": (SHARE, "share", "walkers who stop (>= 1 s)", (0.0, 1.0)),
    **{f"readability_tau{t:g}": (SCALAR, "%", f"manoeuvre readability {t:g} s before (classifier skill)", None)
       for t in READABILITY_TAUS_S},
}


def _windowed(scene: Scene):
    """Per track: (track, speed per sample (n,), heading per sample (n,, rad), dt per sample, a, b),
    where ``a``, ``b`` index the ends of the ``SPEED_WINDOW_S`` window centred on each sample. The
    speed and heading are those of the displacement over that window: JuPedSim's walkers in a
    waiting set jitter in place (0.1 s steps at full speed, position sd about 7 cm), which a
    step-to-step speed counts as walking."""
    for tr in scene.track_list:
        if len(tr.t) < 3:
            continue
        dt = np.r_[np.diff(tr.t), tr.t[-1] - tr.t[-2]]
        a = np.searchsorted(tr.t, tr.t - SPEED_WINDOW_S / 2)
        b = np.minimum(np.searchsorted(tr.t, tr.t + SPEED_WINDOW_S / 2, side="right") - 1, len(tr.t) - 1)
        span = np.maximum(tr.t[b] - tr.t[a], 1e-9)
        d = tr.xy[b] - tr.xy[a]
        v = np.linalg.norm(d, axis=1) / span
        yield tr, v, np.arctan2(d[:, 1], d[:, 0]), dt, a, b


def _rates(tr, v: np.ndarray, heading: np.ndarray, a: np.ndarray, b: np.ndarray, moving: np.ndarray):
    """Median |d speed / dt| (m/s^2) and |d heading / dt| (deg/s) over the moving samples whose window
    ends are moving too, both differences of the windowed values over the same window (the second
    window smooths again: a 0.1 s jitter moves the 1 s speeds little, their 1 s difference less).
    NaN when fewer than ``MIN_MOVING`` samples qualify."""
    span = tr.t[b] - tr.t[a]
    ok = moving & moving[a] & moving[b] & (span > 0)
    if ok.sum() < MIN_MOVING:
        return float("nan"), float("nan")
    acc = np.abs(v[b] - v[a])[ok] / span[ok]
    turn = np.angle(np.exp(1j * (heading[b] - heading[a])))[ok]  # wrapped to (-pi, pi]
    return float(np.median(acc)), float(np.degrees(np.median(np.abs(turn) / span[ok])))


def _longest_still(v: np.ndarray, dt: np.ndarray) -> float:
    still = v < MOVING_MPS
    best = run = 0.0
    for s, d in zip(still, dt):
        run = run + d if s else 0.0
        best = max(best, run)
    return best


def _curb_distance(scene: Scene, tr, moving: np.ndarray) -> float | None:
    lat = []
    for c in scene.corners:
        q = c.frame.to_curb(tr.xy)
        s = np.sin(np.radians(c.frame.angle_deg))
        for along, across in ((0, 1), (1, 0)):  # along curb 1 (distance from it: y' sin a), then curb 2
            d = q[:, across] * s
            on = (q[:, along] > c.zone) & (q[:, along] < c.zone + SIDEWALK_REACH_M) & (d > 0) & (d < SIDEWALK_MAX_M)
            on &= moving
            if on.sum() >= 10:
                lat.append(float(np.median(d[on])))
    return float(np.median(lat)) if lat else None


def _crossing_starts(inside: np.ndarray, along: np.ndarray, t: np.ndarray) -> list[int]:
    """Where a track starts crossing: the first sample of each stay on the crosswalk (stays apart
    by less than :data:`REENTRY_S` merged: a walker waiting at the kerb, or tracking noise, steps
    in and out) that gets at least :data:`CROSSED_SHARE` of the way across; a walker who touches
    the crosswalk's end and turns away has not crossed."""
    starts = np.flatnonzero(inside & ~np.r_[False, inside[:-1]])
    ends = np.flatnonzero(inside & ~np.r_[inside[1:], False])
    out: list[int] = []
    k = 0
    while k < len(starts):
        j = k
        while j + 1 < len(starts) and t[starts[j + 1]] - t[ends[j]] < REENTRY_S:
            j += 1
        run = np.arange(starts[k], ends[j] + 1)
        on = run[inside[run]]
        if np.ptp(along[on]) >= CROSSED_SHARE:
            out.append(int(starts[k]))
        k = j + 1
    return out


def _crosswalk_entries(scene: Scene, tr, v: np.ndarray, dt: np.ndarray, out: dict) -> None:
    """Append this track's crosswalk entries to ``crosswalk_entry_offset``, ``red_crossing_share``
    and ``wait_at_dont_walk``."""
    from shapely import contains_xy
    from shapely.geometry import LineString, Polygon

    has_signals = scene.signals is not None and len(scene.signals) > 0
    for x in scene.crossings:
        line = np.asarray(x.centreline, float)
        poly = Polygon(x.polygon) if x.polygon is not None else LineString(line).buffer(2.0, cap_style="flat")
        inside = contains_xy(poly, tr.xy[:, 0], tr.xy[:, 1])
        a, b = line[0], line[-1]
        u = (b - a) / np.linalg.norm(b - a)
        for i in _crossing_starts(inside, (tr.xy - a) @ u / np.linalg.norm(b - a), tr.t):
            out["crosswalk_entry_offset"].append(abs(float((tr.xy[i] - a) @ np.array([-u[1], u[0]]))))
            if x.signal is None or not has_signals:
                continue
            entry_state = scene.signal_state(x.signal, float(tr.t[i]))
            if entry_state is not None:  # only "red" counts: yellow (flashing don't-walk) is not a red crossing
                out["red_crossing_share"].append(float(entry_state == "red"))
            j0 = int(np.searchsorted(tr.t, tr.t[i] - 60.0))
            near = np.linalg.norm(tr.xy[j0:i] - tr.xy[i], axis=1) < WAIT_NEAR_M
            still = (v[j0:i] < MOVING_MPS) & near
            if still.any():  # arrival: the start of the last still spell near the kerb
                k = int(np.flatnonzero(still)[-1])
                while k > 0 and still[k - 1]:
                    k -= 1
                wait, t_arrive = float(dt[j0:i][k:][still[k:]].sum()), float(tr.t[j0 + k])
            else:
                wait, t_arrive = 0.0, float(tr.t[i])
            if scene.signal_state(x.signal, t_arrive) in ("red", "yellow"):
                out["wait_at_dont_walk"].append(wait)


def _corner_heading_changes(scene: Scene) -> list[float]:
    from experiments.learnability import approach_curb

    events, _ = entry_events(scene)
    out = []
    for e in events:
        c = scene.corner(e.corner_id)
        q_obs = c.frame.to_curb(e.obs)
        fut = c.frame.to_curb(np.vstack([e.obs[-1:], e.future]))
        a = q_obs[-1] - q_obs[max(0, len(q_obs) - 11)]
        b = fut[-1] - fut[0]
        if np.hypot(*b) < 1.0 or np.hypot(*a) < 1e-6:
            continue  # the walker waits: no heading
        if approach_curb(scene, e) == 2:
            a, b = a[::-1], b[::-1]
        out.append(float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))))
    return out


def scene_features(scene: Scene, *, with_readability: bool = True,
                   details: dict | None = None) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    """The features of one scene, each an array (a scalar feature: one value, or none when it has
    none), and the number of walkers or events behind each (for readability: decision events);
    ``details``, when given, receives each readability feature's detail (see :func:`readability`)."""
    out: dict[str, list] = {k: [] for k in FEATURES}
    for tr, v, heading, dt, a, b in _windowed(scene):
        moving = v >= MOVING_MPS
        if moving.sum() >= MIN_MOVING:
            out["speed"].append(float(np.median(v[moving])))
            acc, turn = _rates(tr, v, heading, a, b, moving)
            if math.isfinite(acc):
                out["acceleration"].append(acc)
                out["heading_rate"].append(turn)
        out["stop_share"].append(float(_longest_still(v, dt) >= STOP_S))
        lat = _curb_distance(scene, tr, moving)
        if lat is not None:
            out["curb_distance"].append(lat)
        _crosswalk_entries(scene, tr, v, dt, out)
    out["corner_heading_change"] = _corner_heading_changes(scene)
    n = {k: len(v) for k, v in out.items()}
    if with_readability:
        for k, (value, n_events, detail) in readability(scene).items():
            out[k] = [] if value is None else [value]
            n[k] = n_events
            if details is not None:
                details[k] = detail
    return {k: np.asarray(v, float) for k, v in out.items()}, n


def walker_statistics(scene: Scene, *, with_readability: bool = True) -> dict[str, np.ndarray]:
    """The features of one scene by name (see :func:`scene_features`)."""
    return scene_features(scene, with_readability=with_readability)[0]
