"""The evaluation protocol: decision events, corner entry events, sliding windows, manoeuvre
labels, splits.

A *decision event* (the headline sample set) ends ``tau`` seconds before a walker commits at a
corner: its first sample over one of the corner's kerbs (``0.5`` m into the road beside curb 1 or
curb 2, the labeller's own rule: it takes crossing 1 or 2), or its first sample out of the corner
zone on the block (it walks on; the zone reaches the far side of the corner's crosswalks, so this
is passing them along either curb). Each visit to the zone gives at most one decision; only
``obs_s + tau`` of track before the decision and ``fut_s`` after the observation are needed, so
walkers who enter the view near the corner count. The crossing-intent convention (read 0-2 s
before stepping off, JAAD/PIE) is why ``tau`` = 1, 2, 3 s by default.

An *entry event* is a walker on a corner's sidewalk (the block quadrant ``x', y' > 0`` of the
corner's curbside frame) entering the corner zone ``0 < x', y' <= r``. The observation is the
``obs_s`` before entry (entry sample included), the ground truth the next ``fut_s``.
The zone is defined in curbside coordinates so that it triggers at the same point of the same
path whatever the corner angle. A second sample set, sliding windows, cuts every track every
``stride_s``; each window is labelled in the frame of the corner nearest its last observed point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..data.manoeuvres import Manoeuvre
from ..data.motion import MOVING_SPEED, observed_speed
from ..data.scene import Scene, Track, nearest_corner

#: seconds before the decision at which decision events end their observation (``--tau``)
DECISION_TAUS_S = (1.0, 2.0, 3.0)
#: how far over a kerb line (m) a walker is on the road: the labeller's and the decisions' rule
KERB_MARGIN_M = 0.5


@dataclass(frozen=True)
class ProtocolConfig:
    """Windows of the evaluation protocol: observed and future lengths (s), zone (m), strides (s)."""

    obs_s: float = 2.5
    fut_s: float = 5.0
    zone_m: float | None = None  # None: each corner's own zone from scene.json
    stride_s: float = 1.0
    label_horizon_s: float = 60.0
    debounce_s: float = 2.5

    def to_dict(self) -> dict:
        """The configuration as JSON."""
        return dict(self.__dict__)

    @classmethod
    def from_dict(cls, d: dict) -> ProtocolConfig:
        """The inverse of :meth:`to_dict`."""
        return cls(**d)


@dataclass
class Sample:
    """One test case: observed window and ground truth, both world frame, m; times in s."""

    track_id: str
    corner_id: str
    t0: float  # time of the last observed sample
    obs: np.ndarray  # (n_obs, 2)
    future: np.ndarray  # (n_fut, 2)
    label: str  # a Manoeuvre value: cross1, cross2 or none
    kind: str  # "decision", "corner" or "window"
    signal: np.ndarray = field(default_factory=lambda: np.zeros(2))  # walk indicators at t0
    standing: bool = False  # slower than MOVING_SPEED over the observation's last second (decision events)
    t_decision: float | None = None  # when the walker committed (decision events), s
    row_label: str | None = None  # the tracks' label at the last observed row (None: the scene has no labels)


def steps(seconds: float, dt: float) -> int:
    """Number of ``dt`` steps in ``seconds`` (rounded)."""
    return int(round(seconds / dt))


def min_track_steps(cfg: ProtocolConfig, dt: float) -> int:
    """Steps of ``dt`` a track must span to give any sample: an observation of ``cfg.obs_s`` and a
    future of ``cfg.fut_s`` (``obs_s + fut_s`` on the grid). Every sample set (entry and decision
    events, sliding windows) needs at least this much, so a shorter track can never give a sample.
    """
    return steps(cfg.obs_s, dt) + steps(cfg.fut_s, dt)


def too_short(track: Track, cfg: ProtocolConfig, dt: float) -> bool:
    """Whether ``track`` (sampled every ``dt``) is shorter than :func:`min_track_steps`."""
    return len(track.t) - 1 < min_track_steps(cfg, dt)


def label_manoeuvres(q: np.ndarray, margin: float = KERB_MARGIN_M) -> np.ndarray:
    """Which crosswalk each of a stack of paths takes, from their curbside coordinates ``(..., n, 2)``:
    ``(...)`` labels. The one labeller of tracks and predicted paths: ``cross1`` when a path first
    leaves the block over curb 1 (``y' < -margin``), ``cross2`` over curb 2 (``x' < -margin``),
    ``none`` when it stays on the sidewalks (:class:`tasnsc.data.manoeuvres.Manoeuvre`).
    """
    q = np.asarray(q, float)
    over1, over2 = q[..., 1] < -margin, q[..., 0] < -margin
    n = q.shape[-2]
    i1 = np.where(over1.any(axis=-1), over1.argmax(axis=-1), n)
    i2 = np.where(over2.any(axis=-1), over2.argmax(axis=-1), n)
    return np.where((i1 == n) & (i2 == n), Manoeuvre.NONE.value,
                    np.where(i1 < i2, Manoeuvre.CROSS1.value, Manoeuvre.CROSS2.value))


def label_manoeuvre(q_after: np.ndarray, margin: float = KERB_MARGIN_M) -> str:
    """Which crosswalk a walker took, from its curbside coordinates ``(n, 2)`` after the decision
    point (:func:`label_manoeuvres` of one path).
    """
    return str(label_manoeuvres(q_after, margin))


def entry_events(scene: Scene, cfg: ProtocolConfig = ProtocolConfig()) -> tuple[list[Sample], dict]:
    """All corner entry events of a scene resampled at ``scene.dt``; also counts of skipped ones."""
    dt = scene.dt
    n_obs, n_fut = steps(cfg.obs_s, dt) + 1, steps(cfg.fut_s, dt)
    n_lab, n_deb = steps(cfg.label_horizon_s, dt), steps(cfg.debounce_s, dt)
    samples, skipped = [], {"short_observation": 0, "short_future": 0}
    for tr in scene.track_list:
        for corner in scene.corners:
            r = cfg.zone_m if cfg.zone_m is not None else corner.zone
            q = corner.frame.to_curb(tr.xy)
            block = (q[:, 0] > 0) & (q[:, 1] > 0)
            zone = block & (q[:, 0] <= r) & (q[:, 1] <= r)
            starts = np.flatnonzero(zone[1:] & ~zone[:-1] & block[:-1]) + 1
            last = -10**9
            for i in starts.tolist():
                if zone[max(0, i - n_deb):i].any() or i - last < n_deb:
                    continue
                last = int(i)
                if i - n_obs + 1 < 0:
                    skipped["short_observation"] += 1
                    continue
                if i + n_fut >= len(tr.t):
                    skipped["short_future"] += 1
                    continue
                samples.append(Sample(
                    tr.id, corner.id, float(tr.t[i]), tr.xy[i - n_obs + 1:i + 1].copy(),
                    tr.xy[i + 1:i + 1 + n_fut].copy(), label_manoeuvre(q[i:i + 1 + n_lab]), "corner",
                    scene.walk_signal(corner, tr.t[i])[0], row_label=tr.label_at(i)))
    return samples, skipped


def first_decisions(q: np.ndarray, r: float, margin: float = KERB_MARGIN_M) -> tuple[np.ndarray, np.ndarray]:
    """Where and how paths commit at a corner: the index of each path's first decisive sample
    (-1: none within the path) and its manoeuvre, from curbside coordinates ``(..., n, 2)`` (m) and
    the corner's zone size ``r`` (m). The one labeller of decision events and of predicted paths.

    Once a path has been in the zone ``0 < x', y' <= r``, decisive is a sample over a kerb
    (``y' < -margin``: ``cross1``, ``x' < -margin``: ``cross2``; both at once: ``cross1``) or out of
    the zone on the block side (``x' > r`` or ``y' > r``, neither below ``-margin``: ``none``, it
    walks on). A path with no decisive sample is labelled ``none`` (it takes no crosswalk here).
    """
    q = np.asarray(q, float)
    x, y = q[..., 0], q[..., 1]
    zone = (x > 0) & (y > 0) & (x <= r) & (y <= r)
    over1, over2 = y < -margin, x < -margin
    been = np.logical_or.accumulate(zone, axis=-1)
    decisive = been & (over1 | over2 | ((x > r) | (y > r)))
    has = decisive.any(axis=-1)
    idx = np.where(has, decisive.argmax(axis=-1), -1)
    at = np.maximum(idx, 0)[..., None]
    o1 = np.take_along_axis(over1, at, axis=-1)[..., 0] & has
    o2 = np.take_along_axis(over2, at, axis=-1)[..., 0] & has
    label = np.where(o1, Manoeuvre.CROSS1.value, np.where(o2, Manoeuvre.CROSS2.value, Manoeuvre.NONE.value))
    return idx, label


def decision_moments(q: np.ndarray, r: float, n_deb: int = 0,
                     margin: float = KERB_MARGIN_M) -> tuple[list[tuple[int, str]], int]:
    """Where a walker commits at one corner: ``[(sample index, manoeuvre), ...]`` from its
    positions ``q`` ``(n, 2)`` in the corner's curbside frame (m), zone size ``r`` (m), and how
    many zone visits end with the track before a decision.

    A visit starts at a sample in the zone (at least ``n_deb`` samples after the previous
    decision); its decision is the first decisive sample from there (:func:`first_decisions`).
    """
    x, y = q[:, 0], q[:, 1]
    zone = (x > 0) & (y > 0) & (x <= r) & (y <= r)
    out: list[tuple[int, str]] = []
    undecided, start = 0, 0
    while True:
        visits = np.flatnonzero(zone[start:])
        if not len(visits):
            return out, undecided
        s = start + int(visits[0])
        idx, label = first_decisions(q[s:], r, margin)
        if idx < 0:
            return out, undecided + 1
        d = s + int(idx)
        out.append((d, str(label)))
        start = d + max(1, n_deb)


def decision_events(scene: Scene, cfg: ProtocolConfig = ProtocolConfig(),
                    tau_s: float = 2.0) -> tuple[list[Sample], dict]:
    """Decision events of a scene resampled at ``scene.dt``: observations of ``cfg.obs_s`` ending
    ``tau_s`` seconds before each decision (:func:`decision_moments`), futures of ``cfg.fut_s``;
    also counts of what was skipped (``short_observation``, ``short_future``, ``undecided``).
    Each sample is flagged ``standing`` when the walker is slower than ``MOVING_SPEED`` at the end
    of its observation (a walker waiting at the kerb).
    """
    if not tau_s >= 0:
        raise ValueError(f"tau: expected a time >= 0 s before the decision, got {tau_s}")
    dt = scene.dt
    n_obs, n_fut = steps(cfg.obs_s, dt) + 1, steps(cfg.fut_s, dt)
    n_tau, n_deb = steps(tau_s, dt), steps(cfg.debounce_s, dt)
    samples, skipped = [], {"short_observation": 0, "short_future": 0, "undecided": 0}
    for tr in scene.track_list:
        for corner in scene.corners:
            r = cfg.zone_m if cfg.zone_m is not None else corner.zone
            moments, undecided = decision_moments(corner.frame.to_curb(tr.xy), r, n_deb)
            skipped["undecided"] += undecided
            for d, label in moments:
                e = d - n_tau  # the last observed sample
                if e - n_obs + 1 < 0:
                    skipped["short_observation"] += 1
                    continue
                if e + n_fut >= len(tr.t):
                    skipped["short_future"] += 1
                    continue
                obs = tr.xy[e - n_obs + 1:e + 1].copy()
                samples.append(Sample(tr.id, corner.id, float(tr.t[e]), obs, tr.xy[e + 1:e + 1 + n_fut].copy(),
                                      label, "decision", scene.walk_signal(corner, tr.t[e])[0],
                                      standing=observed_speed(obs, dt) < MOVING_SPEED,
                                      t_decision=float(tr.t[d]), row_label=tr.label_at(e)))
    return samples, skipped


def sliding_windows(scene: Scene, cfg: ProtocolConfig = ProtocolConfig()) -> list[Sample]:
    """Windows every ``stride_s`` along every track, each in the frame of its nearest corner."""
    dt = scene.dt
    n_obs, n_fut = steps(cfg.obs_s, dt) + 1, steps(cfg.fut_s, dt)
    stride, n_lab = max(1, steps(cfg.stride_s, dt)), steps(cfg.label_horizon_s, dt)
    out = []
    for tr in scene.track_list:
        ends = np.arange(n_obs - 1, len(tr.t) - n_fut, stride)
        if len(ends) == 0:
            continue
        near = nearest_corner(tr.xy[ends], scene.corners)
        for i, k in zip(ends, near):
            corner = scene.corners[k]
            q = corner.frame.to_curb(tr.xy[i:i + 1 + n_lab])
            out.append(Sample(tr.id, corner.id, float(tr.t[i]), tr.xy[i - n_obs + 1:i + 1].copy(),
                              tr.xy[i + 1:i + 1 + n_fut].copy(), label_manoeuvre(q), "window",
                              scene.walk_signal(corner, tr.t[i])[0], row_label=tr.label_at(int(i))))
    return out


def split_tracks(track_ids, test_frac: float = 0.15, seed: int = 0, min_test: int = 1) -> tuple[list[str], list[str]]:
    """Seeded split by track: ``(train_ids, test_ids)``, sorted. The test split has
    ``test_frac`` of the tracks but at least ``min_test`` (and at most half of them).
    """
    if not 0.0 < test_frac < 1.0:
        raise ValueError(f"test_frac: expected a value in (0, 1), got {test_frac}")
    ids = np.array(sorted(set(map(str, track_ids))))
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(ids))
    n_test = max(1, int(round(test_frac * len(ids))))
    if n_test < min_test:
        n_test = max(n_test, min(min_test, len(ids) // 2))
    test = sorted(ids[perm[:n_test]].tolist())
    train = sorted(ids[perm[n_test:]].tolist())
    return train, test


def kfold_tracks(track_ids, k: int = 5, seed: int = 0) -> list[tuple[list[str], list[str]]]:
    """Seeded k-fold split by track: ``k`` pairs ``(train_ids, test_ids)``; every track is in
    exactly one test fold (fold sizes differ by at most one).
    """
    ids = np.array(sorted(set(map(str, track_ids))))
    if not 2 <= k <= len(ids):
        raise ValueError(f"folds: expected 2 to {len(ids)} (the number of tracks), got {k}")
    perm = np.random.default_rng(seed).permutation(len(ids))
    folds = np.array_split(perm, k)
    return [(sorted(np.delete(ids, f).tolist()), sorted(ids[f].tolist())) for f in folds]
