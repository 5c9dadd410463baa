"""Exemplar paths of the pattern predictors: futures past the region's edge, fitted to the
walker's pace and heading, and the constant-velocity expert whose weight the fit chooses."""

import json
from pathlib import Path

import numpy as np
import pytest

from tasnsc import TASNSC, load_model
from tasnsc.learning.rollout import MAX_ALIGN_TURN, align_futures
from tasnsc.learning.training import exemplar_windows, window_offsets

OFFSETS = window_offsets(2.5, 0.5, 0.1)  # 25, 20, ..., 0 steps back
SIND = Path(__file__).resolve().parents[2] / "shared" / "data" / "sind"


def _window(speed, heading_deg):
    """Description of a straight walk at ``speed`` m/s: positions 0.5 s apart, the last at the origin."""
    h = np.radians(heading_deg)
    t = -0.1 * OFFSETS.astype(float)
    return (np.stack([np.cos(h) * speed * t, np.sin(h) * speed * t], axis=1)).reshape(1, -1)


def test_align_pace_and_heading():
    fut = np.zeros((1, 1, 50, 2))
    fut[0, 0, :, 0] = 1.0 * 0.1 * np.arange(1, 51)  # neighbour walks on at 1 m/s along x
    nb = _window(1.0, 0.0)[None]  # (r=1, k=1, 2m)
    walker = _window(1.5, 20.0)
    same = align_futures(fut, nb, walker, OFFSETS, "none", 0.1)
    assert same is fut
    pace = align_futures(fut, nb, walker, OFFSETS, "pace", 0.1)
    assert np.allclose(pace[0, 0, -1], [7.5, 0.0])  # 1.5 m/s for 5 s, the neighbour's direction
    head = align_futures(fut, nb, walker, OFFSETS, "heading", 0.1)
    assert np.allclose(head[0, 0, -1], 7.5 * np.array([np.cos(np.radians(20)), np.sin(np.radians(20))]))
    wide = align_futures(fut, nb, _window(1.0, 80.0), OFFSETS, "heading", 0.1)  # turns are clipped
    assert np.isclose(np.arctan2(wide[0, 0, -1, 1], wide[0, 0, -1, 0]), MAX_ALIGN_TURN)
    slow = align_futures(fut, nb, _window(0.1, 80.0), OFFSETS, "heading", 0.1)  # a slow heading is not trusted
    assert np.allclose(slow[0, 0, -1], [2.5, 0.0])  # pace clipped at half the neighbour's, no turn


def test_exemplar_futures_run_into_what_followed_the_visit():
    """A window near the end of a visit gets its future from the walker's positions after it."""
    q = np.stack([0.1 * np.arange(40.0), np.zeros(40)], axis=1)  # 4 s inside the region
    tail = np.stack([4.0 + 0.1 * np.arange(50.0), np.zeros(50)], axis=1)  # 5 s after leaving it
    lab = np.zeros(40, int)
    args = ([(q, q)], [lab], {(0, 0): 0}, OFFSETS, 50, 5)
    X, F, pat, traj, ends = exemplar_windows(*args)
    assert len(X) == 0  # no window of a 4 s visit has 5 s of future inside it
    X, F, pat, traj, ends = exemplar_windows(*args, tails=[tail])
    assert len(X) == 3 and (traj == 0).all() and list(ends) == [25, 30, 35]
    assert np.allclose(F[:, -1, 0], 5.0) and np.allclose(F[:, :, 1], 0.0)  # straight on at 1 m/s


def test_cv_weight_is_fitted_and_used(fitted_on_scene90, scene60):
    model = fitted_on_scene90("tasnsc")
    assert model.cv_weight == "auto" and 0.0 <= model.cv_weight_ < 0.3  # learnable synthetic corners
    from tasnsc import entry_events

    ev = entry_events(scene60)[0][:10]
    corners = [scene60.corner(e.corner_id) for e in ev]
    fixed = TASNSC(cv_weight=0.25, max_iter=5).fit(scene60)
    assert fixed.cv_weight_ == 0.25
    for e, p in zip(ev, fixed.predict_batch([e.obs for e in ev], corners)):
        if p.fallback:
            continue
        cv = e.obs[-1] + (e.obs[-1] - e.obs[-11]) * np.arange(1, 51)[:, None] / 10.0
        hit = np.flatnonzero(np.abs(p.paths - cv).max(axis=(1, 2)) < 1e-9)
        assert len(hit) >= 1 and np.isclose(p.weights[hit].sum(), 0.25) and np.isclose(p.weights.sum(), 1.0)
    with pytest.raises(ValueError, match="cv_weight"):
        TASNSC(cv_weight=1.5).fit(scene60)
    with pytest.raises(ValueError, match="cv_weight"):
        TASNSC(cv_weight="sometimes").fit(scene60)


@pytest.mark.skipif(not (SIND / "chongqing" / "map.osm").exists(), reason=f"SinD samples not found at {SIND}")
def test_cv_weight_is_heavy_where_futures_do_not_carry_over(tmp_path):
    """On the small real sample (40 walkers, diagonal crossings) the fit's own held-out check finds
    that constant velocity explains the walkers' futures better than the learned ones."""
    from tasnsc.data.adapters.sind import import_sind

    model = TASNSC().fit(import_sind(SIND / "chongqing"))
    assert model.cv_weight_ > 0.5


def test_files_without_the_new_parameters_keep_their_predictions(fitted_on_scene90, scene60, tmp_path):
    """A model file written before ``exemplar_align``, ``cv_weight`` and ``coverage_mass`` existed
    loads with the behaviour it had: no alignment, no constant-velocity expert, the absolute
    coverage level alone."""
    model = fitted_on_scene90("tasnsc")
    path = model.save(tmp_path / "m.npz")
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["__header__"]))
    for k in ("exemplar_align", "cv_weight", "coverage_mass"):
        header["params"].pop(k)
    header["meta"].pop("cv_weight")
    arrays["__header__"] = np.array(json.dumps(header))
    np.savez(tmp_path / "old.npz", **arrays)
    old = load_model(tmp_path / "old.npz")
    assert old.exemplar_align == "none" and old.cv_weight == 0.0 and old.cv_weight_ == 0.0
    assert old.coverage_mass == 1.0
    from tasnsc import entry_events

    ev = entry_events(scene60)[0][:10]
    corners = [scene60.corner(e.corner_id) for e in ev]
    ref = load_model(path).set_params(exemplar_align="none", coverage_mass=1.0)
    ref.exemplars_.align, ref.cv_weight_ = "none", 0.0
    for a, b in zip(old.predict_batch([e.obs for e in ev], corners), ref.predict_batch([e.obs for e in ev], corners)):
        assert np.allclose(a.paths, b.paths) and np.allclose(a.weights, b.weights)
