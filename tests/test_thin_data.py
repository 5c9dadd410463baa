"""Thin or awkward data: stationary walkers, no pattern reaching support, no corner events in the
test split, small sites (minimum test size, k-fold by track) and intervals by track."""

import json

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from experiments.models import fit_model, split_scene
from tasnsc import ASNSC, TASNSC, Scene, save_scene
from tasnsc.data.synthetic import make_intersection
from tasnsc.evaluation.evaluate import evaluate
from tasnsc.evaluation.intervals import bootstrap_by_track
from tasnsc.evaluation.protocol import kfold_tracks, split_tracks
from tasnsc.learning.asnsc import Grid, moving_samples, raster_vector
from tasnsc.learning.gp import FlowFieldStack, NoPatternError


def still_tracks(n, x0=3.0, y0=3.0, samples=100):
    return pd.DataFrame([(f"S{k}", i * 0.1, x0 + 0.3 * k, y0) for k in range(n) for i in range(samples)],
                        columns=["track_id", "t", "x", "y"])


def test_stationary_trajectory_gives_the_zero_vector():
    g = Grid(0, 0, 1.0, 10, 10)
    q = np.full((30, 2), 5.0)
    assert np.all(raster_vector(q, g, 0.1) == 0) and moving_samples(q, g, 0.1) == 0
    assert np.all(raster_vector(q[:1], g, 0.1) == 0)


@pytest.mark.parametrize("cls", [TASNSC, ASNSC])
def test_stationary_walkers_are_skipped_and_counted(cls):
    sc = make_intersection(90, 16, seed=0)
    c = sc.corners[0]  # waiting on the corner's sidewalk, 2-3 m from both curbs
    x0, y0 = np.asarray(c.point) + 2.0 * (np.asarray(c.curb1) + np.asarray(c.curb2))
    tracks = pd.concat([sc.tracks[["track_id", "t", "x", "y"]], still_tracks(3, x0, y0)], ignore_index=True)
    mixed = Scene("mixed", tracks, sc.corners, sc.crossings, sc.signals, 0.1)
    model, counts = fit_model(cls(n_atoms=6, max_iter=5, gp_optimise=False), [mixed])
    assert counts["stationary_skipped"] >= 3 and counts["moving"] > 3
    assert len(model.patterns_) > 0


def test_only_stationary_walkers_is_a_clear_error():
    sc = make_intersection(90, 4, seed=0)
    still = Scene("still", still_tracks(3), sc.corners, sc.crossings, sc.signals, 0.1)
    with pytest.raises(ValueError,
                       match=r"train on still: 3 tracks give 3 training trajectories, 3 of them stationary"):
        fit_model(ASNSC(max_iter=5), [still])


def test_no_pattern_reaching_support_names_scene_counts_and_parameter():
    six = make_intersection(90, 6, seed=1, name="six")
    with pytest.raises(ValueError, match=r"train on six: no motion pattern reaches support: \d+ moving training "
                                         r"trajectories .*n_atoms=24.*lower n_atoms"):
        fit_model(ASNSC(max_iter=5), [six])
    with pytest.raises(NoPatternError):
        FlowFieldStack.from_fields([])


def test_train_command_reports_thin_data_without_a_traceback(tmp_path, capsys):
    sc = make_intersection(90, 6, seed=1, name="six")
    save_scene(sc, tmp_path / "six")
    assert main(["train", "--scene", str(tmp_path / "six"), "--model", "asnsc", "--split", "all",
                 "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err
    assert "tasnsc train: error: train on six: no motion pattern reaches support" in err and "Traceback" not in err
    assert not (tmp_path / "m.npz").exists()


def test_evaluate_without_corner_events_says_so(tmp_path, capsys):
    sc = make_intersection(90, 60, seed=0, name="far")
    far = sc.subset(sc.tracks["track_id"].unique())
    far.corners = [c.__class__(c.id, c.point, c.curb1, c.curb2, 0.2) for c in sc.corners]  # tiny zones: no entries
    save_scene(far, tmp_path / "far")
    assert main(["evaluate", "--model", str(tmp_path / "cv.npz"), "--scene", str(tmp_path / "far"),
                 "--out", str(tmp_path / "o")]) == 2  # no such model file
    capsys.readouterr()
    assert main(["train", "--scene", str(tmp_path / "far"), "--model", "cv", "--out", str(tmp_path / "cv.npz")]) == 0
    assert main(["evaluate", "--model", str(tmp_path / "cv.npz"), "--scene", str(tmp_path / "far"),
                 "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "far: no corner entry events in the test split (10 tracks)" in out and "sliding windows of 10 tracks" in out
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["n_samples"] == 0 and m["windows"]["n_samples"] > 0


def test_split_has_a_minimum_test_size():
    ids = [f"t{i}" for i in range(16)]
    assert len(split_tracks(ids, 0.15, 0)[1]) == 2
    train, test = split_tracks(ids, 0.15, 0, min_test=10)
    assert len(test) == 8 and not set(train) & set(test)  # at most half the tracks
    assert len(split_tracks([f"t{i}" for i in range(300)], 0.15, 0, min_test=10)[1]) == 45
    sc = make_intersection(90, 40, seed=0)
    _, info = split_scene(sc, "test", 0.15, 0)
    assert len(info["test"]) == 10


def test_kfold_by_track_covers_every_track_once():
    ids = [f"t{i}" for i in range(23)]
    folds = kfold_tracks(ids, 5, seed=1)
    tests = [t for _, te in folds for t in te]
    assert sorted(tests) == sorted(ids) and len(set(tests)) == 23
    for train, test in folds:
        assert not set(train) & set(test) and len(train) + len(test) == 23 and len(test) in (4, 5)
    assert kfold_tracks(ids, 5, seed=1) == folds
    with pytest.raises(ValueError, match="folds: expected 2 to 23"):
        kfold_tracks(ids, 1)


def test_bootstrap_by_track_is_wider_than_by_window_when_windows_cluster():
    rng = np.random.default_rng(0)
    level = rng.normal(0, 10, 20)  # each walker has its own level; its 50 windows share it
    values = np.repeat(level, 50) + rng.normal(0, 1, 1000)
    tracks = np.repeat([f"p{i}" for i in range(20)], 50)
    lo, hi = bootstrap_by_track(values, tracks)
    from tasnsc.evaluation.metrics import bootstrap_interval

    wlo, whi = bootstrap_interval(values)
    assert lo < values.mean() < hi
    assert (hi - lo) > 3 * (whi - wlo)
    assert bootstrap_by_track(values[:50], tracks[:50]) == pytest.approx((values[:50].mean(),) * 2)
    assert np.isnan(bootstrap_by_track([], [])[0])
    with pytest.raises(ValueError, match="3 values but 2 track ids"):
        bootstrap_by_track([1, 2, 3], ["a", "b"])


def test_evaluate_keeps_window_samples_with_their_tracks():
    from tasnsc import ConstantVelocity

    sc = make_intersection(90, 12, seed=0)
    m = evaluate(ConstantVelocity(), sc, keep_samples=True)
    ws = m["windows"]["samples"]
    assert len(ws["track"]) == len(ws["accuracy"]) == m["windows"]["n_samples"]
    assert m["windows"]["n_tracks"] == len(set(ws["track"])) <= 12
    assert np.mean(ws["accuracy"]) == pytest.approx(m["windows"]["accuracy"])
    assert len(m["samples"]["track"]) == m["n_samples"]
