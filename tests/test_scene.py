import json

import numpy as np
import pandas as pd
import pytest

from tasnsc import Corner, Scene, SceneError, load_scene, save_scene


def tiny_scene():
    tracks = pd.DataFrame({"track_id": ["a"] * 3 + ["b"] * 2, "t": [0.0, 0.1, 0.2, 1.0, 1.3],
                           "x": [0.0, 1.0, 2.0, 5.0, 5.0], "y": [0.0, 0.0, 0.0, 1.0, 4.0]})
    corners = [Corner.from_curbs("ne", (1.0, 1.0), (1, 0), (0, 1), zone=3.0)]
    signals = pd.DataFrame({"t": [0.0, 10.0], "signal": ["p1", "p1"], "state": ["red", "green"]})
    from tasnsc import Crossing
    crossings = [Crossing("x1", ((3.0, 1.5), (3.0, -5.0)), "p1")]
    return Scene("tiny", tracks, corners, crossings, signals, 0.1, "test")


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_round_trip(tmp_path, fmt):
    sc = tiny_scene()
    save_scene(sc, tmp_path / "s", fmt=fmt)
    back = load_scene(tmp_path / "s")
    pd.testing.assert_frame_equal(back.tracks, sc.tracks)
    assert back.corners[0].point == sc.corners[0].point
    assert back.corners[0].zone == 3.0
    assert back.corners[0].crossing1 == "x1"  # derived from the crossing's geometry
    assert back.signal_state("p1", 5.0) == "red"
    assert back.signal_state("p1", 10.0) == "green"
    assert back.signal_state("p1", -1.0) is None
    assert back.to_json_dict()["corners"][0]["id"] == "ne"


def test_save_replaces_atomically(tmp_path):
    sc = tiny_scene()
    save_scene(sc, tmp_path / "s")
    save_scene(sc.subset(["a"]), tmp_path / "s")
    assert load_scene(tmp_path / "s").tracks["track_id"].unique().tolist() == ["a"]
    assert [p.name for p in tmp_path.iterdir()] == ["s"]


def test_resample():
    sc = tiny_scene().resampled(0.1)
    b = sc.tracks[sc.tracks.track_id == "b"]
    assert np.allclose(b["t"], [1.0, 1.1, 1.2, 1.3])
    assert np.allclose(b["y"], [1.0, 2.0, 3.0, 4.0])


def write(tmp_path, tracks=None, meta=None, signals=None):
    d = tmp_path / "scene"
    d.mkdir(exist_ok=True)
    sc = tiny_scene()
    (tracks if tracks is not None else sc.tracks).to_csv(d / "tracks.csv", index=False)
    m = sc.to_json_dict()
    if meta:
        m.update(meta)
    (d / "scene.json").write_text(json.dumps(m))
    if signals is not None:
        signals.to_csv(d / "signals.csv", index=False)
    return d


def test_missing_column(tmp_path):
    d = write(tmp_path, tracks=tiny_scene().tracks.drop(columns="y"))
    with pytest.raises(SceneError, match=r"tracks.csv: missing column 'y'"):
        load_scene(d)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_infinite_position(tmp_path, bad):
    t = tiny_scene().tracks
    t.loc[2, "x"] = bad
    with pytest.raises(SceneError, match=r"row 2: field 'x'.*finite number"):
        load_scene(write(tmp_path, tracks=t))


def test_time_not_increasing(tmp_path):
    t = tiny_scene().tracks
    t.loc[2, "t"] = 0.05
    with pytest.raises(SceneError, match=r"row 2: time 0.05 s of track 'a' does not increase"):
        load_scene(write(tmp_path, tracks=t))


def test_track_with_one_sample(tmp_path):
    t = tiny_scene().tracks.drop(index=4)
    with pytest.raises(SceneError, match=r"track 'b' has 1 sample; expected at least 2"):
        load_scene(write(tmp_path, tracks=t))


def test_unknown_signal_state(tmp_path):
    s = pd.DataFrame({"t": [0.0], "signal": ["p1"], "state": ["blue"]})
    with pytest.raises(SceneError, match=r"signals.csv: row 0: unknown signal state 'blue'; expected one of red"):
        load_scene(write(tmp_path, signals=s))


def test_signal_that_names_no_crossing(tmp_path):
    s = pd.DataFrame({"t": [0.0], "signal": ["nope"], "state": ["red"]})
    with pytest.raises(SceneError, match=r"signal 'nope' governs no crossing"):
        load_scene(write(tmp_path, signals=s))


def test_parallel_curbs(tmp_path):
    meta = {"corners": [{"id": "sw", "point": [0, 0], "curb1": [1, 0], "curb2": [1, 0.02]}]}
    with pytest.raises(SceneError, match=r"corner 'sw': curbs are parallel or nearly so \(angle 1.1 deg\)"):
        load_scene(write(tmp_path, meta=meta))


def test_zero_length_curb(tmp_path):
    meta = {"corners": [{"id": "sw", "point": [0, 0], "curb1": [0, 0], "curb2": [0, 1]}]}
    with pytest.raises(SceneError, match=r"corner 'sw': curb1: curb vector has zero length"):
        load_scene(write(tmp_path, meta=meta))


def test_missing_scene_json(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(SceneError, match=r"scene.json: missing"):
        load_scene(tmp_path / "x")


def test_walk_signal_of_a_corner():
    sc = tiny_scene()
    from tasnsc.scene import assign_crossings
    sc.corners = assign_crossings(sc.corners, sc.crossings)
    w = sc.walk_signal(sc.corners[0], [5.0, 12.0])
    assert w.tolist() == [[0.0, 0.0], [1.0, 0.0]]
