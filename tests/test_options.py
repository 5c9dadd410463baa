"""Options validated before any work (issue 26.6): every numeric option has a validated type, model
parameters are bounded (dt, horizons, counts) with the memory a path length would take, a
parameter a command cannot use is refused naming the commands that can, and windows and folds
are checked against the scene's step and tracks."""

import argparse

import pytest

from experiments.cli import build_parser, main
from experiments.cliargs import PARAM_COMMANDS, check_model_params


def snapshot(root):
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else "dir"
            for p in sorted(root.rglob("*"))}


def refused(argv, capsys, root, *fragments):
    """``argv`` exits 2 with every fragment on stderr, no traceback, and nothing under ``root`` changed."""
    before = snapshot(root)
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in err, err
    assert snapshot(root) == before
    return err


def _options(parser, prefix=""):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                yield from _options(sp, f"{prefix} {name}".strip())
        elif action.option_strings:
            yield prefix, action


def test_every_numeric_option_has_a_validated_type():
    checked = 0
    for command, a in _options(build_parser()):
        numeric = isinstance(a.default, (int, float)) and not isinstance(a.default, bool)
        if a.type is not None or numeric:
            assert getattr(a.type, "expected", None), f"tasnsc {command} {a.option_strings[0]}: no validated type"
            checked += 1
    assert checked > 50


@pytest.mark.parametrize("param,fragment", [
    ("dt=0", "dt=0: expected a number in [0.01, 1] s"),
    ("dt=-1", "dt=-1: expected a number in [0.01, 1] s"),
    ("horizon_s=1e7", "horizon_s=1e+07: expected a number in (0, 60] s; 1e+08 steps a path: one prediction's 6 "
                      "paths alone would take 8.9 GiB"),
    ("horizon_s=0", "horizon_s=0: expected a number in (0, 60] s"),
    ("n_atoms=0", "n_atoms=0: expected an integer in [1, 1000]"),
    ("n_atoms=2.5", "n_atoms=2.5: expected an integer in [1, 1000]"),
    ("cv_weight=2", "cv_weight=2: expected a number in [0, 1] or 'auto'"),
    ("lam=true", "lam=True: expected a number in (0, 100]"),
    ("max_paths=nan", "max_paths='nan': expected an integer"),
])
def test_model_parameters_are_bounded(param, fragment, small, tmp_path, capsys):
    refused(["train", "--scene", small / "scene", "--model", "tasnsc", "--param", param, "--out", tmp_path / "m.npz"],
            capsys, tmp_path, fragment)


def test_path_memory_is_estimated_from_the_settings():
    with pytest.raises(ValueError, match=r"2e\+07 steps a path: one prediction's 100 paths alone would take 29.8 GiB"):
        check_model_params({"horizon_s": 1e6}, {"dt": 0.05, "max_paths": 100})
    check_model_params({"horizon_s": 60.0, "dt": 0.01})  # 6000 steps: the most allowed
    check_model_params({"cv_weight": "auto", "path_mode": "flow"})  # words and unbounded names pass


def test_a_parameter_evaluate_cannot_use_is_refused(small, tmp_path, capsys):
    err = refused(["evaluate", "--model", small / "cv.npz", "--scene", small / "scene", "--param", "n_atoms=3",
                   "--out", tmp_path / "o"], capsys, tmp_path, "--model", "is a model file", "would be ignored")
    assert all(c in err for c in PARAM_COMMANDS) and "train" in err
    refused(["evaluate", "--model", "knn", "--scene", small / "scene", "--param", "bogus=3", "--out", tmp_path / "o"],
            capsys, tmp_path, "bogus")


@pytest.mark.parametrize("argv,fragment", [
    (["--obs", "0.05"], "--obs 0.05 s: shorter than one step of the scene"),
    (["--future", "0.01"], "--future 0.01 s: shorter than one step of the scene"),
    (["--folds", "31"], "--folds 31:"),
    (["--folds", "1"], "--folds: expected an integer in [2, 100], got 1"),
    (["--zone", "-5"], "--zone: expected a number in (0, 100] m, got -5"),
    (["--obs", "-1"], "--obs: expected a number in (0, 60] s, got -1"),
])
def test_learnability_windows_and_folds(argv, fragment, small, tmp_path, capsys):
    err = refused(["learnability", small / "scene", *argv], capsys, tmp_path, fragment)
    if argv == ["--folds", "31"]:
        assert "has 30 tracks; expected --folds in [2, 30]" in err


def test_tune_checks_every_grid_value_before_fitting(small, tmp_path, capsys):
    refused(["tune", "--scene", small / "scene", "--grid", "n_atoms=4,0", "--quiet"], capsys, tmp_path,
            "n_atoms=0: expected an integer in [1, 1000]")


def test_bench_quality_refuses_parameters_no_model_takes(tmp_path, capsys):
    refused(["bench", "quality", "--models", "knn,cv", "--param", "n_atoms=3", "--quiet"], capsys, tmp_path,
            "bench quality sets them on the TASNSC models only", "would be ignored")
    refused(["bench", "quality", "--models", "tasnsc", "--param", "dt=0", "--quiet"], capsys, tmp_path,
            "dt=0: expected a number in [0.01, 1] s")


def test_list_options_repeated_add_up():
    """``--real A --real B`` means both sites (it once kept only the last, silently dropping a site),
    like ``--real A B``; ``bench sim --model`` defaults to all three models and repeats add up too."""
    p = build_parser()
    fid = ["fidelity", "--out", "o", "--sim", "orthogonal", "--sim", "skew60", "skew75",
           "--real", "a", "--real", "b"]
    args = p.parse_args(fid)
    assert args.sim == ["orthogonal", "skew60", "skew75"] and args.real == ["a", "b"]
    assert p.parse_args(["fidelity", "--out", "o", "--sim", "x", "--real", "a", "b"]).real == ["a", "b"]
    assert p.parse_args(["bench", "sim"]).model is None  # the handler reads None as all three
    twice = p.parse_args(["bench", "sim", "--model", "jupedsim", "--model", "striping"])
    assert twice.model == ["jupedsim", "striping"]
