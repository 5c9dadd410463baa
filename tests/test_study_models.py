"""``reproduce --models`` takes any list (issue 26.5): the calibrated rows and the prediction
pictures follow the models present; ``--folds`` of the real-data study is checked before any work."""

import pytest

from experiments.cli import main
from experiments.figures import figure_columns, prediction_figures
from experiments.pipeline import study_tasks
from experiments.study import Study
from tasnsc import CurbsideKNN, save_scene
from tasnsc.data.synthetic import make_intersection


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    """A study folder with scenes A and B and kNN model files, as reproduce would leave them."""
    out = tmp_path_factory.mktemp("study")
    scenes = {}
    for k, (angle, seed) in {"A": (90.0, 1), "B": (60.0, 2)}.items():
        sc = make_intersection(angle, 40, seed=seed)
        save_scene(sc, out / "scenes" / k)
        (out / "models").mkdir(exist_ok=True)
        CurbsideKNN(seed=0).fit(sc).save(out / "models" / f"knn-{k}-s0.npz")
        scenes[k] = str(out / "scenes" / k)
    return out, scenes


@pytest.mark.parametrize("models", [("cv",), ("knn", "cv"), ("asnsc", "cv"), ("tasnsc-paper", "knn")])
def test_calibrated_rows_only_with_their_models(models, tmp_path):
    rows = study_tasks(Study(tmp_path, models), {"A": "a", "B": "b"})
    cal = [r for r in rows if "cal." in r["train"]]
    assert bool(cal) == ("tasnsc" in models)
    assert {r["model"] for r in rows} == set(models)


def test_prediction_pictures_follow_the_models_present(study_dir):
    out, scenes = study_dir
    assert prediction_figures(out, scenes, models=("cv",)) == []  # no model file: no picture, no error
    assert figure_columns(out, ("asnsc", "tasnsc", "cv"), "A", "B") == []  # asked for, but no files
    cols = figure_columns(out, ("knn", "cv"), "A", "B")
    assert [(m, tr) for m, tr, _, _ in cols] == [("knn", "A")]
    written = prediction_figures(out, scenes, models=("knn", "cv"))
    assert sorted(p.name for p in written) == ["predictions-A.png", "predictions-B.png"]
    assert all(p.stat().st_size > 0 for p in written)


def test_real_study_folds_checked_before_any_work(tmp_path, capsys):
    site = tmp_path / "real" / "site1"
    site.mkdir(parents=True)
    (site / "Ped_smoothed_tracks.csv").write_text("track_id,x\n" + "".join(f"P{i},0\n" for i in range(7)))
    (site / "Traffic_Lights.csv").write_text("")
    (site / "map.osm").write_text("")
    out = tmp_path / "o"
    assert main(["reproduce", "--real", str(tmp_path / "real"), "--folds", "8", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--folds 8: site site1" in err and "has 7 tracks; expected --folds in [2, 7]" in err, err
    assert not out.exists()
