"""Segmentation of trajectories into motion primitives, and the transitions between them: each
sample labelled with its dominant active atom (short runs merged), the atom sequences, and the
transition counts that make the motion patterns (the paper's Section III-B).
"""

from __future__ import annotations

import numpy as np

from ..data.motion import HEADING_MIN_SPEED
from .asnsc import Grid, headings


def label_runs(labels: np.ndarray) -> list[list[int]]:
    """Run-length encoding as [label, start, length] lists."""
    labels = np.asarray(labels)
    n = len(labels)
    if n == 0:
        return []
    change = np.empty(n, dtype=bool)
    change[0] = True
    np.not_equal(labels[1:], labels[:-1], out=change[1:])
    starts = np.flatnonzero(change)
    lengths = np.append(starts[1:], n) - starts
    return [list(r) for r in zip(labels[starts].tolist(), starts.tolist(), lengths.tolist())]


def segment(q: np.ndarray, code: np.ndarray, atoms: np.ndarray, grid: Grid, dt: float, *,
            min_run: int = 10, min_speed: float = HEADING_MIN_SPEED) -> np.ndarray:
    """Label each sample with its dominant active atom; runs shorter than ``min_run`` are merged.

    The dominant atom at a sample is the one whose code-weighted heading field at the sample's
    cell agrees most with the sample's heading. Samples with no agreeing atom (standing still,
    outside every atom) take the label of the nearest labelled sample.
    """
    g = grid.n_cells
    h, moving = headings(q, dt, min_speed)
    idx = grid.cell_index(q)
    active = np.flatnonzero(code > 1e-8)
    lab = np.full(len(q), -1)
    if len(active) == 0:
        return lab
    ok = moving & (idx >= 0)
    if ok.any():
        fx = atoms[active][:, idx[ok]]
        fy = atoms[active][:, g + idx[ok]]
        score = code[active, None] * (fx * h[ok, 0] + fy * h[ok, 1])
        best = np.argmax(score, axis=0)
        good = score[best, np.arange(score.shape[1])] > 0
        tmp = np.where(good, active[best], -1)
        lab[np.flatnonzero(ok)] = tmp
    known = np.flatnonzero(lab >= 0)
    if len(known) == 0:
        lab[:] = active[np.argmax(code[active])]
        return lab
    nearest = known[np.clip(np.searchsorted(known, np.arange(len(q))), 0, len(known) - 1)]
    prev = known[np.clip(np.searchsorted(known, np.arange(len(q))) - 1, 0, len(known) - 1)]
    pick = np.where(np.abs(prev - np.arange(len(q))) <= np.abs(nearest - np.arange(len(q))), prev, nearest)
    lab = lab[pick]
    # merge short runs into the longer neighbour until none is left (mode-filter in effect)
    runs = label_runs(lab)
    while len(runs) > 1:
        lengths = [r[2] for r in runs]
        j = int(np.argmin(lengths))
        if lengths[j] >= min_run:
            break
        left = runs[j - 1] if j > 0 else None
        right = runs[j + 1] if j + 1 < len(runs) else None
        tgt = left if right is None or (left is not None and left[2] >= right[2]) else right
        assert tgt is not None  # two runs or more: one neighbour at least
        lab[runs[j][1]:runs[j][1] + runs[j][2]] = tgt[0]
        runs = label_runs(lab)
    return lab


def atom_sequence(labels: np.ndarray) -> list[int]:
    """The atoms of a segmentation's runs in order (unlabelled runs, ``-1``, left out)."""
    return [r[0] for r in label_runs(labels) if r[0] >= 0]


def transition_counts(sequences: list[list[int]], n_atoms: int) -> np.ndarray:
    """``T[i, j]`` = number of trajectories going from atom i to atom j; a single-atom one counts (k, k)."""
    T = np.zeros((n_atoms, n_atoms), dtype=int)
    for seq in sequences:
        if not seq:
            continue
        pairs = {(seq[0], seq[0])} if len(seq) == 1 else set(zip(seq[:-1], seq[1:]))
        for i, j in pairs:
            T[i, j] += 1
    return T
