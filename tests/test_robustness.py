"""Curb-prior robustness: zero error reproduces evaluate, seeded, CV flat, errors hurt TASNSC."""

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from experiments.robustness import perturb_corners, robustness
from tasnsc import ConstantVelocity
from tasnsc.evaluation.evaluate import evaluate


@pytest.fixture(scope="module")
def fitted(fitted_on_scene90):
    return fitted_on_scene90("tasnsc")


def check_zero_error_and_seeds(fitted, scene60, tmp_path, draws):
    kinds = {"angle": (0.0, 10.0), "shift": (0.0, 3.0)}
    models = {"tasnsc": fitted, "cv": ConstantVelocity()}
    s1 = robustness(models, scene60, tmp_path / "a", kinds=kinds, draws=draws, seed=5, max_windows=200, progress=False)
    robustness(models, scene60, tmp_path / "b", kinds=kinds, draws=draws, seed=5, max_windows=200, progress=False)
    assert (tmp_path / "a" / "robustness.csv").read_text() == (tmp_path / "b" / "robustness.csv").read_text()
    assert (tmp_path / "a" / "robustness.png").exists()
    ev = evaluate(fitted, scene60, seed=5, max_windows=200)
    zero = s1[(s1.model == "tasnsc") & (s1.error == 0)]
    assert len(zero) == 2 and np.allclose(zero["accuracy"], ev["accuracy"])
    assert np.allclose(zero["win_fde"], ev["windows"]["fde"])
    cv = s1[s1.model == "cv"]
    assert len(cv) == 4 and cv["accuracy"].nunique() == 1  # ignores corners: a flat line
    t = s1[s1.model == "tasnsc"].set_index(["kind", "error"])["accuracy"]
    assert t[("angle", 10.0)] < t[("angle", 0.0)] and t[("shift", 3.0)] < t[("shift", 0.0)]
    # another seed draws other perturbations (the angle rows suffice to show it)
    s3 = robustness(models, scene60, tmp_path / "c", kinds={"angle": kinds["angle"]}, draws=draws, seed=6,
                    max_windows=200, progress=False)
    angle = s1[s1.kind == "angle"].reset_index(drop=True)
    assert len(s3) == len(angle) and not pd.DataFrame.equals(angle, s3.reset_index(drop=True))


def test_zero_error_reproduces_evaluate_and_is_seeded(fitted, scene60, tmp_path):
    """One draw per error level; the two-draw version is ``-m slow``."""
    check_zero_error_and_seeds(fitted, scene60, tmp_path, draws=1)


@pytest.mark.slow
def test_zero_error_reproduces_evaluate_and_is_seeded_two_draws(fitted, scene60, tmp_path):
    check_zero_error_and_seeds(fitted, scene60, tmp_path, draws=2)


def test_perturbation_sizes(scene60):
    rng = np.random.default_rng(0)
    for kind, err in (("angle", 10.0), ("rotation", 7.0), ("shift", 2.5)):
        pert = perturb_corners(scene60.corners, kind, err, rng)
        for c in scene60.corners:
            p = pert[c.id]
            if kind == "angle":
                assert abs(abs(p.frame.angle_deg - c.frame.angle_deg) - err) < 1e-6
            elif kind == "rotation":
                assert abs(p.frame.angle_deg - c.frame.angle_deg) < 1e-6
                d = np.degrees(np.arccos(np.clip(np.dot(p.curb1, c.curb1), -1, 1)))
                assert abs(d - err) < 1e-6
            else:
                assert abs(np.hypot(*np.subtract(p.point, c.point)) - err) < 1e-9


def test_cli_robustness(tmp_path, capsys):
    scene = tmp_path / "scene"
    assert main(["synth", "--tracks", "80", "--out", str(scene)]) == 0
    assert main(["robustness", "--model", "knn", "--scene", str(scene), "--out", str(tmp_path / "r"),
                 "--kinds", "shift", "--draws", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "knn is worse than cv in window FDE from: shift" in out
    assert (tmp_path / "r" / "robustness_summary.csv").exists()
    from tests.report_page import check_tables_equal_csvs

    report = (tmp_path / "r" / "report.html").read_text()  # its report: the CSVs' cells, the picture
    assert check_tables_equal_csvs(report, tmp_path / "r") == ["robustness.csv", "robustness_summary.csv"]
    assert 'data-file="robustness.png"' in report
    assert main(["robustness", "--model", "knn", "--scene", str(scene), "--out", str(tmp_path / "r"),
                 "--kinds", "tilt"]) == 2


def test_plot_model_pictures(fitted, scene60, tmp_path, capsys):
    from experiments.model_plots import plot_model

    written = plot_model(fitted, tmp_path / "pm", scene60)
    assert [p.name for p in written] == ["primitives.png", "patterns.png", "frames.png"]
    assert all(p.stat().st_size > 10_000 for p in written)
    cv = tmp_path / "cv.npz"
    ConstantVelocity().fit().save(cv)
    assert main(["plot-model", str(cv), "--out", str(tmp_path / "x")]) == 2
    assert "no motion primitives" in capsys.readouterr().err


def test_estimated_corners_are_evaluated_and_matched(fitted, scene60, tmp_path):
    from tasnsc.data.corners import estimate_corners

    est, _, _ = estimate_corners(scene60.tracks)
    models = {"tasnsc": fitted, "cv": ConstantVelocity()}
    s = robustness(models, scene60, tmp_path / "e", kinds={"shift": (0.0,)}, draws=1, seed=0, max_windows=200,
                   progress=False, estimated=est)
    row = s[(s.kind == "estimated") & (s.model == "tasnsc")]
    assert len(row) == 1 and 0 < row["error"].iloc[0] < 2.5  # the largest point error of the estimate (m)
    cv = s[s.model == "cv"]["accuracy"]
    assert cv.nunique() == 1
    with pytest.raises(ValueError, match="match the scene's 4 corners"):
        robustness(models, scene60, tmp_path / "f", kinds={"shift": (0.0,)}, progress=False, estimated=est[:2])


def test_crossover_reads_fde_as_lower_is_better():
    from experiments.robustness import crossover, crossover_lines

    rows = []
    for e, (acc, fde) in zip((0.0, 1.0, 2.0), ((80, 0.5), (70, 0.9), (50, 1.5))):
        rows += [{"model": "m", "kind": "shift", "error": e, "unit": "m", "accuracy": acc, "win_accuracy": acc,
                  "win_fde": fde, "n_events": 30},
                 {"model": "cv", "kind": "shift", "error": e, "unit": "m", "accuracy": 60, "win_accuracy": 60,
                  "win_fde": 0.8, "n_events": 30}]
    s = pd.DataFrame(rows)
    assert crossover(s, "m", "cv", "accuracy") == {"shift": 2.0}
    assert crossover(s, "m", "cv", "win_fde") == {"shift": 1.0}
    lines = crossover_lines(s, {"shift": (0.0, 1.0, 2.0)})
    assert any("corner-event accuracy from: shift 2 m" in x for x in lines), lines
    assert any("window FDE from: shift 1 m" in x for x in lines), lines
