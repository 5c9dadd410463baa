"""The prediction gate: no invalid prediction of any predictor is scored, in evaluate, in a study's
worker processes, in robustness, in check-predictor and in the env; plugins' exits and hangs
become named errors (exit status 1)."""

import re

import numpy as np
import pytest

from experiments.cli import main
from tasnsc.evaluation.gate import PluginError, PredictionError, check_predictions, gated_predict_batch
from tests.gate_plugins import CASES

FAST = ["--plugin-timeout", "1"]


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("gate") / "scene"
    assert main(["synth", "--tracks", "40", "--seed", "3", "--out", str(d)]) == 0
    return d


@pytest.mark.parametrize("case", sorted(CASES))
def test_evaluate_stops_at_the_first_invalid_prediction(case, scene_dir, tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--model", f"tests.gate_plugins:{case}", "--scene", str(scene_dir), "--out", str(out),
                 *FAST]) == 1
    err = capsys.readouterr().err
    assert f"plugin tests.gate_plugins:{case}" in err and CASES[case] in err, err
    assert not (out / "metrics.json").exists()  # nothing scored


def test_evaluate_names_the_offending_sample(scene_dir, tmp_path, capsys):
    assert main(["evaluate", "--model", "tests.gate_plugins:NegativeWeights", "--scene", str(scene_dir),
                 "--out", str(tmp_path / "ev")]) == 1
    err = capsys.readouterr().err
    assert "prediction for " in err and "track '" in err and "at t=" in err and "weights [1.5, -0.5]" in err


def test_the_well_behaved_plugin_passes(scene_dir, tmp_path):
    assert main(["evaluate", "--model", "tests.gate_plugins:Walker", "--scene", str(scene_dir), "--out",
                 str(tmp_path / "ev"), *FAST]) == 0


@pytest.mark.parametrize("case", ["NegativeWeights", "WrongCount", "Exits", "HardExits", "Sleeps", "Mutates"])
def test_a_study_stops_in_its_worker_processes(case, scene_dir, tmp_path, monkeypatch):
    """The tasks of reproduce and sweep: evaluate tasks of a plugin trained in the worker."""
    from experiments.runner import run_tasks
    from experiments.tasks import Task, task_keys

    monkeypatch.setenv("TASNSC_PLUGIN_TIMEOUT", "1")
    tasks = task_keys([Task("evaluate", str(tmp_path / f"{case}-{i}.json"),
                            {"model": f"tests.gate_plugins:{case}", "train": {"scenes": [str(scene_dir)]},
                             "scene": str(scene_dir), "split_seed": i}, deps=(str(scene_dir),)) for i in range(2)])
    with pytest.raises(PredictionError, match=re.escape(CASES[case])):
        run_tasks(tasks, workers=2, progress=False)
    assert not list(tmp_path.glob(f"{case}-*.json"))


@pytest.mark.parametrize("workers", [1, 2])
def test_a_crash_in_a_worker_is_a_named_error(workers, scene_dir, tmp_path):
    """A plugin's study tasks run in worker processes even with one worker: a crash is named."""
    from experiments.runner import run_tasks
    from experiments.tasks import Task

    tasks = [Task("evaluate", str(tmp_path / "c.json"), {"model": "tests.gate_plugins:Crashes",
                                                         "train": {"scenes": [str(scene_dir)]},
                                                         "scene": str(scene_dir)}, deps=(str(scene_dir),))]
    with pytest.raises(PluginError, match=r"plugin tests.gate_plugins:Crashes: the worker process running task .* "
                                          "ended abruptly"):
        run_tasks(tasks, workers=workers, progress=False, keep_going=True)


def test_a_sweep_like_study_stops_despite_keep_going(scene_dir, tmp_path):
    """keep_going records ordinary failures, but an invalid prediction stops the study."""
    from experiments.runner import run_tasks
    from experiments.tasks import Task

    tasks = [Task("evaluate", str(tmp_path / "n.json"), {"model": "tests.gate_plugins:NegativeWeights",
                                                         "train": {"scenes": [str(scene_dir)]},
                                                         "scene": str(scene_dir)}, deps=(str(scene_dir),))]
    with pytest.raises(PredictionError, match="negative"):
        run_tasks(tasks, workers=1, progress=False, keep_going=True)


@pytest.mark.parametrize("case", ["UnnormalisedWeights", "Exits", "Sleeps"])
def test_robustness_stops(case, scene_dir, tmp_path, capsys):
    assert main(["robustness", "--model", f"tests.gate_plugins:{case}", "--scene", str(scene_dir), "--out",
                 str(tmp_path / "r"), "--kinds", "shift", "--draws", "1", *FAST]) == 1
    assert CASES[case] in capsys.readouterr().err


@pytest.mark.parametrize("case", ["NaNPaths", "Exits", "HardExits", "Sleeps", "Mutates"])
def test_check_predictor_reports_the_broken_rule(case, capsys, monkeypatch):
    assert main(["check-predictor", f"tests.gate_plugins:{case}", *FAST]) == 1
    out = capsys.readouterr().out
    rule = "expected finite paths" if case == "NaNPaths" else CASES[case]
    assert f"FAIL tests.gate_plugins:{case}" in out and rule in out and "rule(s) broken" in out, out


def test_a_plugin_module_with_a_syntax_error(tmp_path, monkeypatch, capsys):
    (tmp_path / "broken_plugin.py").write_text("def f(:\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["check-predictor", "broken_plugin:Thing"]) == 2
    err = capsys.readouterr().err
    assert "syntax error" in err and "broken_plugin.py, line 1" in err


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_env_predictions_pass_the_gate(case, scene90, monkeypatch):
    """What the env's ``predictor=`` calls (:class:`sim.env_predict.PredictionLog`)."""
    from types import SimpleNamespace

    from sim.env_predict import PredictionLog
    from tests import gate_plugins

    monkeypatch.setenv("TASNSC_PLUGIN_TIMEOUT", "1")
    net = SimpleNamespace(corners=list(scene90.corners))
    log = PredictionLog(getattr(gate_plugins, case)().fit([scene90]), net, obs_steps=10, horizon_s=5.0)
    hist = {f"p{i}": [tuple(xy) for xy in t.xy[:12]] for i, t in enumerate(scene90.track_list[:3])}
    with pytest.raises(PredictionError, match=re.escape(CASES[case])):
        log.predict(hist, sorted(hist), {}, 3.0, {})
    ok = PredictionLog(gate_plugins.Walker().fit([scene90]), net, obs_steps=10, horizon_s=5.0)
    assert len(ok.predict(hist, sorted(hist), {}, 3.0, {})) == 3


def test_builtin_predictions_pass_and_bad_ones_name_the_rule(fitted_on_scene90, scene90):
    from tasnsc.evaluation.protocol import entry_events

    events = entry_events(scene90)[0][:20]
    obs = [e.obs for e in events]
    model = fitted_on_scene90("tasnsc")
    preds = gated_predict_batch(model, obs, [scene90.corner(e.corner_id) for e in events],
                                [e.signal for e in events])
    assert len(preds) == len(obs)
    preds[4].weights = preds[4].weights * 2
    with pytest.raises(PredictionError, match=r"predictor tasnsc: prediction for input 4 of the batch: weights sum"):
        check_predictions(model, len(obs), preds)
    assert issubclass(PluginError, PredictionError) and not np.isnan(preds[0].paths).any()


@pytest.mark.sumo
@pytest.mark.parametrize("case", ["NegativeWeights", "Sleeps", "HardExits"])
def test_planner_study_stops(case, tmp_path, monkeypatch):
    """planner-study's extra models drive the env through the gate (a sleeping plugin once hung it)."""
    from experiments.models import make_model
    from experiments.planners import planner_study
    from tasnsc import save_scene
    from tasnsc.data.synthetic import make_intersection

    monkeypatch.setenv("TASNSC_PLUGIN_TIMEOUT", "1")
    out = tmp_path / "ps"
    out.mkdir()
    save_scene(make_intersection(90.0, 30, seed=1), out / "train-scene")  # no SUMO training run
    cv = make_model("cv").fit().save(tmp_path / "cv.npz")
    with pytest.raises(PredictionError, match=re.escape(CASES[case])):
        planner_study(out, episodes=1, model=cv, time_limit_s=1.0, progress=False,
                      models=(f"tests.gate_plugins:{case}",), env_kwargs={"warmup_s": 20.0, "max_peds": 4})
    assert not (out / "planners.md").exists()


def test_a_plugin_module_that_exits_or_hangs_as_it_is_imported(tmp_path, monkeypatch, capsys):
    (tmp_path / "exits_on_import.py").write_text("import sys\nsys.exit(4)\n")
    (tmp_path / "hangs_on_import.py").write_text("import time\ntime.sleep(60)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["check-predictor", "exits_on_import:Thing", *FAST]) == 1
    assert "importing module 'exits_on_import' called sys.exit(4)" in capsys.readouterr().err
    assert main(["check-predictor", "hangs_on_import:Thing", *FAST]) == 1
    assert "importing module 'hangs_on_import' ran longer than the time limit of 1 s" in capsys.readouterr().err
    assert main(["evaluate", "--model", "tests.gate_plugins:ExitsWhenMade", "--scene", "nowhere", "--out",
                 str(tmp_path / "o"), *FAST]) == 1
    assert "plugin tests.gate_plugins:ExitsWhenMade: construction called os._exit(3)" in capsys.readouterr().err


@pytest.mark.sumo
@pytest.mark.parametrize("case", ["NegativeWeights", "Mutates", "Exits"])
def test_the_env_stops_at_an_invalid_prediction(case, scene90):
    import gymnasium as gym

    import sim  # noqa: F401 - registers the environment
    from tests import gate_plugins

    env = gym.make("tasnsc/PedestrianCrossing-v0", predictor=getattr(gate_plugins, case)().fit([scene90]),
                   time_limit_s=3.0, warmup_s=20.0, max_peds=4)
    try:
        with pytest.raises(PredictionError, match=re.escape(CASES[case])):
            env.reset(seed=0)
            for _ in range(30):
                env.step(np.array([0.0], np.float32))
    finally:
        env.close()


@pytest.mark.sumo
@pytest.mark.parametrize("command, case", [
    (["reproduce", "--scale", "0.01"], "NegativeWeights"),
    (["sweep", "--duration", "120", "--test-angles", "60", "--seeds", "1"], "Exits"),
])
def test_sumo_studies_stop_at_the_plugin(command, case, tmp_path, capsys):
    """The studies that simulate their scenes (short SUMO runs): the plugin's first invalid
    prediction or exit stops the study with exit status 1, naming the plugin and the rule, and no
    result of the plugin is written."""
    out = tmp_path / command[0]
    assert main([*command, "--models", f"cv,tests.gate_plugins:{case}", "--tau", "2", "--out", str(out),
                 "--quiet", *FAST]) == 1
    err = capsys.readouterr().err
    assert f"plugin tests.gate_plugins:{case}" in err and CASES[case] in err, err
    assert not list((out / "results").glob("*gate_plugins*"))
