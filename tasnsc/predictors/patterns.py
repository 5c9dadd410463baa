"""The pattern predictors: ``ASNSC`` (scene frame) and ``TASNSC`` (curbside frames), thin
scikit-learn shells over the plain functions of :mod:`tasnsc.learning`.

Fitting: :func:`tasnsc.learning.fitting.fit_patterns` (training trajectories -> ASNSC motion
primitives -> one GP flow field per transition pattern, a position density per pattern, exemplar
paths) and [ours] :func:`tasnsc.learning.fitting.fit_cv_weight`. Prediction:
:func:`tasnsc.learning.inference.predict_in_frame` (pattern weights, coverage, paths in the
learning frame) -> :func:`tasnsc.learning.inference.mixture` (world frame). Coverage [ours, on by
default]: a walker who stands, or who is outside the region of interest or where no pattern has
data, gets the constant-velocity path, marked ``fallback`` (``coverage=False``: the published
method). Each class has one learning frame (:mod:`tasnsc.learning.frames`).
"""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike
from sklearn.utils._param_validation import Interval, StrOptions

from ..curbside.frame import CurbsideFrame, FrameStack
from ..data.scene import Corner
from ..learning import asnsc
from ..learning.fitting import exemplar_bank, fit_cv_weight, fit_patterns, successors
from ..learning.flow_grid import FlowGrid
from ..learning.frames import CURBSIDE_FRAMES, SCENE_FRAME, SceneFrame
from ..learning.gp import FlowFieldStack, single_thread_blas
from ..learning.inference import flow_table, length_groups, mixture, predict_in_frame, standing_and_cv
from ..learning.rollout import ALIGN_MODES
from ..learning.scoring import PositionDensity
from ..learning.state import FitSettings, PatternModel, PredictSettings
from .base import ModelFileError, Prediction, Predictor, as_scene_list, check_roi, with_defaults
from .baselines import POSITIVE_S

PATH_MODES = ("exemplar", "flow")
#: the arrays of a pattern model file
PATTERN_ARRAYS = ("atoms", "transitions", "patterns", "log_prior", "f_X", "f_alpha", "f_Kinv", "f_inv_ls",
                  "f_sf2", "f_sn2", "f_mu", "f_n_points")
POSITIVE = Interval(Real, 0, None, closed="neither")
#: what a fit learns, kept as the attribute of the same name with a trailing ``_``
LEARNED = ("grid", "atoms", "transitions", "patterns", "log_prior", "fields", "field_report", "density", "exemplars",
           "successors", "n_skipped_stationary", "n_train_trajectories", "objective")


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

    #: the learning frame (:mod:`tasnsc.learning.frames`): each subclass names its own
    learning_frame: SceneFrame = SCENE_FRAME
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
        if not self.learning_frame.contextual:
            for k in ("use_signal", "use_curb_distance"):
                if getattr(self, k):
                    raise ValueError(f"{type(self).__name__}: {k}={getattr(self, k)!r} is not supported (the "
                                     "scene-frame baseline has no signal or curb context); expected False, or use "
                                     "TASNSC for context")

    def training_trajectories(self, scenes) -> list[tuple[np.ndarray, np.ndarray]]:
        """The training trajectories ``[(q, z), ...]`` a fit on ``scenes`` would start from (learning
        frame positions and GP inputs; see :meth:`tasnsc.learning.frames.CurbsideFrames.trajectories`).
        """
        scenes = as_scene_list(scenes)
        return self.learning_frame.trajectories(scenes, self.learning_frame.roi(scenes, self.roi), self.dt,
                                                self.horizon_s, self.use_signal, self.use_curb_distance)

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, scenes) -> _PatternPredictor:
        """Learn the motion primitives and patterns of one scene or a list of scenes; returns ``self``."""
        with single_thread_blas():  # the fit's products are small (see gp.single_thread_blas)
            self._check_params()
            scenes = as_scene_list(scenes)
            roi = self.learning_frame.roi(scenes, self.roi)
            fit = fit_patterns(self.learning_frame, scenes, roi, FitSettings.of(self))
            self.roi_ = roi
            for name in LEARNED:  # grid_, atoms_, transitions_, patterns_, ... (see FittedPatterns)
                setattr(self, name + "_", getattr(fit, name))
            self._table: FlowGrid | None = None
            self._flow_table(prebuild=self.exemplars_ is None)
            self.fitted_ = True
            self.cv_weight_ = 0.0
            self.calibration_ = None  # (a refit forgets an earlier calibration, tasnsc.predictors.calibration)
            if self.cv_weight == "auto":
                self.cv_weight_ = fit_cv_weight(fit, self._model(), PredictSettings.of(self), seed=self.seed)
            else:
                self.cv_weight_ = float(self.cv_weight)
            if self.exemplars_ is not None:
                self.exemplars_._traj = None  # fit-time only
            return self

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
        settings = PredictSettings.of(self)
        groups = length_groups(obs)
        standing, cv = standing_and_cv(groups, S, self.dt, self.horizon_s)
        wins = [(members, frames.to_curb(o, fi[members])) for members, o in groups]
        paths, weights, owner, fallback = predict_in_frame(self._model(), settings, wins, frames.sin_alpha[fi], sig,
                                                           standing)
        all_p, all_w, starts, ends, has = mixture(paths, weights, owner, cv, S, self.max_paths,
                                                  getattr(self, "cv_weight_", 0.0),
                                                  lambda p, who: frames.to_world(p, fi[who]))
        out = []
        for s in range(S):
            if fallback[s] or not has[s]:
                out.append(Prediction(cv[s:s + 1], np.ones(1), fallback=True))
            else:
                out.append(Prediction(all_p[starts[s]:ends[s]], all_w[starts[s]:ends[s]]))
        return out

    def _model(self) -> PatternModel:
        """The learned state a prediction reads (:class:`~tasnsc.learning.state.PatternModel`)."""
        return PatternModel(self.fields_, self._flow_table(), self.density_, self.log_prior_, self.exemplars_,
                            self.successors_, self.learning_frame.outside(self.roi_))

    def _frame_stack(self, corners: list[Corner | None]) -> tuple[FrameStack, np.ndarray]:
        """The distinct frames of ``corners`` stacked (kept for the next call with the same ones) and
        each walker's row in the stack.
        """
        rows: dict[CurbsideFrame, int] = {}
        frame, owner = self.learning_frame.frame, type(self).__name__
        fi = np.array([rows.setdefault(frame(c, owner), len(rows)) for c in corners])
        key = tuple(rows)
        cache = self.__dict__.setdefault("_frame_stacks", {})
        stack = cache.get(key)
        if stack is None:
            if len(cache) >= 64:
                cache.clear()
            stack = cache[key] = FrameStack.of(key)
        return stack, fi

    def _flow_table(self, prebuild: bool = True) -> FlowGrid | None:
        """The tabulated mean flow, kept until the flows change (None when disabled or when inputs
        vary along a path); see :func:`tasnsc.learning.inference.flow_table`.
        """
        if self.flow_grid_cell <= 0 or self.use_curb_distance:
            return None
        table: FlowGrid | None = getattr(self, "_table", None)
        if table is None or table.stack is not self.fields_:
            table = self._table = flow_table(self.fields_, self.flow_grid_cell, self.use_signal, prebuild)
        return table

    # -- persistence ---------------------------------------------------------------------------
    @classmethod
    def check_state(cls, path, params: dict, meta, a: dict) -> None:
        """The pattern file's state: primitives, patterns, GP flows, raster (``meta.grid``), and a
        raster that agrees with the class (curbside for TASNSC, the scene's extent for ASNSC).
        """
        name = cls.__name__
        missing = [k for k in PATTERN_ARRAYS if k not in a]
        if missing:
            raise ModelFileError(f"{path}: {name} model file lacks array(s) {missing}; the file is damaged or was "
                                 "edited; retrain with 'tasnsc train'")
        if not isinstance(meta, dict) or not isinstance(meta.get("grid"), list) or len(meta["grid"]) != 5:
            raise ModelFileError(f"{path}: header field 'meta.grid' is missing or not [x0, y0, cell, nx, ny]")
        try:
            x0, y0, cell, nx, ny = (float(v) for v in meta["grid"])
        except (TypeError, ValueError):
            raise ModelFileError(f"{path}: header field 'meta.grid' is {meta['grid']!r}; "
                                 "expected five numbers") from None
        if not (cell > 0 and nx >= 1 and ny >= 1 and np.isfinite([x0, y0]).all()):
            raise ModelFileError(f"{path}: header field 'meta.grid' is {meta['grid']!r}; "
                                 "expected cell > 0, nx, ny >= 1")
        K = len(a["atoms"])
        P = len(a["patterns"])
        d = 2 + 2 * bool(params.get("use_signal")) + 2 * bool(params.get("use_curb_distance"))
        shapes = {"atoms": (K, 3 * int(nx) * int(ny)), "transitions": (K, K), "patterns": (P, 2), "log_prior": (P,),
                  "f_inv_ls": (P, d), "f_sf2": (P,), "f_sn2": (P,), "f_mu": (P, 2), "f_n_points": (P,)}
        n = a["f_X"].shape[1] if a["f_X"].ndim == 3 else -1
        shapes.update({"f_X": (P, n, d), "f_alpha": (P, n, 2), "f_Kinv": (P, n, n)})
        for k, want in shapes.items():
            if a[k].shape != want:
                raise ModelFileError(f"{path}: array {k!r} has shape {a[k].shape}; expected {want} from the header "
                                     f"and the other arrays (the file is damaged or was edited)")
            if a[k].dtype.kind not in "fiu" or not np.isfinite(a[k]).all():
                raise ModelFileError(f"{path}: array {k!r} holds non-finite or non-numeric values")
        if P == 0:
            raise ModelFileError(f"{path}: no motion patterns in the file; retrain with 'tasnsc train'")
        # TASNSC learns on a square curbside raster (x0 = y0, nx = ny, upper edge at the ROI's end);
        # ASNSC on the scene's own extents. A header class that contradicts the raster was edited.
        square = x0 == y0 and nx == ny
        roi_hi = float(params["roi"][1]) if params.get("roi") else 30.0
        curbside = square and abs(x0 + nx * cell - roi_hi) < cell
        if cls.learning_frame.curbside and not curbside:
            raise ModelFileError(f"{path}: header class TASNSC, but the raster {meta['grid']} is not a curbside ROI "
                                 "(it looks like an ASNSC file relabelled); retrain or restore the file")
        if not cls.learning_frame.curbside and curbside and (x0 < 0 < x0 + nx * cell) and params.get("roi") is None:
            raise ModelFileError(f"{path}: header class ASNSC, but the raster {meta['grid']} is a curbside ROI "
                                 "(it looks like a TASNSC file relabelled); retrain or restore the file")

    def _state(self):
        g = self.grid_
        f = self.fields_
        meta = {"grid": [g.x0, g.y0, g.cell, g.nx, g.ny], "n_train_trajectories": self.n_train_trajectories_,
                "roi": list(self.roi_), "cv_weight": self.cv_weight_}
        if getattr(self, "calibration_", None):  # the weight was refitted on a target site (predictors.calibration)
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
            self.exemplars_ = exemplar_bank(a["ex_X"], a["ex_F"], a["ex_pat"], len(self.patterns_), self.exemplar_k,
                                            self.exemplar_align, self.dt)
        self.cv_weight_ = float(meta.get("cv_weight", 0.0))
        self.calibration_ = meta.get("calibration")
        self.successors_ = successors(self.patterns_, self.transitions_)
        self._table = None
        self._flow_table(prebuild=self.exemplars_ is None)


class ASNSC(_PatternPredictor):
    """ASNSC baseline: primitives learned in the scene's own world frame, no curb knowledge.

    The parameters of :class:`TASNSC`, with ``n_atoms=24``; ``use_signal`` and
    ``use_curb_distance`` must stay False (``fit`` raises ValueError naming them otherwise).
    """

    name = "asnsc"
    learning_frame = SCENE_FRAME

    __init__ = with_defaults(_PatternPredictor.__init__, n_atoms=24)


class TASNSC(_PatternPredictor):
    """TASNSC: primitives learned in curbside frames, all corners pooled; optional signal context."""

    name = "tasnsc"
    learning_frame = CURBSIDE_FRAMES
