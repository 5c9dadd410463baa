"""Data (issue 26 item 8): track ids kept as written, absurd coordinates refused, hints that name
options the command accepts, and the standing-walker share of the windows reported."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from tasnsc import load_scene
from tasnsc.data.scene import SceneError

CORNER = {"id": "c0", "point": [0, 0], "curb1": [1, 0], "curb2": [0, 1]}


def write_scene(folder, tracks: pd.DataFrame, corners=(CORNER,)):
    folder.mkdir(parents=True)
    (folder / "scene.json").write_text(json.dumps({"name": folder.name, "dt": 0.1, "corners": list(corners)}))
    tracks.to_csv(folder / "tracks.csv", index=False)
    return folder


def walk(ids, n=30):
    return pd.DataFrame([(tid, i * 0.1, 2.0 + 0.13 * i, 2.0 + k) for k, tid in enumerate(ids) for i in range(n)],
                        columns=["track_id", "t", "x", "y"])


def test_track_ids_are_kept_exactly_as_written(tmp_path):
    ids = ["1", "01", "1.0", "007"]
    sc = load_scene(write_scene(tmp_path / "s", walk(ids)))
    assert sc.tracks["track_id"].unique().tolist() == ids  # three spellings of one, three tracks
    csv, corners = tmp_path / "t.csv", tmp_path / "c.json"
    walk(ids).to_csv(csv, index=False)
    corners.write_text(json.dumps([CORNER]))
    assert main(["import-csv", "--tracks", str(csv), "--corners", str(corners), "--out", str(tmp_path / "o")]) == 0
    assert sorted(load_scene(tmp_path / "o").tracks["track_id"].unique()) == sorted(ids)


def test_absurd_positions_are_refused(tmp_path):
    df = walk(["a", "b"])
    df.loc[40, "x"] = 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused, not numpy overflow warnings
        with pytest.raises(SceneError, match=r"row 40: position \(1e\+300, 3\) is 1e\+300 m from the data's centre"):
            load_scene(write_scene(tmp_path / "s", df))


@pytest.mark.parametrize("corners", [[{**CORNER, "point": [1e300, 0]}],
                                     [CORNER, {**CORNER, "id": "far", "point": [3e6, 0]}]])
def test_absurd_corners_are_refused(corners, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SceneError, match="corner '(c0|far)'"):
            load_scene(write_scene(tmp_path / "s", walk(["a", "b"]), corners))


def test_import_sind_accepts_the_option_its_hint_names(tmp_path, capsys):
    from tests.test_adapters import write_fixture

    d = write_fixture(tmp_path)
    tr = pd.read_csv(d / "Ped_smoothed_tracks.csv")
    tr.loc[40:, "x"] += 50.0  # a 50 m jump in 0.1 s
    tr.to_csv(d / "Ped_smoothed_tracks.csv", index=False)
    assert main(["import-sind", "--src", str(d), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--bad-tracks split" in err
    assert main(["import-sind", "--src", str(d), "--out", str(tmp_path / "o"), "--bad-tracks", "split"]) == 0
    assert sorted(load_scene(tmp_path / "o").tracks["track_id"].unique()) == ["P0~1", "P0~2"]
    assert np.isfinite(load_scene(tmp_path / "o").tracks[["x", "y"]].to_numpy()).all()


def test_a_standing_walker_dominating_the_windows_is_warned_and_reported_apart(tmp_path):
    """One walker standing for a minute next to short moving ones: the default windows are kept
    (every stride), a warning names the track, and ``windows.moving`` leaves it out."""
    from tasnsc import ConstantVelocity
    from tasnsc.evaluation.evaluate import DominantTrackWarning, evaluate

    moving = walk([f"m{i}" for i in range(6)], n=90)
    stand = pd.DataFrame({"track_id": "stand", "t": np.arange(600) * 0.1, "x": 3.0, "y": 3.0})
    sc = load_scene(write_scene(tmp_path / "s", pd.concat([moving, stand], ignore_index=True)))
    with pytest.warns(DominantTrackWarning, match=r"track 'stand' supplies \d+ of the \d+ sliding windows"):
        m = evaluate(ConstantVelocity(), sc, max_windows=None)
    w = m["windows"]
    assert w["largest_track"]["track"] == "stand" and w["largest_track"]["share"] > 0.5
    assert w["moving"]["n_samples"] == w["n_samples"] - w["n_standing"] and w["moving"]["n_tracks"] == 6
    with warnings.catch_warnings():
        warnings.simplefilter("error", DominantTrackWarning)  # balanced tracks: no warning
        balanced = evaluate(ConstantVelocity(), load_scene(write_scene(tmp_path / "b", walk(
            [f"m{i}" for i in range(12)], n=90))), max_windows=None)
    assert balanced["windows"]["largest_track"]["share"] <= 0.10


def test_hints_name_options_the_command_accepts():
    from experiments.cli import build_parser
    from experiments.hints import checked_hints

    p = build_parser()
    msg = "x.csv: 2 track(s) with implausible data; load with --bad-tracks split"
    assert checked_hints(p, "evaluate", msg) == msg  # evaluate takes it
    note = checked_hints(p, "corners", msg)
    assert "'tasnsc corners' has no --bad-tracks: it is an option of" in note and "import-csv" in note
    other = "times look like milliseconds (tasnsc import-csv --time-scale 0.001)"
    assert checked_hints(p, "evaluate", other) == other  # a hint for another command, named
    assert "no command takes it" in checked_hints(p, "train", "use --no-such-thing")


def test_a_scene_loading_command_without_the_option_says_where_it_is(tmp_path, capsys):
    df = walk(["a", "b"], n=60)
    df.loc[10:29, "x"] += 500.0  # a 500 m jump in 0.1 s
    scene = write_scene(tmp_path / "s", df)
    assert main(["corners", "--scene", str(scene), "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "--bad-tracks split" in err and "'tasnsc corners' has no --bad-tracks: it is an option of" in err


def test_every_option_the_code_names_exists():
    """No message of the library or the commands names an option that no command takes."""
    import pathlib

    from experiments.cli import build_parser
    from experiments.hints import _OPTION, command_options

    opts = set().union(*command_options(build_parser()).values())
    root = pathlib.Path(__file__).resolve().parents[1]
    unknown = {(str(f.relative_to(root)), o) for pkg in ("tasnsc", "experiments") for f in (root / pkg).rglob("*.py")
               for o in _OPTION.findall(f.read_text()) if o not in opts}
    assert not unknown, sorted(unknown)
