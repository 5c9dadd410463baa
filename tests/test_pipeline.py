"""End-to-end pipeline tests on miniature SUMO studies."""

import json
from pathlib import Path

import pandas as pd
import pytest

from experiments.models import MODELS, model_label
from experiments.pipeline import TABLE_COLUMNS, reproduce
from experiments.sweep import sweep
from tests.report_page import check_tables_equal_csvs

pytestmark = pytest.mark.sumo


def assert_strict_json(folder):
    """Every JSON file under ``folder`` parses with a strict parser (no NaN or Infinity)."""
    def refuse(word):
        raise ValueError(f"non-standard JSON constant {word}")

    files = sorted(folder.rglob("*.json"))
    assert files
    for f in files:
        json.loads(f.read_text(), parse_constant=refuse)


#: the study's models by default (the prediction pictures need TASNSC and ASNSC); all of them with -m slow
QUICK_MODELS = ("tasnsc", "asnsc", "knn", "cv")


@pytest.mark.parametrize("models", [QUICK_MODELS, pytest.param(MODELS, marks=pytest.mark.slow)],
                         ids=["quick-models", "all-models"])
def test_miniature_reproduce(tmp_path, models):
    out = tmp_path / "study"
    reproduce(out, scale=0.1, progress=False, workers=2, models=models)
    for name in ("table.csv", "table.md", "config.json", "predictions-A.png", "predictions-B.png",
                 "learnability.md", "learnability.json"):
        assert (out / name).exists(), name
    table = pd.read_csv(out / "table.csv")
    assert list(table.columns) == TABLE_COLUMNS
    # the paper's rows, plus constant velocity beside them
    keys = {(r.algorithm, r.train, r.test, r.tr) for r in table.itertuples()}
    rows = [("ASNSC", "A", "A", "N"), ("TASNSC", "A", "A", "N"), ("TASNSC", "B", "A", "N"),
            ("TASNSC", "B", "A", "Y"), ("ASNSC", "B", "B", "N"), ("TASNSC", "B", "B", "N"),
            ("TASNSC", "A", "B", "N"), ("TASNSC", "A", "B", "Y"), ("CV", "-", "A", "N"), ("CV", "-", "B", "N"),
            ("kNN", "A", "A", "N"), ("kNN", "A", "B", "N"), ("TASNSC-paper", "A", "A", "N")]
    studied = {model_label(m) for m in models}
    expected = [r for r in rows if (r[0], r[3]) in studied]
    assert len(expected) >= 9 and {r[0] for r in expected} >= {"ASNSC", "TASNSC", "kNN", "CV"}
    for row in expected:
        assert row in keys, row
    if "tasnsc" in models:  # transfers again with the CV weight calibrated on the target's train split
        for row in (("TASNSC", "A, cal. B", "B", "N"), ("TASNSC", "B, cal. A", "A", "N")):
            assert row in keys, row
        from tasnsc import load_model

        cal = load_model(out / "models" / "tasnsc-A-cal-B-s0.npz")
        assert cal.calibration_["windows"] > 0 and cal.calibration_["before"] == load_model(
            out / "models" / "tasnsc-A-s0.npz").cv_weight_
    assert {(r.algorithm, r.tr) for r in table.itertuples()} == studied
    assert (table["n_samples"] > 0).all()
    assert ((table["accuracy"] >= 0) & (table["accuracy"] <= 100)).all()
    assert (table["accuracy_ci_lo"] <= table["accuracy"]).all() and (table["accuracy"] <= table["accuracy_ci_hi"]).all()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["versions"]["eclipse-sumo"] and cfg["sumo"].startswith("SUMO")
    assert set(cfg["scenarios"]) == {"A", "B"}
    assert_strict_json(out)
    md = (out / "table.md").read_text()
    decisions, _, paper = md.partition("The paper's protocol (corner entry events) and sliding windows:\n\n")
    # decision events first (tau = 2 s), one row per result and per test scene the floors, then the detectable
    # difference; then the paper's protocol, one row per result, then per test scene the best fixed heading
    assert decisions.startswith("Decision events, tau = 2 s")
    assert decisions.count("*best fixed manoeuvre*") == 2 and "Smallest detectable difference" in decisions
    assert paper.startswith("| algorithm |") and paper.count("\n") == len(table) + 2 + table["test"].nunique()
    assert paper.count("*best fixed heading*") == 2
    heads = [line[:len("Decision events, tau = 1 s")] for line in (out / "decisions.md").read_text().splitlines()
             if line.startswith("Decision events")]
    assert heads == [f"Decision events, tau = {t} s" for t in ("1", "2", "3")]
    assert (table["dec2_n"] > 0).all() and table["dec2_man"].between(0, 100).all()
    cv = table[table["algorithm"] == "CV"]
    assert (cv["dec2_d_man"] == 0).all()  # constant velocity against itself
    assert (table["dec2_d_man_lo"] <= table["dec2_d_man"]).all()
    assert (table["dec2_d_man"] <= table["dec2_d_man_hi"]).all()
    report = (out / "report.html").read_text()  # its report: table.csv's cells, every picture
    assert check_tables_equal_csvs(report, out, ["table.csv"]) and report.count("<figure ") >= 2
    assert cfg["wall_s"] > 0


def test_sweep_resumes_without_redoing_finished_tasks(tmp_path):
    out = tmp_path / "sweep"
    kw = dict(seeds=1, duration_s=150.0, progress=False, workers=1, models=("tasnsc", "cv"))
    df = sweep(out, 90.0, [60.0, 90.0], **kw)
    assert set(df["test_angle"]) == {60.0, 90.0} and set(df["model"]) == {"tasnsc", "cv"}
    assert (out / "sweep.png").exists() and (out / "sweep.csv").exists()
    assert check_tables_equal_csvs((out / "report.html").read_text(), out) == ["sweep.csv", "sweep_per_seed.csv"]
    done = sorted(p for p in out.rglob("*") if p.is_file() and p.parent.name in ("models", "results"))
    stamps = {p: p.stat().st_mtime_ns for p in done}
    # an interrupted sweep: one result is missing
    victim = out / "results" / "tasnsc-60-s0.json"
    victim.unlink()
    sweep(out, 90.0, [60.0, 90.0], **kw)
    assert victim.exists()
    for p, t in stamps.items():
        if p != victim:
            assert p.stat().st_mtime_ns == t, f"{p.name} was redone"


def test_sweep_rejects_bad_angles(tmp_path):
    with pytest.raises(ValueError, match="angle 10: expected a crossing angle in 30..150 deg"):
        sweep(tmp_path, 90.0, [10.0], progress=False)


SIND = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared" / "data" / "sind"


@pytest.mark.skipif(not (SIND / "changchun" / "map.osm").exists(),
                    reason=f"SinD samples not found at {SIND} (shared/data/sind beside the project)")
@pytest.mark.parametrize("learned", ["knn", pytest.param("tasnsc", marks=pytest.mark.slow)])
def test_miniature_real_study(tmp_path, learned):
    """The real-data study with one learned model: the quick kNN by default, TASNSC with ``-m slow``."""
    from experiments.real_study import reproduce_real

    out = tmp_path / "real"
    df = reproduce_real(out, SIND, scale=0.1, progress=False, workers=2, folds=2, models=(learned, "cv"))
    tests = set(df["test"])
    assert tests == {"changchun", "chongqing"}
    trains = set(df["train"])
    assert {"changchun", "chongqing", "SUMO-A", "-"} <= trains  # same-scene, transfer, sim-to-real, CV
    assert (df["n_windows"] > 200).all()
    # every row of a site scores all of its tracks (k-fold on the same site, all tracks elsewhere)
    for _site, g in df.groupby("test"):
        assert g["n_tracks"].nunique() == 1 and g["n_tracks"].iloc[0] >= 40, g
        assert g["n_windows"].nunique() == 1
    assert ((df["win_accuracy_ci_lo"] <= df["win_accuracy"]) & (df["win_accuracy"] <= df["win_accuracy_ci_hi"])).all()
    same = df[(df["train"] == df["test"])]
    assert set(same["protocol"]) == {"2-fold by track"}
    if learned == "tasnsc":  # transfers again, calibrated on the other folds of the target (scored as above)
        assert {"changchun, cal. chongqing", "chongqing, cal. changchun", "SUMO-A, cal. changchun"} <= trains
    assert_strict_json(out)
    # decision events exist at the real corners (where corner entry barely does), pooled over the folds
    assert (df["dec2_n"] >= 20).all() and (df["dec2_n"] > df["n_events"]).all()
    md = (out / "table.md").read_text()
    assert "tracks | windows" in md and "CI by track" in md
    for name in ("table.csv", "table.md", "config.json", "frames-changchun.png", "frames-chongqing.png",
                 "predictions-changchun.png", "predictions-chongqing.png"):
        assert (out / name).exists(), name
    assert check_tables_equal_csvs((out / "report.html").read_text(), out, ["table.csv"])


def test_sweep_params_reach_the_model_and_redo_only_what_they_change(tmp_path):
    from tasnsc import load_model

    out = tmp_path / "sweep"
    kw = dict(seeds=1, duration_s=150.0, progress=False, workers=1, models=("knn", "cv"))
    sweep(out, 90.0, [90.0], params={"n_neighbors": 3}, **kw)
    assert load_model(out / "models" / "knn-s0.npz").n_neighbors == 3
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["params"] == {"n_neighbors": 3} and cfg["models"] == ["knn", "cv"]
    sweep(out, 90.0, [90.0], params={"n_neighbors": 3}, **kw)  # unchanged: everything reused
    assert all(t["reused"] for t in json.loads((out / "config.json").read_text())["tasks"])
    sweep(out, 90.0, [90.0], params={"n_neighbors": 4}, **kw)  # changed: the knn training and its evaluations
    redone = {Path(t["out"]).name for t in json.loads((out / "config.json").read_text())["tasks"] if not t["reused"]}
    assert redone == {"knn-s0.npz", "knn-90-s0.json"}
    assert load_model(out / "models" / "knn-s0.npz").n_neighbors == 4
