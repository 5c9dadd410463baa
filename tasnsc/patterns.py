"""The pattern predictors: ``ASNSC`` (scene frame) and ``TASNSC`` (curbside frames).

Fitting: training trajectories (:mod:`tasnsc.training`) -> ASNSC motion primitives
(:mod:`tasnsc.asnsc`) -> one GP flow field per transition pattern (:mod:`tasnsc.gp`) and a
position density per pattern. Prediction: pattern weights (:func:`tasnsc.scoring.pattern_log_weights`)
-> paths (:func:`tasnsc.rollout.integrate`) -> world frame. Coverage [ours, on by default]: a
walker who stands, or who is outside the region of interest or where no pattern has data,
gets the constant-velocity path, marked ``fallback`` (``coverage=False``: the published method).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from numbers import Integral, Real
from typing import cast

import numpy as np
from numpy.typing import ArrayLike
from sklearn.utils._param_validation import Interval, StrOptions

from . import asnsc
from .baselines import POSITIVE_S, extrapolate_batch
from .calibration import em_mixing_weight, expert_densities
from .frame import IDENTITY, CurbsideFrame, FrameStack
from .gp import (
    FlowFieldStack,
    FlowGrid,
    NoPatternError,
    fit_flow_field,
    hyperparameter_report,
    single_thread_blas,
)
from .predictor import (
    MOVING_SPEED,
    Prediction,
    Predictor,
    as_scene_list,
    check_roi,
    observed_speeds,
    with_defaults,
)
from .rollout import ALIGN_MODES, ExemplarBank, concat, integrate
from .scene import Corner, Scene
from .scoring import PositionDensity, pattern_log_weights, window_points
from .training import (
    corner_visits,
    default_roi,
    exemplar_windows,
    transition_samples,
    window_features,
    window_offsets,
    with_tail,
)

PATH_MODES = ("exemplar", "flow")
#: GP length-scale range over position (m): up to the size of a corner's region, so that a flow
#: that is constant along an arm is not held at an arbitrary bound
POSITION_LENGTH_BOUNDS = (0.5, 30.0)
POSITIVE = Interval(Real, 0, None, closed="neither")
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


def length_groups(windows: Sequence[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Windows ``(n_i, 2)`` grouped by length, in order of first appearance: ``[(indices, (s, n, 2)), ...]``."""
    by_len: dict[int, list[int]] = {}
    for s, q in enumerate(windows):
        by_len.setdefault(len(q), []).append(s)
    if len(by_len) == 1:
        return [(np.arange(len(windows)), np.stack(windows))]
    return [(np.array(m), np.stack([windows[s] for s in m])) for m in by_len.values()]


@lru_cache(maxsize=64)
def _density_index(n: int, stride: int) -> np.ndarray:
    """Samples of a window of ``n`` scored by the position density: every ``stride`` back from the last."""
    return np.arange(n - 1, -1, -stride)[::-1]


class _PatternPredictor(Predictor):
    """ASNSC motion primitives + GP motion patterns, in a scene frame or in curbside frames.

    Parameters (keyword-only; ranges in ``_parameter_constraints``): dictionary ``n_atoms``,
    sparsity ``lam``, raster ``cell`` (m) and ``blur``, ``max_iter``; the curbside region of
    interest ``roi`` ``(lo, hi)`` (m, None: from the data); patterns need ``min_support``
    transitions and segments of ``min_run_s``; GP flows on at most ``max_points`` inputs
    (``gp_optimise``, ``gp_noise_floor``); scoring by ``likelihood_weight``, ``lik_stride_s``,
    ``density_stride_s``, ``density_bandwidth`` / ``density_cell`` (m); paths: ``max_paths``
    above ``min_weight``, ``path_mode`` (``"exemplar"`` or ``"flow"``), ``exemplar_k`` neighbours
    among at most ``exemplar_max`` windows per pattern, fitted to the walker by ``exemplar_align``
    (``"none"``, ``"pace"``, ``"heading"``); ``cv_weight``, the weight of a constant-velocity path
    in the mixture (``"auto"``: fitted by held-out likelihood on the training windows),
    ``support_threshold``, ``flow_grid_cell`` (m, 0: exact), ``keep_speed``, ``keep_stationary``;
    coverage fallback ``coverage`` where no pattern has at least ``coverage_log_density`` at the
    walker's last position (and, with ``coverage_mass`` < 1, where it is inside no pattern's
    highest-density region of that share); context ``use_signal`` and
    ``use_curb_distance``; ``horizon_s`` and ``dt`` (s); ``seed``.
    """

    frame_mode = "scene"
    #: values of parameters added since the model file format was fixed, for files that lack them
    #: (their predictions stay as they were)
    _legacy_params = {"exemplar_align": "none", "cv_weight": 0.0, "coverage_mass": 1.0}
    _parameter_constraints: dict = {
        "n_atoms": [Interval(Integral, 1, None, closed="left")],
        "lam": [Interval(Real, 0, None, closed="left")],
        "cell": [POSITIVE],
        "roi": [None, "array-like"],
        "blur": [Interval(Real, 0, None, closed="left")],
        "min_support": [Interval(Integral, 0, None, closed="left")],
        "min_run_s": [Interval(Real, 0, None, closed="left")],
        "max_points": [Interval(Integral, 1, None, closed="left")],
        "gp_optimise": ["boolean"],
        "gp_noise_floor": [POSITIVE],
        "likelihood_weight": [Interval(Real, 0, None, closed="left")],
        "lik_stride_s": [POSITIVE_S],
        "density_stride_s": [POSITIVE_S],
        "max_paths": [Interval(Integral, 1, None, closed="left")],
        "min_weight": [Interval(Real, 0, 1, closed="both")],
        "support_threshold": [Interval(Real, 0, 1, closed="both")],
        "density_bandwidth": [Interval(Real, 0, None, closed="left")],
        "density_cell": [POSITIVE],
        "coverage": ["boolean"],
        "coverage_log_density": [Real],
        "coverage_mass": [Interval(Real, 0, 1, closed="right")],
        "keep_speed": ["boolean"],
        "path_mode": [StrOptions(set(PATH_MODES))],
        "exemplar_k": [Interval(Integral, 1, None, closed="left")],
        "exemplar_max": [Interval(Integral, 1, None, closed="left")],
        "exemplar_align": [StrOptions(set(ALIGN_MODES))],
        "cv_weight": [StrOptions({"auto"}), Interval(Real, 0, 1, closed="both")],
        "flow_grid_cell": [Interval(Real, 0, None, closed="left")],
        "keep_stationary": ["boolean", None],
        "horizon_s": [POSITIVE_S],
        "dt": [POSITIVE_S],
        "use_signal": ["boolean"],
        "use_curb_distance": ["boolean"],
        "max_iter": [Interval(Integral, 1, None, closed="left")],
        "seed": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, *, n_atoms: int = 12, lam: float = 0.05, cell: float = 1.0, roi=None,
                 blur: float = 1.0, min_support: int = 3, min_run_s: float = 1.0, max_points: int = 60,
                 gp_optimise: bool = True, gp_noise_floor: float = 1e-4, likelihood_weight: float = 3.0,
                 lik_stride_s: float = 0.6, density_stride_s: float = 0.2,
                 max_paths: int = 6, min_weight: float = 0.01, support_threshold: float = 0.1,
                 density_bandwidth: float = 0.2, density_cell: float = 0.2, coverage: bool = True,
                 coverage_log_density: float = -9.0, coverage_mass: float = 1.0, keep_speed: bool = True,
                 path_mode: str = "exemplar",
                 exemplar_k: int = 12, exemplar_max: int = 20000, exemplar_align: str = "heading",
                 cv_weight: float | str = "auto", flow_grid_cell: float = 0.25,
                 keep_stationary: bool | None = None,
                 horizon_s: float = 5.0, dt: float = 0.1, use_signal: bool = False,
                 use_curb_distance: bool = False, max_iter: int = 30, seed: int = 0):
        self.n_atoms = n_atoms
        self.lam = lam
        self.cell = cell
        self.roi = roi
        self.blur = blur
        self.min_support = min_support
        self.min_run_s = min_run_s
        self.max_points = max_points
        self.gp_optimise = gp_optimise
        self.gp_noise_floor = gp_noise_floor
        self.likelihood_weight = likelihood_weight
        self.lik_stride_s = lik_stride_s
        self.density_stride_s = density_stride_s
        self.max_paths = max_paths
        self.min_weight = min_weight
        self.support_threshold = support_threshold
        self.density_bandwidth = density_bandwidth
        self.density_cell = density_cell
        self.coverage = coverage
        self.coverage_log_density = coverage_log_density
        self.coverage_mass = coverage_mass
        self.keep_speed = keep_speed
        self.path_mode = path_mode
        self.exemplar_k = exemplar_k
        self.exemplar_max = exemplar_max
        self.exemplar_align = exemplar_align
        self.cv_weight = cv_weight
        self.flow_grid_cell = flow_grid_cell
        self.keep_stationary = keep_stationary
        self.horizon_s = horizon_s
        self.dt = dt
        self.use_signal = use_signal
        self.use_curb_distance = use_curb_distance
        self.max_iter = max_iter
        self.seed = seed

    def _check_params(self) -> None:
        """The declared constraints, then what they cannot say (ValueError naming the parameter)."""
        self._validate_params()
        check_roi(type(self).__name__, self.roi)
        if self.frame_mode == "scene":
            for k in ("use_signal", "use_curb_distance"):
                if getattr(self, k):
                    raise ValueError(f"{type(self).__name__}: {k}={getattr(self, k)!r} is not supported (the "
                                     "scene-frame baseline has no signal or curb context); expected False, or use "
                                     "TASNSC for context")

    # -- features ------------------------------------------------------------------------------
    def _frame(self, corner: Corner | None) -> CurbsideFrame:
        if self.frame_mode == "scene":
            return IDENTITY
        if corner is None:
            raise ValueError(f"{type(self).__name__}.predict: a corner is required (curbside frames)")
        return corner.frame

    def _features(self, q: np.ndarray, sin_a, signal: np.ndarray | None) -> np.ndarray:
        """GP inputs ``(..., d)``: position, then walk signals (2), then curb distances (2).

        ``sin_a`` (sine of the corner angle) and ``signal`` broadcast against ``q[..., :1]``.
        """
        if not (self.use_signal or self.use_curb_distance):
            return q
        parts = [q]
        if self.use_signal:
            s = np.zeros(q.shape[:-1] + (2,)) if signal is None else np.broadcast_to(signal, q.shape[:-1] + (2,))
            parts.append(s)
        if self.use_curb_distance:
            sa = np.asarray(sin_a, float)
            sa = sa[..., None] if sa.ndim == q.ndim - 1 else sa
            parts.append(np.abs(q[..., ::-1]) * sa)
        return np.concatenate(parts, axis=-1)

    def _roi(self, scenes: list[Scene]) -> tuple[float, float]:
        if self.roi is not None:
            return float(self.roi[0]), float(self.roi[1])
        return default_roi(scenes)

    def _trajectories(self, scenes: list[Scene], roi,
                      visits: list | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Training trajectories in the learning frame with their GP inputs: ``[(q, z), ...]``.

        ``visits``: a list to receive, per trajectory, ``(tail, sin_a, signal)``: where its walker
        went next (up to one horizon of positions after it left the region, same frame; exemplar
        futures are then not only those of walkers who stayed inside [ours]), the sine of its
        corner's angle and its walk signals (``(n, 2)`` or None).
        """
        out = []
        min_len = max(3, int(round(2.0 / self.dt)))
        H = int(round(self.horizon_s / self.dt))
        for sc in scenes:
            tracks = sc.resampled_tracks(self.dt)  # one at a time: no resampled table (the signals are sc's)
            if self.frame_mode == "scene":
                xys = [tr.xy for tr in tracks]
                out += [(xy, xy) for xy in xys]  # no context in the scene frame: z is q
                if visits is not None:
                    visits += [(np.zeros((0, 2)), 1.0, None)] * len(xys)
                continue
            for tr, corner, a, b, q in corner_visits(sc, roi, min_len, tracks):
                sig = sc.walk_signal(corner, tr.t[a:b]) if self.use_signal else None
                qv = q[a:b]  # GP inputs: with context, the features; else the positions themselves (no copy)
                contextual = self.use_signal or self.use_curb_distance
                out.append((qv, self._features(qv, np.sin(corner.frame.alpha), sig) if contextual else qv))
                if visits is not None:
                    visits.append((q[b:b + H].copy(), float(np.sin(corner.frame.alpha)), sig))
        return out

    # -- fitting -------------------------------------------------------------------------------
    def _exemplar_offsets(self) -> np.ndarray:
        return window_offsets(EXEMPLAR_OBS_S, EXEMPLAR_SAMPLE_S, self.dt)

    def fit(self, scenes) -> _PatternPredictor:
        """Learn the motion primitives and patterns of one scene or a list of scenes; returns ``self``."""
        with single_thread_blas():  # the fit's products are small (see gp.single_thread_blas)
            return self._fit(scenes)

    def _fit(self, scenes) -> _PatternPredictor:
        self._check_params()
        scenes = as_scene_list(scenes)
        roi = self._roi(scenes)
        visits: list = []
        trajs = self._trajectories(scenes, roi, visits)
        if len(trajs) < 3:
            raise ValueError(f"fit: found {len(trajs)} training trajectories in {[s.name for s in scenes]}; "
                             "expected at least 3")
        if self.frame_mode == "scene":
            allq = np.concatenate([q for q, _ in trajs])
            grid = asnsc.robust_grid(allq, self.cell, pad=2.0)  # one outlier cannot stretch the raster
            lo = np.array([grid.x0, grid.y0])
            hi = np.array([grid.x0 + grid.nx * grid.cell, grid.y0 + grid.ny * grid.cell])
        else:
            lo, hi = np.array((roi[0],) * 2), np.array((roi[1],) * 2)
            grid = asnsc.Grid.covering(lo, hi, self.cell)
        X, cells = asnsc.raster_matrix([q for q, _ in trajs], grid, self.dt, blur=self.blur)
        used = asnsc.row_norms_squared(X) > 0
        if not used.all():  # (a row selection copies the matrix: only when there is something to drop)
            trajs = [t for t, u in zip(trajs, used) if u]
            visits = [t for t, u in zip(visits, used) if u]
            X = X[used]
        self.n_skipped_stationary_ = int((~used).sum())
        if len(trajs) < 3:
            raise ValueError(f"fit: {len(trajs)} moving training trajectories in {[s.name for s in scenes]} "
                             f"({self.n_skipped_stationary_} stationary ones skipped); expected at least 3")
        res = asnsc.learn_dictionary(X, self.n_atoms, self.lam, len(cells), max_iter=self.max_iter, seed=self.seed)
        del X
        res.atoms = asnsc.expand_atoms(res.atoms, cells, grid.n_cells)
        K = len(res.atoms)
        min_run = max(1, int(round(self.min_run_s / self.dt)))
        labels = [asnsc.segment(q, res.codes[i], res.atoms, grid, self.dt, min_run=min_run)
                  for i, (q, _) in enumerate(trajs)]
        T = asnsc.transition_counts([asnsc.atom_sequence(lab) for lab in labels], K)
        samples = transition_samples(trajs, labels, self.dt)
        keys = sorted(k for k, lst in samples.items() if T[k] >= self.min_support)
        if not keys:  # too little data for the support threshold: keep every transition
            keys = sorted(samples)
        if not keys:
            raise NoPatternError(f"fit: no motion pattern in {[s.name for s in scenes]} ({len(trajs)} trajectories, "
                             f"{K} atoms): too few moving walkers; add data or lower min_run_s / min_support")
        d = trajs[0][1].shape[1]
        bounds = ([POSITION_LENGTH_BOUNDS] * 2 + [(0.2, 20.0)] * (2 if self.use_signal else 0)
                  + [(0.5, 10.0)] * (2 if self.use_curb_distance else 0))
        init = [2.0, 2.0] + [1.0] * (2 if self.use_signal else 0) + [2.0] * (2 if self.use_curb_distance else 0)
        fields, positions = [], []
        keep_still = self.use_signal if self.keep_stationary is None else self.keep_stationary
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
            fields.append(fit_flow_field(Z, V, max_points=self.max_points, length_bounds=bounds[:d],
                                         initial_length=init[:d], optimise=self.gp_optimise,
                                         noise_floor=self.gp_noise_floor, seed=self.seed + n))
        del samples  # the transitions below min_support
        counts = np.array([T[k] for k in keys], float)
        self.roi_ = roi
        self.grid_ = grid
        self.atoms_ = res.atoms
        self.transitions_ = T
        self.patterns_ = np.array(keys, dtype=int).reshape(-1, 2)
        self.log_prior_ = np.log(counts / counts.sum())
        self.fields_ = FlowFieldStack.from_fields(fields)
        self.field_report_ = (hyperparameter_report(self.fields_, bounds[:d], self.gp_noise_floor)
                              if self.gp_optimise else {})
        self.density_ = None
        if self.density_bandwidth > 0:
            cell = max(self.density_cell, float(np.max(hi - lo)) / 600.0)  # bounded memory on wide scenes
            lazy = cast("list[np.ndarray]", _Positions(positions))  # (fit only takes its len and iterates it)
            self.density_ = PositionDensity.fit(lazy, lo, hi, bandwidth=self.density_bandwidth, cell=cell)
        del positions  # fit-time only: every pattern's training positions
        self.exemplars_ = None
        if self.path_mode == "exemplar":
            H = int(round(self.horizon_s / self.dt))
            stride = max(1, int(round(EXEMPLAR_STRIDE_S / self.dt)))
            index = {k: i for i, k in enumerate(keys)}
            ex_X, ex_F, ex_pat, ex_traj, ex_end = exemplar_windows(
                trajs, labels, index, self._exemplar_offsets(), H, stride, max_per_pattern=self.exemplar_max,
                seed=self.seed, tails=[v[0] for v in visits])
            self.exemplars_ = self._bank(ex_X, ex_F, ex_pat, traj=ex_traj)
        del labels  # the segmentations: no longer needed (memory)
        self.n_train_trajectories_ = len(trajs)
        self.objective_ = res.objective
        self._build_successors()
        self._table: FlowGrid | None = None
        self._flow_table(prebuild=self.exemplars_ is None)
        self.fitted_ = True
        self.cv_weight_ = 0.0
        self.calibration_ = None  # (a refit forgets an earlier calibration, tasnsc.calibration)
        if self.cv_weight == "auto":
            if self.exemplars_ is not None:
                self.cv_weight_ = self._fit_cv_weight(trajs, visits, ex_traj, ex_end)
        else:
            self.cv_weight_ = float(self.cv_weight)
        if self.exemplars_ is not None:
            self.exemplars_._traj = None  # fit-time only
        return self

    def _bank(self, X, F, pat, traj=None) -> ExemplarBank:
        return ExemplarBank(X, F, pat, self._exemplar_offsets(), len(self.patterns_), k=self.exemplar_k,
                            align=self.exemplar_align, dt=self.dt, traj=traj)

    def _fit_cv_weight(self, trajs, visits, ex_traj, ex_end, n_max: int = CV_WEIGHT_WINDOWS) -> float:
        """Weight of the constant-velocity path in the mixture [ours]: the maximum-likelihood mixing
        weight (EM) of "model" and "constant velocity" for the true positions 1, 3 and 5 s ahead
        (:func:`tasnsc.metrics.mixture_nll`'s spreads) on up to ``n_max`` training windows, each
        predicted without its own trajectory's futures (:data:`CV_WEIGHT_WINDOWS`: the estimate's
        spread over window draws is a quarter of 500 windows'). A scene where the learned futures do not
        carry over between walkers gets a heavy constant-velocity path; one where they do, a light one.
        """
        H = int(round(self.horizon_s / self.dt))
        back = int(self._exemplar_offsets()[0])
        rng = np.random.default_rng(self.seed)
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
            standing, cv = self._standing_and_cv(wins, n)
            paths, weights, owner, fallback = self._predict_curb(
                wins, np.array(sin_a[part]), None if not self.use_signal else np.array(sig[part], float), standing,
                exclude=np.array(traj[part]))
            pm, pc = expert_densities(paths, weights, owner, cv, np.stack(futures[part]), self.dt)
            ok = np.tile(~fallback, len(pm) // n)
            pm_all.append(pm[ok])
            pc_all.append(pc[ok])
        return em_mixing_weight(np.concatenate(pm_all), np.concatenate(pc_all))

    def _build_successors(self):
        """For each pattern (i -> j), the patterns (j -> k), k != j, and their probabilities."""
        pats = self.patterns_
        T = self.transitions_
        self.successors_ = []
        for i, j in pats:
            nxt = [] if i == j else [b for b, (a, c) in enumerate(pats) if a == j and c != j]
            w = np.array([T[pats[b][0], pats[b][1]] for b in nxt], float)
            self.successors_.append((np.array(nxt, int), w / w.sum() if len(w) else w))

    # -- prediction ----------------------------------------------------------------------------
    def predict_batch(self, obs_list: Sequence[ArrayLike], corners: Sequence[Corner | None] | None = None,
                      signals: Sequence[ArrayLike | None] | None = None) -> list[Prediction]:
        """Predict for many walkers at once. ``obs_list``: windows ``(n_obs, 2)`` at ``dt``."""
        self._check_fitted()
        S = len(obs_list)
        if S == 0:
            return []
        corner_list: list[Corner | None] = [None] * S if corners is None else list(corners)
        frames, fi = self._frame_stack(corner_list)
        obs = [np.asarray(o, float) for o in obs_list]
        sig = None
        if self.use_signal:
            sig = np.array([np.zeros(2) if signals is None or signals[s] is None else np.asarray(signals[s], float)
                            for s in range(S)])
        # walkers whose windows have one length are handled together (world -> learning frame,
        # speeds, constant-velocity paths), with the same arithmetic as one by one
        H = int(round(self.horizon_s / self.dt))
        groups = length_groups(obs)
        standing, cv = self._standing_and_cv(groups, S)
        wins = [(members, frames.to_curb(o, fi[members])) for members, o in groups]
        paths, weights, owner, fallback = self._predict_curb(wins, frames.sin_alpha[fi], sig, standing)
        # per walker: the max_paths heaviest paths (in order), back in the world frame, renormalised
        srt = np.lexsort((-weights, owner))
        owner = owner[srt]
        bounds = np.searchsorted(owner, np.arange(S + 1))
        rank = np.arange(len(owner)) - bounds[owner]
        top = rank < self.max_paths
        srt, owner, rank = srt[top], owner[top], rank[top]
        world = frames.to_world(paths[srt], fi[owner])
        weights = weights[srt]
        n_paths = np.minimum(bounds[1:] - bounds[:-1], self.max_paths)
        has = n_paths > 0  # walkers that do not fall back (each has a path)
        padded = np.zeros((S, self.max_paths))  # row sums of the zero-padded weights: bit for bit each slice's sum
        padded[owner, rank] = weights
        total = padded.sum(axis=1)
        w_cv = getattr(self, "cv_weight_", 0.0)
        weights = weights / total[owner]
        extra = int(w_cv > 0)  # [ours] constant velocity as one more expert of the mixture
        size = n_paths + extra * has
        ends = np.cumsum(size)
        starts = ends - size
        all_p = np.empty((int(ends[-1]), H, 2))
        all_w = np.empty(int(ends[-1]))
        dest = starts[owner] + rank
        all_p[dest] = world
        if extra:
            all_w[dest] = weights * (1.0 - w_cv)
            cv_rows = ends[has] - 1
            all_p[cv_rows] = cv[has]
            all_w[cv_rows] = w_cv
        else:
            all_w[dest] = weights
        out = []
        for s in range(S):
            if fallback[s] or not has[s]:
                out.append(Prediction(cv[s:s + 1], np.ones(1), fallback=True))
            else:
                out.append(Prediction(all_p[starts[s]:ends[s]], all_w[starts[s]:ends[s]]))
        return out

    def _standing_and_cv(self, groups: list[tuple[np.ndarray, np.ndarray]], S: int) -> tuple[np.ndarray, np.ndarray]:
        """Which of ``S`` walkers stand (under ``MOVING_SPEED``) and their constant-velocity paths
        ``(S, H, 2)``, from their windows grouped by length (:func:`length_groups`; any frame, the
        map between frames being affine).
        """
        standing = np.empty(S, bool)
        cv = np.empty((S, int(round(self.horizon_s / self.dt)), 2))
        for members, q in groups:
            standing[members] = observed_speeds(q, self.dt) < MOVING_SPEED
            cv[members] = extrapolate_batch(q, self.horizon_s, self.dt)
        return standing, cv

    def _frame_stack(self, corners: list[Corner | None]) -> tuple[FrameStack, np.ndarray]:
        """The distinct frames of ``corners`` stacked (kept for the next call with the same ones) and
        each walker's row in the stack.
        """
        rows: dict[CurbsideFrame, int] = {}
        fi = np.array([rows.setdefault(self._frame(c), len(rows)) for c in corners])
        key = tuple(rows)
        cache = self.__dict__.setdefault("_frame_stacks", {})
        stack = cache.get(key)
        if stack is None:
            if len(cache) >= 64:
                cache.clear()
            stack = cache[key] = FrameStack.of(key)
        return stack, fi

    def _predict_curb(self, wins: list[tuple[np.ndarray, np.ndarray]], sin_a: np.ndarray, sig: np.ndarray | None,
                      standing: np.ndarray, *, exclude: np.ndarray | None = None):
        """Prediction in the learning frame: paths ``(m, H, 2)``, weights and owners (walker index)
        of the windows ``wins`` (learning frame, :func:`length_groups`: walker indices and their
        windows of one length, stacked), and which walkers fall back (their paths are unused).

        ``exclude``: per walker, a training trajectory not to take exemplar futures from.
        """
        S = len(sin_a)
        stride = max(1, int(round(self.lik_stride_s / self.dt)))
        dstride = max(1, int(round(self.density_stride_s / self.dt)))
        ps, pcounts = [], []
        zs, vs, counts = [], [], []
        last_q = np.empty((S, 2))
        for members, q in wins:  # walkers with equal windows are scored together
            last_q[members] = q[:, -1]
            pts, vel = window_points(q, stride, self.dt)
            z = self._features(pts, sin_a[members][:, None], None if sig is None else sig[members][:, None, :])
            zs.append(z.reshape(-1, z.shape[-1]))
            vs.append(vel.reshape(-1, 2))
            counts.append(np.full(len(members), pts.shape[1]))
            didx = _density_index(q.shape[1], dstride)
            ps.append(q[:, didx].reshape(-1, 2))
            pcounts.append(np.full(len(members), len(didx)))
        rows = np.concatenate([m for m, _ in wins])
        w = np.empty((S, len(self.log_prior_)))
        support = np.empty(S)
        w[rows], support[rows] = pattern_log_weights(self.fields_, self.density_, self.log_prior_,
                                                       concat(zs), concat(vs), concat(counts),
                                                       self.likelihood_weight, concat(ps), concat(pcounts),
                                                       self._coverage_levels())
        fallback = np.zeros(S, bool)
        if self.coverage:
            fallback = standing | (support < 0.0)
            if self.frame_mode == "curbside":
                fallback |= ((last_q < self.roi_[0]) | (last_q > self.roi_[1])).any(axis=1)
        k = min(self.max_paths, w.shape[1])
        top = np.argsort(-w, axis=1)[:, :k]  # (S, k)
        wk = w[np.arange(S)[:, None], top]
        keep = wk >= self.min_weight
        keep[:, 0] = True
        keep &= ~fallback[:, None]
        wk = np.where(keep, wk, 0.0)
        wk /= np.maximum(wk.sum(axis=1, keepdims=True), 1e-300)
        owner = np.nonzero(keep)[0]
        paths, weights, owner = self._paths(top[keep], wk[keep], owner, wins, last_q, sin_a, sig, exclude)
        return paths, weights, owner, fallback

    def _coverage_levels(self) -> np.ndarray | float:
        """The log density ``(P,)`` a pattern needs at a walker's last position to cover it: at least
        ``coverage_log_density``, and inside the pattern's highest-density region holding
        ``coverage_mass`` of its training positions [ours].
        """
        if self.density_ is None:
            return self.coverage_log_density
        return np.maximum(self.density_.levels(self.coverage_mass), self.coverage_log_density)

    def _paths(self, pat, w, owner, wins, last_q, sin_a, sig, exclude=None):
        """Paths in the learning frame for (pattern, weight, owner) triples: exemplar paths where the
        pattern has exemplars, else (and with ``path_mode="flow"``) the integrated GP mean flow.
        """
        bank = self.exemplars_
        if bank is None or len(pat) == 0:
            return integrate(self, pat, w, owner, last_q, sin_a, sig, self._pace(wins, len(last_q)))
        feats = np.empty((len(last_q), bank.X.shape[1]))
        for members, q in wins:
            feats[members] = window_features(q, bank.offsets)
        got, missing = bank.paths(pat, w, owner, feats, last_q, exclude)
        if not len(missing):
            assert got is not None  # every pattern had exemplars
            return got
        parts = [] if got is None else [got]
        parts.append(integrate(self, pat[missing], w[missing], owner[missing], last_q, sin_a, sig,
                               self._pace(wins, len(last_q))))
        return tuple(np.concatenate(x) for x in zip(*parts))

    def _pace(self, wins, S: int) -> np.ndarray | None:
        """Each walker's speed in the learning frame, for the pace of its flow paths (``keep_speed``)."""
        if not self.keep_speed:
            return None
        speed = np.empty(S)
        for members, q in wins:
            speed[members] = observed_speeds(q, self.dt)
        return speed

    def _flow_table(self, prebuild: bool = True):
        """The tabulated mean flow (None when disabled or when inputs vary along a path).

        ``prebuild``: tabulate every pattern now; else each (pattern, context) table is built when
        a path first needs it (exemplar paths use the flow only for patterns without exemplars).
        """
        if self.flow_grid_cell <= 0 or self.use_curb_distance:
            return None
        table: FlowGrid | None = getattr(self, "_table", None)
        if table is None or table.stack is not self.fields_:
            table = FlowGrid(self.fields_, self.flow_grid_cell)
            self._table = table
            if not prebuild:
                return table
            if self.use_signal:  # tabulate the steady signal states up front
                combos = np.array([[a, b] for a in (0.0, 0.5, 1.0) for b in (0.0, 0.5, 1.0)])
                pats = np.repeat(np.arange(len(self.fields_)), len(combos))
                table.ids(pats, np.tile(combos, (len(self.fields_), 1)))
            else:
                table.ids(np.arange(len(self.fields_)), None)
        return table

    # -- persistence ---------------------------------------------------------------------------
    def _state(self):
        g = self.grid_
        f = self.fields_
        meta = {"grid": [g.x0, g.y0, g.cell, g.nx, g.ny], "n_train_trajectories": self.n_train_trajectories_,
                "roi": list(self.roi_), "cv_weight": self.cv_weight_}
        if getattr(self, "calibration_", None):  # the weight was refitted on a target site (tasnsc.calibration)
            meta["calibration"] = self.calibration_
        arrays = {"atoms": self.atoms_, "transitions": self.transitions_, "patterns": self.patterns_,
                  "log_prior": self.log_prior_, "f_X": f.X, "f_alpha": f.alpha, "f_Kinv": f.Kinv,
                  "f_inv_ls": f.inv_ls, "f_sf2": f.sf2, "f_sn2": f.sn2, "f_mu": f.mu, "f_n_points": f.n_points}
        if self.density_ is not None:
            meta["density"], arrays["density"] = self.density_.state()
        if self.exemplars_ is not None:
            arrays.update(ex_X=self.exemplars_.X, ex_F=self.exemplars_.F, ex_pat=self.exemplars_.pat)
        return meta, arrays

    def _set_state(self, meta, a):
        x0, y0, cell, nx, ny = meta["grid"]
        self.grid_ = asnsc.Grid(x0, y0, cell, int(nx), int(ny))
        self.n_train_trajectories_ = meta["n_train_trajectories"]
        self.roi_ = tuple(meta["roi"])
        self.atoms_, self.transitions_, self.patterns_ = a["atoms"], a["transitions"], a["patterns"]
        self.log_prior_ = a["log_prior"]
        self.fields_ = FlowFieldStack(a["f_X"], a["f_alpha"], a["f_Kinv"], a["f_inv_ls"], a["f_sf2"], a["f_sn2"],
                                      a["f_mu"], a["f_n_points"])
        self.density_ = PositionDensity.from_state(meta["density"], a["density"]) if "density" in meta else None
        self.exemplars_ = None
        if "ex_X" in a:
            self.exemplars_ = self._bank(a["ex_X"], a["ex_F"], a["ex_pat"])
        self.cv_weight_ = float(meta.get("cv_weight", 0.0))
        self.calibration_ = meta.get("calibration")
        self._build_successors()
        self._table = None
        self._flow_table(prebuild=self.exemplars_ is None)


class ASNSC(_PatternPredictor):
    """ASNSC baseline: primitives learned in the scene's own world frame, no curb knowledge.

    The parameters of :class:`TASNSC`, with ``n_atoms=24``; ``use_signal`` and
    ``use_curb_distance`` must stay False (``fit`` raises ValueError naming them otherwise).
    """

    name = "asnsc"
    frame_mode = "scene"

    __init__ = with_defaults(_PatternPredictor.__init__, n_atoms=24)


class TASNSC(_PatternPredictor):
    """TASNSC: primitives learned in curbside frames, all corners pooled; optional signal context."""

    name = "tasnsc"
    frame_mode = "curbside"
