"""Model files import nothing they name: commands that read a model file (evaluate, robustness,
calibrate, a study's evaluate task, the env's predictor=) never import the module its header
names; a plugin's file loads only with the plugin named on the command line, and must agree."""

import sys

import pytest

from experiments.cli import main
from tests.spy import spy_model_file


@pytest.fixture()
def spy_file(tmp_path, monkeypatch):
    """A model file whose header names ``spy_recorder:Spy``, a module on sys.path whose import
    writes a marker file; returns (file, marker)."""
    bad, marker = spy_model_file(tmp_path, "spy_recorder")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "spy_recorder", raising=False)
    return bad, marker


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("imports") / "scene"
    assert main(["synth", "--tracks", "30", "--seed", "4", "--out", str(d)]) == 0
    return d


def _not_imported(marker) -> bool:
    return not marker.exists() and "spy_recorder" not in sys.modules


@pytest.mark.parametrize("command", [
    ["evaluate", "--no-windows"],
    ["robustness", "--kinds", "shift", "--draws", "1"],
    ["calibrate"],
])
def test_commands_do_not_import_what_a_model_file_names(command, spy_file, scene_dir, tmp_path, capsys):
    bad, marker = spy_file
    name, *rest = command
    out = ["--out", str(tmp_path / ("o.npz" if name == "calibrate" else "o"))]
    assert main([name, "--model", str(bad), "--scene", str(scene_dir), *out, *rest]) == 2
    err = capsys.readouterr().err
    assert "imports no module a model file names" in err or "spy_recorder:Spy" in err, err
    assert _not_imported(marker)


def test_a_plugin_named_on_the_command_line_must_agree_with_the_file(spy_file, scene_dir, tmp_path, capsys):
    bad, marker = spy_file
    args = ["evaluate", "--model", str(bad), "--scene", str(scene_dir), "--out", str(tmp_path / "o"), "--no-windows"]
    assert main([*args, "--plugin", "tests.gate_plugins:Walker"]) == 2
    assert "the file holds a 'spy_recorder:Spy' model; expected 'tests.gate_plugins:Walker'" in capsys.readouterr().err
    assert _not_imported(marker)
    assert main([*args, "--plugin", "spy_recorder:Spy"]) == 0  # named by the user: imported, and it agrees
    assert marker.exists()


def test_a_builtin_file_with_a_plugin_named_is_refused(scene_dir, tmp_path, capsys):
    from experiments.models import make_model

    cv = make_model("cv").fit().save(tmp_path / "cv.npz")
    assert main(["evaluate", "--model", str(cv), "--plugin", "tests.gate_plugins:Walker", "--scene", str(scene_dir),
                 "--out", str(tmp_path / "o"), "--no-windows"]) == 2
    assert "holds a built-in" in capsys.readouterr().err


def test_a_study_task_and_the_env_do_not_import_it(spy_file, scene_dir, tmp_path):
    from experiments.tasks import run_task
    from sim.env_predict import load_predictor

    bad, marker = spy_file
    with pytest.raises(ValueError, match="imports no module a model file names"):
        run_task({"kind": "evaluate", "out": str(tmp_path / "e.json"),
                  "args": {"model_file": str(bad), "scene": str(scene_dir)}})
    with pytest.raises(ValueError, match="imports no module a model file names"):
        load_predictor(str(bad))
    assert _not_imported(marker)
