"""The realism report and the learnability command on small scenes."""

import json

import numpy as np
import pytest

from experiments.cli import main
from tasnsc import save_scene
from tasnsc.data.synthetic import make_intersection


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    root = tmp_path_factory.mktemp("realism")
    a, b = root / "a", root / "b"
    save_scene(make_intersection(90.0, 80, seed=1), a)
    save_scene(make_intersection(60.0, 80, seed=2, cue=0.0), b)
    return a, b


def test_realism_report_files_and_distances(scenes, tmp_path, capsys):
    a, b = scenes
    out = tmp_path / "rep"
    assert main(["realism", "--sim", str(a), "--real", str(a), "--real", str(b), "--out", str(out)]) == 0
    rep = json.loads((out / "realism.json").read_text())
    assert (out / "realism.png").read_bytes()[:4] == b"\x89PNG"
    assert "| walking speed (track median) | m/s |" in (out / "realism.md").read_text()
    name_a = rep["real"][0]
    compared = [k for k, row in rep["stats"].items() if row["sim"]["n"]]
    assert "speed" in compared and "heading_change" in compared, compared
    for k in compared:
        assert rep["stats"][k]["w1"][name_a] == pytest.approx(0.0, abs=1e-9), k  # a scene against itself
    assert rep["stats"]["speed"]["sim"]["n"] == 80
    assert np.isfinite(rep["stats"]["heading_change"]["w1"][rep["real"][1]])


def test_realism_out_keeps_the_users_files(scenes, tmp_path, capsys):
    a, b = scenes
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["realism", "--sim", str(a), "--real", str(b), "--out", str(out)]) == 2
    assert "holds files this report did not write (notes.txt)" in capsys.readouterr().err
    assert main(["realism", "--sim", str(a), "--real", str(b), "--out", str(out), "--force"]) == 0
    assert (out / "notes.txt").read_text() == "mine" and (out / "realism.md").exists()


def test_learnability_command(scenes, tmp_path, capsys):
    a, _ = scenes
    assert main(["learnability", str(a), "--json", str(tmp_path / "l.json")]) == 0
    text = capsys.readouterr().out
    assert "best fixed heading" in text and "classifier of the manoeuvre" in text
    r = json.loads((tmp_path / "l.json").read_text())
    assert r["n_events"] > 0 and 0 <= r["classifier_accuracy"] <= 100
    assert sum(r["manoeuvre_mix"].values()) == pytest.approx(1.0)
