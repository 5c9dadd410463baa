"""Predictors with one interface: ``ASNSC``, ``TASNSC`` and ``ConstantVelocity``.

``fit(scenes) -> self``; ``predict(obs, corner, signal) -> Prediction`` with world-frame paths
``(k, H, 2)`` and weights ``(k,)`` summing to 1; ``predict_batch`` for many walkers at once;
``save(path)`` / :func:`load_model` with a versioned file format.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.exceptions import NotFittedError

from . import asnsc
from .frame import IDENTITY, CurbsideFrame
from .gp import FlowFieldStack, FlowGrid, fit_flow_field
from .scene import Corner, Scene

MODEL_FORMAT = "tasnsc-model"
MODEL_VERSION = 1


@dataclass
class Prediction:
    """Predicted paths ``(k, H, 2)`` (world frame, m, at the model's dt) with weights ``(k,)``.

    ``fallback`` is True when no learned pattern covers the walker and the model extrapolated
    its velocity instead."""

    paths: np.ndarray
    weights: np.ndarray
    fallback: bool = False

    @property
    def best(self) -> np.ndarray:
        return self.paths[int(np.argmax(self.weights))]


def _as_list(scenes) -> list[Scene]:
    if isinstance(scenes, Scene):
        return [scenes]
    scenes = list(scenes)
    if not scenes or not all(isinstance(s, Scene) for s in scenes):
        raise ValueError("fit: expected a Scene or a non-empty list of Scene objects")
    return scenes


class Predictor:
    """Common shell: parameters in ``__init__``, learned state ending in ``_``."""

    name = "predictor"
    _params: tuple[str, ...] = ()

    def get_params(self) -> dict:
        return {k: getattr(self, k) for k in self._params}

    def _check_fitted(self):
        if not getattr(self, "fitted_", False):
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet; call fit(scenes) first")

    def predict(self, obs, corner: Corner | None = None, signal=None) -> Prediction:
        """Predict from one observed window ``obs`` ``(n_obs, 2)`` (world, m, at ``dt``)."""
        return self.predict_batch([obs], [corner], None if signal is None else [signal])[0]

    def predict_batch(self, obs_list, corners, signals=None) -> list[Prediction]:
        raise NotImplementedError

    # -- persistence ---------------------------------------------------------------------------
    def _state(self) -> tuple[dict, dict]:
        return {}, {}

    def _set_state(self, meta: dict, arrays: dict) -> None:
        pass

    def save(self, path) -> Path:
        """Write the fitted model to ``path`` (``.npz``) atomically."""
        self._check_fitted()
        meta, arrays = self._state()
        header = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "class": type(self).__name__,
                  "params": self.get_params(), "meta": meta}
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
        os.close(fd)
        try:
            np.savez(tmp, __header__=np.array(json.dumps(header)), **arrays)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


def load_model(path) -> Predictor:
    """Load a model written by :meth:`Predictor.save`; refuses other formats and versions."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["__header__"]))
            arrays = {k: z[k] for k in z.files if k != "__header__"}
    except (ValueError, KeyError, OSError) as e:
        raise ValueError(f"{path}: not a {MODEL_FORMAT} file ({e})") from None
    if header.get("format") != MODEL_FORMAT:
        raise ValueError(f"{path}: format {header.get('format')!r}; expected {MODEL_FORMAT!r}")
    if header.get("version") != MODEL_VERSION:
        raise ValueError(f"{path}: model file version {header.get('version')}; this tasnsc reads version "
                         f"{MODEL_VERSION}. Retrain the model with this version (tasnsc train ...)")
    classes = {c.__name__: c for c in (ConstantVelocity, ASNSC, TASNSC)}
    cls = classes.get(header.get("class"))
    if cls is None:
        raise ValueError(f"{path}: unknown model class {header.get('class')!r}; expected one of {sorted(classes)}")
    model = cls(**header["params"])
    model._set_state(header["meta"], arrays)
    model.fitted_ = True
    return model


class ConstantVelocity(Predictor):
    """Extrapolates the mean velocity of the last ``window_s`` of the observation."""

    name = "cv"
    _params = ("horizon_s", "dt", "window_s")

    def __init__(self, horizon_s: float = 5.0, dt: float = 0.1, window_s: float = 1.0):
        self.horizon_s, self.dt, self.window_s = horizon_s, dt, window_s

    def fit(self, scenes=None) -> "ConstantVelocity":
        self.fitted_ = True
        return self

    def _check_fitted(self):  # nothing to learn: usable without fit
        pass

    def predict_batch(self, obs_list, corners=None, signals=None) -> list[Prediction]:
        self._check_fitted()
        H = int(round(self.horizon_s / self.dt))
        steps = np.arange(1, H + 1)[:, None] * self.dt
        out = []
        for obs in obs_list:
            obs = np.asarray(obs, float)
            n = min(len(obs) - 1, max(1, int(round(self.window_s / self.dt))))
            v = (obs[-1] - obs[-1 - n]) / (n * self.dt) if n > 0 else np.zeros(2)
            out.append(Prediction((obs[-1] + steps * v)[None], np.ones(1)))
        return out


class _PatternPredictor(Predictor):
    """ASNSC motion primitives + GP motion patterns, in a scene frame or in curbside frames."""

    frame_mode = "scene"
    _params = ("n_atoms", "lam", "cell", "roi", "blur", "min_support", "min_run_s", "max_points",
               "gp_optimise", "likelihood_weight", "lik_stride_s", "max_paths", "min_weight",
               "support_threshold", "density_bandwidth", "fallback_log_density", "flow_grid_cell",
               "keep_stationary", "horizon_s", "dt", "use_signal", "use_curb_distance", "max_iter", "seed")

    def __init__(self, n_atoms: int = 12, lam: float = 0.05, cell: float = 1.0, roi=None,
                 blur: float = 1.0, min_support: int = 3, min_run_s: float = 1.0, max_points: int = 60,
                 gp_optimise: bool = True, likelihood_weight: float = 3.0, lik_stride_s: float = 0.6,
                 max_paths: int = 6, min_weight: float = 0.01, support_threshold: float = 0.1,
                 density_bandwidth: float = 0.75, fallback_log_density: float | None = None,
                 flow_grid_cell: float = 0.25, keep_stationary: bool | None = None,
                 horizon_s: float = 5.0, dt: float = 0.1, use_signal: bool = False,
                 use_curb_distance: bool = False, max_iter: int = 30, seed: int = 0):
        self.n_atoms, self.lam, self.cell, self.roi, self.blur = n_atoms, lam, cell, roi, blur
        self.min_support, self.min_run_s, self.max_points = min_support, min_run_s, max_points
        self.gp_optimise, self.likelihood_weight, self.lik_stride_s = gp_optimise, likelihood_weight, lik_stride_s
        self.max_paths, self.min_weight, self.support_threshold = max_paths, min_weight, support_threshold
        self.density_bandwidth, self.flow_grid_cell = density_bandwidth, flow_grid_cell
        self.fallback_log_density = fallback_log_density
        self.keep_stationary = keep_stationary
        self.horizon_s, self.dt, self.use_signal = horizon_s, dt, use_signal
        self.use_curb_distance, self.max_iter, self.seed = use_curb_distance, max_iter, seed

    # -- features ------------------------------------------------------------------------------
    def _frame(self, corner: Corner | None) -> CurbsideFrame:
        if self.frame_mode == "scene":
            return IDENTITY
        if corner is None:
            raise ValueError(f"{type(self).__name__}.predict: a corner is required (curbside frames)")
        return corner.frame

    def _features(self, q: np.ndarray, sin_a, signal: np.ndarray | None) -> np.ndarray:
        """GP inputs ``(..., d)``: position, then walk signals (2), then curb distances (2).

        ``sin_a`` (sine of the corner angle) and ``signal`` broadcast against ``q[..., :1]``."""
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
        """Region of interest in curbside coordinates (m): ``roi`` if given, else from 12 m past
        the curbs (or the longest crosswalk plus 2 m, up to 25 m) to 30 m along them [ours]."""
        if self.roi is not None:
            return float(self.roi[0]), float(self.roi[1])
        spans = [float(np.linalg.norm(np.subtract(x.centreline[-1], x.centreline[0]))) for sc in scenes for x in sc.crossings]
        lo = min(25.0, max(12.0, max(spans, default=0.0) + 2.0))
        return -lo, 30.0

    def _trajectories(self, scenes: list[Scene], roi) -> list[tuple[np.ndarray, np.ndarray]]:
        """Training trajectories in the learning frame with their GP inputs: ``[(q, z), ...]``."""
        out = []
        min_len = max(3, int(round(2.0 / self.dt)))
        for sc in scenes:
            sc = sc.resampled(self.dt)
            for tr in sc.track_list:
                if self.frame_mode == "scene":
                    z = self._features(tr.xy, 1.0, None)
                    out.append((tr.xy, z))
                    continue
                for corner in sc.corners:
                    q = corner.frame.to_curb(tr.xy)
                    inside = ((q >= roi[0]) & (q <= roi[1])).all(axis=1)
                    if not inside.any():
                        continue
                    edges = np.flatnonzero(np.diff(np.r_[0, inside.astype(int), 0]))
                    near = ((q > -1.0) & (q < corner.zone + 2.0)).all(axis=1)
                    for a, b in zip(edges[::2], edges[1::2]):
                        # only the visits to this corner: other corners' walkers stay out [ours]
                        if b - a < min_len or not near[a:b].any():
                            continue
                        sig = sc.walk_signal(corner, tr.t[a:b]) if self.use_signal else None
                        out.append((q[a:b], self._features(q[a:b], np.sin(corner.frame.alpha), sig)))
        return out

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, scenes) -> "_PatternPredictor":
        scenes = _as_list(scenes)
        roi = self._roi(scenes)
        trajs = self._trajectories(scenes, roi)
        if len(trajs) < 3:
            raise ValueError(f"fit: found {len(trajs)} training trajectories in {[s.name for s in scenes]}; expected at least 3")
        if self.frame_mode == "scene":
            allq = np.concatenate([q for q, _ in trajs])
            grid = asnsc.robust_grid(allq, self.cell, pad=2.0)  # one outlier row must not size it
        else:
            grid = asnsc.Grid.covering((roi[0],) * 2, (roi[1],) * 2, self.cell)
        X = np.stack([asnsc.raster_vector(q, grid, self.dt, blur=self.blur) for q, _ in trajs])
        used = np.linalg.norm(X, axis=1) > 0
        trajs = [t for t, u in zip(trajs, used) if u]
        X = X[used]
        res = asnsc.learn_dictionary(X, self.n_atoms, self.lam, grid.n_cells, max_iter=self.max_iter, seed=self.seed)
        K = len(res.atoms)
        min_run = max(1, int(round(self.min_run_s / self.dt)))
        labels = [asnsc.segment(q, res.codes[i], res.atoms, grid, self.dt, min_run=min_run) for i, (q, _) in enumerate(trajs)]
        seqs = [asnsc.atom_sequence(lab) for lab in labels]
        T = asnsc.transition_counts(seqs, K)
        # samples of each transition pattern (i -> j): the i run followed by the j run
        samples: dict[tuple[int, int], list[tuple[np.ndarray, np.ndarray]]] = {}
        for (q, z), lab in zip(trajs, labels):
            v = np.gradient(q, self.dt, axis=0)
            runs = asnsc._runs(lab)
            runs = [r for r in runs if r[0] >= 0]
            if len(runs) == 1:
                r = runs[0]
                samples.setdefault((r[0], r[0]), []).append((z[r[1]:r[1] + r[2]], v[r[1]:r[1] + r[2]]))
            for r1, r2 in zip(runs[:-1], runs[1:]):
                sl = slice(r1[1], r2[1] + r2[2])
                samples.setdefault((r1[0], r2[0]), []).append((z[sl], v[sl]))
        keys = sorted(k for k, lst in samples.items() if T[k] >= self.min_support)
        if not keys:  # too little data for the support threshold: keep every transition
            keys = sorted(samples)
        d = trajs[0][1].shape[1]
        bounds = [(0.5, 10.0)] * 2 + [(0.2, 20.0)] * (2 if self.use_signal else 0) + [(0.5, 10.0)] * (2 if self.use_curb_distance else 0)
        init = [2.0, 2.0] + [1.0] * (2 if self.use_signal else 0) + [2.0] * (2 if self.use_curb_distance else 0)
        fields = []
        keep_still = self.use_signal if self.keep_stationary is None else self.keep_stationary
        for n, key in enumerate(keys):
            Z = np.concatenate([s[0] for s in samples[key]])
            V = np.concatenate([s[1] for s in samples[key]])
            if not keep_still:  # [ours] without context the mean of "wait" and "go" is neither
                moving = np.linalg.norm(V, axis=1) > 0.3
                if moving.sum() >= 5:
                    Z, V = Z[moving], V[moving]
            fields.append(fit_flow_field(Z, V, max_points=self.max_points, length_bounds=bounds[:d],
                                         initial_length=init[:d], optimise=self.gp_optimise, seed=self.seed + n))
        counts = np.array([T[k] for k in keys], float)
        self.grid_ = grid
        self.atoms_ = res.atoms
        self.transitions_ = T
        self.patterns_ = np.array(keys, dtype=int).reshape(-1, 2)
        self.log_prior_ = np.log(counts / counts.sum())
        self.fields_ = FlowFieldStack.from_fields(fields)
        self.n_train_trajectories_ = len(trajs)
        self.objective_ = res.objective
        self._build_successors()
        self._table = None
        self._flow_table()
        self.fitted_ = True
        return self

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
    def predict_batch(self, obs_list, corners, signals=None) -> list[Prediction]:
        """Predict for many walkers at once. ``obs_list``: windows ``(n_obs, 2)`` at ``dt``."""
        self._check_fitted()
        S = len(obs_list)
        if S == 0:
            return []
        corners = [None] * S if corners is None else list(corners)
        frames = [self._frame(c) for c in corners]
        sin_a = np.array([np.sin(f.alpha) for f in frames])
        sig = None
        if self.use_signal:
            sig = np.array([np.zeros(2) if signals is None or signals[s] is None else np.asarray(signals[s], float)
                            for s in range(S)])
        lin = np.stack([f.linear for f in frames])  # (S, 2, 2)
        basis = np.stack([f.basis for f in frames])
        origin = np.array([f.point for f in frames])
        stride = max(1, int(round(self.lik_stride_s / self.dt)))
        zs, vs, counts = [], [], []
        last_q = np.zeros((S, 2))
        by_len: dict[int, list[int]] = {}
        for s, obs in enumerate(obs_list):
            by_len.setdefault(len(obs), []).append(s)
        for n, members in by_len.items():  # walkers with equal windows are handled together
            mem = np.array(members)
            obs = np.stack([np.asarray(obs_list[s], float) for s in members])  # (s, n, 2)
            q = np.einsum("sij,snj->sni", lin[mem], obs - origin[mem][:, None, :])
            last_q[mem] = q[:, -1]
            idx = np.arange(n - 1, -1, -stride)[::-1]
            if len(idx) < 2:
                idx = np.array([0, n - 1])
            pts = 0.5 * (q[:, idx[1:]] + q[:, idx[:-1]])
            vel = (q[:, idx[1:]] - q[:, idx[:-1]]) / (np.diff(idx)[None, :, None] * self.dt)
            z = self._features(pts, sin_a[mem][:, None], None if sig is None else sig[mem][:, None, :])
            zs.append(z.reshape(-1, z.shape[-1]))
            vs.append(vel.reshape(-1, 2))
            counts.append(np.full(len(mem), len(idx) - 1))
        order_s = np.concatenate([np.array(m) for m in by_len.values()])
        counts = np.concatenate(counts)
        zall = np.concatenate(zs)
        ll = self.fields_.loglik(zall, np.concatenate(vs))  # (P, sum m)
        starts = np.r_[0, np.cumsum(counts)[:-1]]
        unsupported = np.zeros(S, bool)
        if self.density_bandwidth > 0:
            dens = self.fields_.log_density(zall[:, :2], self.density_bandwidth)
            ll = ll + dens
            if self.fallback_log_density is not None:  # walkers where no pattern has data [ours]
                unsupported[order_s] = dens[:, starts + counts - 1].max(axis=0) < self.fallback_log_density
        mean_ll = np.empty((len(self.log_prior_), S))
        mean_ll[:, order_s] = np.add.reduceat(ll, starts, axis=1) / counts
        score = self.log_prior_[None, :] + self.likelihood_weight * mean_ll.T  # (S, P)
        score -= score.max(axis=1, keepdims=True)
        w = np.exp(score)
        w /= w.sum(axis=1, keepdims=True)
        k = min(self.max_paths, w.shape[1])
        top = np.argsort(-w, axis=1)[:, :k]  # (S, k)
        wk = np.take_along_axis(w, top, axis=1)
        keep = wk >= self.min_weight
        keep[:, 0] = True
        wk = np.where(keep, wk, 0.0)
        wk /= wk.sum(axis=1, keepdims=True)
        owner_grid = np.broadcast_to(np.arange(S)[:, None], top.shape)
        paths, weights, owner = self._integrate(top[keep], wk[keep], owner_grid[keep], last_q, sin_a, sig)
        # back to the world frame, then per walker: the max_paths heaviest paths, renormalised
        world = np.einsum("pij,phj->phi", basis[owner], paths) + origin[owner][:, None, :]
        srt = np.lexsort((-weights, owner))
        world, weights, owner = world[srt], weights[srt], owner[srt]
        bounds = np.searchsorted(owner, np.arange(S + 1))
        out = []
        for s in range(S):
            if unsupported[s]:
                out.append(self._extrapolate(np.asarray(obs_list[s], float)))
                continue
            lo, hi = bounds[s], min(bounds[s + 1], bounds[s] + self.max_paths)
            w_s = weights[lo:hi]
            out.append(Prediction(world[lo:hi], w_s / w_s.sum()))
        return out

    def _extrapolate(self, obs: np.ndarray) -> Prediction:
        """Constant-velocity path, for walkers outside every learned pattern."""
        p = ConstantVelocity(self.horizon_s, self.dt).predict(obs)
        return Prediction(p.paths, p.weights, fallback=True)

    def _integrate(self, pat, w, owner, last_q, sin_a, sig):
        """Euler-integrate the GP mean flow of each path's pattern, switching to successor patterns
        when a path leaves its pattern's support."""
        H = int(round(self.horizon_s / self.dt))
        m = len(pat)
        q = last_q[owner].copy()
        hist = np.zeros((m, H, 2))
        sig = None if sig is None else sig[owner]
        sa = sin_a[owner]
        table = self._flow_table()
        exact = table is None
        g = self.fields_.gather(pat) if exact else None
        ids = None if exact else table.prepare(table.ids(pat, sig))
        entered = np.zeros(m, bool)
        switched = np.zeros(m, bool)
        contextual = self.use_signal or self.use_curb_distance
        for h in range(H):
            if exact:
                v, support = g.mean_and_support(self._features(q, sa, sig) if contextual else q)
            else:
                v, support = table.lookup(ids, q)
            inside = support >= self.support_threshold
            leaving = entered & ~inside & ~switched
            entered |= inside
            if leaving.any():
                new = self._branch(leaving, pat, w, owner)
                switched |= leaving
                if new is not None:
                    pat, w, owner, rows = new  # one switch per path: successors do not branch again
                    q, hist, sa, entered, switched = q[rows], hist[rows], sa[rows], entered[rows], switched[rows]
                    sig = None if sig is None else sig[rows]
                    if exact:
                        g = self.fields_.gather(pat)
                        v, _ = g.mean_and_support(self._features(q, sa, sig) if contextual else q)
                    else:
                        ids = table.prepare(table.ids(pat, sig))
                        v, _ = table.lookup(ids, q)
            q = q + v * self.dt
            hist[:, h] = q
        return hist, w, owner

    def _flow_table(self):
        """The tabulated mean flow (None when disabled or when inputs vary along a path)."""
        if self.flow_grid_cell <= 0 or self.use_curb_distance:
            return None
        if getattr(self, "_table", None) is None or self._table.stack is not self.fields_:
            self._table = FlowGrid(self.fields_, self.flow_grid_cell)
            ctx = None
            if self.use_signal:  # tabulate the steady signal states up front
                combos = np.array([[a, b] for a in (0.0, 0.5, 1.0) for b in (0.0, 0.5, 1.0)])
                pats = np.repeat(np.arange(len(self.fields_)), len(combos))
                ctx = np.tile(combos, (len(self.fields_), 1))
                self._table.ids(pats, ctx)
            else:
                self._table.ids(np.arange(len(self.fields_)), ctx)
        return self._table

    def _branch(self, leaving, pat, w, owner):
        """Replace each leaving path that has successor patterns by one path per successor
        (weights split by the transition counts; branches under 1e-3 are pruned)."""
        n_succ = np.array([len(self.successors_[p][0]) if l else 0 for p, l in zip(pat, leaving)])
        if not n_succ.any():
            return None
        rows, new_pat, new_w = [], [], []
        for r in range(len(pat)):
            if n_succ[r] == 0:
                rows.append(r), new_pat.append(pat[r]), new_w.append(w[r])
                continue
            succ, prob = self.successors_[pat[r]]
            ok = w[r] * prob >= 1e-3
            if not ok.any():
                ok = prob == prob.max()
            for b, p in zip(succ[ok], prob[ok] / prob[ok].sum()):
                rows.append(r), new_pat.append(b), new_w.append(w[r] * p)
        rows = np.array(rows)
        return np.array(new_pat), np.array(new_w), owner[rows], rows

    # -- persistence ---------------------------------------------------------------------------
    def _state(self):
        g = self.grid_
        f = self.fields_
        meta = {"grid": [g.x0, g.y0, g.cell, g.nx, g.ny], "n_train_trajectories": self.n_train_trajectories_}
        arrays = {"atoms": self.atoms_, "transitions": self.transitions_, "patterns": self.patterns_,
                  "log_prior": self.log_prior_, "f_X": f.X, "f_alpha": f.alpha, "f_Kinv": f.Kinv,
                  "f_inv_ls": f.inv_ls, "f_sf2": f.sf2, "f_sn2": f.sn2, "f_mu": f.mu, "f_n_points": f.n_points}
        return meta, arrays

    def _set_state(self, meta, a):
        x0, y0, cell, nx, ny = meta["grid"]
        self.grid_ = asnsc.Grid(x0, y0, cell, int(nx), int(ny))
        self.n_train_trajectories_ = meta["n_train_trajectories"]
        self.atoms_, self.transitions_, self.patterns_ = a["atoms"], a["transitions"], a["patterns"]
        self.log_prior_ = a["log_prior"]
        self.fields_ = FlowFieldStack(a["f_X"], a["f_alpha"], a["f_Kinv"], a["f_inv_ls"], a["f_sf2"], a["f_sn2"],
                                      a["f_mu"], a["f_n_points"])
        self._build_successors()
        self._table = None
        self._flow_table()

    def get_params(self) -> dict:
        p = super().get_params()
        p["roi"] = None if p["roi"] is None else list(p["roi"])
        return p


class ASNSC(_PatternPredictor):
    """ASNSC baseline: primitives learned in the scene's own world frame, no curb knowledge."""

    name = "asnsc"
    frame_mode = "scene"

    def __init__(self, n_atoms: int = 24, **kw):
        kw.pop("use_signal", None)
        kw.pop("use_curb_distance", None)
        super().__init__(n_atoms=n_atoms, use_signal=False, use_curb_distance=False, **kw)


class TASNSC(_PatternPredictor):
    """TASNSC: primitives learned in curbside frames, all corners pooled; optional signal context."""

    name = "tasnsc"
    frame_mode = "curbside"
