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


def test_track_list_interleaved_rows_and_resampled_tracks():
    """Rows of walkers interleaved: tracks in order of first appearance, rows kept in order (as a
    groupby gives them); resampled_tracks gives resampled's tracks and caches nothing."""
    tracks = pd.DataFrame({"track_id": ["b", "a", "b", "a", "c", "b"], "t": [0.0, 0.05, 0.1, 0.25, 1.0, 0.2],
                           "x": [0.0, 1.0, 1.0, 2.0, 5.0, 2.0], "y": [0.0, 0.0, 0.5, 0.0, 1.0, 1.0]})
    sc = Scene("mix", tracks, tiny_scene().corners)
    expected = [(str(k), g["t"].to_numpy(), g[["x", "y"]].to_numpy())
                for k, g in tracks.groupby("track_id", sort=False)]
    fresh = Scene("mix", tracks, sc.corners)
    res = list(fresh.resampled_tracks(0.1))
    assert "track_list" not in fresh.__dict__
    got = sc.track_list
    assert [t.id for t in got] == ["b", "a", "c"]
    for (tid, t, xy), tr in zip(expected, got):
        assert tid == tr.id and np.array_equal(t, tr.t) and np.array_equal(xy, tr.xy)
    table = sc.resampled(0.1).tracks
    assert [t.id for t in res] == ["b", "a"]  # "c" has one sample: no grid of two points
    assert np.array_equal(np.concatenate([t.t for t in res]), table["t"].to_numpy())
    assert np.array_equal(np.concatenate([t.xy for t in res]), table[["x", "y"]].to_numpy())
    assert table["track_id"].tolist() == ["b"] * 3 + ["a"] * 2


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
    from tasnsc.curbside.geometry import assign_crossings
    sc.corners = assign_crossings(sc.corners, sc.crossings)
    w = sc.walk_signal(sc.corners[0], [5.0, 12.0])
    assert w.tolist() == [[0.0, 0.0], [1.0, 0.0]]


# -- the split modules: geometry, atomic writes, one manoeuvre vocabulary --------------------------

def test_old_module_paths_import_for_one_release_with_a_deprecation_warning():
    import importlib
    import sys

    import tasnsc.curbside.geometry
    import tasnsc.data.files
    import tasnsc.data.io
    import tasnsc.data.validation
    from tasnsc._compat import MOVED

    for old in ("tasnsc.scene", "tasnsc.models", "tasnsc.adapters.sind"):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated since tasnsc 0.3"):
            importlib.import_module(old)
    from tasnsc import scene  # the names the old module had, from where they live now

    for name in ("OUTPUT_MARKER", "check_output_dir", "write_scene_files", "atomic_replace_dir", "load_scene",
                 "save_scene", "parse_corners", "parse_crossings"):
        assert getattr(scene, name) is getattr(tasnsc.data.io, name)
    for name in ("validate_tracks", "check_tracks", "validate_signals", "MAX_SPEED_MS"):
        assert getattr(scene, name) is getattr(tasnsc.data.validation, name)
    assert scene.assign_crossings is tasnsc.curbside.geometry.assign_crossings
    assert scene.staging_prefix is tasnsc.data.files.staging_prefix
    assert scene.WALK_VALUE["yellow"] == 0.5
    from tasnsc.models import TASNSC

    assert TASNSC is tasnsc.TASNSC
    with pytest.raises(AttributeError, match="tasnsc.scene.*has no attribute 'nothing_here'"):
        scene.nothing_here  # noqa: B018
    for new in {t for targets in MOVED.values() for t in targets}:  # every target exists
        importlib.import_module(new)


def test_line_helpers():
    from tasnsc.curbside.geometry import fit_line, line_intersection, polygon_centreline, strip_polygon

    pts = np.array([[0.0, 1.0], [1.0, 2.0], [2.0, 3.0], [3.0, 4.0]])
    c, d = fit_line(pts)
    assert np.allclose(c, [1.5, 2.5]) and np.isclose(abs(d @ [1, 1]) / np.sqrt(2), 1.0)
    assert np.allclose(line_intersection([0, 0], [1, 0], [2, -1], [0, 1]), [2, 0])
    with pytest.raises(np.linalg.LinAlgError):
        line_intersection([0, 0], [1, 0], [0, 1], [2, 0])
    poly = strip_polygon([0, 0], [10, 0], 2.0)
    assert np.allclose(poly, [[0, 2], [10, 2], [10, -2], [0, -2]])
    assert np.allclose(sorted(map(tuple, polygon_centreline(poly))), [(0, 0), (10, 0)])


def test_atomic_write_replaces_or_leaves_nothing(tmp_path):
    from tasnsc.data.files import atomic_path, atomic_write

    target = tmp_path / "out" / "a.json"
    with atomic_write(target) as f:
        f.write("one")
    assert target.read_text() == "one" and oct(target.stat().st_mode & 0o777) == "0o644"
    with pytest.raises(RuntimeError):
        with atomic_write(target) as f:
            f.write("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "one" and [p.name for p in target.parent.iterdir()] == ["a.json"]
    with atomic_path(tmp_path / "out" / "m.npz") as tmp:
        assert tmp.suffix == ".npz" and tmp.parent == target.parent
        np.savez(tmp, x=np.arange(3))
    assert np.load(tmp_path / "out" / "m.npz")["x"].tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="mode: expected 'w'"):
        with atomic_write(target, "a"):
            pass


def test_staged_dir_is_removed_when_the_save_fails(tmp_path, monkeypatch):
    import tasnsc.data.io as sceneio

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(sceneio, "atomic_replace_dir", boom)
    with pytest.raises(OSError, match="disk full"):
        save_scene(tiny_scene(), tmp_path / "s")
    assert list(tmp_path.iterdir()) == []


def test_manoeuvre_vocabulary_and_old_words():
    from scenarios.spec import ScenarioSpec
    from tasnsc.data.manoeuvres import FIRST_MANOEUVRE, MANOEUVRES, ROUTES, Manoeuvre, parse_manoeuvre
    from tasnsc.evaluation.protocol import label_manoeuvre

    assert MANOEUVRES == ("cross1", "cross2", "none") and Manoeuvre.CROSS1 == "cross1"
    assert set(FIRST_MANOEUVRE) == set(ROUTES) and set(FIRST_MANOEUVRE.values()) - {None} == set(MANOEUVRES)
    assert label_manoeuvre(np.array([[1.0, 1.0], [1.0, -2.0]])) == "cross1"
    assert type(label_manoeuvre(np.array([[1.0, 1.0]]))) is str  # plain strings in tables and files
    assert ([parse_manoeuvre(w) for w in ("turn", "straight", "stay", "CROSS2")]
            == ["cross1", "cross2", "none", "cross2"])
    with pytest.raises(ValueError, match="unknown manoeuvre 'left'; expected one of cross1, cross2, none"):
        parse_manoeuvre("left")
    old = ScenarioSpec.from_dict({"demand": {"route_mix": {"continue": 0.35, "cross_one": 0.45, "cross_both": 0.15,
                                                           "turn_back": 0.05}}})
    assert old.demand.route_mix == pytest.approx({"walk_on": 0.35, "cross1": 0.225, "cross2": 0.225,
                                                  "cross_both": 0.15, "turn_back": 0.05})

