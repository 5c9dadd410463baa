"""The evaluation protocol: corner entry events, sliding windows, manoeuvre labels, splits.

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
from ..data.scene import Scene, nearest_corner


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
    kind: str  # "corner" or "window"
    signal: np.ndarray = field(default_factory=lambda: np.zeros(2))  # walk indicators at t0


def steps(seconds: float, dt: float) -> int:
    """Number of ``dt`` steps in ``seconds`` (rounded)."""
    return int(round(seconds / dt))


def label_manoeuvre(q_after: np.ndarray, margin: float = 0.5) -> str:
    """Which crosswalk a walker took, from its curbside coordinates after the decision point.

    ``cross1`` when it first leaves the block over curb 1 (``y' < -margin``), ``cross2`` over
    curb 2 (``x' < -margin``), ``none`` when it stays on the sidewalks (:class:`tasnsc.data.manoeuvres.Manoeuvre`).
    """
    over1 = np.flatnonzero(q_after[:, 1] < -margin)
    over2 = np.flatnonzero(q_after[:, 0] < -margin)
    i1 = over1[0] if len(over1) else np.inf
    i2 = over2[0] if len(over2) else np.inf
    if i1 == i2 == np.inf:
        return Manoeuvre.NONE.value
    return Manoeuvre.CROSS1.value if i1 < i2 else Manoeuvre.CROSS2.value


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
                    scene.walk_signal(corner, tr.t[i])[0]))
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
                              scene.walk_signal(corner, tr.t[i])[0]))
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
