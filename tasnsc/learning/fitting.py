"""The fit of the pattern models, as plain functions: training trajectories in the learning frame
-> ASNSC motion primitives (:mod:`.asnsc`) -> one GP flow field per transition pattern
(:mod:`.gp`), a position density per pattern (:mod:`.scoring`), exemplar windows and paths
(:mod:`.rollout`) -> [ours] the weight of the constant-velocity path (:mod:`.mixture`).

:meth:`tasnsc.TASNSC.fit` calls :func:`fit_patterns` and :func:`fit_cv_weight` with its
settings (:class:`~tasnsc.learning.state.FitSettings`) and keeps what they return.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..data.motion import MOVING_SPEED
from ..data.scene import Scene
from . import asnsc
from .frames import SceneFrame
from .gp import FlowFieldStack, NoPatternError, fit_flow_field, hyperparameter_report
from .inference import length_groups, predict_in_frame, standing_and_cv
from .mixture import em_mixing_weight, expert_densities
from .rollout import ExemplarBank
from .scoring import PositionDensity
from .segments import atom_sequence, segment, transition_counts
from .state import FitSettings, PatternModel, PredictSettings
from .training import exemplar_windows, transition_samples, window_offsets, with_tail

#: GP length-scale range over position (m): up to the size of a corner's region, so that a flow
#: that is constant along an arm is not held at an arbitrary bound
POSITION_LENGTH_BOUNDS = (0.5, 30.0)
EXEMPLAR_SAMPLE_S, EXEMPLAR_OBS_S, EXEMPLAR_STRIDE_S = 0.5, 2.5, 0.5  # window description of exemplar paths
#: training windows the constant-velocity weight is fitted on (at most): over five window draws on
#: validation splits its spread was 0.095 (SUMO A) and 0.045 (striping A) with 500, 0.024 and 0.020
#: with 2,000, at about 0.5 s of fit time
CV_WEIGHT_WINDOWS = 2000
CV_WEIGHT_CHUNK = 100  # windows predicted at once while fitting it: the neighbour search of 20,000
#: trajectories peaked at 1757 MB with 2,000 at once, 1437 MB with 250, 1386 MB with 100


class _Positions(Sequence):
    """Each pattern's training positions ``(n_p, 2)``, concatenated from its sample inputs only when
    asked for (fit-time memory: all patterns' positions are never held at once).
    """

    def __init__(self, parts: list[list[np.ndarray]]):
        self.parts = parts

    def __len__(self) -> int:
        return len(self.parts)

    def __getitem__(self, p):
        return np.concatenate(self.parts[p])[:, :2]


@dataclass
class FittedPatterns:
    """What :func:`fit_patterns` learns (the estimator's attributes of the same names, with ``_``),
    and the fit-time data :func:`fit_cv_weight` reuses (``trajs``, ``visits``, ``ex_traj``,
    ``ex_end``: each exemplar window's trajectory and last sample).
    """

    grid: asnsc.Grid
    atoms: np.ndarray
    transitions: np.ndarray
    patterns: np.ndarray
    log_prior: np.ndarray
    fields: FlowFieldStack
    field_report: dict
    density: PositionDensity | None
    exemplars: ExemplarBank | None
    successors: list
    n_skipped_stationary: int
    n_train_trajectories: int
    objective: list[float]
    trajs: list
    visits: list
    ex_traj: np.ndarray | None = None
    ex_end: np.ndarray | None = None


def exemplar_offsets(dt: float) -> np.ndarray:
    """Sample offsets (steps of ``dt``) of the exemplar window description."""
    return window_offsets(EXEMPLAR_OBS_S, EXEMPLAR_SAMPLE_S, dt)


def exemplar_bank(X, F, pat, n_patterns: int, k: int, align: str, dt: float, traj=None) -> ExemplarBank:
    """The exemplar paths of windows ``X`` with futures ``F`` and patterns ``pat``."""
    return ExemplarBank(X, F, pat, exemplar_offsets(dt), n_patterns, k=k, align=align, dt=dt, traj=traj)


def successors(patterns: np.ndarray, transitions: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each pattern (i -> j), the patterns (j -> k), k != j, and their probabilities."""
    out = []
    for i, j in patterns:
        nxt = [] if i == j else [b for b, (a, c) in enumerate(patterns) if a == j and c != j]
        w = np.array([transitions[patterns[b][0], patterns[b][1]] for b in nxt], float)
        out.append((np.array(nxt, int), w / w.sum() if len(w) else w))
    return out


def fit_patterns(frame: SceneFrame, scenes: list[Scene], roi: tuple[float, float], f: FitSettings) -> FittedPatterns:
    """Learn the motion primitives and patterns of ``scenes`` in the learning ``frame`` (region of
    interest ``roi``, m). Raises ValueError for fewer than 3 (moving) training trajectories and
    :class:`~tasnsc.learning.gp.NoPatternError` when no motion pattern can be formed.
    """
    visits: list = []
    trajs = frame.trajectories(scenes, roi, f.dt, f.horizon_s, f.use_signal, f.use_curb_distance, visits)
    if len(trajs) < 3:
        raise ValueError(f"fit: found {len(trajs)} training trajectories in {[s.name for s in scenes]}; "
                         "expected at least 3")
    grid, lo, hi = frame.raster(trajs, roi, f.cell)
    X, cells = asnsc.raster_matrix([q for q, _ in trajs], grid, f.dt, blur=f.blur)
    used = asnsc.row_norms_squared(X) > 0
    if not used.all():  # (a row selection copies the matrix: only when there is something to drop)
        trajs = [t for t, u in zip(trajs, used) if u]
        visits = [t for t, u in zip(visits, used) if u]
        X = X[used]
    n_still = int((~used).sum())
    if len(trajs) < 3:
        raise ValueError(f"fit: {len(trajs)} moving training trajectories in {[s.name for s in scenes]} "
                         f"({n_still} stationary ones skipped); expected at least 3")
    res = asnsc.learn_dictionary(X, f.n_atoms, f.lam, len(cells), max_iter=f.max_iter, seed=f.seed)
    del X
    res.atoms = asnsc.expand_atoms(res.atoms, cells, grid.n_cells)
    K = len(res.atoms)
    min_run = max(1, int(round(f.min_run_s / f.dt)))
    labels = [segment(q, res.codes[i], res.atoms, grid, f.dt, min_run=min_run) for i, (q, _) in enumerate(trajs)]
    T = transition_counts([atom_sequence(lab) for lab in labels], K)
    samples = transition_samples(trajs, labels, f.dt)
    keys = sorted(k for k, lst in samples.items() if T[k] >= f.min_support)
    if not keys:  # too little data for the support threshold: keep every transition
        keys = sorted(samples)
    if not keys:
        raise NoPatternError(f"fit: no motion pattern in {[s.name for s in scenes]} ({len(trajs)} trajectories, "
                             f"{K} atoms): too few moving walkers; add data or lower min_run_s / min_support")
    d = trajs[0][1].shape[1]
    bounds = ([POSITION_LENGTH_BOUNDS] * 2 + [(0.2, 20.0)] * (2 if f.use_signal else 0)
              + [(0.5, 10.0)] * (2 if f.use_curb_distance else 0))
    init = [2.0, 2.0] + [1.0] * (2 if f.use_signal else 0) + [2.0] * (2 if f.use_curb_distance else 0)
    fields, positions = [], []
    keep_still = f.use_signal if f.keep_stationary is None else f.keep_stationary
    for n, key in enumerate(keys):
        pairs = samples.pop(key)  # (the velocities go once no pattern holds them: memory)
        Z = np.concatenate([s[0] for s in pairs])
        V = np.concatenate([s[1] for s in pairs])
        positions.append([s[0] for s in pairs])  # views: concatenated one pattern at a time for the density
        del pairs
        if not keep_still:  # [ours] without context the mean of "wait" and "go" is neither
            moving = np.linalg.norm(V, axis=1) > MOVING_SPEED
            if moving.sum() >= 5:
                Z, V = Z[moving], V[moving]
        fields.append(fit_flow_field(Z, V, max_points=f.max_points, length_bounds=bounds[:d],
                                     initial_length=init[:d], optimise=f.gp_optimise,
                                     noise_floor=f.gp_noise_floor, seed=f.seed + n))
    del samples  # the transitions below min_support
    counts = np.array([T[k] for k in keys], float)
    patterns = np.array(keys, dtype=int).reshape(-1, 2)
    stack = FlowFieldStack.from_fields(fields)
    density = None
    if f.density_bandwidth > 0:
        cell = max(f.density_cell, float(np.max(hi - lo)) / 600.0)  # bounded memory on wide scenes
        lazy = cast("list[np.ndarray]", _Positions(positions))  # (fit only takes its len and iterates it)
        density = PositionDensity.fit(lazy, lo, hi, bandwidth=f.density_bandwidth, cell=cell)
    del positions  # fit-time only: every pattern's training positions
    out = FittedPatterns(grid=grid, atoms=res.atoms, transitions=T, patterns=patterns,
                         log_prior=np.log(counts / counts.sum()), fields=stack,
                         field_report=hyperparameter_report(stack, bounds[:d], f.gp_noise_floor) if f.gp_optimise
                         else {}, density=density, exemplars=None, successors=successors(patterns, T),
                         n_skipped_stationary=n_still, n_train_trajectories=len(trajs), objective=res.objective,
                         trajs=trajs, visits=visits)
    if f.path_mode == "exemplar":
        H = int(round(f.horizon_s / f.dt))
        stride = max(1, int(round(EXEMPLAR_STRIDE_S / f.dt)))
        index = {k: i for i, k in enumerate(keys)}
        ex_X, ex_F, ex_pat, out.ex_traj, out.ex_end = exemplar_windows(
            trajs, labels, index, exemplar_offsets(f.dt), H, stride, max_per_pattern=f.exemplar_max,
            seed=f.seed, tails=[v[0] for v in visits])
        out.exemplars = exemplar_bank(ex_X, ex_F, ex_pat, len(patterns), f.exemplar_k, f.exemplar_align, f.dt,
                                      traj=out.ex_traj)
    return out


def fit_cv_weight(fit: FittedPatterns, m: PatternModel, s: PredictSettings, *,
                  n_max: int = CV_WEIGHT_WINDOWS, seed: int = 0) -> float:
    """Weight of the constant-velocity path in the mixture [ours]: the maximum-likelihood mixing
    weight (EM) of "model" and "constant velocity" for the true positions 1, 3 and 5 s ahead
    (:func:`tasnsc.evaluation.metrics.mixture_nll`'s spreads) on up to ``n_max`` training windows,
    each predicted by ``m`` without its own trajectory's futures (:data:`CV_WEIGHT_WINDOWS`: the
    estimate's spread over window draws is a quarter of 500 windows'). A scene where the learned
    futures do not carry over between walkers gets a heavy constant-velocity path; one where they
    do, a light one. 0 without exemplar windows.
    """
    if fit.ex_end is None or fit.ex_traj is None:
        return 0.0
    trajs, visits, ex_traj, ex_end = fit.trajs, fit.visits, fit.ex_traj, fit.ex_end
    H = s.steps
    back = int(exemplar_offsets(s.dt)[0])
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(len(ex_end), min(n_max, len(ex_end)), replace=False))
    qwin: list[np.ndarray] = []
    futures: list[np.ndarray] = []
    sin_a, sig, traj = [], [], []
    i_q, q = -1, np.zeros((0, 2))
    for j in pick:  # sorted: the windows of one trajectory come together
        i, e = int(ex_traj[j]), int(ex_end[j])
        if i != i_q:
            i_q, q = i, with_tail(trajs[i][0], visits[i][0])
        qwin.append(q[e - back:e + 1])
        futures.append(q[e + 1:e + 1 + H])
        sin_a.append(visits[i][1])
        sig.append(None if visits[i][2] is None else visits[i][2][e])
        traj.append(i)
    if not qwin:
        return 0.0
    pm_all, pc_all = [], []
    for c in range(0, len(qwin), CV_WEIGHT_CHUNK):  # in chunks: the neighbour distances stay small
        part = slice(c, c + CV_WEIGHT_CHUNK)
        wins = length_groups(qwin[part])  # all of one length (the exemplar description's)
        n = len(qwin[part])
        standing, cv = standing_and_cv(wins, n, s.dt, s.horizon_s)
        paths, weights, owner, fallback = predict_in_frame(
            m, s, wins, np.array(sin_a[part]), None if not s.use_signal else np.array(sig[part], float), standing,
            exclude=np.array(traj[part]))
        pm, pc = expert_densities(paths, weights, owner, cv, np.stack(futures[part]), s.dt)
        ok = np.tile(~fallback, len(pm) // n)
        pm_all.append(pm[ok])
        pc_all.append(pc[ok])
    return em_mixing_weight(np.concatenate(pm_all), np.concatenate(pc_all))
