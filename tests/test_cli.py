import json
import subprocess
import sys

import pytest

from experiments.cli import main


def test_synth_train_evaluate(tmp_path, capsys):
    scene = tmp_path / "scene"
    assert main(["synth", "--angle", "75", "--tracks", "120", "--out", str(scene)]) == 0
    for model in ("tasnsc", "cv"):
        out = tmp_path / f"{model}.npz"
        assert main(["train", "--scene", str(scene), "--model", model, "--out", str(out)]) == 0
        res = tmp_path / f"res-{model}"
        assert main(["evaluate", "--model", str(out), "--scene", str(scene), "--out", str(res)]) == 0
        m = json.loads((res / "metrics.json").read_text())
        for key in ("accuracy", "mhd", "ade", "fde", "min_ade", "min_fde", "n_samples"):
            assert key in m and key in m["windows"], key
        assert m["median_predict_s"] > 0  # the corner events' timing (not reported for the windows)
        assert m["n_samples"] > 0 and 0 <= m["accuracy"] <= 100
        split = json.loads((res / "split.json").read_text())
        assert split["used"] == "test" and not set(split["train"]) & set(split["test"])


def test_bad_input_exits_with_a_reason(tmp_path, capsys):
    assert main(["train", "--scene", str(tmp_path / "nope"), "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err
    assert "tasnsc train: error:" in err and "nope" in err
    bad = tmp_path / "m.npz"
    bad.write_text("x")
    assert main(["evaluate", "--model", str(bad), "--scene", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a tasnsc-model file" in capsys.readouterr().err


def test_help_shows_defaults():
    out = subprocess.run([sys.executable, "-m", "experiments.cli", "evaluate", "--help"],
                         capture_output=True, text=True, check=True).stdout
    out = " ".join(out.split())  # help lines wrap at the terminal width
    assert "(default: 2.5)" in out and "--obs OBS observed window, s; a number in (0, 60] s" in out


def test_every_help_renders(capsys):
    """``tasnsc --help`` and each command's help format without error (argparse formats help
    strings with %: a bare % in one of them breaks the top-level help)."""
    from experiments.cli import build_parser

    parser = build_parser()
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0 and "realism" in capsys.readouterr().out
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        assert p.format_help(), name


def test_tune_reports_a_grid(tmp_path, capsys):
    scene = tmp_path / "scene"
    assert main(["synth", "--angle", "90", "--tracks", "100", "--out", str(scene)]) == 0
    assert main(["tune", "--scene", str(scene), "--atoms", "6,12", "--lams", "0.05", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "--param n_atoms=" in out and "--param lam=0.05" in out
    params = tmp_path / "best.json"
    assert main(["tune", "--scene", str(scene), "--model", "knn", "--grid", "n_neighbors=5,20", "--quiet",
                 "--out", str(params)]) == 0
    import json

    best = json.loads(params.read_text())
    assert list(best) == ["n_neighbors"] and best["n_neighbors"] in (5, 20)
    model = tmp_path / "m.npz"
    assert main(["train", "--scene", str(scene), "--model", "knn", "--params", str(params), "--out", str(model)]) == 0
    from tasnsc import load_model

    assert load_model(model).n_neighbors == best["n_neighbors"]  # the chosen values go into the model file
    before = model.read_bytes()
    # never written over unasked
    assert main(["train", "--scene", str(scene), "--model", "knn", "--out", str(model)]) == 2
    assert "exists" in capsys.readouterr().err and model.read_bytes() == before
    assert main(["train", "--scene", str(scene), "--model", "knn", "--out", str(model), "--force"]) == 0
    assert main(["train", "--scene", str(scene), "--model", "knn", "--param", "bogus=1", "--out", str(model)]) == 2
    import pytest

    with pytest.raises(SystemExit) as e:  # argparse rejects it with its usage line
        main(["tune", "--scene", str(scene), "--model", "cv"])
    assert e.value.code == 2


def test_bench_datasets_table(tmp_path, capsys):
    """One row per model and dataset; a train:test pair; the table file is written once, then kept."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["synth", "--tracks", "60", "--seed", "1", "--out", str(a)]) == 0
    assert main(["synth", "--tracks", "40", "--angle", "60", "--seed", "2", "--out", str(b)]) == 0
    out = tmp_path / "t.md"
    args = ["bench", "datasets", "--no-synthetic", "--models", "knn,cv", "--scene", f"a={a}",
            "--scene", f"a2b={a}:{b}", "--out", str(out), "--quiet"]
    assert main(args) == 0
    table = out.read_text().splitlines()
    assert len(table) == 2 + 4 and table[2].startswith("| a | knn |") and table[5].startswith("| a2b | cv |")
    from tests.report_page import check_tables_equal_csvs

    assert check_tables_equal_csvs(out.with_suffix(".html").read_text(), tmp_path) == ["t.csv"]  # its report
    before = out.read_bytes()
    assert main(args) == 2  # never written over unasked
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before
    with pytest.raises(SystemExit, match="not a scene folder"):
        main(["bench", "datasets", "--no-synthetic", "--scene", f"x={tmp_path / 'nope'}"])
    with pytest.raises(SystemExit, match="expected NAME=DIR"):
        main(["bench", "datasets", "--no-synthetic", "--scene", str(a)])


def test_a_model_name_is_not_taken_for_a_folder_of_that_name(tmp_path, monkeypatch):
    """``--model tasnsc`` run from the project's own folder (which holds the package folder tasnsc/)."""
    from experiments.models import is_model_file

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tasnsc").mkdir()
    (tmp_path / "m.bin").write_text("x")
    assert not is_model_file("tasnsc") and is_model_file("./tasnsc") and is_model_file("m.bin")


def test_stage_times_cover_the_prediction_and_restore_the_code(fitted_on_scene90, scene60):
    """``bench predict --stages``: each stage's median is inside the whole prediction's, the
    nested ones inside their parents', and the timed functions are the originals afterwards."""
    import tasnsc.learning.gp
    from experiments.bench import STAGES, stage_times
    from tasnsc import entry_events

    before = tasnsc.learning.gp.FlowFieldStack.loglik
    events = entry_events(scene60)[0][:15]
    st = stage_times(fitted_on_scene90("tasnsc"), events, {c.id: c for c in scene60.corners})
    assert tasnsc.learning.gp.FlowFieldStack.loglik is before
    assert set(st) == {"total"} | {label for _, _, label in STAGES}
    assert all(0.0 < v <= st["total"] for v in st.values())
    curb = st["prediction in the learning frame"]
    weights = st["  pattern weights (scoring.pattern_log_weights)"]
    assert weights + st["  exemplar paths"] <= curb and st["    GP likelihood"] <= weights


@pytest.mark.parametrize("argv, option, expected", [
    (["learnability", "x", "--folds", "1"], "--folds", "expected an integer in [2, 100], got 1"),
    (["learnability", "x", "--obs", "-1"], "--obs", "expected a number in (0, 60] s, got -1"),
    (["bench", "quality", "--cue", "1.5"], "--cue", "expected a number in [0, 1], got 1.5"),
    (["check-predictor", "cv", "--seed", "x"], "--seed", "expected an integer in [0, 2147483647], got 'x'"),
    (["reproduce", "--out", "o", "--folds", "nan"], "--folds", "expected an integer in [2, 100], got 'nan'"),
])
def test_a_numeric_option_rejects_a_bad_value_in_one_line(argv, option, expected, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"tasnsc {argv[0]}") and f"argument {option}" in err and expected in err, err


def test_no_bare_numeric_types_in_the_command_line():
    """Every numeric option goes through experiments.cliargs.number (a range and a message naming it)."""
    import argparse

    from experiments.cli import build_parser

    def walk(p):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sp in a.choices.values():
                    yield from walk(sp)
            else:
                yield a

    bare = [a.option_strings for a in walk(build_parser()) if a.type in (int, float)]
    assert not bare


class _Stop(Exception):
    """Raised instead of running a study's tasks: the test reads what would run."""


@pytest.mark.parametrize("command", [["reproduce", "--scale", "0.1"], ["sweep", "--seeds", "1", "--duration", "60",
                                                                        "--test-angles", "60"]])
def test_study_params_go_to_every_training_task_and_its_key(command, tmp_path, monkeypatch):
    import experiments.study as study

    seen = {}

    def capture(tasks, **kw):
        seen["tasks"] = tasks
        raise _Stop

    monkeypatch.setattr(study, "run_tasks", capture)
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"n_neighbors": 5, "max_paths": 4}))
    argv = [*command, "--out", str(tmp_path / "o"), "--models", "knn,cv", "--params", str(params),
            "--param", "n_neighbors=7", "--quiet"]
    with pytest.raises(_Stop):
        main(argv)
    train = [t for t in seen["tasks"] if t.kind == "train"]
    assert train and all(t.args["model"] == "knn" and t.args["params"] == {"n_neighbors": 7, "max_paths": 4}
                         for t in train)  # --param wins over --params
    cv = [t for t in seen["tasks"] if t.kind == "evaluate" and t.args.get("model") == "cv"]
    assert cv and all("params" not in t.args and "train" not in t.args for t in cv)  # learns nothing: untrained
    from experiments.tasks import task_keys

    keys = {t.out: t.key for t in task_keys(seen["tasks"])}
    with pytest.raises(_Stop):
        main([a if a != "n_neighbors=7" else "n_neighbors=8" for a in argv])
    changed = {t.out: t.key for t in task_keys(seen["tasks"])}
    assert all(changed[t.out] != keys[t.out] for t in train)  # a changed parameter redoes the training
    assert all(changed[t.out] == keys[t.out] for t in seen["tasks"] if t.kind == "simulate")


@pytest.mark.parametrize("command", [["reproduce"], ["sweep"], ["robustness", "--model", "knn", "--scene", "nope"]])
def test_a_study_parameter_no_model_takes_fails_before_any_work(command, tmp_path, capsys):
    out = tmp_path / "o"
    extra = ["--models", "knn,cv"] if command[0] != "robustness" else []
    assert main([*command, *extra, "--out", str(out), "--param", "bogus=1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"tasnsc {command[0]}: error:" in err and "bogus" in err and "knn" in err.lower(), err
    assert not out.exists()  # nothing simulated, trained or written


def test_robustness_params_reach_the_models_it_trains(tmp_path, monkeypatch):
    import experiments.robustness as rob

    scene = tmp_path / "scene"
    assert main(["synth", "--tracks", "60", "--out", str(scene)]) == 0
    seen = {}
    real = rob.robustness

    def spy(models, *a, **kw):
        seen.update(models)
        return real(models, *a, **kw)

    monkeypatch.setattr(rob, "robustness", spy)
    out = tmp_path / "r"
    assert main(["robustness", "--model", "knn", "--scene", str(scene), "--out", str(out), "--param",
                 "n_neighbors=3", "--kinds", "shift", "--draws", "1", "--quiet"]) == 0
    assert seen["knn"].n_neighbors == 3 and "cv" in seen
    assert json.loads((out / "config.json").read_text())["params"] == {"n_neighbors": 3}
