"""Adapters: SinD (real data when it is there) and the generic CSV import, with edge-case fixtures."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from tasnsc import SceneError, entry_events, load_scene, sliding_windows
from tasnsc.data.adapters.csv import import_csv
from tasnsc.data.adapters.sind import import_sind, read_lights

SIND = Path(__file__).resolve().parents[2] / "shared" / "data" / "sind"
needs_sind = pytest.mark.skipif(not (SIND / "changchun" / "map.osm").exists(),
                                reason=f"SinD samples not found at {SIND} (shared/data/sind beside the project)")


@needs_sind
@pytest.mark.parametrize("city", ["changchun", "chongqing"])
def test_import_real_sind(city, tmp_path):
    out = tmp_path / city
    assert main(["import-sind", "--src", str(SIND / city), "--out", str(out)]) == 0
    sc = load_scene(out)
    assert sc.source == "sind" and sc.tracks["track_id"].nunique() >= 40
    assert len(sc.corners) == 4
    for c in sc.corners:
        assert 80 < c.frame.angle_deg < 110  # near-orthogonal corners
        assert c.crossing1 and c.crossing2 and c.crossing1 != c.crossing2
        # the corner frame lines up with the tracks: near the corner, walkers are on the block or
        # on its crosswalks, hardly ever in the quadrant opposite the block (the carriageway)
        xy = sc.tracks[["x", "y"]].to_numpy()
        q = c.frame.to_curb(xy)
        near = np.hypot(*(xy - np.asarray(c.point)).T) < 12
        assert near.sum() > 500
        assert ((q[near] < -1).all(axis=1)).mean() < 0.1
    assert len(sliding_windows(sc)) > 200
    assert sc.meta["light_clock"]["chosen"] in ("timestamp", "frames")
    assert any(x.signal for x in sc.crossings)
    ev, _ = entry_events(sc)
    assert len(ev) >= 1


def write_fixture(tmp_path, tracks=True, lights="rows", curbs=True):
    d = tmp_path / "sind"
    d.mkdir()
    if tracks:
        rows = [{"track_id": "P0", "frame_id": i, "timestamp_ms": 100.0 * i, "agent_type": "pedestrian",
                 "x": 10.0 - 0.13 * i, "y": 2.0} for i in range(80)]
        pd.DataFrame(rows).to_csv(d / "Ped_smoothed_tracks.csv", index=False)
    if lights == "rows":
        (d / "Traffic_Lights.csv").write_text("RawFrameID,timestamp(ms),Vehicle Traffic light 1\n"
                                              "0,-500.0,0\n90,2500.0,1\n")
    elif lights == "empty":
        (d / "Traffic_Lights.csv").write_text("")
    from pyproj import Transformer

    tr = Transformer.from_crs("EPSG:32631", "EPSG:4326", always_xy=True)
    e0, n0 = Transformer.from_crs("EPSG:4326", "EPSG:32631", always_xy=True).transform(0.0, 0.0)

    def node(i, x, y):
        lon, lat = tr.transform(e0 + x, n0 + y)
        return f'<node id="{i}" lat="{lat:.11f}" lon="{lon:.11f}"/>'

    nodes = [node(1, 30, 0), node(2, 4, 0), node(3, 0, 4), node(4, 0, 30)]
    kind = "curbstone" if curbs else "virtual"
    ways = (f'<way id="10"><nd ref="1"/><nd ref="2"/><tag k="type" v="{kind}"/></way>'
            f'<way id="11"><nd ref="2"/><nd ref="3"/><tag k="type" v="{kind}"/></way>'
            f'<way id="12"><nd ref="3"/><nd ref="4"/><tag k="type" v="{kind}"/></way>')
    (d / "map.osm").write_text(f'<?xml version="1.0"?><osm version="0.6">{"".join(nodes)}{ways}</osm>')
    return d


def test_sind_fixture_corner_from_joined_curbs(tmp_path):
    sc = import_sind(write_fixture(tmp_path))
    assert len(sc.corners) == 1
    c = sc.corners[0]
    assert np.allclose(c.point, (0.0, 0.0), atol=0.05)  # the straight runs meet at the origin, not on the fillet
    assert np.isclose(c.frame.angle_deg, 90.0, atol=0.2)
    assert c.zone >= 4.0


def test_sind_missing_column(tmp_path):
    d = write_fixture(tmp_path)
    pd.read_csv(d / "Ped_smoothed_tracks.csv").drop(columns="x").to_csv(d / "Ped_smoothed_tracks.csv", index=False)
    with pytest.raises(SceneError, match=r"Ped_smoothed_tracks.csv: missing column 'x'"):
        import_sind(d)


def test_sind_empty_light_file(tmp_path):
    d = write_fixture(tmp_path, lights="empty")
    with pytest.raises(SceneError, match=r"Traffic_Lights.csv: empty light file"):
        import_sind(d)


def test_sind_map_without_curbstones(tmp_path):
    d = write_fixture(tmp_path, curbs=False)
    with pytest.raises(SceneError, match=r"map.osm: no ways tagged type=curbstone"):
        import_sind(d)


def test_sind_missing_file(tmp_path):
    d = write_fixture(tmp_path)
    (d / "map.osm").unlink()
    assert main(["import-sind", "--src", str(d), "--out", str(tmp_path / "o")]) == 2


def test_light_clocks(tmp_path):
    d = write_fixture(tmp_path)
    ts = read_lights(d / "Traffic_Lights.csv", "timestamp")
    fr = read_lights(d / "Traffic_Lights.csv", "frames")
    assert ts["t"].tolist() == [-0.5, 2.5]  # negative: the log starts before the video
    assert np.allclose(fr["t"], [0.0, 90 / 29.97])
    assert ts["state"].tolist() == ["red", "green"]
    (d / "Traffic_Lights.csv").write_text("RawFrameID,timestamp(ms),Vehicle Traffic light 1\n0,0,7\n")
    with pytest.raises(SceneError, match=r"row 0 \(line 2\): column 'Vehicle Traffic light 1' has state 7;"):
        read_lights(d / "Traffic_Lights.csv")


def test_import_csv_with_custom_columns(tmp_path):
    tracks = pd.DataFrame({"id": ["b", "b", "a", "a"], "time_ms": [100, 0, 0, 100], "east": [1.0, 0.0, 5.0, 5.0],
                           "north": [0.0, 0.0, 1.0, 2.0]})
    tracks.to_csv(tmp_path / "t.csv", index=False)
    (tmp_path / "c.json").write_text(json.dumps([{"id": "sw", "point": [0, 0], "curb1": [0, 1], "curb2": [1, 0]}]))
    out = tmp_path / "scene"
    assert main(["import-csv", "--tracks", str(tmp_path / "t.csv"), "--corners", str(tmp_path / "c.json"),
                 "--track-col", "id", "--t-col", "time_ms", "--x-col", "east", "--y-col", "north",
                 "--time-scale", "0.001", "--out", str(out)]) == 0
    sc = load_scene(out)
    assert sc.tracks["track_id"].tolist() == ["a", "a", "b", "b"] and sc.tracks["t"].tolist() == [0.0, 0.1, 0.0, 0.1]
    assert sc.corners[0].curb1 == (1.0, 0.0)  # relabelled by the handedness rule


def test_import_csv_errors(tmp_path):
    pd.DataFrame({"track_id": ["a"], "t": [0.0], "x": [0.0]}).to_csv(tmp_path / "t.csv", index=False)
    (tmp_path / "c.json").write_text(json.dumps([{"id": "sw", "point": [0, 0], "curb1": [0, 1], "curb2": [1, 0]}]))
    with pytest.raises(SceneError, match=r"missing y column 'y'.*--y-col"):
        import_csv(tmp_path / "t.csv", tmp_path / "c.json")
    pd.DataFrame({"track_id": ["a", "a"], "t": [0.0, 0.1], "x": [0.0, 1.0],
                  "y": [0.0, 0.0]}).to_csv(tmp_path / "t.csv", index=False)
    (tmp_path / "c.json").write_text(json.dumps([{"id": "sw", "point": [0, 0], "curb1": [0, 1], "curb2": [0, 2]}]))
    with pytest.raises(SceneError, match=r"corner 'sw': curbs are parallel"):
        import_csv(tmp_path / "t.csv", tmp_path / "c.json")


def test_sind_bad_source_rows_are_dropped_and_counted(tmp_path, capsys):
    d = write_fixture(tmp_path)
    # the light log's first row has an empty timestamp (the scene used to get a NaN time), one an
    # empty state; the tracks have a non-numeric time, an empty x and a repeated time
    (d / "Traffic_Lights.csv").write_text("RawFrameID,timestamp(ms),Vehicle Traffic light 1\n"
                                          "0,,0\n30,500.0,\n90,2500.0,1\n120,3500.0,0\n")
    tr = pd.read_csv(d / "Ped_smoothed_tracks.csv")
    tr["timestamp_ms"] = tr["timestamp_ms"].astype(object)
    tr.loc[5, "timestamp_ms"] = "n/a"
    tr["x"] = tr["x"].astype(object)
    tr.loc[7, "x"] = None
    tr.loc[9, "timestamp_ms"] = tr.loc[8, "timestamp_ms"]
    tr.to_csv(d / "Ped_smoothed_tracks.csv", index=False)
    out = tmp_path / "scene"
    assert main(["import-sind", "--src", str(d), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    sc = load_scene(out)
    drops = sc.meta["dropped_rows"]
    assert drops["Ped_smoothed_tracks.csv"] == {"empty or non-numeric t": {"rows": 1, "first": "line 7"},
                                                "empty or non-numeric x": {"rows": 1, "first": "line 9"},
                                                "repeated time within a track": {"rows": 1, "first": "line 11"}}
    assert drops["Traffic_Lights.csv"]["empty or non-numeric timestamp(ms)"] == {"rows": 1, "first": "line 2"}
    assert drops["Traffic_Lights.csv"]["empty light state"] == {"rows": 1, "first": "line 3"}
    assert "dropped source rows" in err and "1 empty or non-numeric timestamp(ms) (line 2)" in err
    assert len(sc.tracks) == 80 - 3


def test_unknown_light_state_is_refused_with_the_row(tmp_path, capsys):
    d = write_fixture(tmp_path)
    (d / "Traffic_Lights.csv").write_text("RawFrameID,timestamp(ms),Vehicle Traffic light 1\n0,0,1\n30,900,green\n")
    out = tmp_path / "scene"
    assert main(["import-sind", "--src", str(d), "--out", str(out)]) == 2
    assert "row 1 (line 3): column 'Vehicle Traffic light 1' has state green" in capsys.readouterr().err
    assert not out.exists()


def test_importer_never_writes_a_scene_it_cannot_load(tmp_path, monkeypatch):
    import tasnsc.data.adapters as adapters

    d = write_fixture(tmp_path)
    sc = import_sind(d)
    sc.signals = pd.DataFrame({"t": [np.nan], "signal": ["veh1"], "state": ["green"]})  # what the old importer wrote
    out = tmp_path / "scene"
    with pytest.raises(SceneError,
                       match=r"does not load, so .*scene was not written: .*scene/signals.csv: row 0: field 't'"):
        adapters.save_imported(sc, out)
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["sind"]  # no temporary folder left


def test_import_csv_drops_bad_rows(tmp_path, capsys):
    (tmp_path / "t.csv").write_text("track_id,t,x,y\na,0,0,0\na,0.1,1,0\na,,2,0\n"
                                    "b,0,5,x\nb,0.1,5,1\nc,0,1,1\nc,0.1,1,2\n")
    (tmp_path / "c.json").write_text(json.dumps([{"id": "sw", "point": [0, 0], "curb1": [0, 1], "curb2": [1, 0]}]))
    out = tmp_path / "scene"
    assert main(["import-csv", "--tracks", str(tmp_path / "t.csv"), "--corners", str(tmp_path / "c.json"),
                 "--out", str(out)]) == 0
    sc = load_scene(out)
    assert sorted(sc.tracks["track_id"].unique()) == ["a", "c"]
    d = sc.meta["dropped_rows"]["t.csv"]
    assert d["empty or non-numeric t"] == {"rows": 1, "first": "line 4"}
    assert d["empty or non-numeric y"] == {"rows": 1, "first": "line 5"}
    assert d["track with a single sample"] == {"rows": 1, "first": "line 6"}
    assert "t.csv: 1 empty or non-numeric t (line 4)" in capsys.readouterr().err


# a light log as real recordings come: an empty first timestamp (line 2), rows out of time order,
# an exact repeat (line 5 = line 3) and a line at the same timestamp as line 3 with the same states
# but the next video frame (line 7: no new state under either clock, and no conflict)
MESSY_LIGHTS = ("RawFrameID,timestamp(ms),Traffic light 1,Traffic light 2\n"
                "30,,0,1\n"
                "3762,125526.0,3,0\n"
                "90,3003.0,1,0\n"
                "3762,125526.0,3,0\n"
                "60,2002.0,0,1\n"
                "3763,125526.0,3,0\n")


@pytest.mark.parametrize("clock", ["timestamp", "frames"])
def test_messy_light_log_imports(clock, tmp_path, capsys):
    import tasnsc.data.adapters as adapters

    d = write_fixture(tmp_path)
    (d / "Traffic_Lights.csv").write_text(MESSY_LIGHTS)
    out = tmp_path / "scene"
    assert main(["import-sind", "--src", str(d), "--out", str(out), "--clock", clock]) == 0
    err = capsys.readouterr().err
    drops = load_scene(out).meta["dropped_rows"]["Traffic_Lights.csv"]
    assert drops["repeated row"] == {"rows": 1, "first": "line 5"}
    assert "dropped source rows: Traffic_Lights.csv: " in err and "1 repeated row (line 5)" in err
    if clock == "timestamp":  # the frames clock has a time on line 2
        assert drops["empty or non-numeric timestamp(ms)"] == {"rows": 1, "first": "line 2"}
        assert "1 empty or non-numeric timestamp(ms) (line 2)" in err
    else:
        assert len(drops) == 1
    sig = read_lights(d / "Traffic_Lights.csv", clock)
    first = 2.002 if clock == "timestamp" else 1.001  # line 6 (or line 2) first in time; line 6 then no change
    assert sig.values.tolist() == [[first, "light1", "red"], [first, "light2", "green"], [3.003, "light1", "green"],
                                   [3.003, "light2", "red"], [125.526, "light1", "yellow"]]
    sc = import_sind(d, clock=clock)
    sc.signals = sig  # the fixture's scene has no crosswalk to keep them: the loader must take them as they are
    loaded = adapters.save_imported(sc, tmp_path / "with_signals")
    assert loaded.signals.values.tolist() == sig.values.tolist()


@pytest.mark.parametrize("clock, rows, what", [
    # unchanged green on line 3, then yellow at the same time on line 4
    ("timestamp", "0,0,1\n30,1000,1\n60,1000,3\n", "lines 3 and 4: light 'Vehicle Traffic light 1' is 'green' on "
                                                    "line 3 and 'yellow' on line 4 at the same time (timestamp(ms) "
                                                    "1000, t = 1 s)"),
    # the same frame twice, out of order
    ("frames", "90,3000,0\n0,0,1\n90,3100,3\n", "lines 2 and 4: light 'Vehicle Traffic light 1' is 'red' on line 2 "
                                                "and 'yellow' on line 4 at the same time (RawFrameID 90, t = 3.003 s)"),
])
def test_two_states_of_one_light_at_one_time_are_refused(clock, rows, what, tmp_path, capsys):
    d = write_fixture(tmp_path)
    (d / "Traffic_Lights.csv").write_text("RawFrameID,timestamp(ms),Vehicle Traffic light 1\n" + rows)
    out = tmp_path / "scene"
    assert main(["import-sind", "--src", str(d), "--out", str(out), "--clock", clock]) == 2
    assert what in capsys.readouterr().err
    assert not out.exists()


def test_light_header_variants(tmp_path, capsys):
    d = write_fixture(tmp_path)
    (d / "Traffic_Lights.csv").write_text("rawframeid,Timestamp (ms),traffic light 1,VEHICLE TRAFFIC LIGHT 2,"
                                          "Pedestrian traffic light 3,Traffic_Light_4\n0,0,1,0,0,3\n90,3000,0,1,1,0\n")
    sig = read_lights(d / "Traffic_Lights.csv")
    assert sorted(set(sig["signal"])) == ["light1", "light4", "ped3", "veh2"]
    assert main(["import-sind", "--src", str(d), "--out", str(tmp_path / "scene")]) == 0
    (d / "Traffic_Lights.csv").write_text("RawFrameID,timestamp(ms),Traffic light 1,traffic light 1\n0,0,1,1\n")
    with pytest.raises(SceneError, match=r"columns 'Traffic light 1' and 'traffic light 1' both name light 'light1'"):
        read_lights(d / "Traffic_Lights.csv")


def test_saved_signals_exact_repeats_dropped_conflicts_refused():
    from tasnsc.data.validation import SignalWarning, validate_signals

    df = pd.DataFrame({"t": [5.0, 0.0, 5.0, 0.0], "signal": ["s1", "s1", "s1", "s2"],
                       "state": ["green", "red", "Green", "red"]})
    with pytest.warns(SignalWarning, match=r"signals.csv: 1 row\(s\) repeating an earlier row exactly .*row\(s\) 2"):
        out = validate_signals(df, "signals.csv")
    assert out.values.tolist() == [[5.0, "s1", "green"], [0.0, "s1", "red"], [0.0, "s2", "red"]]
    df.loc[3, "signal"] = "s1"  # now rows 1 and 3 (not 0 and 2) clash
    df.loc[3, "state"] = "yellow"
    with pytest.raises(SceneError, match=r"rows 1 and 3: signal 's1' has two states at t = 0 s \('red' and 'yellow'\)"):
        validate_signals(df, "signals.csv")
