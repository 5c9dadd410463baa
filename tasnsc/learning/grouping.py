"""Grouping of neighbours' futures into weighted paths: greedily by where they end (the kNN peer's
paths and TASNSC's exemplar paths).
"""

from __future__ import annotations

import numpy as np

#: sets of futures up to which :func:`group_futures_batch` groups in plain Python (fewer, cheaper steps)
SMALL_BATCH = 16


def _greedy_groups(near: np.ndarray) -> np.ndarray:
    """Group labels ``(R, k)`` of :func:`group_futures`'s greedy pass for ``R`` sets at once, one step
    per group: in each set the first ungrouped future opens group g and takes every ungrouped one
    near it (``near`` ``(R, k, k)``).
    """
    R, k = near.shape[:2]
    group = np.full((R, k), -1)
    free = np.ones((R, k), bool)
    rows = np.arange(R)
    g = 0
    while True:
        i = free.argmax(axis=1)  # first ungrouped future of each set (0 in a set with none)
        if not free[rows, i].any():
            break
        take = free & near[rows, i]  # nothing in a set with no ungrouped future
        group[take] = g
        free &= ~take
        free[rows, i] = False  # opened, even if it is not near itself (NaN end)
        g += 1
    return group


def _greedy_groups_one(near: list[list[bool]]) -> list[int]:
    """:func:`_greedy_groups` of one set, ``near`` as nested lists ``k x k``."""
    group = [-1] * len(near)
    g = 0
    for i, row in enumerate(near):
        if group[i] >= 0:
            continue
        for j, close in enumerate(row):
            if close and group[j] < 0:
                group[j] = g
        g += 1
    return group


def group_futures_batch(fut: np.ndarray, radius: float, max_paths: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`group_futures` for ``R`` sets at once: futures ``(R, k, H, 2)`` (nearest first) ->
    paths ``(R, G, H, 2)`` and weights ``(R, G)`` (``G = min(k, max_paths)``; unused slots weigh 0).
    """
    R, k = fut.shape[:2]
    ex, ey = fut[:, :, -1, 0], fut[:, :, -1, 1]  # end points (R, k)
    dx, dy = ex[:, :, None] - ex[:, None, :], ey[:, :, None] - ey[:, None, :]
    near = np.sqrt(dx * dx + dy * dy) <= radius  # (R, k, k); the numbers of np.linalg.norm, fewer calls
    rows = np.arange(R)
    group = _greedy_groups(near) if R > SMALL_BATCH else np.array(
        [_greedy_groups_one(nr) for nr in near.tolist()], int).reshape(R, k)
    grouped = group >= 0
    counts = np.bincount((rows[:, None] * k + group)[grouped], minlength=R * k).reshape(R, k).astype(float)
    G = min(k, max_paths)
    order = np.argsort(-counts, axis=1, kind="stable")[:, :G]
    w = counts[rows[:, None], order]
    onehot = group[:, None, :] == order[:, :, None]  # (R, G, k): the kept groups only
    sums = np.matmul(onehot.astype(fut.dtype), fut.reshape(R, k, -1))  # (R, G, H * 2)
    paths = sums.reshape(R, G, *fut.shape[2:]) / np.maximum(w, 1)[:, :, None, None]
    return paths, w / w.sum(axis=1, keepdims=True)


def group_futures(fut: np.ndarray, radius: float, max_paths: int) -> tuple[np.ndarray, np.ndarray]:
    """Greedy grouping of futures ``(k, H, 2)`` (nearest neighbour first) by their end points: each
    ungrouped future opens a group that takes every other one ending within ``radius`` m. Paths are
    the group means, weights the groups' shares (the ``max_paths`` largest, renormalised).
    """
    ends = fut[:, -1]
    group = np.full(len(fut), -1)
    g = 0
    for i in range(len(fut)):
        if group[i] >= 0:
            continue
        near = (group < 0) & (np.linalg.norm(ends - ends[i], axis=1) <= radius)
        group[near] = g
        g += 1
    counts = np.bincount(group, minlength=g).astype(float)
    order = np.argsort(-counts, kind="stable")[:max_paths]
    paths = np.stack([fut[group == j].mean(axis=0) for j in order])
    w = counts[order]
    return paths, w / w.sum()
