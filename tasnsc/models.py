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
from .gp import FlowFieldStack, fit_flow_field
from .scene import Corner, Scene

MODEL_FORMAT = "tasnsc-model"
MODEL_VERSION = 1


@dataclass
class Prediction:
    """Predicted paths ``(k, H, 2)`` (world frame, m, at the model's dt) with weights ``(k,)``."""

    paths: np.ndarray
    weights: np.ndarray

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
               "support_threshold", "density_bandwidth", "horizon_s", "dt", "use_signal", "use_curb_distance", "max_iter", "seed")

    def __init__(self, n_atoms: int = 12, lam: float = 0.05, cell: float = 1.0, roi=(-12.0, 16.0),
                 blur: float = 1.0, min_support: int = 3, min_run_s: float = 1.0, max_points: int = 60,
                 gp_optimise: bool = True, likelihood_weight: float = 3.0, lik_stride_s: float = 0.5,
                 max_paths: int = 6, min_weight: float = 0.01, support_threshold: float = 0.1,
                 density_bandwidth: float = 0.75,
                 horizon_s: float = 5.0, dt: float = 0.1, use_signal: bool = False,
                 use_curb_distance: bool = False, max_iter: int = 30, seed: int = 0):
        self.n_atoms, self.lam, self.cell, self.roi, self.blur = n_atoms, lam, cell, roi, blur
        self.min_support, self.min_run_s, self.max_points = min_support, min_run_s, max_points
        self.gp_optimise, self.likelihood_weight, self.lik_stride_s = gp_optimise, likelihood_weight, lik_stride_s
        self.max_paths, self.min_weight, self.support_threshold = max_paths, min_weight, support_threshold
        self.density_bandwidth = density_bandwidth
        self.horizon_s, self.dt, self.use_signal = horizon_s, dt, use_signal
        self.use_curb_distance, self.max_iter, self.seed = use_curb_distance, max_iter, seed

    # -- features ------------------------------------------------------------------------------
    def _frame(self, corner: Corner | None) -> CurbsideFrame:
        if self.frame_mode == "scene":
            return IDENTITY
        if corner is None:
            raise ValueError(f"{type(self).__name__}.predict: a corner is required (curbside frames)")
        return corner.frame

    def _features(self, q: np.ndarray, sin_a: np.ndarray | float, signal: np.ndarray | None) -> np.ndarray:
        """GP inputs ``(..., d)``: position, then walk signals (2), then curb distances (2)."""
        parts = [q]
        if self.use_signal:
            s = np.zeros(q.shape[:-1] + (2,)) if signal is None else np.broadcast_to(signal, q.shape[:-1] + (2,))
            parts.append(s)
        if self.use_curb_distance:
            sa = np.asarray(sin_a)[..., None] if np.ndim(sin_a) else sin_a
            parts.append(np.abs(q[..., ::-1]) * sa)
        return np.concatenate(parts, axis=-1)

    def _trajectories(self, scenes: list[Scene]) -> list[tuple[np.ndarray, np.ndarray]]:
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
                    inside = ((q >= self.roi[0]) & (q <= self.roi[1])).all(axis=1)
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
        trajs = self._trajectories(scenes)
        if len(trajs) < 3:
            raise ValueError(f"fit: found {len(trajs)} training trajectories in {[s.name for s in scenes]}; expected at least 3")
        if self.frame_mode == "scene":
            allq = np.concatenate([q for q, _ in trajs])
            grid = asnsc.Grid.covering(allq.min(axis=0) - 2, allq.max(axis=0) + 2, self.cell)
        else:
            grid = asnsc.Grid.covering((self.roi[0],) * 2, (self.roi[1],) * 2, self.cell)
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
        for n, key in enumerate(keys):
            Z = np.concatenate([s[0] for s in samples[key]])
            V = np.concatenate([s[1] for s in samples[key]])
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
        self.fitted_ = True
        return self

    def _build_successors(self):
        """For each pattern (i -> j), the patterns (j -> k), k != j, and their probabilities."""
        pats = self.patterns_
        T = self.transitions_
        self.successors_ = []
        for i, j in pats:
            nxt = [b for b, (a, c) in enumerate(pats) if a == j and c != j and not (i == j)]
            if i == j:
                nxt = []
            w = np.array([T[pats[b][0], pats[b][1]] for b in nxt], float)
            self.successors_.append((np.array(nxt, int), w / w.sum() if len(w) else w))

    # -- prediction ----------------------------------------------------------------------------
    def predict_batch(self, obs_list, corners, signals=None) -> list[Prediction]:
        """Predict for many walkers at once. ``obs_list``: windows ``(n_obs, 2)`` at ``dt``."""
        self._check_fitted()
        S = len(obs_list)
        if corners is None:
            corners = [None] * S
        if signals is None:
            signals = [None] * S
        stride = max(1, int(round(self.lik_stride_s / self.dt)))
        frames = [self._frame(c) for c in corners]
        sin_a = np.array([np.sin(f.alpha) for f in frames])
        qs, zs, vs, m_pts = [], [], [], None
        last_q = np.zeros((S, 2))
        for s, (obs, f) in enumerate(zip(obs_list, frames)):
            q = f.to_curb(np.asarray(obs, float))
            last_q[s] = q[-1]
            idx = np.arange(len(q) - 1, -1, -stride)[::-1]
            if len(idx) < 2:
                idx = np.array([0, len(q) - 1])
            pts = 0.5 * (q[idx[1:]] + q[idx[:-1]])
            vel = (q[idx[1:]] - q[idx[:-1]]) / (np.diff(idx)[:, None] * self.dt)
            sig = None if signals[s] is None else np.asarray(signals[s], float)
            zs.append(self._features(pts, sin_a[s], sig))
            vs.append(vel)
        counts = np.array([len(z) for z in zs])
        zall = np.concatenate(zs)
        ll = self.fields_.loglik(zall, np.concatenate(vs))  # (P, sum m)
        if self.density_bandwidth > 0:
            ll = ll + self.fields_.log_density(zall[:, :2], self.density_bandwidth)
        starts = np.r_[0, np.cumsum(counts)[:-1]]
        mean_ll = np.add.reduceat(ll, starts, axis=1) / counts  # (P, S)
        score = self.log_prior_[None, :] + self.likelihood_weight * mean_ll.T  # (S, P)
        score -= score.max(axis=1, keepdims=True)
        w = np.exp(score)
        w /= w.sum(axis=1, keepdims=True)
        k = min(self.max_paths, w.shape[1])
        order = np.argsort(-w, axis=1)[:, :k]  # (S, k)
        wk = np.take_along_axis(w, order, axis=1)
        keep = (wk >= self.min_weight)
        keep[:, 0] = True
        owner_grid = np.broadcast_to(np.arange(S)[:, None], order.shape)
        wk = np.where(keep, wk, 0.0)
        wk /= wk.sum(axis=1, keepdims=True)
        path_pat, path_w, path_owner = order[keep], wk[keep], owner_grid[keep]
        paths, weights, owner = self._integrate(path_pat, path_w, path_owner, last_q, sin_a, signals)
        out = []
        for s, f in enumerate(frames):
            sel = owner == s
            w = weights[sel]
            order = np.argsort(-w)[:self.max_paths]
            w = w[order] / w[order].sum()
            out.append(Prediction(f.to_world(paths[sel][order]), w))
        return out

    def _integrate(self, pat, w, owner, last_q, sin_a, signals):
        """Euler-integrate the GP mean flow of each path's pattern, switching to successor patterns
        when a path leaves its pattern's support."""
        H = int(round(self.horizon_s / self.dt))
        m = len(pat)
        q = last_q[owner].copy()
        hist = np.zeros((m, H, 2))
        sig = None
        if self.use_signal:
            sig = np.array([np.zeros(2) if signals[o] is None else np.asarray(signals[o], float) for o in owner])
        sa = sin_a[owner]
        g = self.fields_.gather(pat)
        entered = np.zeros(m, bool)
        switched = np.zeros(m, bool)
        for h in range(H):
            z = self._features(q, sa, sig) if (self.use_signal or self.use_curb_distance) else q
            v, support = g.mean_and_support(z)
            inside = support >= self.support_threshold
            leaving = entered & ~inside & ~switched
            entered |= inside
            if leaving.any():
                new = self._branch(np.flatnonzero(leaving), pat, w, owner)
                if new is not None:
                    pat, w, owner, keep_rows, switched = new[0], new[1], new[2], new[3], new[4]
                    q, hist, sa, entered = q[keep_rows], hist[keep_rows], sa[keep_rows], entered[keep_rows]
                    sig = None if sig is None else sig[keep_rows]
                    g = self.fields_.gather(pat)
                    z = self._features(q, sa, sig) if (self.use_signal or self.use_curb_distance) else q
                    v, _ = g.mean_and_support(z)
                else:
                    switched |= leaving
            q = q + v * self.dt
            hist[:, h] = q
        return hist, w, owner

    def _branch(self, rows, pat, w, owner):
        """Replace each leaving path by its successors (weights split by the transition counts)."""
        rows_set = set(rows.tolist())
        new_pat, new_w, new_owner, keep, sw = [], [], [], [], []
        changed = False
        for r in range(len(pat)):
            succ, prob = self.successors_[pat[r]] if r in rows_set else (np.array([], int), None)
            if r in rows_set and len(succ):
                changed = True
                for b, p in zip(succ, prob):
                    if w[r] * p < 1e-3:
                        continue
                    new_pat.append(b)
                    new_w.append(w[r] * p)
                    new_owner.append(owner[r])
                    keep.append(r)
                    sw.append(True)
            else:
                new_pat.append(pat[r])
                new_w.append(w[r])
                new_owner.append(owner[r])
                keep.append(r)
                sw.append(r in rows_set)
        if not changed:
            return None
        return np.array(new_pat), np.array(new_w), np.array(new_owner), np.array(keep), np.array(sw)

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

    def get_params(self) -> dict:
        p = super().get_params()
        p["roi"] = list(p["roi"])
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
