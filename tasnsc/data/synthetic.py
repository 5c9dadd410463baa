"""Synthetic four-corner intersections with planted routes: unit-test and benchmark data only.

The product's data comes from SUMO (``sim/``) and real recordings; this module exists so the
core library can be tested and benchmarked without either. Geometry is physical: two roads
cross at ``angle_deg``; walkers keep a perpendicular offset from the curb they walk beside,
cross each road perpendicular to it, wait at a red pedestrian signal, and (with ``cue`` > 0)
give their intended route away by where on the sidewalk they walk.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d

from ..curbside.geometry import assign_crossings
from .manoeuvres import Route, crossing
from .scene import Corner, Crossing, Scene

#: what ``route_mix`` weighs, in order, relative to the sidewalk a walker arrives on: it crosses the
#: road beside that sidewalk (``cross1`` when it arrives along curb 1, else ``cross2``), crosses the
#: other road, or walks on along the other sidewalk (``walk_on``; formerly ``cross_same``,
#: ``cross_other``, ``turn``: see :mod:`tasnsc.data.manoeuvres`)
ROUTE_MIX_ORDER = ("cross the road beside the arrival sidewalk", "cross the other road", Route.WALK_ON.value)
#: the cue: mean lateral offset (m) from the curb of a walker who crosses beside, crosses the other road, walks on
_CUE_LATERAL_M = (1.0, 2.0, 3.0)


def _signal_plan(cycle: float, duration: float):
    """Two pedestrian signals in opposite phase: rows (t, signal, state)."""
    rows = []
    g, y = 0.45 * cycle, 0.08 * cycle
    t = 0.0
    while t < duration + cycle:
        rows += [(t, "pA", "green"), (t, "pB", "red"),
                 (t + g, "pA", "yellow"), (t + g + y, "pA", "red"), (t + 0.5 * cycle, "pB", "green"),
                 (t + 0.5 * cycle + g, "pB", "yellow"), (t + 0.5 * cycle + g + y, "pB", "red")]
        t += cycle
    rows.sort(key=lambda r: r[0])
    return pd.DataFrame(rows, columns=["t", "signal", "state"])


def _next_green(plan: dict, name: str, t: float) -> float:
    """First time >= ``t`` (s) at which signal ``name`` shows green; ``plan``: name -> (times, states)."""
    ts, st = plan[name]
    i = np.searchsorted(ts, t, side="right") - 1
    if i >= 0 and st[i] == "green":
        return t
    later = np.flatnonzero((ts > t) & (st == "green"))
    return float(ts[later[0]]) if len(later) else t


def _route_mixes(route_mix) -> np.ndarray:
    """``route_mix`` as two normalised rows, one per arrival curb (one mix: the same for both)."""
    mix = np.asarray(route_mix, float)
    if mix.shape == (3,):
        mix = np.stack([mix, mix])
    if mix.shape != (2, 3) or not np.isfinite(mix).all() or (mix < 0).any() or (mix.sum(axis=1) <= 0).any():
        raise ValueError(f"route_mix: expected 3 non-negative weights ({', '.join(ROUTE_MIX_ORDER)}), or two such "
                         f"rows (arrival along curb 1, curb 2), got {route_mix!r}")
    return mix / mix.sum(axis=1, keepdims=True)


def make_intersection(angle_deg: float = 90.0, n_tracks: int = 300, *, seed: int = 0,
                      half_road: float = 4.0, cue: float = 0.8, route_mix=(0.4, 0.35, 0.25),
                      violators: float = 0.05, noise: float = 0.03, dt: float = 0.1,
                      cycle: float = 40.0, geometry: str = "physical", name: str | None = None) -> Scene:
    """A scene with roads crossing at ``angle_deg`` (deg) and ``n_tracks`` walkers.

    Each walker starts 25 m up a sidewalk arm, walks to its corner and then crosses the road it
    arrived beside (``cross1`` if it arrived along the corner's curb 1, else ``cross2``), crosses
    the other road (straight on) or turns onto the other sidewalk (``walk_on``), with
    probabilities ``route_mix`` in that order (:data:`ROUTE_MIX_ORDER`). ``route_mix`` may also
    be two such mixes, one for the walkers arriving along each curb (curb 1, curb 2): swapping
    the two mirrors the routes between the curbs.

    ``geometry="physical"``: walkers keep offsets from the curbs in metres and cross each road
    at right angles (as on SUMO's crossings). ``geometry="curbside"``: the paper's modelling
    assumption, behaviour fixed in contravariant curbside coordinates (offsets scale with
    ``1 / sin(angle)``, crossings run along the line of the other curb), so that it is exactly
    affine-equivalent across corner angles.
    """
    if geometry not in ("physical", "curbside"):
        raise ValueError(f"geometry: expected 'physical' or 'curbside', got {geometry!r}")
    mixes = _route_mixes(route_mix)
    rng = np.random.default_rng(seed)
    phi = np.radians(angle_deg)
    dir_a, dir_b = np.array([1.0, 0.0]), np.array([np.cos(phi), np.sin(phi)])
    n_a, n_b = np.array([0.0, 1.0]), np.array([-np.sin(phi), np.cos(phi)])
    w = half_road
    arrival_rate = 1.0 / 3.0  # walkers per s
    duration = n_tracks / arrival_rate
    signals = _signal_plan(cycle, duration + 120)
    plan = {n: (g["t"].to_numpy(), g["state"].to_numpy()) for n, g in signals.groupby("signal")}

    corners, geo = [], {}
    for sa in (1, -1):
        for sb in (1, -1):
            cid = f"{'N' if sa > 0 else 'S'}{'W' if sb > 0 else 'E'}"
            normal = np.array([n_a, n_b])

            def offset_point(d, e, sa=sa, sb=sb, normal=normal):
                return np.linalg.solve(normal, [sa * (w + d), sb * (w + e)])

            pt = offset_point(0.0, 0.0)
            ca = sb * np.sign(n_b @ dir_a) * dir_a  # along road A, away from road B
            cb = sa * np.sign(n_a @ dir_b) * dir_b  # along road B, away from road A
            corner = Corner.from_curbs(cid, pt, ca, cb, zone=4.0)
            corners.append(corner)
            # the corner's curb number of road A's sidewalk (the handedness rule may relabel the curbs)
            curb_a = 1 if np.allclose(corner.curb1, ca) else 2
            geo[cid] = dict(sa=sa, sb=sb, ca=ca, cb=cb, off=offset_point, curb_a=curb_a)
    crossings = []
    for sb in (1, -1):  # over road A, on each side of road B
        c = np.linalg.solve(np.array([n_a, n_b]), [0.0, sb * (w + 2.0)])
        ends_a = (tuple(c - (w + 0.5) * n_a), tuple(c + (w + 0.5) * n_a))
        crossings.append(Crossing(f"xA{'W' if sb > 0 else 'E'}", ends_a, "pA"))
    for sa in (1, -1):
        c = np.linalg.solve(np.array([n_a, n_b]), [sa * (w + 2.0), 0.0])
        ends_b = (tuple(c - (w + 0.5) * n_b), tuple(c + (w + 0.5) * n_b))
        crossings.append(Crossing(f"xB{'N' if sa > 0 else 'S'}", ends_b, "pB"))
    corners = assign_crossings(corners, crossings)

    t_start = 0.0
    rows, n_rows, lens = np.empty((1 << 16, 3)), 0, []  # (t, x, y) of all walkers, filled in order
    ids = [c.id for c in corners]
    for _ in range(n_tracks):
        t_start += rng.exponential(1.0 / arrival_rate)
        g = geo[ids[rng.integers(4)]]
        arm = rng.integers(2)  # 0: arrive along road A's sidewalk, 1: along road B's
        arrival_curb = g["curb_a"] if arm == 0 else 3 - g["curb_a"]
        choice = int(rng.choice(3, p=mixes[arrival_curb - 1]))
        route = (crossing(arrival_curb), crossing(3 - arrival_curb), Route.WALK_ON.value)[choice]
        lateral = cue * _CUE_LATERAL_M[choice] + (1 - cue) * rng.uniform(0.6, 3.4) + rng.normal(0, 0.25)
        lateral = float(np.clip(lateral, 0.5, 3.5))
        turn_at = float(rng.uniform(1.0, 3.0))
        if geometry == "curbside":
            lateral, turn_at = lateral * np.sin(phi), turn_at * np.sin(phi)
        if arm == 0:  # beside road A: offset d from curb A, turn point offset e from curb B
            d, e = lateral, turn_at
            along, same_n, other_n, turn_dir = g["ca"], g["sa"] * n_a, g["sb"] * n_b, g["cb"]
            same_sig, other_sig, same_off, other_off = "pA", "pB", d, e
        else:
            d, e = turn_at, lateral
            along, same_n, other_n, turn_dir = g["cb"], g["sb"] * n_b, g["sa"] * n_a, g["ca"]
            same_sig, other_sig, same_off, other_off = "pB", "pA", e, d
        kp = g["off"](d, e)
        start = kp + 25.0 * along
        if geometry == "curbside":  # along the other curb: distances along it grow by 1/sin
            s_ = 1.0 / abs(np.sin(phi))
            same_dir, other_dir = -turn_dir, -along
        else:
            s_ = 1.0
            same_dir, other_dir = -same_n, -other_n
        if route == crossing(arrival_curb):  # over the road beside the arrival sidewalk
            direction, kerb, sig, length = same_dir, same_off * s_, same_sig, (same_off + 2 * w) * s_ + 3
        elif route == crossing(3 - arrival_curb):  # over the other road
            direction, kerb, sig, length = other_dir, other_off * s_, other_sig, (other_off + 2 * w) * s_ + 3
        else:
            direction, kerb, sig, length = turn_dir, None, None, 12.0
        speed = float(np.clip(rng.normal(1.3, 0.2), 0.7, 2.0))
        s1 = 25.0
        s_total = s1 + length
        # arc length as a function of time, with a wait at the kerb when the signal is red
        s_grid = np.arange(0.0, s_total, speed * dt)
        t_grid = t_start + np.arange(len(s_grid)) * dt
        if kerb is not None and rng.random() >= violators:
            s_kerb = s1 + max(kerb - 0.4, 0.0)
            i_kerb = int(np.searchsorted(s_grid, s_kerb))
            t_kerb = t_start + i_kerb * dt
            go = _next_green(plan, str(sig), t_kerb)  # a kerb comes with the crossing's signal
            if go > t_kerb:
                go += rng.uniform(0.5, 1.5)
                n_wait = int(round((go - t_kerb) / dt))
                wait = np.full(n_wait, s_grid[min(i_kerb, len(s_grid) - 1)])
                s_grid = np.concatenate([s_grid[:i_kerb], wait, s_grid[i_kerb:]])
                t_grid = t_start + np.arange(len(s_grid)) * dt
        pos = np.where(s_grid[:, None] <= s1, start + (kp - start) * (s_grid[:, None] / s1),
                       kp + direction * (s_grid[:, None] - s1))
        pos = gaussian_filter1d(pos, sigma=max(0.6 / (speed * dt), 1.0), axis=0, mode="nearest")
        pos = pos + rng.normal(0, noise, pos.shape)
        t_grid = np.round(np.ceil(t_start / dt) * dt + np.arange(len(s_grid)) * dt, 6)
        m = len(t_grid)
        if n_rows + m > len(rows):  # grow by doubling (few large copies, nothing left on the heap)
            grown = np.empty((max(2 * len(rows), n_rows + m), 3))
            grown[:n_rows] = rows[:n_rows]
            rows = grown
        rows[n_rows:n_rows + m, 0] = t_grid
        rows[n_rows:n_rows + m, 1:] = pos
        n_rows += m
        lens.append(m)
    # one table built from the columns at the end: no per-walker tables or arrays kept (on 20,000
    # walkers those left hundreds of MB of freed heap behind)
    tracks = pd.DataFrame({"track_id": np.repeat(np.array([f"p{k:05d}" for k in range(n_tracks)], dtype=object), lens),
                           "t": rows[:n_rows, 0], "x": rows[:n_rows, 1], "y": rows[:n_rows, 2]}, copy=True)
    del rows
    return Scene(name or f"synthetic-{angle_deg:g}", tracks, corners, crossings,
                 signals, dt, "synthetic", {"angle_deg": angle_deg, "seed": seed, "cue": cue})
