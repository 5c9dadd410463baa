"""The environment's observation layout and action scale, in one place for the env and its planners.

Observation (float32, fixed size, bounded; values outside the bounds are clipped):

====================  ==========================================================  ==========
block                 contents                                                    bounds
====================  ==========================================================  ==========
ego (6)               x, y (m, world), speed (m/s), cos, sin heading,             extent of
                      distance to the crosswalk the ego crosses (m)               the network
pedestrian slot (i)   mask (1 filled, 0 padding), x - ego x, y - ego y (m),
``max_peds`` slots,   vx, vy (m/s), predicted paths ``n_paths x path_points x``
nearest first         ``(dx, dy)`` relative to the ego (m), path weights
signals (4)           walk state of the four crosswalks (1 walk, 0.5 flashing,    0..1
                      0 don't walk)
====================  ==========================================================  ==========

Action: one number in [-1, 1]; negative values brake at up to :data:`MAX_BRAKE_MS2`, positive
ones accelerate at up to :data:`MAX_ACCEL_MS2` (:func:`action_to_accel`, :func:`accel_to_action`).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

MAX_BRAKE_MS2 = 6.0  # m/s^2, action -1
MAX_ACCEL_MS2 = 3.0  # m/s^2, action +1
MAX_EGO_SPEED_MS = 20.0  # m/s, the ego's speed is kept in 0..this
MAX_WALKER_SPEED_MS = 5.0  # m/s, bound of the observed walker velocities (the spec caps speed_max at 3)
EXTENT_MARGIN_M = 10.0  # m beyond the arms' ends that positions may reach
EGO_SIZE = 6
N_SIGNALS = 4


class InvalidAction(gym.error.InvalidAction, ValueError):
    """An action that is not one finite number."""


def check_action(action) -> float:
    """The acceleration (m/s^2) of a valid action; raises :class:`InvalidAction` (naming the value)
    for anything but one finite real number (shape ``(1,)`` or a scalar; a complex number, a
    bool or a string is refused, not cast)."""
    if action is None:
        raise InvalidAction("action None: expected one number in [-1, 1] (acceleration), an array of shape (1,)")
    try:
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":  # complex, bool, strings, objects: not one real number
            raise TypeError(f"dtype {raw.dtype}")
        arr = raw.astype(np.float64)
    except (TypeError, ValueError):
        raise InvalidAction(f"action {action!r}: expected one real number in [-1, 1] (-1 = -6 m/s^2, +1 = +3 m/s^2), "
                            "an array of shape (1,) (values outside are clipped)") from None
    if arr.shape not in ((1,), ()):
        raise InvalidAction(f"action of shape {arr.shape}: expected shape (1,), one number in [-1, 1]")
    if not np.isfinite(arr).all():
        raise InvalidAction(f"action {arr.tolist()}: expected a finite number in [-1, 1] "
                            "(NaN or infinite given); the episode is unchanged")
    return action_to_accel(arr)


def action_to_accel(action) -> float:
    """Acceleration (m/s^2) of an action in [-1, 1] (clipped): -1 -> -6, 0 -> 0, +1 -> +3."""
    u = float(np.clip(np.asarray(action, np.float64).reshape(-1)[0], -1.0, 1.0))
    return u * (MAX_BRAKE_MS2 if u < 0 else MAX_ACCEL_MS2)


def accel_to_action(accel_ms2: float) -> np.ndarray:
    """The action (shape ``(1,)``, float32) asking for ``accel_ms2``, clipped to -6..3 m/s^2."""
    a = float(accel_ms2)
    u = a / MAX_BRAKE_MS2 if a < 0 else a / MAX_ACCEL_MS2
    return np.array([np.clip(u, -1.0, 1.0)], np.float32)


@dataclass(frozen=True)
class ObservationLayout:
    """Where each block of the flat observation lives; ``unpack`` gives named, shaped views."""

    max_peds: int
    n_paths: int
    path_points: int

    @property
    def per_ped(self) -> int:
        """Floats per pedestrian slot: mask, relative x, y, vx, vy, paths, weights."""
        return 5 + self.n_paths * self.path_points * 2 + self.n_paths

    @property
    def size(self) -> int:
        return EGO_SIZE + self.max_peds * self.per_ped + N_SIGNALS

    def slot(self, i: int) -> int:
        """Index of pedestrian slot ``i``'s first float (its mask)."""
        return EGO_SIZE + i * self.per_ped

    @property
    def signals(self) -> slice:
        return slice(self.size - N_SIGNALS, self.size)

    def unpack(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Named views of ``obs``: ``ego`` (6,), ``mask`` (n,), ``rel`` (n, 2), ``vel`` (n, 2),
        ``paths`` (n, n_paths, path_points, 2), ``weights`` (n, n_paths), ``signals`` (4,)."""
        obs = np.asarray(obs)
        n, k, p = self.max_peds, self.n_paths, self.path_points
        peds = obs[EGO_SIZE:EGO_SIZE + n * self.per_ped].reshape(n, self.per_ped)
        return {"ego": obs[:EGO_SIZE], "mask": peds[:, 0], "rel": peds[:, 1:3], "vel": peds[:, 3:5],
                "paths": peds[:, 5:5 + k * p * 2].reshape(n, k, p, 2), "weights": peds[:, 5 + k * p * 2:],
                "signals": obs[self.signals]}

    def bounds(self, arm_length_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 arrays for a network whose arms reach ``arm_length_m`` from the junction."""
        r = float(arm_length_m) + EXTENT_MARGIN_M
        lo, hi = np.zeros(self.size, np.float32), np.zeros(self.size, np.float32)
        lo[:EGO_SIZE] = [-r, -r, 0.0, -1.0, -1.0, 0.0]
        hi[:EGO_SIZE] = [r, r, MAX_EGO_SPEED_MS, 1.0, 1.0, 2 * r]
        k, p = self.n_paths, self.path_points
        slot_lo = np.r_[0.0, -2 * r, -2 * r, -MAX_WALKER_SPEED_MS, -MAX_WALKER_SPEED_MS,
                        np.full(k * p * 2, -2 * r), np.zeros(k)]
        slot_hi = np.r_[1.0, 2 * r, 2 * r, MAX_WALKER_SPEED_MS, MAX_WALKER_SPEED_MS,
                        np.full(k * p * 2, 2 * r), np.ones(k)]
        lo[EGO_SIZE:EGO_SIZE + self.max_peds * self.per_ped] = np.tile(slot_lo, self.max_peds)
        hi[EGO_SIZE:EGO_SIZE + self.max_peds * self.per_ped] = np.tile(slot_hi, self.max_peds)
        lo[self.signals], hi[self.signals] = 0.0, 1.0
        return lo, hi
