"""Bring your own predictor: plugins by module path through train, evaluate, the env, and the check."""

import json

import numpy as np
import pytest

from experiments.cli import main
from experiments.contract import check_predictor
from tasnsc import Prediction, Predictor, load_model


class Straight(Predictor):
    """A plugin defined in a test module: walk on at the median training speed."""

    name = "straight"
    _params = ("horizon_s", "dt")

    def __init__(self, horizon_s: float = 5.0, dt: float = 0.1):
        self.horizon_s, self.dt = horizon_s, dt

    def fit(self, scenes):
        self.speed_ = float(np.median([np.hypot(*np.diff(t.xy, axis=0).T).mean() / self.dt
                                       for s in scenes for t in s.track_list]))
        self.fitted_ = True
        return self

    def predict_batch(self, obs_list, corners=None, signals=None):
        self._check_fitted()
        H = int(round(self.horizon_s / self.dt))
        out = []
        for o in obs_list:
            d = o[-1] - o[-2]
            d = d / max(np.hypot(*d), 1e-9)
            out.append(Prediction((o[-1] + np.arange(1, H + 1)[:, None] * self.dt * self.speed_ * d)[None], np.ones(1)))
        return out

    def _state(self):
        return {"speed": self.speed_}, {}

    def _set_state(self, meta, arrays):
        self.speed_ = meta["speed"]


class WrongShape(Straight):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(p.paths[:, :10], p.weights) for p in super().predict_batch(obs_list, corners, signals)]


class BadWeights(Straight):
    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(np.concatenate([p.paths, p.paths]), np.array([0.7, 0.7]))
                for p in super().predict_batch(obs_list, corners, signals)]


class FailsToFit(Straight):
    def fit(self, scenes):
        raise RuntimeError("no data for me")


class Forgetful(Straight):
    def _state(self):  # forgets its learned speed in the model file
        return {}, {}

    def _set_state(self, meta, arrays):
        self.speed_ = 0.0


def test_plugin_through_train_and_evaluate(tmp_path, capsys):
    scene, model, out = tmp_path / "scene", tmp_path / "m.npz", tmp_path / "ev"
    assert main(["synth", "--tracks", "60", "--out", str(scene)]) == 0
    assert main(["train", "--scene", str(scene), "--model", "test_plugins:Straight", "--out", str(model)]) == 0
    loaded = load_model(model, plugin=Straight)
    assert type(loaded).__name__ == "Straight" and loaded.speed_ > 0
    # the file names its class, but only the plugin the user names is imported
    assert main(["evaluate", "--model", str(model), "--scene", str(scene), "--out", str(out), "--no-windows"]) == 2
    assert "--plugin test_plugins:Straight" in capsys.readouterr().err
    assert main(["evaluate", "--model", str(model), "--plugin", "test_plugins:Straight", "--scene", str(scene),
                 "--out", str(out), "--no-windows"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["model"]["class"] == "test_plugins:Straight" and m["n_samples"] > 0
    # by name: trained in the evaluating process, and the result says so
    assert main(["evaluate", "--model", "test_plugins:Straight", "--scene", str(scene), "--out", str(out),
                 "--no-windows"]) == 0
    assert "not cached" in capsys.readouterr().out
    assert json.loads((out / "metrics.json").read_text())["model"]["trained_in_process"] is True


def test_check_predictor_names_the_broken_rule():
    assert check_predictor("test_plugins:Straight") == []
    assert check_predictor("examples.damped_velocity:DampedVelocity") == []
    (f,) = check_predictor("test_plugins:WrongShape")
    assert "paths shape" in f and "expected (k, 50, 2)" in f
    (f,) = check_predictor("test_plugins:BadWeights")
    assert "weights sum to 1.4" in f
    (f,) = check_predictor("test_plugins:FailsToFit")
    assert f.startswith("fit: raised RuntimeError: no data for me")
    (f,) = check_predictor("test_plugins:Forgetful")
    assert f.startswith("save/load")


def test_check_predictor_cli_and_builtins(capsys):
    assert main(["check-predictor", "cv"]) == 0
    assert main(["check-predictor", "test_plugins:BadWeights"]) == 1
    assert "FAIL test_plugins:BadWeights: prediction 0: weights sum" in capsys.readouterr().out


def test_unknown_plugin_lists_the_models(tmp_path, capsys):
    assert main(["check-predictor", "no_such_module:Thing"]) == 2
    err = capsys.readouterr().err
    assert "cannot import module 'no_such_module'" in err and "tasnsc, tasnsc-signal" in err and "knn" in err
    assert main(["models"]) == 0
    assert "knn" in capsys.readouterr().out


@pytest.mark.sumo
def test_plugin_in_the_env(scene90):
    import gymnasium as gym

    import sim  # noqa: F401 - registers the environment

    env = gym.make("tasnsc/PedestrianCrossing-v0", predictor=Straight().fit([scene90]), time_limit_s=3.0,
                   warmup_s=20.0)
    try:
        obs, info = env.reset(seed=0)
        for _ in range(10):
            obs, reward, term, trunc, info = env.step(np.array([0.0], np.float32))
            assert np.isfinite(obs).all()
            if term or trunc:
                break
    finally:
        env.close()


@pytest.mark.sumo
def test_plugin_in_a_sweep_cell(tmp_path):
    from experiments.sweep import sweep

    df = sweep(tmp_path / "sw", 90.0, [90.0], seeds=1, duration_s=150.0, progress=False, workers=1,
               models=("test_plugins:Straight", "cv"))
    assert set(df["model"]) == {"test_plugins:Straight", "cv"} and (df["n_samples"] > 0).all()
    res = json.loads(next((tmp_path / "sw" / "results").glob("test_plugins-Straight-*.json")).read_text())
    assert res["model_info"]["class"] == "test_plugins:Straight"


def test_sweep_refuses_a_plugin_it_cannot_cache(tmp_path):
    from experiments.sweep import sweep

    with pytest.raises(ValueError, match="subclasses tasnsc.Predictor"):
        sweep(tmp_path / "sw", 90.0, [90.0], seeds=1, models=("test_plugins:NotAPredictor",))


class NotAPredictor:
    """Duck-typed: fit and predict_batch, but no tasnsc.Predictor (so no model file)."""

    horizon_s, dt = 5.0, 0.1

    def fit(self, scenes):
        return self

    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(np.repeat(o[-1:], 50, axis=0)[None], np.ones(1)) for o in obs_list]


def test_a_model_file_imports_no_module_it_names(tmp_path, monkeypatch):
    """A file whose header names ``spy_module:Spy`` must not import ``spy_module`` (whose import
    records itself); it loads only when the user names the plugin, and then must agree with it."""
    import importlib
    import sys

    from tasnsc.predictors.persist import load_model, read_model
    from tests.spy import spy_model_file

    bad, marker = spy_model_file(tmp_path, "spy_module")
    monkeypatch.syspath_prepend(str(tmp_path))
    for load in (load_model, read_model):
        with pytest.raises(ValueError, match="tasnsc imports no module a model file names"):
            load(bad)
    assert not marker.exists() and "spy_module" not in sys.modules
    # named by the user, the plugin loads its file; a file of another class is refused
    spy_module = importlib.import_module("spy_module")  # the user's own import (written above)

    assert type(load_model(bad, plugin=spy_module.Spy)).__name__ == "Spy"
    with pytest.raises(ValueError, match="the file holds a 'spy_module:Spy' model; expected"):
        load_model(bad, plugin=Straight)
