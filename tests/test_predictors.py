"""The contract every predictor keeps: shapes, weights, world frame, persistence, parameters."""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from experiments.models import MODELS, make_model
from tasnsc import TASNSC, entry_events, load_model
from tasnsc.evaluation.evaluate import evaluate


@pytest.fixture(scope="module")
def events(scene60):
    ev = entry_events(scene60)[0][:25]
    assert len(ev) == 25
    return ev


@pytest.fixture(scope="module", params=[m for m in MODELS if m != "tasnsc-signal"])
def fitted(request, fitted_on_scene90):
    return request.param, fitted_on_scene90(request.param)


def test_shapes_weights_and_world_frame(fitted, scene60, events):
    name, model = fitted
    corners = [scene60.corner(e.corner_id) for e in events]
    preds = model.predict_batch([e.obs for e in events], corners, [e.signal for e in events])
    assert len(preds) == len(events)
    for e, p in zip(events, preds):
        assert p.paths.ndim == 3 and p.paths.shape[1:] == (50, 2), name
        assert p.weights.shape == (len(p.paths),) and np.isclose(p.weights.sum(), 1.0) and (p.weights > 0).all()
        assert np.isfinite(p.paths).all()
        assert np.linalg.norm(p.paths[:, 0] - e.obs[-1], axis=1).max() < 1.0, name  # starts at the walker


def test_save_load_round_trip(fitted, scene60, events, tmp_path):
    name, model = fitted
    path = model.save(tmp_path / f"{name}.npz")
    again = load_model(path)
    assert type(again) is type(model) and again.get_params() == model.get_params()
    corners = [scene60.corner(e.corner_id) for e in events]
    a = model.predict_batch([e.obs for e in events], corners)
    b = again.predict_batch([e.obs for e in events], corners)
    for x, y in zip(a, b):
        assert np.allclose(x.paths, y.paths) and np.allclose(x.weights, y.weights) and x.fallback == y.fallback


def test_clone_params_and_not_fitted(fitted, scene60, events):
    name, model = fitted
    c = clone(model)
    assert c.get_params() == model.get_params() and not hasattr(c, "fitted_")
    assert repr(c).startswith(type(model).__name__ + "(")
    with pytest.raises(ValueError, match="Invalid parameter 'no_such_parameter'"):
        c.set_params(no_such_parameter=1)
    if name != "cv":  # constant velocity learns nothing (its tags say requires_fit=False)
        with pytest.raises(NotFittedError, match="call fit"):
            c.predict(events[0].obs, scene60.corner(events[0].corner_id))
    else:
        assert c.predict(events[0].obs).paths.shape == (1, 50, 2)


def test_knn_is_a_real_peer(scene90, scene60):
    """The nearest-neighbour peer learns: far above constant velocity on the synthetic corners."""
    knn = evaluate(make_model("knn").fit(scene90), scene60, windows=False)
    cv = evaluate(make_model("cv"), scene60, windows=False)
    assert knn["accuracy"] > cv["accuracy"] + 10, (knn["accuracy"], cv["accuracy"])
    assert knn["fde"] < cv["fde"]


def test_make_model_params(tmp_path):
    m = make_model("tasnsc", params={"density_bandwidth": 0.5})
    assert m.density_bandwidth == 0.5
    with pytest.raises(ValueError, match="Invalid parameter 'bandwidth' for estimator CurbsideKNN"):
        make_model("knn", params={"bandwidth": 1})
    with pytest.raises(ValueError, match="'path_mode' parameter of TASNSC must be a str among"):
        make_model("tasnsc", params={"path_mode": "teleport"}).fit([])


def test_batched_grouping_matches_the_single_one():
    from tasnsc.learning.grouping import group_futures, group_futures_batch

    rng = np.random.default_rng(3)
    fut = np.cumsum(rng.normal(0, 0.3, (20, 12, 50, 2)), axis=2)
    bp, bw = group_futures_batch(fut, 1.5, 4)
    for r in range(len(fut)):
        p, w = group_futures(fut[r], 1.5, 4)
        assert np.allclose(bw[r, :len(w)], w) and np.allclose(bw[r, len(w):], 0)
        assert np.allclose(bp[r, :len(w)], p)


def test_small_batches_group_as_large_ones():
    """Up to SMALL_BATCH sets are grouped by the plain-Python pass, more by the vectorised one: the same groups."""
    from tasnsc.learning.grouping import SMALL_BATCH, group_futures, group_futures_batch

    rng = np.random.default_rng(4)
    fut = np.cumsum(rng.normal(0, 0.3, (SMALL_BATCH + 4, 12, 50, 2)), axis=2)
    big_p, big_w = group_futures_batch(fut, 1.5, 4)
    small_p, small_w = group_futures_batch(fut[:5], 1.5, 4)
    assert np.array_equal(small_w, big_w[:5]) and np.array_equal(small_p, big_p[:5])
    p, w = group_futures(fut[0], 1.5, 4)
    assert np.allclose(small_w[0, :len(w)], w) and np.allclose(small_p[0, :len(w)], p)


class _Field:
    """Two hand-made patterns in the learning frame: 0 walks +x with support while x < 2 m,
    1 walks +y everywhere; pattern 0's successor is 1 (probability 1)."""

    def gather(self, pat):
        return _FieldState(np.asarray(pat))


class _FieldState:
    def __init__(self, pat):
        self.pat = pat

    def mean_and_support(self, q):
        v = np.where((self.pat == 0)[:, None], [[1.0, 0.0]], [[0.0, 1.0]])
        support = np.where(self.pat == 0, (q[:, 0] < 2.0).astype(float), 1.0)
        return v, support


def test_rollout_switches_to_the_successor_pattern():
    """A path that leaves its pattern's support continues on the pattern's successor."""
    from dataclasses import replace

    from tasnsc.learning.rollout import integrate
    from tasnsc.learning.state import PatternModel, PredictSettings

    settings = replace(PredictSettings.of(TASNSC()), support_threshold=0.1)
    model = PatternModel(fields=_Field(), table=None, density=None, log_prior=np.zeros(2), exemplars=None,
                         successors=[(np.array([1]), np.array([1.0])), (np.array([], int), np.array([]))], roi=None)
    last_q = np.zeros((2, 2))
    paths, w, owner = integrate(model, settings, np.array([0, 1]), np.array([0.7, 0.3]), np.array([0, 1]), last_q,
                                np.ones(2), None)
    assert paths.shape == (2, 50, 2) and np.allclose(w, [0.7, 0.3]) and list(owner) == [0, 1]
    p0 = paths[0]
    turn = int(np.argmax(p0[:, 1] > 0))  # the first step on the successor
    assert turn > 0 and np.isclose(p0[turn - 1, 0], 2.0, atol=0.11) and np.allclose(p0[:turn, 1], 0)
    assert np.allclose(p0[turn:, 0], p0[turn - 1, 0]) and p0[-1, 1] > 2.5  # then along +y, no more +x
    assert np.allclose(paths[1, :, 0], 0) and np.isclose(paths[1, -1, 1], 5.0)  # pattern 1 has no successor
    # without a successor the path would walk on along +x
    model.successors = [(np.array([], int), np.array([])), (np.array([], int), np.array([]))]
    straight, _, _ = integrate(model, settings, np.array([0]), np.array([1.0]), np.array([0]), last_q[:1], np.ones(1),
                               None)
    assert np.allclose(straight[0, :, 1], 0) and straight[0, -1, 0] > 4.5


def test_loads_a_model_file_written_before_the_estimator_rework():
    """A format-2 file written by the code before the scikit-learn rework (tests/data) still loads.
    (Checked by hand for TASNSC, ASNSC and kNN files too: identical predictions; they are MBs.)"""
    from pathlib import Path

    from tasnsc import ConstantVelocity
    from tasnsc.predictors.persist import read_model

    m = read_model(Path(__file__).parent / "data" / "cv-v2-before-estimators.npz")
    assert type(m) is ConstantVelocity and m.get_params() == ConstantVelocity().get_params()
    obs = np.stack([np.arange(26) * 0.1, np.zeros(26)], axis=1)
    assert np.allclose(m.predict(obs).paths[0, -1], [2.5 + 5.0, 0.0])
