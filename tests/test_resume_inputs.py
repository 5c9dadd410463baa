"""Resume keyed on every input: an edited plugin, replaced tracks and a truncated model file are
redone, never reused stale, and a damaged cached model is retrained instead of a traceback."""

import json
import sys

import pytest

from experiments.runner import run_tasks
from experiments.tasks import Task
from tasnsc import save_scene
from tasnsc.data.synthetic import make_intersection

PLUGIN = '''
import numpy as np
from tasnsc import Prediction, Predictor

SPEED = {speed}


class Walk(Predictor):
    name = "walk"

    def __init__(self, horizon_s: float = 5.0, dt: float = 0.1):
        self.horizon_s, self.dt = horizon_s, dt

    def fit(self, scenes):
        self.fitted_ = True
        return self

    def predict_batch(self, obs_list, corners=None, signals=None):
        H = int(round(self.horizon_s / self.dt))
        out = []
        for o in obs_list:
            d = o[-1] - o[-2]
            d = d / max(float(np.hypot(*d)), 1e-9)
            out.append(Prediction((o[-1] + np.arange(1, H + 1)[:, None] * self.dt * SPEED * d)[None], np.ones(1)))
        return out
'''


def skipped(res):
    return [r["skipped"] for r in res]


@pytest.fixture()
def scene(tmp_path):
    save_scene(make_intersection(90.0, 30, seed=1), tmp_path / "scene")
    return tmp_path / "scene"


def test_an_edited_plugin_is_redone(tmp_path, scene, monkeypatch):
    (tmp_path / "walk_plugin.py").write_text(PLUGIN.format(speed=1.2))
    monkeypatch.syspath_prepend(str(tmp_path))
    model, result = str(tmp_path / "walk.npz"), tmp_path / "walk.json"
    tasks = [Task("train", model, {"model": "walk_plugin:Walk", "scenes": [str(scene)]}, (str(scene),)),
             Task("evaluate", str(result), {"model_file": model, "model": "walk_plugin:Walk", "scene": str(scene)},
                  (model,))]
    assert skipped(run_tasks(tasks, workers=1, progress=False)) == [False, False]
    before = json.loads(result.read_text())["ade"]
    assert skipped(run_tasks(tasks, workers=1, progress=False)) == [True, True]
    (tmp_path / "walk_plugin.py").write_text(PLUGIN.format(speed="2.5  # edited (another size: no stale .pyc)"))
    monkeypatch.delitem(sys.modules, "walk_plugin", raising=False)  # as a new tasnsc process would import it
    assert skipped(run_tasks(tasks, workers=1, progress=False)) == [False, False]
    assert json.loads(result.read_text())["ade"] != pytest.approx(before)


def test_replaced_tracks_redo_what_reads_them(tmp_path, monkeypatch):
    """A scene made by a task of the study (as reproduce simulates its scenes) whose tracks are
    then replaced: the evaluations that read it are redone on the tracks now there."""
    from experiments import tasks as T

    def fake_simulate(task, key):  # a synthetic scene in place of a SUMO run
        s = make_intersection(90.0, 30, seed=1)
        s.meta.update({"task_key": key, "task_inputs": task.get("inputs", {})})
        save_scene(s, task["out"])

    monkeypatch.setitem(T.RUNNERS, "simulate", fake_simulate)
    scene = tmp_path / "scene"
    graph = T.task_keys([Task("simulate", str(scene), {"spec": {}}),
                         Task("evaluate", str(tmp_path / "cv.json"), {"model": "cv", "scene": str(scene)},
                              (str(scene),))])
    runs = lambda: [T.run_task(t.to_dict())["skipped"] for t in graph]  # noqa: E731 - in this process
    assert runs() == [False, False]
    n = json.loads((tmp_path / "cv.json").read_text())["ade"]
    assert runs() == [True, True]
    other = make_intersection(90.0, 60, seed=7)
    other.meta.update(json.loads((scene / "scene.json").read_text()))  # the same record, other tracks
    save_scene(other, scene, force=True)
    assert [t.done for t in graph] == [True, False]
    assert runs() == [True, False]
    assert json.loads((tmp_path / "cv.json").read_text())["ade"] != pytest.approx(n)


@pytest.mark.parametrize("damage", ["truncate", "empty", "replace"])
def test_a_damaged_cached_model_is_retrained(damage, tmp_path, scene):
    model = tmp_path / "knn.npz"
    tasks = [Task("train", str(model), {"model": "knn", "scenes": [str(scene)]}, (str(scene),)),
             Task("evaluate", str(tmp_path / "knn.json"), {"model_file": str(model), "scene": str(scene)},
                  (str(model),))]
    assert skipped(run_tasks(tasks, workers=1, progress=False)) == [False, False]
    data = model.read_bytes()
    damaged = {"truncate": data[: len(data) // 2], "empty": b"", "replace": data[:-1] + bytes([data[-1] ^ 1])}
    model.write_bytes(damaged[damage])
    # retrained; the evaluation read the same bytes as those now retrained, so it stands
    assert skipped(run_tasks(tasks, workers=1, progress=False)) == [False, True]
    assert model.read_bytes() == data and json.loads((tmp_path / "knn.json").read_text())["n_samples"] > 0
    assert skipped(run_tasks(tasks, workers=1, progress=False)) == [True, True]


def test_an_edited_helper_of_a_plugin_package_changes_its_key(tmp_path, monkeypatch):
    from experiments.tasks import plugin_digests

    pkg = tmp_path / "walkpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "model.py").write_text("from .speed import SPEED\n" + PLUGIN.format(speed="SPEED"))
    (pkg / "speed.py").write_text("SPEED = 1.2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    args = {"model": "walkpkg.model:Walk"}
    before = plugin_digests(args)
    assert plugin_digests(args) == before and before["walkpkg.model:Walk"]["source"]
    (pkg / "speed.py").write_text("SPEED = 2.5\n")
    assert plugin_digests(args) != before
    assert plugin_digests({"model": "knn"}) == {}  # built-ins: the project's source digest keys them
