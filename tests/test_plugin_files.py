"""A plugin named by its file (``path/to/file.py:ClassName``) loads from any folder: train, evaluate
(model file with ``--plugin``), check-predictor, the task digest, and the errors that name the file."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.models import is_model_file
from experiments.plugins import module_spec, resolve_class

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "damped_velocity.py"


@pytest.fixture
def clean_imports(monkeypatch):
    """sys.path and the plugin modules as they were before the test."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    before = set(sys.modules)
    yield
    for name in set(sys.modules) - before:
        if name.split(".")[0] in ("damped_copy", "pkgx"):
            del sys.modules[name]


def test_the_example_by_its_path_is_the_example_module(clean_imports):
    """By path, a file inside a package keeps its dotted name (what its model files record)."""
    assert module_spec(f"{EXAMPLE}:DampedVelocity") == "examples.damped_velocity:DampedVelocity"
    assert resolve_class(f"{EXAMPLE}:DampedVelocity") is resolve_class("examples.damped_velocity:DampedVelocity")
    assert not is_model_file(f"{EXAMPLE}:DampedVelocity") and is_model_file("runs/m.npz")
    assert module_spec("examples.damped_velocity:DampedVelocity") == "examples.damped_velocity:DampedVelocity"


def test_a_plugin_file_from_another_folder(tmp_path, monkeypatch, clean_imports, capsys):
    plugins, here = tmp_path / "plugins", tmp_path / "elsewhere"
    plugins.mkdir()
    here.mkdir()
    shutil.copy(EXAMPLE, plugins / "damped_copy.py")
    monkeypatch.chdir(here)  # neither the plugin's folder nor the project's is the working folder
    assert main(["synth", "--tracks", "40", "--out", "scene"]) == 0
    spec = "../plugins/damped_copy.py:DampedVelocity"
    assert main(["train", "--scene", "scene", "--model", spec, "--out", "m.npz"]) == 0
    assert main(["evaluate", "--model", "m.npz", "--plugin", f"{plugins / 'damped_copy.py'}:DampedVelocity",
                 "--scene", "scene", "--out", "ev", "--no-windows"]) == 0
    m = json.loads((here / "ev" / "metrics.json").read_text())
    assert m["model"]["class"] == "damped_copy:DampedVelocity" and m["n_samples"] > 0
    assert main(["check-predictor", spec]) == 0
    from experiments.tasks import plugin_digests

    (digest,) = plugin_digests({"model": spec}).values()
    assert digest["target"] == "damped_copy:DampedVelocity" and digest["source"]


def test_a_file_inside_a_package_imports_by_its_dotted_name(tmp_path, clean_imports):
    (tmp_path / "pkgx").mkdir()
    (tmp_path / "pkgx" / "__init__.py").write_text("")
    shutil.copy(EXAMPLE, tmp_path / "pkgx" / "damped.py")
    cls = resolve_class(f"{tmp_path / 'pkgx' / 'damped.py'}:DampedVelocity")
    assert cls.__module__ == "pkgx.damped" and str(tmp_path) in sys.path


def test_a_module_that_does_not_import_suggests_its_file():
    with pytest.raises(ValueError, match=r"No module named 'nosuchpkg'; from another folder, name its file: "
                                         r"path/to/nosuchpkg/mod\.py:Cls\)"):
        resolve_class("nosuchpkg.mod:Cls")


def test_a_python_file_without_its_class_is_not_read_as_a_model_file(tmp_path, capsys):
    assert main(["evaluate", "--model", str(EXAMPLE), "--scene", str(tmp_path), "--out", str(tmp_path / "ev")]) == 2
    assert f"{EXAMPLE}: a Python file, not a model file; to use a predictor class it defines, name the class: " \
           f"{EXAMPLE}:ClassName" in capsys.readouterr().err


def test_a_missing_file_or_a_taken_name_is_named(tmp_path, clean_imports):
    with pytest.raises(ValueError, match=r"plugin nosuch/m\.py:C: no such file 'nosuch/m\.py'"):
        resolve_class("nosuch/m.py:C")
    (tmp_path / "json.py").write_text("class C: pass\n")
    with pytest.raises(ValueError, match=r"its module name 'json' is taken by .*json.*; rename the file"):
        resolve_class(f"{tmp_path / 'json.py'}:C")


@pytest.mark.sumo
def test_a_plugin_file_in_a_sweep_cell_runs_in_its_worker(tmp_path, monkeypatch, clean_imports):
    """The studies run a plugin's tasks in worker processes: they import the file the same way."""
    from experiments.sweep import sweep

    (tmp_path / "plugins").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "plugins" / "damped_copy.py")
    monkeypatch.chdir(tmp_path)
    spec = "plugins/damped_copy.py:DampedVelocity"
    df = sweep(tmp_path / "sw", 90.0, [90.0], seeds=1, duration_s=150.0, progress=False, workers=1,
               models=(spec, "cv"))
    assert set(df["model"]) == {spec, "cv"} and (df["n_samples"] > 0).all()
    res = json.loads(next((tmp_path / "sw" / "results").glob("plugins-damped_copy.py-DampedVelocity-*.json"))
                     .read_text())
    assert res["model_info"]["class"] == "damped_copy:DampedVelocity"
