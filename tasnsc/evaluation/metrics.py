"""Metrics: 40-degree classification accuracy, modified Hausdorff distance, ADE and FDE,
plus top-1 accuracy, a proper score of the predicted mixture and the best fixed heading.

Direction of a path [ours, the paper leaves it open]: the displacement from the last observed
point to the path's end. When the ground truth moves less than ``still_m`` (the walker waits),
a predicted path is correct when it too moves less than ``still_m``.

The paper's accuracy is likelihood-weighted: it rewards hedging between directions and
penalises calibrated uncertainty. Beside it: ``top1`` (is the heaviest path right?), and the
negative log-likelihood ``nll_{1,3,5}s`` of the true position under the weighted paths, each
path an isotropic Gaussian of spread :func:`nll_sigma` (0.25 m + 0.25 m per second ahead)
[ours]. :func:`fixed_heading_accuracy` is a model-free number per sample set: the accuracy of
the best single turn away from the last observed heading, an upper bound on what a scene pays
for always answering the same direction.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np

from ..curbside.geometry import angle_between
from .protocol import first_decisions

#: paths the field's min-over-k metrics consider (Argoverse 2 and the Waymo motion benchmark: 6)
TOP_K = 6
#: endpoint error (m) over which a prediction misses (Argoverse 2's miss rate)
MISS_M = 2.0


def correct_paths(paths: np.ndarray, truth: np.ndarray, origin: np.ndarray, *,
                  tol_deg: float = 40.0, still_m: float = 1.0) -> np.ndarray:
    """``(k,)`` booleans: whether each path ``(k, H, 2)`` is within ``tol_deg`` of the ground truth ``(H, 2)``."""
    g = truth[-1] - origin
    p = paths[:, -1] - origin
    if np.hypot(*g) < still_m:
        return np.hypot(p[:, 0], p[:, 1]) < still_m
    return (angle_between(p, g[None]) <= tol_deg) & (np.hypot(p[:, 0], p[:, 1]) >= 1e-9)


def classification_accuracy(paths, weights, truth, origin, **kw) -> float:
    """Likelihood-weighted share of correct paths, in percent."""
    ok = correct_paths(np.asarray(paths), np.asarray(truth), np.asarray(origin), **kw)
    w = np.asarray(weights, float)
    return float(100.0 * w[ok].sum() / w.sum())


def modified_hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Dubuisson and Jain (1994): ``max(d(A, B), d(B, A))``, ``d`` the mean nearest-point distance (m)."""
    d = np.linalg.norm(np.asarray(a)[:, None, :] - np.asarray(b)[None, :, :], axis=-1)
    return float(max(d.min(axis=1).mean(), d.min(axis=0).mean()))


def ade(path: np.ndarray, truth: np.ndarray) -> float:
    """Average displacement (m) between a path and the truth ``(H, 2)`` over their common length."""
    n = min(len(path), len(truth))
    return float(np.linalg.norm(path[:n] - truth[:n], axis=-1).mean())


def fde(path: np.ndarray, truth: np.ndarray) -> float:
    """Final displacement (m) between a path and the truth ``(H, 2)`` at their common end."""
    n = min(len(path), len(truth))
    return float(np.linalg.norm(path[n - 1] - truth[n - 1]))


NLL_TIMES_S = (1.0, 3.0, 5.0)
NLL_SIGMA_M, NLL_SIGMA_GROWTH = 0.25, 0.25  # spread of each predicted path: 0.25 m + 0.25 m/s * t


def nll_sigma(t_s: float) -> float:
    """Stated spread (m) of a predicted position ``t_s`` seconds ahead, for :func:`mixture_nll`."""
    return NLL_SIGMA_M + NLL_SIGMA_GROWTH * t_s


def mixture_nll(paths: np.ndarray, weights: np.ndarray, truth: np.ndarray, step: int, sigma: float) -> float:
    """Negative log-likelihood (nats) of ``truth[step]`` under the paths' positions at ``step``, each an
    isotropic Gaussian of spread ``sigma`` m, mixed with ``weights``. NaN when a path is too short.
    """
    if step >= min(paths.shape[1], len(truth)):
        return float("nan")
    d2 = ((paths[:, step] - truth[step]) ** 2).sum(-1)
    w = np.asarray(weights, float) / np.sum(weights)
    logp = np.log(np.maximum(w, 1e-300)) - 0.5 * d2 / sigma**2 - np.log(2 * np.pi * sigma**2)
    m = logp.max()
    return float(-(m + np.log(np.exp(logp - m).sum())))


class SampleView:
    """One prediction and its ground truth, as every per-sample metric reads them: ``paths``
    ``(k, H, 2)``, ``weights`` ``(k,)``, ``truth`` ``(H, 2)``, the last observed point ``origin``
    (world frame, m) and the paths' step ``dt`` (s). What several metrics share (the heaviest path,
    which paths are correct, each path's ADE and FDE) is computed once, when first asked for.
    """

    def __init__(self, paths, weights, truth, origin, dt: float = 0.1, corner=None, label: str | None = None,
                 zone: float | None = None):
        self.paths, self.truth, self.origin, self.dt = paths, truth, origin, dt
        self.weights = np.asarray(weights, float)
        # for the manoeuvre metrics: the walker's corner, the true manoeuvre, the zone size (m; None: the corner's)
        self.corner, self.label, self.zone = corner, label, zone

    @cached_property
    def top_k(self) -> np.ndarray:
        """Indices of the :data:`TOP_K` heaviest paths, heaviest first (ties in path order)."""
        return np.argsort(-self.weights, kind="stable")[:TOP_K]

    @cached_property
    def min_fde_index(self) -> int:
        """The path among :attr:`top_k` whose end is nearest the truth's."""
        return int(self.top_k[int(np.argmin([self.fdes[i] for i in self.top_k]))])

    @cached_property
    def manoeuvres(self) -> np.ndarray | None:
        """Each path's manoeuvre by the decision events' labeller
        (:func:`~tasnsc.evaluation.protocol.first_decisions`, from the last observed point on) in
        the corner's frame; None without a corner.
        """
        if self.corner is None:
            return None
        paths = np.asarray(self.paths, float)
        start = np.broadcast_to(np.asarray(self.origin, float), (len(paths), 1, 2))
        q = self.corner.frame.to_curb(np.concatenate([start, paths], axis=1))
        return first_decisions(q, self.corner.zone if self.zone is None else self.zone)[1]

    @cached_property
    def best_index(self) -> int:
        """Index of the heaviest path."""
        return int(np.argmax(self.weights))

    @cached_property
    def best(self) -> np.ndarray:
        """The heaviest path ``(H, 2)``."""
        return self.paths[self.best_index]

    @cached_property
    def correct(self) -> np.ndarray:
        """``(k,)``: which paths are within 40 degrees of the truth (:func:`correct_paths`)."""
        return correct_paths(np.asarray(self.paths), np.asarray(self.truth), np.asarray(self.origin))

    @cached_property
    def ades(self) -> list[float]:
        """ADE of each path."""
        return [ade(p, self.truth) for p in self.paths]

    @cached_property
    def fdes(self) -> list[float]:
        """FDE of each path."""
        return [fde(p, self.truth) for p in self.paths]


#: the per-sample metrics, by name, in the order of result files: each a function of a
#: :class:`SampleView`. A new metric is one function registered with :func:`metric` (and its test).
METRICS: dict[str, Callable[[SampleView], float]] = {}


def metric(name: str) -> Callable[[Callable[[SampleView], float]], Callable[[SampleView], float]]:
    """Register a per-sample metric under ``name`` (a key of ``metrics.json``); names are unique."""
    def register(fn: Callable[[SampleView], float]) -> Callable[[SampleView], float]:
        if name in METRICS:
            raise ValueError(f"metric {name!r} is registered already")
        METRICS[name] = fn
        return fn
    return register


@metric("accuracy")
def _accuracy(s: SampleView) -> float:
    """The paper's likelihood-weighted 40-degree accuracy, percent."""
    return float(100.0 * s.weights[s.correct].sum() / s.weights.sum())


@metric("top1")
def _top1(s: SampleView) -> float:
    """Whether the heaviest path is within 40 degrees, percent (0 or 100)."""
    return 100.0 * float(s.correct[s.best_index])


@metric("mhd")
def _mhd(s: SampleView) -> float:
    """Modified Hausdorff distance of the heaviest path (m)."""
    return modified_hausdorff(s.best, s.truth)


@metric("ade")
def _ade(s: SampleView) -> float:
    """ADE of the heaviest path (m)."""
    return ade(s.best, s.truth)


@metric("fde")
def _fde(s: SampleView) -> float:
    """FDE of the heaviest path (m)."""
    return fde(s.best, s.truth)


@metric("min_ade")
def _min_ade(s: SampleView) -> float:
    """Smallest ADE over all paths (m)."""
    return float(min(s.ades))


@metric("min_fde")
def _min_fde(s: SampleView) -> float:
    """Smallest FDE over all paths (m)."""
    return float(min(s.fdes))


@metric("manoeuvre_accuracy")
def _manoeuvre_accuracy(s: SampleView) -> float:
    """Weight on paths that take the walker's manoeuvre (its crosswalk, or none), percent: each path
    labelled like the tracks [this project's decision-event protocol]. NaN without frame or label.
    """
    if s.manoeuvres is None or s.label is None:
        return float("nan")
    return float(100.0 * s.weights[s.manoeuvres == s.label].sum() / s.weights.sum())


@metric("manoeuvre_top1")
def _manoeuvre_top1(s: SampleView) -> float:
    """Whether the heaviest path takes the walker's manoeuvre, percent (0 or 100); NaN without frame or label."""
    if s.manoeuvres is None or s.label is None:
        return float("nan")
    return 100.0 * float(s.manoeuvres[s.best_index] == s.label)


@metric("min_ade_6")
def _min_ade_6(s: SampleView) -> float:
    """Smallest ADE over the 6 heaviest paths (m): the field's minADE (Argoverse 2, nuScenes, Waymo, k = 6)."""
    return float(min(s.ades[i] for i in s.top_k))


@metric("min_fde_6")
def _min_fde_6(s: SampleView) -> float:
    """Smallest FDE over the 6 heaviest paths (m): the field's minFDE (Argoverse 2, nuScenes, Waymo, k = 6)."""
    return float(s.fdes[s.min_fde_index])


@metric("miss_rate_2m")
def _miss_rate_2m(s: SampleView) -> float:
    """1 when minFDE over the 6 heaviest paths is over 2 m, else 0 (Argoverse 2's miss rate; its mean
    is the share of missed samples, 0..1). nuScenes uses the largest pointwise error instead, Waymo
    thresholds that grow with speed.
    """
    return float(s.fdes[s.min_fde_index] > MISS_M)


@metric("brier_min_fde")
def _brier_min_fde(s: SampleView) -> float:
    """Argoverse 2's brier-minFDE (m): minFDE over the 6 heaviest paths + (1 - p)^2, ``p`` the weight
    of that path among the 6 (renormalised).
    """
    w = s.weights[s.top_k]
    p = float(s.weights[s.min_fde_index] / w.sum())
    return float(s.fdes[s.min_fde_index] + (1.0 - p) ** 2)


def _nll_at(t: float) -> Callable[[SampleView], float]:
    def nll(s: SampleView) -> float:
        return mixture_nll(s.paths, s.weights, s.truth, int(round(t / s.dt)) - 1, nll_sigma(t))
    nll.__doc__ = f"Mixture NLL (nats) of the true position {t:g} s ahead (:func:`mixture_nll`)."
    return nll


for _t in NLL_TIMES_S:
    metric(f"nll_{_t:g}s")(_nll_at(_t))


def sample_metrics(paths: np.ndarray, weights: np.ndarray, truth: np.ndarray, origin: np.ndarray,
                   dt: float = 0.1, *, corner=None, label: str | None = None, zone: float | None = None) -> dict:
    """Every registered per-sample metric (:data:`METRICS`) of one prediction: MHD, ADE and FDE of
    the best-weighted path, min over paths (all, and the 6 heaviest), miss rate, brier-minFDE,
    accuracy, top-1, the mixture NLL at 1, 3 and 5 s (``dt``: the paths' time step, s) and, given
    the walker's ``corner`` and its decision's manoeuvre ``label``, the manoeuvre accuracy.
    """
    view = SampleView(paths, weights, truth, origin, dt, corner, label, zone)
    return {name: fn(view) for name, fn in METRICS.items()}


METRIC_KEYS = tuple(METRICS)


def fixed_heading_accuracy(obs_list, futures, *, tol_deg: float = 40.0, still_m: float = 1.0,
                           step_deg: float = 5.0, window: int = 10) -> tuple[float, float]:
    """Accuracy (%) of the best single fixed turn from the last observed heading, and that turn (deg).

    For each sample the direction of the true displacement is measured against the heading of
    the last ``window`` observed steps; a turn ``theta`` is right where the two are within
    ``tol_deg``. A waiting walker (truth moves < ``still_m``) counts as wrong for every turn, as
    it is for a moving prediction. The best ``theta`` is chosen on these very samples: it says
    how far answering one direction goes on this scene, not what a model can learn.
    """
    rel, still = [], []
    for obs, fut in zip(obs_list, futures):
        obs, fut = np.asarray(obs, float), np.asarray(fut, float)
        n = min(len(obs) - 1, window)
        h = obs[-1] - obs[-1 - n] if n > 0 else np.zeros(2)
        g = fut[-1] - obs[-1]
        still.append(np.hypot(*g) < still_m)
        ang = np.degrees(np.arctan2(h[0] * g[1] - h[1] * g[0], h @ g)) if np.hypot(*h) > 1e-9 else np.nan
        rel.append(ang)
    if not rel:
        return float("nan"), float("nan")
    rel_deg, stays = np.array(rel), np.array(still)
    thetas = np.arange(-180.0, 180.0, step_deg)
    diff = np.abs((rel_deg[None, :] - thetas[:, None] + 180.0) % 360.0 - 180.0)
    ok = (diff <= tol_deg) & ~stays[None, :] & np.isfinite(rel_deg)[None, :]
    acc = ok.mean(axis=1)
    b = int(np.argmax(acc))
    return float(100.0 * acc[b]), float(thetas[b])


def fixed_manoeuvre_accuracy(labels) -> tuple[float, str | None]:
    """Accuracy (%) of always answering the commonest manoeuvre of ``labels``, and that manoeuvre
    (chosen on these very samples, as :func:`fixed_heading_accuracy`'s turn is). NaN for none.
    """
    labels = list(labels)
    if not labels:
        return float("nan"), None
    names, counts = np.unique(np.asarray(labels, dtype=str), return_counts=True)
    b = int(np.argmax(counts))
    return float(100.0 * counts[b] / len(labels)), str(names[b])


def aggregate(rows: list[dict], labels: list[str] | None = None) -> dict:
    """Mean of each metric over samples, ``n_samples``, and the same per manoeuvre label."""
    out: dict = {k: _mean([r.get(k, np.nan) for r in rows]) for k in METRIC_KEYS}
    out["n_samples"] = len(rows)
    if labels is not None:
        per = {}
        for lab in sorted(set(labels)):
            sub = [r for r, label in zip(rows, labels) if label == lab]
            per[lab] = {k: _mean([r.get(k, np.nan) for r in sub]) for k in METRIC_KEYS}
            per[lab]["n_samples"] = len(sub)
        out["per_manoeuvre"] = per
    return out


def _mean(values) -> float:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else float("nan")


def bootstrap_interval(values, *, n_boot: int = 1000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values``."""
    v = np.asarray(values, float)
    if len(v) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(n_boot, len(v)))].mean(axis=1)
    lo, hi = np.percentile(means, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)
