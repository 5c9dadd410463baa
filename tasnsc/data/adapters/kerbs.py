"""Corners from kerb polylines: straight runs by curvature, curbs fitted to the straight runs only.

A corner's kerb in a map is one chain (often split over several ways): a straight stub along one
road, a fillet (wide on real junctions: 10-30 m of arc), a straight stub along the other road.
Fitting a line to whole ways, or telling straight ways by their chord ratio, takes part of the
fillet in and tilts the curbs. Here:

1. the chain is resampled every ``step_m`` along its length (shapely), so dense fillet nodes
   weigh no more than sparse straight ones;
2. the curvature at each sample is the heading change between the chords ``half_window_m``
   before and after it, per metre (deg/m); samples under ``max_curvature`` are straight;
3. each straight stretch is trimmed until every sample lies within ``max_dev_m`` of the
   least-squares line through it (the gentle start of a fillet goes), and kept if at least
   ``min_run_m`` long;
4. two consecutive straight runs that turn by a plausible corner angle make a corner: the
   curbs are their lines, the corner point where the lines meet;
5. the result is checked (:func:`check_corner`): the corner angle, the corner point's distance
   from the kerb against what a fillet between the runs' ends allows, and each curb's
   direction against the lane markings of the road beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import LineString, Point

from ...curbside.geometry import fit_line, left_normal, line_intersection


@dataclass
class Run:
    """A straight run of a kerb chain: resampled points, arc-length span, fitted line."""

    s0: float
    s1: float
    pts: np.ndarray  # (n, 2) resampled points, in chain order
    centre: np.ndarray  # (2,)
    direction: np.ndarray  # (2,) unit, along the chain
    max_dev: float  # largest distance of a point from the line, m

    @property
    def length(self) -> float:
        """Arc length of the run along the chain (m)."""
        return self.s1 - self.s0


@dataclass
class KerbCorner:
    """A corner of a kerb chain: the point where two straight runs' lines meet, and its curbs."""

    point: np.ndarray
    curbs: tuple[np.ndarray, np.ndarray]  # unit, pointing from the corner along each run
    runs: tuple[Run, Run]
    near: tuple[float, float]  # distance from the corner point to the nearer end of each run, m
    angle_deg: float
    checks: dict = field(default_factory=dict)


def resample(pts: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step_m`` along the polyline (both ends kept) and their arc lengths."""
    line = LineString(pts)
    n = max(2, int(np.ceil(line.length / step_m)) + 1)
    s = np.linspace(0.0, line.length, n)
    return s, np.array([line.interpolate(v).coords[0] for v in s])


def curvature(pts: np.ndarray, step_m: float, half_window_m: float) -> np.ndarray:
    """Unsigned heading change per metre (deg/m) at each of the evenly spaced points ``pts``:
    the turn between the chord from ``half_window_m`` before to the point and the chord from it
    to ``half_window_m`` after, divided by the half window (shorter near the ends).
    """
    n = len(pts)
    h = max(1, int(round(half_window_m / step_m)))
    i = np.arange(n)
    a, b = np.clip(i - h, 0, n - 1), np.clip(i + h, 0, n - 1)
    k = np.minimum(i - a, b - i)  # a symmetric window that fits in the chain
    out = np.zeros(n)
    ok = k > 0
    i, k = i[ok], k[ok]
    u, v = pts[i] - pts[i - k], pts[i + k] - pts[i]
    turn = np.degrees(np.abs(np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(1))))
    out[ok] = turn / (k * step_m)
    if (~ok).any():  # the two end points take their neighbour's value
        out[0], out[-1] = out[min(1, n - 1)], out[max(n - 2, 0)]
    return out


def _trim(s: np.ndarray, pts: np.ndarray, max_dev_m: float,
          min_pts: int) -> tuple[int, int, np.ndarray, np.ndarray, float]:
    """Drop end points (the worse end first) until all points are within ``max_dev_m`` of their line."""
    lo, hi = 0, len(pts)
    while True:
        c, d = fit_line(pts[lo:hi])
        nrm = left_normal(d)
        dev = np.abs((pts[lo:hi] - c) @ nrm)
        if dev.max() <= max_dev_m or hi - lo <= min_pts:
            return lo, hi, c, d, float(dev.max())
        # the end whose outer few points stray more goes
        m = max(1, min(4, (hi - lo) // 4))
        if dev[:m].max() >= dev[-m:].max():
            lo += 1
        else:
            hi -= 1


def straight_runs(pts: np.ndarray, *, step_m: float = 0.5, half_window_m: float = 3.0, max_curvature: float = 1.0,
                  max_dev_m: float = 0.15, min_run_m: float = 8.0) -> list[Run]:
    """Straight runs of a kerb polyline ``pts`` ``(n, 2)``, in chain order (see the module notes)."""
    s, q = resample(np.asarray(pts, float), step_m)
    straight = curvature(q, step_m, half_window_m) <= max_curvature
    edges = np.flatnonzero(np.diff(np.r_[0, straight.astype(int), 0]))
    min_pts = max(3, int(np.ceil(min_run_m / step_m)))
    runs = []
    for a, b in zip(edges[::2], edges[1::2]):
        if s[b - 1] - s[a] < min_run_m:
            continue
        lo, hi, c, d, dev = _trim(s[a:b], q[a:b], max_dev_m, min_pts)
        lo, hi = a + lo, a + hi
        if s[hi - 1] - s[lo] < min_run_m or dev > max_dev_m:
            continue
        if (q[hi - 1] - q[lo]) @ d < 0:
            d = -d
        runs.append(Run(float(s[lo]), float(s[hi - 1]), q[lo:hi], c, d, dev))
    return runs


def _turn_deg(d1: np.ndarray, d2: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(d1[0] * d2[1] - d1[1] * d2[0], d1 @ d2)))


def corners_of_chain(pts: np.ndarray, *, min_angle: float = 30.0, max_angle: float = 150.0,
                     **run_kw) -> list[KerbCorner]:
    """Corners of one kerb chain: consecutive straight runs that turn by a corner angle in
    ``[min_angle, max_angle]`` deg (smaller turns are kinks of one kerb, larger ones spikes).
    """
    runs = straight_runs(pts, **run_kw)
    out = []
    for r1, r2 in zip(runs[:-1], runs[1:]):
        angle = 180.0 - abs(_turn_deg(r1.direction, r2.direction))
        if not min_angle <= angle <= max_angle:
            continue
        p = line_intersection(r1.centre, r1.direction, r2.centre, r2.direction)
        # curbs point from the corner along the runs, away from it: back along run 1, on along run 2
        u1, u2 = -r1.direction, r2.direction
        near1 = float(max(0.0, (r1.pts[-1] - p) @ u1))
        near2 = float(max(0.0, (r2.pts[0] - p) @ u2))
        out.append(KerbCorner(p, (u1, u2), (r1, r2), (near1, near2), angle))
    return out


def fillet_gap(near: tuple[float, float], angle_deg: float) -> float:
    """How far the corner point of two straight kerbs lies from a circular fillet tangent to them
    at the nearer of the runs' ends (m): ``t tan(a/2) (1/sin(a/2) - 1)``; a fillet that starts
    further in lies closer.
    """
    half = np.radians(angle_deg) / 2
    t = min(near)
    return float(t * np.tan(half) * (1 / np.sin(half) - 1))


def arm_direction(run: Run, lines: list[np.ndarray], *, search_m: float = 20.0,
                  max_deg: float = 20.0) -> tuple[float | None, float]:
    """Axial direction (deg, 0..180) of the lane markings beside a kerb run: segments of
    ``lines`` within ``search_m`` of the run and within ``max_deg`` of its direction, weighted
    by length; and their total length (m). None when there are none.
    """
    kerb = LineString(run.pts)
    th0 = np.degrees(np.arctan2(run.direction[1], run.direction[0])) % 180.0
    acc, total = np.zeros(2), 0.0
    for pts in lines:
        d = np.diff(pts, axis=0)
        length = np.linalg.norm(d, axis=1)
        mid = 0.5 * (pts[1:] + pts[:-1])
        for seg, L, m in zip(d, length, mid):
            if L < 0.5 or kerb.distance(Point(m)) > search_m:
                continue
            th = np.degrees(np.arctan2(seg[1], seg[0])) % 180.0
            diff = (th - th0 + 90.0) % 180.0 - 90.0
            if abs(diff) > max_deg:
                continue
            acc += L * np.array([np.cos(np.radians(2 * th)), np.sin(np.radians(2 * th))])  # axial mean
            total += L
    if total == 0:
        return None, 0.0
    return float(np.degrees(np.arctan2(acc[1], acc[0])) / 2 % 180.0), float(total)


def axial_diff(a_deg: float, b_deg: float) -> float:
    """Angle (deg, 0..90) between the axial directions ``a_deg`` and ``b_deg`` (taken mod 180)."""
    return float(abs((a_deg - b_deg + 90.0) % 180.0 - 90.0))


def check_corner(kc: KerbCorner, chain: np.ndarray, lines: list[np.ndarray], *, max_arm_deg: float = 3.0,
                 refuse_arm_deg: float = 10.0, gap_tol_m: float = 2.0, plausible=(45.0, 135.0),
                 labels=(1, 2)) -> tuple[dict, list[str], list[str]]:
    """Checks of one corner: ``(measures, warnings, refusals)`` (messages without the corner's name).

    - the corner angle is in ``plausible`` deg (warning otherwise);
    - the corner point is no further from the kerb than a fillet between the runs' ends allows,
      plus ``gap_tol_m`` (refused otherwise: the straight runs do not meet where the kerb turns);
    - each curb is within ``max_arm_deg`` of the lane markings of the road beside it (warning),
      refused beyond ``refuse_arm_deg`` (a fillet taken for a curb).

    ``labels``: the curb number of each run in the corner as saved (curbs are relabelled by the
    handedness rule); the per-curb measures are listed in that order.
    """
    dist = float(LineString(chain).distance(Point(kc.point)))
    gap = fillet_gap(kc.near, kc.angle_deg)
    order = sorted(range(2), key=lambda i: labels[i])
    arm_deg: list[float | None] = []
    curb_vs_arm_deg: list[float | None] = []
    meas = {"angle_deg": round(kc.angle_deg, 2), "distance_from_kerb_m": round(dist, 2),
            "fillet_gap_m": round(gap, 2), "run_lengths_m": [round(kc.runs[i].length, 1) for i in order],
            "fillet_ends_m": [round(kc.near[i], 1) for i in order], "arm_deg": arm_deg,
            "curb_vs_arm_deg": curb_vs_arm_deg}
    warns, refuse = [], []
    if not plausible[0] <= kc.angle_deg <= plausible[1]:
        warns.append(f"angle {kc.angle_deg:.1f} deg is outside the plausible {plausible[0]:g}-{plausible[1]:g} deg")
    if dist > gap + gap_tol_m:
        refuse.append(f"corner point ({kc.point[0]:.1f}, {kc.point[1]:.1f}) is {dist:.1f} m from the kerb; a fillet "
                      f"between the straight runs allows {gap:.1f} m (+{gap_tol_m:g} m)")
    for k, run in ((labels[i], kc.runs[i]) for i in order):
        arm, _ = arm_direction(run, lines)
        th = np.degrees(np.arctan2(run.direction[1], run.direction[0])) % 180.0
        if arm is None:
            warns.append(f"curb {k}: no lane markings within 20 m to check its direction against")
            arm_deg.append(None)
            curb_vs_arm_deg.append(None)
            continue
        diff = axial_diff(th, arm)
        arm_deg.append(round(arm, 2))
        curb_vs_arm_deg.append(round(diff, 2))
        msg = (f"curb {k} (straight run of {run.length:.1f} m, heading {th:.1f} deg) is {diff:.1f} deg off the lane "
               f"markings beside it ({arm:.1f} deg)")
        if diff > refuse_arm_deg:
            refuse.append(msg + f"; expected within {max_arm_deg:g} deg")
        elif diff > max_arm_deg:
            warns.append(msg + f"; expected within {max_arm_deg:g} deg")
    return meas, warns, refuse
