"""Kinematics of observed windows, with the one definition of each speed threshold.

- :data:`MOVING_SPEED`: a *walker* whose mean speed over the last second of its window is below it
  is standing (the coverage fallback, the kNN peer, the GP fit's moving samples, walking lines).
- :data:`HEADING_MIN_SPEED`: a *sample* slower than it has no trusted heading (the ASNSC raster,
  the segmentation, the exemplar alignment). A different notion from standing: a walker who starts
  or stops has samples under it while it moves on average.
"""

from __future__ import annotations

import numpy as np

#: one speed (m/s) below which a walker counts as standing, everywhere in the library
MOVING_SPEED = 0.3
#: one speed (m/s) below which a sample's direction of motion is noise, everywhere in the library
HEADING_MIN_SPEED = 0.2


def observed_speeds(obs: np.ndarray, dt: float, window_s: float = 1.0) -> np.ndarray:
    """Mean speeds (m/s) over the last ``window_s`` of windows of one length ``(s, n, 2)``: ``(s,)``."""
    n = min(obs.shape[1] - 1, max(1, int(round(window_s / dt))))
    if n <= 0:
        return np.zeros(len(obs))
    d = obs[:, -1] - obs[:, -1 - n]
    return np.hypot(d[:, 0], d[:, 1]) / (n * dt)


def observed_speed(obs: np.ndarray, dt: float, window_s: float = 1.0) -> float:
    """Mean speed (m/s) over the last ``window_s`` of an observed window ``(n, 2)``."""
    return float(observed_speeds(np.asarray(obs)[None], dt, window_s)[0])


def extrapolate_batch(obs: np.ndarray, horizon_s: float, dt: float, window_s: float = 1.0) -> np.ndarray:
    """Constant-velocity paths ``(s, H, 2)`` of windows of one length ``(s, n, 2)`` at ``dt``: the
    mean velocity of the last ``window_s`` extrapolated.
    """
    H = int(round(horizon_s / dt))
    n = min(obs.shape[1] - 1, max(1, int(round(window_s / dt))))
    v = (obs[:, -1] - obs[:, -1 - n]) / (n * dt) if n > 0 else np.zeros((len(obs), 2))
    return obs[:, -1][:, None, :] + (np.arange(1, H + 1)[:, None] * dt)[None] * v[:, None, :]


def extrapolate(obs: np.ndarray, horizon_s: float, dt: float, window_s: float = 1.0) -> np.ndarray:
    """Constant-velocity path ``(H, 2)`` from an observed window ``(n, 2)`` at ``dt``."""
    return extrapolate_batch(np.asarray(obs)[None], horizon_s, dt, window_s)[0]
