"""Evaluate a fitted predictor on a scene with the shared protocol.

Decision events are the headline figures, under ``decisions`` keyed by tau in seconds (``"1"``,
``"2"``, ``"3"``), each block with its paired difference to constant velocity on the same samples
(``delta_vs_cv``: ``[d, lo, hi]``, a 95% bootstrap by track) and again without standing walkers
(``moving``). Corner entry events (the paper's protocol) stay at the top level, sliding windows
under ``windows``. Time per prediction is measured by single ``predict`` calls on corner events.

Every block states its ``coverage`` (:class:`TrackCoverage`): the scene's tracks, those giving at
least one of the block's samples, and those too short for any sample (shorter than observation
plus future); the top-level ``coverage`` is the whole evaluation's, the corner entry events'
own is ``entry_coverage``. A scene with a label column (``tasnsc import-csv --label-col``) gets
every block again per label (``per_label``), each sample taking the label of its walker's last
observed row; a scene without labels has no ``per_label`` keys.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..data.motion import MOVING_SPEED, extrapolate, observed_speed
from ..data.scene import LABEL_COLUMN, Scene
from .gate import gated_predict_batch
from .intervals import bootstrap_by_track
from .metrics import aggregate, bootstrap_interval, fixed_heading_accuracy, fixed_manoeuvre_accuracy, sample_metrics
from .protocol import (
    DECISION_TAUS_S,
    ProtocolConfig,
    Sample,
    decision_events,
    entry_events,
    min_track_steps,
    sliding_windows,
    too_short,
)

if TYPE_CHECKING:  # the evaluation needs only predict_batch (any predictor, plugins included)
    from ..predictors.base import Predictor


@dataclass(frozen=True)
class TrackCoverage:
    """Which tracks of an evaluated scene could give samples: every block's ``coverage``.

    Short clips (a labelled situation of a few seconds) often cannot hold an observation plus a
    future; without these counts a block of a few hundred samples does not say how many of the
    scene's tracks it stands for. ``too_short``: the tracks shorter than the observation plus the
    future on the model's time grid (:func:`tasnsc.evaluation.protocol.too_short`), which no
    sample set can use; ``by_label``: the tracks with at least one row of each label.
    """

    track_ids: frozenset[str]
    too_short: frozenset[str]
    by_label: dict[str, frozenset[str]]
    longest_s: float  # the longest track's span on the model's grid, s
    needed_s: float  # observation plus future, s: what a track must span to give a sample

    @classmethod
    def of(cls, scene: Scene, grid: Scene, cfg: ProtocolConfig) -> TrackCoverage:
        """The coverage of ``scene`` (its tracks as given) resampled as ``grid`` (at the model's dt):
        a track the resampling drops (under two grid steps) counts as too short.
        """
        ids = frozenset(map(str, scene.tracks["track_id"].unique()))
        longest = max((float(tr.t[-1] - tr.t[0]) for tr in grid.track_list), default=0.0)
        long_enough = {tr.id for tr in grid.track_list if not too_short(tr, cfg, grid.dt)}
        by_label: dict[str, frozenset[str]] = {}
        if scene.has_labels:
            for lab, g in scene.tracks.groupby(LABEL_COLUMN, sort=True)["track_id"]:
                by_label[str(lab)] = frozenset(map(str, g.unique()))
        return cls(ids, ids - long_enough, by_label, longest, min_track_steps(cfg, grid.dt) * grid.dt)

    @property
    def labels(self) -> list[str]:
        """The scene's labels, sorted (empty: no label column)."""
        return sorted(self.by_label)

    def block(self, samples: list[Sample], label: str | None = None) -> dict:
        """The ``coverage`` of a block of ``samples``: ``n_tracks`` (the scene's tracks, those with a
        row of ``label`` when given), ``n_tracks_used`` (giving at least one of the samples) and
        ``n_tracks_too_short`` (of ``n_tracks``, too short to give any sample).
        """
        ids = self.track_ids if label is None else self.by_label.get(label, frozenset())
        return {"n_tracks": len(ids), "n_tracks_used": len({s.track_id for s in samples} & ids),
                "n_tracks_too_short": len(self.too_short & ids)}

    def summary(self, used: set[str]) -> dict:
        """The whole evaluation's ``coverage``: :meth:`block` with ``used`` the tracks giving a sample
        of any block, and what a track must span (``needed_s``: observation plus future) beside the
        longest track's span (``longest_track_s``), both on the model's grid.
        """
        return {"n_tracks": len(self.track_ids), "n_tracks_used": len(used & self.track_ids),
                "n_tracks_too_short": len(self.too_short), "needed_s": round(self.needed_s, 6),
                "longest_track_s": round(self.longest_s, 6)}


def by_label(samples: list[Sample], labels: list[str]) -> dict[str, list[int]]:
    """The indices of ``samples`` for each of ``labels`` (by :attr:`Sample.row_label`), every
    label listed even when it has no sample.
    """
    out: dict[str, list[int]] = {lab: [] for lab in labels}
    for i, s in enumerate(samples):
        if s.row_label is not None:
            out.setdefault(s.row_label, []).append(i)
    return out


def check_track_lengths(scene: Scene, cfg: ProtocolConfig, dt: float | None = None) -> TrackCoverage:
    """Refuse a scene none of whose tracks can give a sample at ``cfg``'s observation and future
    (on a grid of ``dt`` s, the model's; default the scene's): a ValueError naming the longest
    track's span, the future asked, and the advice to score short clips with a shorter
    ``--future`` (below the model's horizon). Returns the coverage otherwise.
    """
    grid = scene.resampled(dt or scene.dt)
    cov = TrackCoverage.of(scene, grid, cfg)
    if cov.track_ids and cov.too_short == cov.track_ids:
        room = cov.longest_s - cfg.obs_s
        advice = (f"score short clips with a shorter --future (at most {room:.3g} s here, below the model's horizon)"
                  if room >= grid.dt else f"shorten --obs too, so that --obs + --future fit in {cov.longest_s:.3g} s")
        raise ValueError(f"{scene.name}: every one of the {len(cov.track_ids)} tracks is shorter than --obs "
                         f"{cfg.obs_s:g} s + --future {cfg.fut_s:g} s = {cov.needed_s:.3g} s (the longest spans "
                         f"{cov.longest_s:.3g} s), so no sample can be scored with a {cfg.fut_s:g} s horizon; "
                         f"{advice}")
    return cov


def _manoeuvre_context(scene: Scene, s: Sample, zone: float | None) -> dict:
    """What the manoeuvre metrics need of a decision event (its true corner, label and zone);
    nothing for other samples, whose labels follow the paper's protocol (NaN manoeuvre metrics).
    """
    if s.kind != "decision":
        return {}
    return {"corner": scene.corner(s.corner_id), "label": s.label, "zone": zone}


def _sample_name(scene: Scene, s: Sample) -> str:
    """A sample as the prediction gate names it: scene, track, time and kind."""
    return f"{scene.name} track {s.track_id!r} at t={s.t0:g} s ({s.kind} sample)"


def _namer(scene: Scene, chunk: list[Sample]) -> Callable[[int], str]:
    """``describe(i)`` for the gate: the name of sample ``i`` of ``chunk``."""
    return lambda i: _sample_name(scene, chunk[i])


def score_samples(model: Predictor, scene: Scene, samples: list[Sample], *, timed: bool = False,
                  batch: int = 256, model_corners: dict | None = None,
                  zone: float | None = None) -> tuple[list[dict], list[float], list]:
    """Per-sample metric rows, per-call latencies (s) when ``timed``, and the predictions.

    ``model_corners`` (corner id -> Corner) replaces the corners the *model* is given, while the
    samples stay those of the true corners: how a curb-prior error alone moves the numbers.
    """
    rows: list[dict] = []
    lat: list[float] = []
    preds: list = []
    for start in range(0, len(samples), 1 if timed else batch):
        chunk = samples[start:start + (1 if timed else batch)]
        corners = [model_corners[s.corner_id] if model_corners else scene.corner(s.corner_id) for s in chunk]
        out = gated_predict_batch(model, [s.obs for s in chunk], corners, [s.signal for s in chunk],
                                  describe=_namer(scene, chunk), timings=lat)
        for s, p in zip(chunk, out):
            rows.append(sample_metrics(p.paths, p.weights, s.future, s.obs[-1], scene.dt,
                                       **_manoeuvre_context(scene, s, zone)))
            preds.append(p)
    return rows, lat, preds


#: the fields of a decision block, in order (``metrics.json`` ``decisions[tau]``)
DECISION_FIELDS = ("n_samples", "n_tracks", "manoeuvre_accuracy", "manoeuvre_top1", "accuracy", "ade", "fde",
                   "min_ade_6", "min_fde_6", "miss_rate_2m", "brier_min_fde", "nll_5s", "fallback_share",
                   "fixed_manoeuvre_accuracy", "fixed_heading_accuracy")
#: the metrics whose paired difference to constant velocity every decision block states
DELTA_METRICS = ("manoeuvre_accuracy", "min_fde_6", "fde")


def _decision_block(rows: list[dict], cv_rows: list[dict], samples: list[Sample], preds: list, *,
                    seed: int, cov: TrackCoverage | None = None, label: str | None = None) -> dict:
    """One decision block over ``samples``: the metrics, the floors over moving walkers, the
    paired difference to constant velocity by track (``delta_vs_cv``) and, given ``cov``, the
    block's ``coverage`` (of the tracks with a row of ``label`` when given).
    """
    agg = aggregate(rows, [s.label for s in samples])
    out: dict = {k: agg.get(k) for k in DECISION_FIELDS if k in agg}
    out["n_samples"] = len(samples)
    out["n_tracks"] = len({s.track_id for s in samples})
    out["fallback_share"] = float(np.mean([p.fallback for p in preds])) if preds else 0.0
    moving = [s for s in samples if not s.standing]
    out["fixed_manoeuvre_accuracy"] = fixed_manoeuvre_accuracy([s.label for s in moving])[0]
    out["fixed_heading_accuracy"] = fixed_heading_accuracy([s.obs for s in moving], [s.future for s in moving])[0]
    out["n_standing"] = len(samples) - len(moving)
    out["per_manoeuvre"] = agg.get("per_manoeuvre", {})
    tracks = [s.track_id for s in samples]
    delta = {}
    for k in DELTA_METRICS:
        d = np.array([r[k] - c[k] for r, c in zip(rows, cv_rows)], float)
        ok = np.isfinite(d)
        lo, hi = bootstrap_by_track(d[ok], np.asarray(tracks)[ok], seed=seed)
        delta[k] = [float(d[ok].mean()) if ok.any() else float("nan"), lo, hi]
    out["delta_vs_cv"] = delta
    if cov is not None:
        out["coverage"] = cov.block(samples, label)
    return out


def _labelled_decision_block(rows: list[dict], cv_rows: list[dict], samples: list[Sample], preds: list, *,
                             seed: int, cov: TrackCoverage) -> dict:
    """:func:`_decision_block` with its ``coverage`` and, when the scene has labels, the same block
    for each label's samples (``per_label``).
    """
    out = _decision_block(rows, cv_rows, samples, preds, seed=seed, cov=cov)
    if cov.labels:
        out["per_label"] = {
            lab: _decision_block([rows[i] for i in idx], [cv_rows[i] for i in idx], [samples[i] for i in idx],
                                 [preds[i] for i in idx], seed=seed, cov=cov, label=lab)
            for lab, idx in by_label(samples, cov.labels).items()}
    return out


def evaluate_decisions(model, scene: Scene, cfg: ProtocolConfig, taus=DECISION_TAUS_S, *, seed: int = 0,
                       model_corners: dict | None = None, keep_samples: bool = False,
                       cov: TrackCoverage | None = None) -> dict:
    """The ``decisions`` blocks of ``metrics.json``: for each tau (s) the decision events of
    ``scene`` (resampled at the model's dt), all of them and those whose walker moves (``moving``),
    each with its paired difference to constant velocity on the same samples, its ``coverage``
    (``cov``; default: that of ``scene`` itself) and ``per_label`` blocks when the scene has labels.
    """
    return _evaluate_decisions(model, scene, cfg, taus, seed=seed, model_corners=model_corners,
                               keep_samples=keep_samples, cov=cov)[0]


def _evaluate_decisions(model, scene: Scene, cfg: ProtocolConfig, taus, *, seed: int, model_corners: dict | None,
                        keep_samples: bool, cov: TrackCoverage | None) -> tuple[dict, set[str]]:
    """:func:`evaluate_decisions` and the ids of the tracks giving at least one decision event."""
    horizon_s = getattr(model, "horizon_s", cfg.fut_s)
    cov = cov or TrackCoverage.of(scene, scene, cfg)
    out: dict = {}
    used: set[str] = set()
    for tau in taus:
        events, skipped = decision_events(scene, cfg, float(tau))
        used.update(s.track_id for s in events)
        rows, _, preds = score_samples(model, scene, events, model_corners=model_corners, zone=cfg.zone_m)
        cv_rows = [sample_metrics(extrapolate(s.obs, horizon_s, scene.dt)[None], np.ones(1), s.future, s.obs[-1],
                                  scene.dt, **_manoeuvre_context(scene, s, cfg.zone_m)) for s in events]
        block = _labelled_decision_block(rows, cv_rows, events, preds, seed=seed, cov=cov)
        moving = [i for i, s in enumerate(events) if not s.standing]
        block["moving"] = _labelled_decision_block([rows[i] for i in moving], [cv_rows[i] for i in moving],
                                                   [events[i] for i in moving], [preds[i] for i in moving],
                                                   seed=seed, cov=cov)
        block["skipped"] = skipped
        if keep_samples:
            block["samples"] = {k: [r[k] for r in rows]
                                for k in DELTA_METRICS + ("miss_rate_2m", "manoeuvre_top1", "brier_min_fde", "nll_5s")}
            block["samples"].update({f"cv_{k}": [r[k] for r in cv_rows] for k in DELTA_METRICS})
            block["samples"].update({"track": [s.track_id for s in events], "label": [s.label for s in events],
                                     "standing": [bool(s.standing) for s in events],
                                     "row_label": [s.row_label for s in events]})
        out[f"{float(tau):g}"] = block
    return out, used


def _event_block(rows: list[dict], samples: list[Sample], preds: list, *, seed: int, cov: TrackCoverage,
                 label: str | None = None) -> dict:
    """The corner entry events' fields over ``samples``: the metrics per manoeuvre, the fallback
    share, the fixed-heading floor and the accuracy's bootstrap interval.
    """
    out = aggregate(rows, [s.label for s in samples])
    out["fallback_share"] = float(np.mean([p.fallback for p in preds])) if preds else 0.0
    out["fixed_heading_accuracy"], out["fixed_heading_deg"] = fixed_heading_accuracy(
        [s.obs for s in samples], [s.future for s in samples])
    out["accuracy_ci95"] = list(bootstrap_interval([r["accuracy"] for r in rows], seed=seed))
    if label is not None:
        out["coverage"] = cov.block(samples, label)
    return out


def _window_block(rows: list[dict], samples: list[Sample], preds: list, *, cov: TrackCoverage,
                  label: str | None = None) -> dict:
    """The sliding windows' fields over ``samples``: the metrics per manoeuvre, the fallback share,
    the fixed-heading floor, the tracks they come from and the ``coverage``.
    """
    out = aggregate(rows, [s.label for s in samples])
    out["fallback_share"] = float(np.mean([p.fallback for p in preds])) if preds else 0.0
    out["fixed_heading_accuracy"], out["fixed_heading_deg"] = fixed_heading_accuracy(
        [s.obs for s in samples], [s.future for s in samples])
    out["n_tracks"] = len({s.track_id for s in samples})
    out["coverage"] = cov.block(samples, label)
    return out


#: a track supplying more than this share of the sliding windows is named in a warning
DOMINANT_TRACK_SHARE = 0.10


class DominantTrackWarning(UserWarning):
    """One track supplies more than :data:`DOMINANT_TRACK_SHARE` of the sliding windows (a walker
    standing for minutes gives a window every stride), so the windows' figures mostly measure it.
    """


def _window_balance(rows: list[dict], samples: list[Sample], scene: Scene) -> dict:
    """How the sliding windows spread over tracks, and the windows' figures over moving walkers
    only (``moving``: windows whose walker is faster than ``MOVING_SPEED`` at the end of the
    observation). The default window set is unchanged; this is reported beside it, and a
    :class:`DominantTrackWarning` names a track above :data:`DOMINANT_TRACK_SHARE` of them (or
    above twice its fair share, ``2 / n_tracks``, when there are fewer than 20 tracks: of 10, each
    supplies 10% on average).
    """
    if not samples:
        return {}
    ids, counts = np.unique([str(s.track_id) for s in samples], return_counts=True)
    top = int(np.argmax(counts))
    share = float(counts[top] / len(samples))
    moving = [i for i, s in enumerate(samples) if observed_speed(s.obs, scene.dt) >= MOVING_SPEED]
    out: dict = {"largest_track": {"track": str(ids[top]), "n_windows": int(counts[top]), "share": share},
                 "n_standing": len(samples) - len(moving)}
    mv = aggregate([rows[i] for i in moving], [samples[i].label for i in moving]) if moving else {}
    out["moving"] = {"n_samples": len(moving), "n_tracks": len({samples[i].track_id for i in moving}),
                     **{k: mv.get(k) for k in ("accuracy", "ade", "fde") if k in mv}}
    limit = max(DOMINANT_TRACK_SHARE, 2.0 / len(ids))  # of a few tracks, each has a large share by right
    out["largest_track"]["warn_above"] = limit
    if share > limit:
        m = out["moving"]
        fig = (f"; over moving walkers only: {m['n_samples']} windows, accuracy {m['accuracy']:.1f}%"
               if m.get("accuracy") is not None else "; no window of a moving walker")
        warnings.warn(f"{scene.name}: track {str(ids[top])!r} supplies {counts[top]} of the {len(samples)} sliding "
                      f"windows ({100 * share:.0f}%, more than {100 * limit:.0f}%), so the windows' "
                      f"figures mostly measure it ({out['n_standing']} windows of standing walkers){fig} "
                      "(metrics.json windows.moving)", DominantTrackWarning, stacklevel=3)
    return out


def _per_label(block_fn, rows: list[dict], samples: list[Sample], preds: list, cov: TrackCoverage, **kw) -> dict:
    """``block_fn`` over each label's samples: a block's ``per_label``."""
    return {lab: block_fn([rows[i] for i in idx], [samples[i] for i in idx], [preds[i] for i in idx], cov=cov,
                          label=lab, **kw)
            for lab, idx in by_label(samples, cov.labels).items()}


def evaluate(model: Predictor, scene: Scene, cfg: ProtocolConfig | None = None, *,
             windows: bool = True, max_windows: int | None = 2000, seed: int = 0,
             keep_samples: bool = False, model_corners: dict | None = None, taus=DECISION_TAUS_S) -> dict:
    """``metrics.json`` content for ``model`` on ``scene`` (already restricted to its test tracks).

    ``model_corners``: corners given to the model instead of the scene's (see :func:`score_samples`);
    ``taus``: the decision events' times before the decision (s; empty: none). Coverage and the
    per-label blocks: see the module docstring.
    """
    cfg = cfg or ProtocolConfig()
    grid = scene.resampled(getattr(model, "dt", scene.dt))
    cov = TrackCoverage.of(scene, grid, cfg)
    scene = grid
    events, skipped = entry_events(scene, cfg)
    rows, lat, preds = score_samples(model, scene, events, timed=True, model_corners=model_corners)
    out = _event_block(rows, events, preds, seed=seed, cov=cov)
    out["median_predict_s"] = float(np.median(lat)) if lat else float("nan")
    out["skipped"] = skipped
    out["entry_coverage"] = cov.block(events)
    if cov.labels:
        out["per_label"] = _per_label(_event_block, rows, events, preds, cov, seed=seed)
    out["decisions"], used = _evaluate_decisions(model, scene, cfg, taus, seed=seed, model_corners=model_corners,
                                                 keep_samples=keep_samples, cov=cov)
    used.update(s.track_id for s in events)
    if keep_samples:  # per-event rows, for pooled intervals across seeds
        out["samples"] = {"accuracy": [r["accuracy"] for r in rows], "mhd": [r["mhd"] for r in rows],
                          "ade": [r["ade"] for r in rows], "fde": [r["fde"] for r in rows],
                          "label": [s.label for s in events], "corner": [s.corner_id for s in events],
                          "track": [s.track_id for s in events], "row_label": [s.row_label for s in events]}
    if windows:
        win = sliding_windows(scene, cfg)
        if max_windows is not None and len(win) > max_windows:
            rng = np.random.default_rng(seed)
            win = [win[i] for i in sorted(rng.choice(len(win), max_windows, replace=False))]
        wrows, _, wpreds = score_samples(model, scene, win, model_corners=model_corners)
        out["windows"] = _window_block(wrows, win, wpreds, cov=cov)
        out["windows"].update(_window_balance(wrows, win, scene))
        if cov.labels:
            out["windows"]["per_label"] = _per_label(_window_block, wrows, win, wpreds, cov)
        used.update(s.track_id for s in win)
        if keep_samples:  # per-window rows with their tracks, for intervals by track (tasnsc.evaluation.intervals)
            out["windows"]["samples"] = {k: [r[k] for r in wrows]
                                         for k in ("accuracy", "top1", "mhd", "ade", "fde", "nll_5s")}
            out["windows"]["samples"].update({"track": [s.track_id for s in win], "label": [s.label for s in win],
                                              "fallback": [bool(p.fallback) for p in wpreds],
                                              "row_label": [s.row_label for s in win]})
    out["coverage"] = cov.summary(used)
    return out
