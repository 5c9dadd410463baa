"""Calibrating the constant-velocity weight on tracks of the site a model will predict at."""

import copy
import json

import numpy as np
import pytest

from experiments.cli import main
from tasnsc import TASNSC, load_model, save_scene
from tasnsc.data.synthetic import make_intersection
from tasnsc.evaluation.evaluate import evaluate
from tasnsc.learning.mixture import em_mixing_weight
from tasnsc.predictors.calibration import calibrate_cv_weight


def test_em_recovers_a_known_mixing_weight():
    rng = np.random.default_rng(0)
    # observations drawn from 0.3 N(0, 1) + 0.7 N(4, 1); the experts' densities of each
    x = np.where(rng.random(20000) < 0.3, rng.normal(0, 1, 20000), rng.normal(4, 1, 20000))
    p_cv, p_model = np.exp(-0.5 * x**2), np.exp(-0.5 * (x - 4) ** 2)
    assert em_mixing_weight(p_model, p_cv) == pytest.approx(0.3, abs=0.02)
    assert em_mixing_weight(np.full(5, 1e-9), np.ones(5)) > 0.99  # only CV explains the data
    assert em_mixing_weight(np.ones(5), np.full(5, 1e-9)) < 0.01
    assert em_mixing_weight(np.zeros(0), np.zeros(0)) == 0.0


@pytest.fixture(scope="module")
def fitted():
    return TASNSC(n_atoms=12).fit(make_intersection(90.0, 200, seed=1))


def test_calibration_raises_the_weight_where_the_learned_routes_are_wrong(fitted):
    """Trained where walkers turn, calibrated where everyone walks straight on: constant velocity
    explains the new site, and the calibrated model is better there than the uncalibrated one."""
    model = copy.deepcopy(fitted)
    fitted_w = model.cv_weight_
    same = calibrate_cv_weight(model, [make_intersection(90.0, 80, seed=2)])
    model.cv_weight_ = fitted_w
    straight = dict(route_mix=(0.0, 1.0, 0.0), violators=0.0)
    info = calibrate_cv_weight(model, [make_intersection(90.0, 80, seed=3, **straight)])
    assert info["before"] == pytest.approx(fitted_w) and info["windows"] > 100 and info["tracks"] == 80
    assert info["cv_weight"] > same["cv_weight"] + 0.2, (same, info)
    test = make_intersection(90.0, 60, seed=4, **straight)
    after = evaluate(model, test, max_windows=500)["windows"]
    model.cv_weight_ = fitted_w
    before = evaluate(model, test, max_windows=500)["windows"]
    assert after["nll_5s"] < before["nll_5s"] and after["fde"] <= before["fde"] + 1e-9


def test_calibrate_command_writes_a_new_model_and_never_overwrites(tmp_path, fitted, capsys):
    src = tmp_path / "m.npz"
    fitted.save(src)
    scene = tmp_path / "site"
    save_scene(make_intersection(60.0, 60, seed=5), scene)
    out = tmp_path / "cal.npz"
    assert main(["calibrate", "--model", str(src), "--scene", str(scene), "--out", str(out), "--split", "all",
                 "--tracks", "30"]) == 0
    assert "sliding windows of 30 tracks" in capsys.readouterr().out
    cal = load_model(out)
    assert cal.calibration_["tracks"] == 30 and cal.cv_weight_ == pytest.approx(cal.calibration_["cv_weight"])
    assert load_model(src).calibration_ is None  # the input model is untouched
    before = out.read_bytes()
    for argv, msg in ((["--out", str(out)], "exists"), (["--out", str(src)], "is the --model file")):
        assert main(["calibrate", "--model", str(src), "--scene", str(scene), *argv]) == 2
        assert msg in capsys.readouterr().err
    assert out.read_bytes() == before
    knn = tmp_path / "knn.npz"
    from tasnsc.predictors.knn import CurbsideKNN

    CurbsideKNN().fit(make_intersection(90.0, 60, seed=6)).save(knn)
    assert main(["calibrate", "--model", str(knn), "--scene", str(scene), "--out", str(tmp_path / "k.npz")]) == 2
    assert "no constant-velocity weight" in capsys.readouterr().err
    assert json.loads(json.dumps(cal.calibration_))  # JSON-able as written to the header
    assert cal.fit(make_intersection(90.0, 60, seed=7)).calibration_ is None  # a refit forgets it
