"""Every registered predictor is a scikit-learn estimator and keeps the predictor contract:
clone, get_params / set_params, parameter validation at fit, NotFittedError before fit, identical
predict signatures, and a model file that loads back to identical predictions."""

import inspect

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError
from sklearn.utils import get_tags
from sklearn.utils._param_validation import Interval, generate_invalid_param_val, make_constraint

from experiments.models import MODELS, make_model
from tasnsc import Predictor, entry_events, load_model
from tasnsc.data.synthetic import make_intersection

PLUGIN = "examples.damped_velocity:DampedVelocity"
SPECS = [*MODELS, PLUGIN]
#: quick settings of the pattern models: the same structure (context, path mode, coverage), less work
FAST = {"n_atoms": 4, "max_iter": 4, "gp_optimise": False, "max_points": 20}


def fast_model(spec):
    m = make_model(spec, 0)
    return m.set_params(**{k: v for k, v in FAST.items() if k in m.get_params()})


@pytest.fixture(scope="module")
def small():
    return make_intersection(90.0, 40, seed=5)


@pytest.fixture(scope="module")
def events(scene60):
    ev = entry_events(scene60)[0][:12]
    assert len(ev) == 12
    return ev


def inputs(scene, events):
    return [e.obs for e in events], [scene.corner(e.corner_id) for e in events], [e.signal for e in events]


@pytest.mark.parametrize("spec", SPECS)
def test_is_an_estimator_with_keyword_only_parameters(spec):
    model = make_model(spec, 0)
    cls = type(model)
    assert isinstance(model, BaseEstimator) and isinstance(model, Predictor)
    sig = inspect.signature(cls)
    assert sig.parameters, spec
    assert all(p.kind is p.KEYWORD_ONLY for p in sig.parameters.values()), sig
    assert not any("_params" in vars(k) for k in cls.__mro__), "parameters are declared once, in __init__"
    assert sorted(model.get_params()) == sorted(sig.parameters)
    with pytest.raises(TypeError):
        cls(1.0)  # keyword-only
    # __init__ stores its arguments unchanged: the defaults, and a value given as is
    assert cls().get_params() == {k: p.default for k, p in sig.parameters.items()}
    marker = (4.0,)
    assert cls(horizon_s=marker).horizon_s is marker


@pytest.mark.parametrize("spec", SPECS)
def test_clone_and_params_round_trip(spec):
    model = make_model(spec, 0)
    c = clone(model)
    assert type(c) is type(model) and c is not model and c.get_params() == model.get_params()
    params = model.get_params()
    other = type(model)()
    assert other.set_params(**params) is other and other.get_params() == params
    assert other.set_params(horizon_s=4.0).get_params()["horizon_s"] == 4.0
    assert "horizon_s=4.0" in repr(other) and repr(other).startswith(type(model).__name__ + "(")
    assert clone(other).horizon_s == 4.0
    with pytest.raises(ValueError, match="no_such_parameter"):
        other.set_params(no_such_parameter=1)


@pytest.mark.parametrize("spec", SPECS)
def test_not_fitted_before_fit(spec, scene60, events):
    model = make_model(spec, 0)
    obs, corners, signals = inputs(scene60, events)
    if get_tags(model).requires_fit:
        with pytest.raises(NotFittedError, match="fit"):
            model.predict(obs[0], corners[0], signals[0])
        with pytest.raises(NotFittedError):
            model.predict_batch(obs, corners, signals)
        with pytest.raises(NotFittedError):
            model.save("never-written.npz")
    else:  # a model with nothing to learn says so in its tags, and predicts unfitted
        assert len(model.predict_batch(obs, corners, signals)) == len(obs)


def invalid_values(constraints):
    """Values that break every constraint of a parameter: a foreign type, and out-of-range numbers."""
    yield object()
    cons = [make_constraint(c) for c in constraints]
    for c in cons:
        if isinstance(c, Interval):
            try:
                bad = generate_invalid_param_val(c)
            except NotImplementedError:
                continue
            if not any(o.is_satisfied_by(bad) for o in cons):
                yield bad


@pytest.mark.parametrize("spec", SPECS)
def test_bad_parameter_value_raises_naming_it(spec, small):
    model = make_model(spec, 0)
    declared = type(model)._parameter_constraints
    assert declared and set(declared) <= set(model.get_params())
    if spec != PLUGIN:
        assert set(declared) == set(model.get_params()), "every built-in parameter has declared values"
    n = 0
    for name, constraints in declared.items():
        for bad in invalid_values(constraints):
            with pytest.raises(ValueError, match=f"'{name}' parameter"):
                clone(model).set_params(**{name: bad}).fit([small])
            n += 1
    assert n >= len(declared)
    if "roi" in declared:
        with pytest.raises(ValueError, match="roi"):
            clone(model).set_params(roi=(5.0, 1.0)).fit([small])


def test_asnsc_refuses_context_it_cannot_use(small):
    from tasnsc import ASNSC

    for k in ("use_signal", "use_curb_distance"):
        m = ASNSC(**{k: True})
        assert m.get_params()[k] is True  # stored as given, not silently dropped
        with pytest.raises(ValueError, match=f"{k}=True is not supported"):
            m.fit([small])


def _arg_spec(fn):
    return [(p.name, p.kind, p.default) for p in inspect.signature(fn).parameters.values()]


@pytest.mark.parametrize("spec", SPECS)
def test_predict_signatures_are_identical(spec):
    cls = type(make_model(spec, 0))
    for meth in ("predict", "predict_batch"):
        assert _arg_spec(getattr(cls, meth)) == _arg_spec(getattr(Predictor, meth)), (spec, meth)
        if spec != PLUGIN:
            assert inspect.signature(getattr(cls, meth)) == inspect.signature(getattr(Predictor, meth))


@pytest.mark.parametrize("spec", SPECS)
def test_save_load_gives_identical_predictions(spec, small, scene60, events, tmp_path):
    model = fast_model(spec)
    assert model.fit([small]) is model
    obs, corners, signals = inputs(scene60, events)
    again = load_model(model.save(tmp_path / "m.npz"), plugin=type(model))  # a plugin is named by the user
    assert type(again) is type(model) and again.get_params() == model.get_params()
    a, b = model.predict_batch(obs, corners, signals), again.predict_batch(obs, corners, signals)
    assert len(a) == len(b) == len(obs)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.paths, y.paths)
        np.testing.assert_array_equal(x.weights, y.weights)
        assert x.fallback == y.fallback
    if get_tags(model).requires_fit:
        assert clone(again).get_params() == model.get_params()
        with pytest.raises(NotFittedError):
            clone(again).predict_batch(obs, corners, signals)
