"""The task runner: local pool and Ray run the same task code; finished tasks are skipped."""

import json

import pytest

from experiments.runner import run_tasks
from experiments.tasks import Task
from tasnsc import save_scene
from tasnsc.data.synthetic import make_intersection


def graph(tmp_path):
    scene = tmp_path / "scene"
    save_scene(make_intersection(90.0, 80, seed=1), scene)
    model = str(tmp_path / "m.npz")
    return [
        Task("train", model, {"model": "knn", "scenes": [str(scene)]}, (str(scene),)),  # quick to fit
        Task("evaluate", str(tmp_path / "tasnsc.json"), {"model_file": model, "scene": str(scene)}, (model,)),
        Task("evaluate", str(tmp_path / "cv.json"), {"model": "cv", "scene": str(scene)}, ()),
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


# -- resume keyed on the task's parameters (issue 15) -----------------------------------------

def cheap_graph(tmp_path, *, obs=2.5, seed=0):
    scene = tmp_path / "scene"
    model = str(tmp_path / "cv.npz")
    return [
        Task("train", model, {"model": "cv", "scenes": [str(scene)], "seed": seed}, (str(scene),)),
        Task("evaluate", str(tmp_path / "from-model.json"), {"model_file": model, "scene": str(scene)}, (model,)),
        Task("evaluate", str(tmp_path / "cv.json"), {"model": "cv", "scene": str(scene),
                                                     "protocol": {"obs_s": obs}}, (str(scene),)),
    ]


def test_resume_redoes_exactly_what_changed(tmp_path):
    save_scene(make_intersection(90.0, 30, seed=1), tmp_path / "scene")
    skipped = lambda res: [r["skipped"] for r in res]  # noqa: E731
    assert skipped(run_tasks(cheap_graph(tmp_path), workers=1, progress=False)) == [False, False, False]
    assert skipped(run_tasks(cheap_graph(tmp_path), workers=1, progress=False)) == [True, True, True]
    # other protocol: that evaluation only
    assert skipped(run_tasks(cheap_graph(tmp_path, obs=2.0), workers=1, progress=False)) == [True, True, False]
    assert json.loads((tmp_path / "cv.json").read_text())["task"]["args"]["protocol"] == {"obs_s": 2.0}
    # other training args: the model and the evaluation that reads it
    assert skipped(run_tasks(cheap_graph(tmp_path, obs=2.0, seed=1), workers=1, progress=False)) == [False, False, True]
    # a result written without a key (an older tasnsc) is not trusted
    m = json.loads((tmp_path / "cv.json").read_text())
    del m["task_key"]
    (tmp_path / "cv.json").write_text(json.dumps(m))
    assert skipped(run_tasks(cheap_graph(tmp_path, obs=2.0, seed=1), workers=1, progress=False)) == [True, True, False]
    # the input scene changed on disk (no task of the study makes it): everything that reads it
    save_scene(make_intersection(90.0, 30, seed=2), tmp_path / "scene")
    again = run_tasks(cheap_graph(tmp_path, obs=2.0, seed=1), workers=1, progress=False)
    assert skipped(again) == [False, False, False]


def test_stale_dependency_is_redone_before_its_readers(tmp_path):
    save_scene(make_intersection(90.0, 30, seed=1), tmp_path / "scene")
    run_tasks(cheap_graph(tmp_path), workers=2, progress=False)
    t_model = (tmp_path / "cv.npz").stat().st_mtime_ns
    res = run_tasks(cheap_graph(tmp_path, seed=5), workers=2, progress=False)
    assert [r["skipped"] for r in res] == [False, False, True]
    rec = json.loads((tmp_path / "from-model.json").read_text())
    assert (tmp_path / "cv.npz").stat().st_mtime_ns > t_model
    assert rec["task"]["deps"] == [str(tmp_path / "cv.npz")]
    assert json.loads((tmp_path / "cv.npz.task.json").read_text())["task"]["args"]["seed"] == 5


# -- interruption -----------------------------------------------------------------------------

SLOW_STUDY = """
import sys
from pathlib import Path
from experiments.runner import run_tasks
from experiments.tasks import Task
from tasnsc import save_scene
from tasnsc.data.synthetic import make_intersection
d = Path(sys.argv[1])
save_scene(make_intersection(90.0, 160, seed=1), d / "scene")
tasks = [Task("train", str(d / f"m{k}.npz"), {"model": "tasnsc", "scenes": [str(d / "scene")], "seed": k},
              (str(d / "scene"),)) for k in range(6)]
print("start", flush=True)
run_tasks(tasks, workers=2, progress=False)
"""


def _children(pid):
    import os

    out = []
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                with open(f"/proc/{p}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(p))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _alive(pid):
    import os

    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
    return bool(os)


def _default_sigint():
    """In the child: Ctrl-C as in a terminal, even when this test runs where SIGINT is ignored
    (a shell's background job), since Python only turns SIGINT into KeyboardInterrupt if it was
    not ignored when the interpreter started."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_study(tmp_path):
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-c", SLOW_STUDY, str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=_default_sigint)
    assert proc.stdout.readline().strip() == "start"
    deadline = time.monotonic() + 60
    workers = []
    while time.monotonic() < deadline:
        workers = [c for c in _children(proc.pid) if c != proc.pid]
        if len(workers) >= 2:
            break
        time.sleep(0.2)
    time.sleep(3.0)  # the workers are inside their first tasks
    return proc, _children(proc.pid)


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/stat"), reason="needs /proc")
def test_ctrl_c_stops_the_pool_within_seconds(tmp_path):
    import os
    import signal
    import time

    proc, workers = _start_study(tmp_path)
    assert workers
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    proc.wait(timeout=30)
    assert time.monotonic() - t0 < 10
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)]
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no half-written model


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/stat"), reason="needs /proc")
def test_workers_die_with_a_killed_parent(tmp_path):
    import os
    import signal
    import time

    proc, workers = _start_study(tmp_path)
    assert workers
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and [w for w in workers if _alive(w)]:
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)]


def test_an_edit_of_the_source_changes_task_keys(tmp_path, monkeypatch):
    """Results are keyed on the project's source, not only its version: an edited checkout
    (editable install, no version bump) redoes them instead of serving the old code's results."""
    from experiments import tasks as T

    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(T._SOURCE_PACKAGES, "simulate", ("fakepkg",))
    task = Task("simulate", str(tmp_path / "scene"), {"spec": {}})
    before = T.own_key(task)
    assert T.own_key(task) == before  # stable while nothing changes
    (pkg / "__init__.py").write_text("X = 2\n")
    T.source_digest.cache_clear()
    assert T.own_key(task) != before


def test_train_task_sets_its_params_and_is_keyed_on_them(tmp_path):
    """The train task fits the model with the task's ``params`` (they reach the model file), and
    they are part of its key: a changed parameter redoes it, the same ones resume."""
    from tasnsc import load_model

    save_scene(make_intersection(90.0, 60, seed=1), tmp_path / "scene")
    scene, model = str(tmp_path / "scene"), str(tmp_path / "knn.npz")

    def train(params):
        return [Task("train", model, {"model": "knn", "scenes": [scene], "params": params}, (scene,))]

    assert not run_tasks(train({"n_neighbors": 7}), workers=1, progress=False)[0]["skipped"]
    assert load_model(model).n_neighbors == 7
    again = run_tasks(train({"n_neighbors": 7}), workers=1, progress=False)[0]
    assert again["skipped"]
    other = run_tasks(train({"n_neighbors": 9}), workers=1, progress=False)[0]
    assert not other["skipped"] and other["key"] != again["key"]
    assert load_model(model).n_neighbors == 9


def test_an_evaluate_task_needs_a_model(tmp_path):
    from experiments.tasks import run_task

    with pytest.raises(ValueError, match="expected a model_file or a model name"):
        run_task(Task("evaluate", str(tmp_path / "r.json"), {"scene": str(tmp_path)}).to_dict())
