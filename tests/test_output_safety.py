"""Output folders: nothing of the user's is deleted, renamed aside or overwritten unasked."""

import pytest

from experiments.cli import main
from tasnsc.data.io import OUTPUT_MARKER


def _synth(out, *extra):
    return main(["synth", "--tracks", "12", "--out", str(out), *extra])


def test_refuses_folder_with_user_files(tmp_path, capsys):
    out = tmp_path / "thesis"
    (out / "chapter").mkdir(parents=True)
    (out / "thesis.txt").write_text("years of work")
    (out / "chapter" / "1.tex").write_text("intro")
    assert _synth(out) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "--force" in err and "thesis.txt" in err
    assert (out / "thesis.txt").read_text() == "years of work"
    assert (out / "chapter" / "1.tex").read_text() == "intro"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]  # no temporary left behind


def test_refuses_file_in_the_way_and_never_renames_it(tmp_path, capsys):
    out = tmp_path / "scene"
    out.write_text("mine")
    assert _synth(out) == 2
    assert "is a file" in capsys.readouterr().err
    assert out.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene"]


def test_replaces_own_scene_folder_and_force(tmp_path):
    out = tmp_path / "scene"
    assert _synth(out) == 0
    assert (out / OUTPUT_MARKER).exists()
    assert _synth(out, "--seed", "1") == 0  # a folder tasnsc wrote may be replaced
    (out / "notes.txt").write_text("mine")
    assert _synth(out) == 2  # now it holds a user's file
    assert (out / "notes.txt").exists()
    assert _synth(out, "--force") == 0
    assert not (out / "notes.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene"]


def test_empty_folder_is_fine(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert _synth(out) == 0
    assert (out / "scene.json").exists()


@pytest.mark.sumo
def test_simulate_refuses_before_running(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["simulate", "--scenario", "orthogonal", "--duration", "5", "--quiet", "--out", str(out)]) == 2
    assert "keep.txt" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "x"
