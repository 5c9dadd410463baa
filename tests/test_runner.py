"""The task runner: local pool and Ray run the same task code; finished tasks are skipped."""

import json

import pytest

from experiments.runner import run_tasks
from experiments.tasks import Task
from tasnsc import save_scene
from tasnsc.synthetic import make_intersection


def graph(tmp_path):
    scene = tmp_path / "scene"
    save_scene(make_intersection(90.0, 80, seed=1), scene)
    model = str(tmp_path / "m.npz")
    return [
        Task("train", model, {"model": "tasnsc", "scenes": [str(scene)]}, (str(scene),)),
        Task("evaluate", str(tmp_path / "tasnsc.json"), {"model_file": model, "scene": str(scene)}, (model,)),
        Task("evaluate", str(tmp_path / "cv.json"), {"model_file": None, "scene": str(scene)}, ()),
    ]


def test_local_pool_runs_in_dependency_order_and_skips_finished(tmp_path):
    tasks = graph(tmp_path)
    res = run_tasks(tasks, workers=2, progress=False)
    assert [r["skipped"] for r in res] == [False, False, False]
    m = json.loads((tmp_path / "tasnsc.json").read_text())
    assert m["n_samples"] > 0 and m["task"]["kind"] == "evaluate"
    again = run_tasks(tasks, workers=2, progress=False)
    assert all(r["skipped"] for r in again)


def test_unknown_task_kind(tmp_path):
    from experiments.tasks import run_task

    with pytest.raises(ValueError, match="task kind"):
        run_task(Task("bake", str(tmp_path / "x")).to_dict())


def test_ray_local_instance(tmp_path):
    ray = pytest.importorskip("ray", reason="the optional Ray extra is not installed (pip install -e '.[ray]')")
    try:
        res = run_tasks(graph(tmp_path), ray_address="local", progress=False)
    finally:
        ray.shutdown()
    assert [r["skipped"] for r in res] == [False, False, False]
    assert json.loads((tmp_path / "cv.json").read_text())["n_samples"] > 0
