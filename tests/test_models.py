import json

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from tasnsc import ASNSC, TASNSC, ConstantVelocity, entry_events, load_model
from tasnsc.data.synthetic import make_intersection
from tasnsc.evaluation.evaluate import evaluate
from tasnsc.predictors.base import MODEL_VERSION


@pytest.fixture(scope="module")
def fitted(fitted_on_scene90):
    return fitted_on_scene90("tasnsc")  # TASNSC(seed=0) fitted on scene90, shared with other test modules


@pytest.fixture(scope="module")
def events(scene60):
    ev = entry_events(scene60)[0]
    assert len(ev) >= 30  # the tests below use the first 12, 20 and 30
    return ev


def test_prediction_shapes_and_weights(fitted, scene60, events):
    for e in events[:20]:
        p = fitted.predict(e.obs, scene60.corner(e.corner_id))
        assert p.paths.ndim == 3 and p.paths.shape[1:] == (50, 2)
        assert p.weights.shape == (len(p.paths),)
        assert np.isclose(p.weights.sum(), 1.0) and np.all(p.weights > 0)
        assert np.all(np.isfinite(p.paths))
        assert np.linalg.norm(p.paths[:, 0] - e.obs[-1], axis=1).max() < 0.5  # starts where the walker is


def test_batch_matches_single(fitted, scene60, events):
    ev = events[:12]
    corners = [scene60.corner(e.corner_id) for e in ev]
    batch = fitted.predict_batch([e.obs for e in ev], corners)
    for e, c, b in zip(ev, corners, batch):
        s = fitted.predict(e.obs, c)
        assert np.allclose(s.paths, b.paths) and np.allclose(s.weights, b.weights)


def test_save_load_round_trip(fitted, scene60, events, tmp_path):
    path = fitted.save(tmp_path / "m.npz")
    back = load_model(path)
    assert isinstance(back, TASNSC) and back.get_params() == fitted.get_params()
    e = events[0]
    c = scene60.corner(e.corner_id)
    a, b = fitted.predict(e.obs, c), back.predict(e.obs, c)
    assert np.allclose(a.paths, b.paths) and np.allclose(a.weights, b.weights)


def test_refuses_an_incompatible_version(fitted, tmp_path):
    path = fitted.save(tmp_path / "m.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["__header__"]))
    header["version"] = MODEL_VERSION + 1
    arrays["__header__"] = np.array(json.dumps(header))
    np.savez(tmp_path / "new.npz", **arrays)
    with pytest.raises(ValueError, match=rf"version {MODEL_VERSION + 1}; this tasnsc reads version {MODEL_VERSION}"):
        load_model(tmp_path / "new.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a tasnsc-model file"):
        load_model(tmp_path / "junk.npz")


def test_unfitted_and_missing_corner(events):
    with pytest.raises(NotFittedError, match="call fit"):
        TASNSC().predict(events[0].obs, None)
    with pytest.raises(ValueError, match="at least 3"):
        TASNSC().fit(make_intersection(90.0, 1, seed=0).subset([]))


def test_tasnsc_needs_a_corner(fitted, events):
    with pytest.raises(ValueError, match="corner is required"):
        fitted.predict(events[0].obs, None)


def test_constant_velocity_extrapolates():
    obs = np.stack([np.arange(26) * 0.13, np.zeros(26)], axis=1)
    p = ConstantVelocity().fit().predict(obs)
    assert p.paths.shape == (1, 50, 2)
    assert np.allclose(p.paths[0, -1], [obs[-1, 0] + 1.3 * 5.0, 0.0])


def test_signal_context_changes_predictions(scene60, events):
    m = TASNSC(use_signal=True, seed=0).fit(make_intersection(90.0, 80, seed=11))  # half of scene90: quicker
    assert m.fields_.X.shape[2] == 4
    diffs = []
    for e in events[:30]:
        c = scene60.corner(e.corner_id)
        a = m.predict(e.obs, c, [1.0, 0.0]).best
        b = m.predict(e.obs, c, [0.0, 1.0]).best
        diffs.append(np.linalg.norm(a[-1] - b[-1]))
    assert max(diffs) > 0.5


def _transfer(seeds, n_train=250):
    test60 = make_intersection(60.0, 200, seed=100, geometry="curbside")
    acc = {"T90": [], "T60": [], "A90": []}
    for s in range(seeds):
        tr90 = make_intersection(90.0, n_train, seed=10 + s, geometry="curbside")
        tr60 = make_intersection(60.0, n_train, seed=20 + s, geometry="curbside")
        acc["T90"].append(evaluate(TASNSC(seed=s).fit(tr90), test60, windows=False)["accuracy"])
        acc["T60"].append(evaluate(TASNSC(seed=s).fit(tr60), test60, windows=False)["accuracy"])
        if s == 0:
            acc["A90"].append(evaluate(ASNSC(seed=s).fit(tr90), test60, windows=False)["accuracy"])
    cv = evaluate(ConstantVelocity(), test60, windows=False)["accuracy"]
    return (*(float(np.mean(v)) for v in acc.values()), cv, acc)


def test_transfer_target():
    """TASNSC trained at 90 deg and tested at 60 deg is within 2 points of TASNSC trained and
    tested at 60 deg (the issue's target); ASNSC trained at 90 deg is clearly worse at 60 deg
    (synthetic corners whose behaviour is fixed in curbside coordinates, the paper's assumption).
    One small draw here: 150 training tracks per angle (measured 81.9% vs 83.7%, ASNSC 47.7%,
    constant velocity 58.5%); the three-draw version on 250 training tracks is ``-m slow``
    (measured 83.3% vs 81.8%, TASNSC's draws within 2.0 points of each other)."""
    t90, t60, a90, cv, acc = _transfer(seeds=1, n_train=150)
    assert abs(t90 - t60) <= 2.0, acc
    assert a90 < t90 - 15.0, acc
    assert t90 > cv + 10.0, (acc, cv)


@pytest.mark.slow
def test_transfer_target_three_draws():
    t90, t60, a90, cv, acc = _transfer(seeds=3)
    assert abs(t90 - t60) <= 2.0, acc
    assert a90 < t90 - 15.0, acc


def test_tabulated_flow_matches_the_exact_gp(fitted, scene60, events):
    exact = TASNSC(**{**fitted.get_params(), "flow_grid_cell": 0.0})
    exact.__dict__.update({k: v for k, v in fitted.__dict__.items() if k.endswith("_")})
    gaps = []
    for e in events[:30]:
        c = scene60.corner(e.corner_id)
        a, b = fitted.predict(e.obs, c), exact.predict(e.obs, c)
        assert a.paths.shape == b.paths.shape and np.allclose(a.weights, b.weights)
        gaps.append(np.abs(a.paths - b.paths).max())
    assert np.median(gaps) < 0.15 and max(gaps) < 0.6


def test_walkers_outside_every_pattern_fall_back_to_extrapolation(fitted):
    far = np.stack([500 + np.arange(26) * 0.13, np.full(26, 500.0)], axis=1)  # nowhere near the training data
    from tasnsc import Corner

    corner = Corner.from_curbs("far", (0.0, 0.0), (1, 0), (0, 1))  # 500 m from the corner
    p = fitted.predict(far, corner)  # coverage is on by default
    assert p.fallback and p.paths.shape == (1, 50, 2)
    assert np.allclose(p.paths[0, -1], [far[-1, 0] + 1.3 * 5.0, 500.0])
    paper = TASNSC(**{**fitted.get_params(), "coverage": False})  # the method as published
    paper.__dict__.update({k: v for k, v in fitted.__dict__.items() if k.endswith("_")})
    assert not paper.predict(far, corner).fallback


def test_standing_walker_gets_the_stay_path(fitted, scene60, events):
    e = events[0]
    still = np.repeat(e.obs[-1:], len(e.obs), axis=0) + np.random.default_rng(0).normal(0, 0.005, e.obs.shape)
    p = fitted.predict(still, scene60.corner(e.corner_id))
    assert p.fallback and np.linalg.norm(p.paths[0, -1] - still[-1]) < 0.5

