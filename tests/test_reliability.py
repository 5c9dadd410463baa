"""Bad input, damaged files and stale results (issue 15): each case ends in a clear error or a
documented, correct result; nothing else on disk changes. Fixtures are a few rows."""

import json
import shutil
import zipfile

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main


def snapshot(root):
    """Every path under ``root`` with its size and modification time."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else "dir"
            for p in sorted(root.rglob("*"))}


def fails(argv, capsys, tmp_path, *fragments, code=2):
    """``argv`` exits with ``code``, its stderr holds every fragment, and nothing under tmp_path changed."""
    before = snapshot(tmp_path)
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        rc = e.code
    err = capsys.readouterr().err
    assert rc == code, err
    for f in fragments:
        assert f in err, err
    assert "Traceback" not in err
    assert snapshot(tmp_path) == before
    return err


def write_scene(folder, tracks: pd.DataFrame, dt=0.1, signals=None, **corner):
    folder.mkdir(parents=True)
    c = {"id": "c0", "point": [0, 0], "curb1": [1, 0], "curb2": [0, 1], **corner}
    (folder / "scene.json").write_text(json.dumps({"name": folder.name, "dt": dt, "corners": [c]}))
    tracks.to_csv(folder / "tracks.csv", index=False)
    if signals is not None:
        signals.to_csv(folder / "signals.csv", index=False)
    return folder


def walk(n=30, dt=0.1, ids=("a", "b"), x0=2.0):
    rows = []
    for k, tid in enumerate(ids):
        for i in range(n):
            rows.append((tid, i * dt, x0 + 1.3 * i * dt, 2.0 + k))
    return pd.DataFrame(rows, columns=["track_id", "t", "x", "y"])


# -- numeric options -------------------------------------------------------------------------

@pytest.mark.parametrize("argv,fragment", [
    (["evaluate", "--obs", "0"], "--obs: expected a number in (0, 60] s, got 0"),
    (["evaluate", "--obs", "-1"], "--obs: expected a number in (0, 60] s, got -1"),
    (["evaluate", "--obs", "1e6"], "--obs: expected a number in (0, 60] s"),
    (["evaluate", "--future", "0"], "--future: expected a number in (0, 60] s"),
    (["evaluate", "--zone", "0"], "--zone: expected a number in (0, 100] m"),
    (["evaluate", "--zone", "-1"], "--zone: expected a number in (0, 100] m"),
    (["evaluate", "--stride", "0"], "--stride: expected a number in (0, 3600] s"),
    (["evaluate", "--obs", "nan"], "--obs: expected a number in (0, 60] s, got nan"),
    (["evaluate", "--test-frac", "1"], "--test-frac: expected a number in (0, 1)"),
    (["reproduce", "--scale", "0"], "--scale: expected a number in (0, 10], got 0"),
    (["reproduce", "--workers", "0"], "--workers: expected an integer in [1, 256], got 0"),
    (["reproduce", "--seed", "-1"], "--seed: expected an integer in [0,"),
    (["synth", "--cue", "2"], "--cue: expected a number in [0, 1], got 2"),
    (["synth", "--tracks", "0"], "--tracks: expected an integer in [3, 100000]"),
    (["synth", "--angle", "10"], "--angle: expected a number in [30, 150] deg"),
    (["sweep", "--test-angles", "45,abc"], "--test-angles: expected a number in [30, 150] deg, got 'abc'"),
    (["sweep", "--seeds", "0"], "--seeds: expected an integer in [1, 100]"),
    (["simulate", "--scenario", "orthogonal", "--duration", "inf"], "--duration: expected a number in [1, 86400] s"),
    (["tune", "--scene", "x", "--atoms", "8,0"], "--atoms: expected an integer in [1, 1000], got 0"),
    (["tune", "--scene", "x", "--lams", "0"], "--lams: expected a number in (0, 100]"),
    (["bench", "sim", "--peds-per-hour", "inf"], "--peds-per-hour: expected a number in (0, 36000]"),
    (["import-csv", "--tracks", "t", "--corners", "c", "--time-scale", "0"], "--time-scale: expected a number in (0,"),
    (["plot-scene", "x", "--max-tracks", "0"], "--max-tracks: expected an integer in [1, 100000]"),
])
def test_numeric_options_name_their_range(argv, fragment, tmp_path, capsys):
    need = {"evaluate": ["--model", "m", "--scene", "s", "--out", "o"], "reproduce": ["--out", "o"],
            "synth": ["--out", "o"], "sweep": ["--out", "o"], "simulate": ["--out", "o"]}.get(argv[0], [])
    fails([*argv, *need], capsys, tmp_path, fragment)


# -- evaluate: windows, empty results, --out --------------------------------------------------

def test_future_longer_than_the_model_horizon_is_refused(small, tmp_path, capsys):
    fails(["evaluate", "--model", small / "cv.npz", "--scene", small / "scene", "--out", tmp_path / "o",
           "--future", "8"], capsys, tmp_path, "--future 8 s: the ConstantVelocity model", "predicts 5 s ahead")
    fails(["evaluate", "--model", small / "cv.npz", "--scene", small / "scene", "--out", tmp_path / "o",
           "--obs", "0.05"], capsys, tmp_path, "--obs 0.05 s", "at least two observed positions")


def test_nothing_to_score_is_an_error(small, tmp_path, capsys):
    scene = write_scene(tmp_path / "short", walk(n=10))  # 1 s tracks: no 2.5 s + 5 s window fits
    fails(["evaluate", "--model", small / "cv.npz", "--scene", scene, "--out", tmp_path / "o", "--split", "all"],
          capsys, tmp_path, "every one of the 2 tracks is shorter than --obs 2.5 s + --future 5 s = 7.5 s",
          "the longest spans 0.9 s", "shorten --obs too", "nothing was written")


def test_nothing_to_score_without_windows_is_an_error(small, tmp_path, capsys):
    scene = write_scene(tmp_path / "far", walk(n=120, x0=20.0))  # long enough, but never at a corner
    fails(["evaluate", "--model", small / "cv.npz", "--scene", scene, "--out", tmp_path / "o", "--split", "all",
           "--no-windows", "--tau", "2"], capsys, tmp_path, "nothing to score", "0 corner entry events",
          "0 sliding windows", "nothing was written")


def test_no_corner_events_is_a_marked_empty_result(small, tmp_path, capsys):
    scene = write_scene(tmp_path / "far", walk(n=120, x0=20.0))  # 12 s walks that never enter the zone
    out = tmp_path / "o"
    assert main(["evaluate", "--model", str(small / "cv.npz"), "--scene", str(scene), "--out", str(out),
                 "--split", "all"]) == 0
    assert "EMPTY: no corner entry events" in capsys.readouterr().out
    text = (out / "metrics.json").read_text()
    assert "NaN" not in text
    m = json.loads(text)
    assert m["n_samples"] == 0 and m["accuracy"] is None and "no corner entry events" in m["empty"]
    assert m["windows"]["n_samples"] > 0 and m["windows"]["accuracy"] is not None


def test_out_that_is_a_file_or_unwritable(small, tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("mine")
    base = ["--model", small / "cv.npz", "--scene", small / "scene"]
    fails(["evaluate", *base, "--out", f], capsys, tmp_path, "is a file, not a folder")
    fails(["reproduce", "--out", f], capsys, tmp_path, "is a file, not a folder")
    fails(["evaluate", *base, "--out", f / "sub"], capsys, tmp_path, "is a file, so no folder can be made there")
    fails(["train", "--scene", small / "scene", "--model", "cv", "--out", tmp_path], capsys, tmp_path, "is a folder")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        import os

        if os.access(locked, os.W_OK):  # running as root: permissions do not bind
            pytest.skip("permissions are not enforced for this user")
        fails(["evaluate", *base, "--out", locked / "o"], capsys, tmp_path, "permission denied")
    finally:
        locked.chmod(0o700)
    assert f.read_text() == "mine"


def test_plot_scene_out_must_be_an_image_file(small, tmp_path, capsys):
    fails(["plot-scene", small / "scene", "--out", tmp_path], capsys, tmp_path, "is a folder")
    fails(["plot-scene", small / "scene", "--out", tmp_path / "pic"], capsys, tmp_path, "no extension")


# -- model files ------------------------------------------------------------------------------

def _evaluate(model, small, tmp_path, capsys, *fragments):
    return fails(["evaluate", "--model", model, "--scene", small / "scene", "--out", tmp_path / "o"],
                 capsys, tmp_path, *fragments)


def test_damaged_model_files(small, tmp_path, capsys):
    good = (small / "tasnsc.npz").read_bytes()
    cases = {"empty.npz": (b"", "empty file (0 bytes)"),
             "truncated.npz": (good[: len(good) // 2], "truncated or damaged .npz archive"),
             "random.npz": (np.random.default_rng(0).bytes(4000), "not an .npz archive")}
    for name, (data, msg) in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        _evaluate(p, small, tmp_path, capsys, str(p), msg)
    _evaluate(tmp_path, small, tmp_path, capsys, "is a folder")


def _edit(src, dst, header=None, drop=()):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k not in drop}
    h = json.loads(str(arrays.pop("__header__")))
    if header:
        header(h)
    np.savez(dst, __header__=np.array(json.dumps(h)), **arrays)
    return dst


def test_edited_model_files(small, tmp_path, capsys):
    p = _edit(small / "tasnsc.npz", tmp_path / "noarray.npz", drop=("f_alpha",))
    _evaluate(p, small, tmp_path, capsys, "lacks array(s) ['f_alpha']")
    p = _edit(small / "cv.npz", tmp_path / "params.npz", header=lambda h: h.update({"class": "ConstantVelocity",
                                                                                   "params": {"n_atoms": 3}}))
    _evaluate(p, small, tmp_path, capsys, "takes no parameter(s) ['n_atoms']", "class and params disagree")
    p = _edit(small / "tasnsc.npz", tmp_path / "relabel1.npz", header=lambda h: h.update({"class": "ASNSC"}))
    _evaluate(p, small, tmp_path, capsys, "header class ASNSC, but the raster", "TASNSC file relabelled")
    p = _edit(small / "asnsc.npz", tmp_path / "relabel2.npz", header=lambda h: h.update({"class": "TASNSC"}))
    _evaluate(p, small, tmp_path, capsys, "header class TASNSC, but the raster", "ASNSC file relabelled")
    # the untouched files still load and score
    from tasnsc.predictors.persist import read_model

    assert type(read_model(small / "tasnsc.npz")).__name__ == "TASNSC"
    assert type(read_model(small / "asnsc.npz")).__name__ == "ASNSC"
    assert zipfile.is_zipfile(small / "tasnsc.npz")


# -- scene data -------------------------------------------------------------------------------

def _plot(scene, tmp_path, capsys, *fragments, extra=()):
    return fails(["plot-scene", scene, "--out", tmp_path / "p.png", *extra], capsys, tmp_path, *fragments)


def test_header_only_tracks(tmp_path, capsys):
    scene = write_scene(tmp_path / "s", walk().iloc[:0])
    _plot(scene, tmp_path, capsys, "no rows (a header only)")


def test_nan_track_id_names_its_row(tmp_path, capsys):
    df = walk()
    df["track_id"] = df["track_id"].astype(object)
    df.loc[31, "track_id"] = None
    scene = write_scene(tmp_path / "s", df)
    _plot(scene, tmp_path, capsys, "row 31: field 'track_id' is empty or NaN")


def test_zone_that_is_not_a_number(tmp_path, capsys):
    scene = write_scene(tmp_path / "s", walk(), zone="big")
    _plot(scene, tmp_path, capsys, "corner 'c0': field 'zone' is 'big'; expected a number")


def test_stated_dt_disagrees_with_the_data(tmp_path, capsys):
    scene = write_scene(tmp_path / "s", walk(), dt=5.0)
    _plot(scene, tmp_path, capsys, "median time step is 0.1 s but dt is 5 s")


def test_times_in_milliseconds_get_a_hint(tmp_path, capsys):
    df = walk()
    df["t"] *= 1000
    scene = write_scene(tmp_path / "s", df)
    _plot(scene, tmp_path, capsys, "look like milliseconds", "--time-scale 0.001")


def test_jumps_and_gaps_refused_or_split(tmp_path, capsys):
    df = walk(n=60)
    df.loc[10:, "x"] += np.where(df.loc[10:, "track_id"] == "a", 500.0, 0.0)  # a: 500 m jump in 0.1 s
    df.loc[df.track_id == "b", "t"] += np.where(np.arange(60) >= 30, 500.0, 0.0)  # b: a 500 s gap
    scene = write_scene(tmp_path / "s", df)
    err = _plot(scene, tmp_path, capsys, "2 track(s) with implausible data", "track 'a': jump of 500 m in 0.1 s",
                "track 'b': gap of 500.1 s", "--bad-tracks split")
    assert "Traceback" not in err
    from tasnsc import load_scene

    sc = load_scene(scene, bad_tracks="split")
    assert sorted(sc.tracks.track_id.unique()) == ["a~1", "a~2", "b~1", "b~2"]
    assert sc.meta["track_checks"]["jumps"] == 1 and sc.meta["track_checks"]["gaps"] == 1
    assert main(["plot-scene", str(scene), "--out", str(tmp_path / "ok.png"), "--bad-tracks", "split"]) == 0


def test_positions_far_from_every_corner(tmp_path, capsys):
    df = walk()
    df[["x", "y"]] += 1e12
    scene = write_scene(tmp_path / "s", df)
    _plot(scene, tmp_path, capsys, "every track is farther than 500 m from every corner")
    df = walk(ids=("a", "b", "c"))
    df.loc[df.track_id == "c", ["x", "y"]] += 1e4
    scene = write_scene(tmp_path / "t", df)
    _plot(scene, tmp_path, capsys, "track 'c': never nearer than 1.41e+04 m to a corner (limit 500 m)")


def test_two_signal_states_at_one_time(tmp_path, capsys):
    sig = pd.DataFrame({"t": [0.0, 0.0, 5.0], "signal": ["s1", "s1", "s1"], "state": ["red", "green", "red"]})
    scene = write_scene(tmp_path / "s", walk(), signals=sig)
    _plot(scene, tmp_path, capsys, "rows 0 and 1: signal 's1' has two states at t = 0 s")


def test_import_csv_nan_track_id_names_the_source_line(tmp_path, capsys):
    csv = tmp_path / "t.csv"
    csv.write_text("track_id,t,x,y\na,0,1,1\na,0.1,1.1,1\n,0.2,1.2,1\n")
    corners = tmp_path / "c.json"
    corners.write_text(json.dumps([{"id": "c0", "point": [0, 0], "curb1": [1, 0], "curb2": [0, 1]}]))
    fails(["import-csv", "--tracks", csv, "--corners", corners, "--out", tmp_path / "o"], capsys, tmp_path,
          "line 4 (data row 2): column 'track_id' is empty or NaN")


# -- robust rasters ---------------------------------------------------------------------------

def test_one_outlier_row_does_not_size_the_asnsc_raster():
    from tasnsc.learning.asnsc import robust_bounds, robust_grid

    rng = np.random.default_rng(0)
    xy = rng.uniform(-30, 30, (2000, 2))
    lo, hi = robust_bounds(xy)
    assert np.allclose(lo, xy.min(0)) and np.allclose(hi, xy.max(0))  # no change on walking-like data
    bad = np.vstack([xy, [[1e4, 0.0]], [[0.0, 1e12]]])
    g = robust_grid(bad, 1.0)
    assert g.n_cells == robust_grid(xy, 1.0).n_cells
    with pytest.raises(ValueError, match="expected at most 250000"):
        robust_grid(rng.uniform(-1e3, 1e3, (5000, 2)), 1.0)


# -- leftovers of killed runs -----------------------------------------------------------------

def test_staging_folders_of_dead_processes_are_swept(tmp_path):
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    left = tmp_path / f".scene.work-{dead}-abc"
    (left / "net").mkdir(parents=True)
    live = tmp_path / f".scene.work-{os.getpid()}-xyz"  # a run still going: kept
    live.mkdir()
    mine = tmp_path / ".scene.notes"  # not a staging name: kept
    mine.mkdir()
    assert main(["synth", "--tracks", "6", "--out", str(tmp_path / "scene")]) == 0
    assert not left.exists() and live.exists() and mine.exists()
    shutil.rmtree(live)
