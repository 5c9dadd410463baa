"""Corners estimated from tracks alone (``tasnsc corners``): accuracy, file format, bad input."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from experiments.cli import main
from tasnsc.data.adapters.csv import import_csv
from tasnsc.data.adapters.lanelet import CornerWarning
from tasnsc.data.corners import ANGLE_OK_DEG, MEET_OK_M, corner_errors, estimate_corners
from tasnsc.data.scene import Corner, SceneError
from tasnsc.data.synthetic import make_intersection

SIND = Path(__file__).resolve().parents[2] / "shared" / "data" / "sind"


@pytest.mark.parametrize("angle", [90.0, 60.0])
def test_corners_from_synthetic_tracks(angle):
    # another generator than the SUMO scenes the thresholds were chosen on
    sc = make_intersection(angle, 160, seed=11)
    est, _, rep = estimate_corners(sc.tracks)
    err = corner_errors(est, sc.corners)
    assert len(err) == 4 and rep["method"] == "sidewalks"
    assert err.point_m.max() < 2.0, err
    assert err.angle_deg.max() < 1.0 and err.curb_deg.max() < 1.0, err


def test_cli_writes_a_corners_file_import_csv_reads(tmp_path, capsys):
    sc = make_intersection(75.0, 160, seed=3)
    csv = tmp_path / "tracks.csv"
    sc.tracks.rename(columns={"t": "time"}).to_csv(csv, index=False)
    out = tmp_path / "corners.json"
    assert main(["corners", "--tracks", str(csv), "--t-col", "time", "--bootstrap", "8", "--out", str(out)]) == 0
    assert "+-" in capsys.readouterr().out  # the uncertainty on screen
    meta = json.loads(out.read_text())
    assert len(meta["corners"]) == 4 and meta["estimated_from_tracks"]["walkers"] == sc.tracks.track_id.nunique()
    for c in meta["corners"]:  # each corner's bootstrap spread, in the file import-csv reads
        assert 0 <= c["point_sd_m"] < 1.0 and 0 <= c["angle_sd_deg"] < 5.0 and c["found_share"] >= 0.5, c
    imported = import_csv(csv, out, t_col="time")
    assert len(imported.corners) == 4
    angles = np.sort([c.frame.angle_deg for c in imported.corners])
    assert np.abs(angles - [75, 75, 105, 105]).max() < 1.0, angles
    before = out.read_bytes()
    assert main(["corners", "--tracks", str(csv), "--t-col", "time", "--bootstrap", "0", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before


def test_too_few_walkers_is_a_clear_error():
    sc = make_intersection(90.0, 160, seed=11)
    few = sc.tracks[sc.tracks.track_id.isin(sc.tracks.track_id.unique()[:2])]
    with pytest.raises(SceneError, match=r"found 2 walkers"):
        estimate_corners(few, where="few.csv")
    with pytest.raises(SceneError, match="missing column 'x'"):
        estimate_corners(sc.tracks.drop(columns="x"))


@pytest.mark.skipif(not (SIND / "changchun" / "map.osm").exists(), reason=f"SinD samples not found at {SIND}")
def test_corners_on_sind_changchun_against_its_map(tmp_path):
    from tasnsc.data.adapters.sind import import_sind

    sc = import_sind(SIND / "changchun")
    est, _, rep = estimate_corners(sc.tracks)
    err = corner_errors(est, sc.corners)
    # 49 walkers, mostly on the crosswalks: the crosswalk method, errors of a few metres (measured 1.6-4.5 m)
    assert rep["method"] == "crosswalks" and len(err) == 4
    assert err.point_m.max() < 6.0 and err.angle_deg.max() < 6.0, err


def _camera_view(sc, corner: Corner, radius: float = 12.0):
    """The samples one camera at ``corner`` sees: within ``radius`` m of its point."""
    tr = sc.tracks
    return tr[np.hypot(tr.x - corner.point[0], tr.y - corner.point[1]) < radius]


@pytest.mark.parametrize("angle", [90.0, 60.0])
def test_one_camera_at_one_corner_finds_it_from_two_crosswalks(angle):
    # no ring round the junction in view: the corner's two crosswalks and their waiting places
    sc = make_intersection(angle, 400, seed=31)
    for corner in (sc.corners[0], sc.corners[1]):  # the obtuse and the acute corner at 60 degrees
        view = _camera_view(sc, corner)
        with warnings.catch_warnings():
            warnings.simplefilter("error", CornerWarning)  # a clean estimate: no warning
            est, crossings, rep = estimate_corners(view, n_corners=1, bootstrap=10, where="view.csv")
        err = corner_errors(est, [corner])
        assert rep["method"] == "crosswalk pair" and len(est) == 1 and len(crossings) == 2, rep
        assert err.point_m[0] < 1.5 and err.angle_deg[0] < 8.0 and err.curb_deg[0] < 8.0, err
        row = rep["corners"][0]
        assert 0 < row["point_sd_m"] < 0.5 and 0 < row["angle_sd_deg"] < 3.0 and row["found_share"] > 0.9, row


@pytest.mark.parametrize("angle", [90.0, 60.0])
@pytest.mark.parametrize("view", ["junction", "camera"])
def test_sixteen_walkers_give_supported_corners_or_a_clear_refusal(angle, view):
    sc = make_intersection(angle, 400, seed=33)
    tracks = sc.tracks if view == "junction" else _camera_view(sc, sc.corners[0])
    few = tracks[tracks.track_id.isin(tracks.track_id.unique()[:16])]
    n = 4 if view == "junction" else 1
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CornerWarning)
            est, _, rep = estimate_corners(few, n_corners=n, bootstrap=20, where="few.csv")
    except SceneError as e:
        assert "few.csv" in str(e) and "16 walkers" in str(e), e  # names the file and what was found
        return
    err = corner_errors(est, sc.corners)
    assert len(err) == len(est) >= 1
    assert err.point_m.max() < 1.5 and err.angle_deg.max() < 8.0, err
    if len(est) < n:
        assert any("of the 4 corners asked for" in str(w.message) for w in caught)


def test_implausible_corners_warn():
    # a corner at 155 degrees, 12 m from where its walkers' lines meet (as 16 walkers gave before)
    from tasnsc.data import corners as C

    f = C._Found(np.array([20.0, 0.0]), np.array([1.0, 0.0]), np.array([np.cos(np.radians(155)),
                 np.sin(np.radians(155))]), 5, np.array([8.0, 0.0]))
    c = Corner.from_curbs("c0", tuple(f.point), tuple(f.curb1), tuple(f.curb2))
    assert not ANGLE_OK_DEG[0] <= c.frame.angle_deg <= ANGLE_OK_DEG[1]
    rows = [{"id": "c0", "support": 5, "from_lines_meet_m": 12.0}]
    res = C._Result("ring", [f])
    notes = C._checks([c], rows, 4, res, [res])
    assert any("angle 155.0 deg" in m for m in notes), notes
    assert any(f"12.0 m from where its walkers' lines meet; expected within {MEET_OK_M:g} m" in m for m in notes)
    assert any("found 1 of the 4 corners" in m for m in notes), notes


def test_the_bootstrap_is_seeded():
    view = _camera_view(make_intersection(90.0, 200, seed=32), make_intersection(90.0, 1, seed=32).corners[0])
    a = estimate_corners(view, n_corners=1, bootstrap=6, seed=4)[2]["corners"]
    b = estimate_corners(view, n_corners=1, bootstrap=6, seed=4)[2]["corners"]
    c = estimate_corners(view, n_corners=1, bootstrap=6, seed=5)[2]["corners"]
    assert a == b and a != c
    with pytest.raises(SceneError, match="bootstrap is 1; expected 0"):
        estimate_corners(view, n_corners=1, bootstrap=1)


def test_a_file_that_is_not_a_csv_or_a_scene_folder_is_named(tmp_path, capsys):
    sc = make_intersection(90.0, 20, seed=1)
    pq = tmp_path / "tracks.parquet"
    sc.tracks.to_parquet(pq)
    out = tmp_path / "c.json"
    assert main(["corners", "--tracks", str(pq), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(pq) in err and "parquet" in err and "expected a CSV" in err and "codec" not in err, err
    scene = tmp_path / "scene"
    assert main(["synth", "--tracks", "20", "--out", str(scene)]) == 0
    capsys.readouterr()
    for given in (scene, next(scene.glob("tracks.*"))):
        assert main(["corners", "--tracks", str(given), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert str(given) in err and f"use --scene {scene}" in err, err
    assert not out.exists()


@pytest.mark.parametrize("angle", [90.0, 60.0])
@pytest.mark.parametrize("seed", [33, 34])
def test_a_thin_camera_view_is_right_or_warns(angle, seed):
    # 48 walkers in one camera's view: the camera's corner within 1.5 m and 8 degrees, a warning
    # saying why not (a neighbouring corner), or a refusal naming what is missing
    sc = make_intersection(angle, 400, seed=seed)
    view = _camera_view(sc, sc.corners[0])
    few = view[view.track_id.isin(view.track_id.unique()[:48])]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CornerWarning)
        try:
            est, _, rep = estimate_corners(few, n_corners=1, bootstrap=20)
        except SceneError as e:
            assert "48 walkers" in str(e), e
            return
    err = corner_errors(est, [sc.corners[0]])
    if err.point_m[0] >= 1.5 or err.angle_deg[0] >= 8.0:
        assert any(issubclass(w.category, CornerWarning) for w in caught), (err, rep)


@pytest.mark.parametrize("shift", [(512_340.0, 5_012_350.0), (-3.3e5, 4.4e6)])
def test_real_world_coordinates_give_the_same_corners_shifted(shift):
    """UTM-like coordinates (issue 26.7): a local origin (10 m grid) is subtracted, so the
    Hough space is sized by the data's extent; the corners are those of the unshifted tracks,
    shifted back."""
    sc = make_intersection(75.0, 160, seed=3)
    moved = sc.tracks.assign(x=sc.tracks.x + shift[0], y=sc.tracks.y + shift[1])
    est, xs, rep = estimate_corners(sc.tracks, bootstrap=4)
    est_m, xs_m, rep_m = estimate_corners(moved, bootstrap=4)
    assert len(est_m) == len(est) == 4 and rep_m["method"] == rep["method"]
    for a, b in zip(est, est_m):
        assert np.allclose(np.subtract(b.point, shift), a.point, atol=1e-5), (a, b)
        assert np.allclose(b.curb1, a.curb1, atol=1e-6) and np.allclose(b.curb2, a.curb2, atol=1e-6)
    for a, b in zip(xs, xs_m):
        assert np.allclose(np.subtract(b.centreline, shift), a.centreline, atol=1e-5)
    assert np.allclose(np.subtract(rep_m["local_origin"], shift), rep["local_origin"], atol=1e-6)
    assert np.allclose(np.subtract(rep_m["centre"], shift), rep["centre"], atol=1e-5)
    assert [r["point_sd_m"] for r in rep_m["corners"]] == pytest.approx([r["point_sd_m"] for r in rep["corners"]],
                                                                      abs=1e-6)
    assert corner_errors(est, sc.corners).point_m.max() < 2.0


def test_tracks_spanning_too_far_are_refused():
    sc = make_intersection(90.0, 160, seed=11)
    far = sc.tracks.copy()
    far.loc[far.index[:50], "x"] += 1e5  # one walker's positions 100 km off (a unit or column mix-up)
    with pytest.raises(SceneError, match=r"far.csv: the tracks span 10\d{4} m in x .* at most 5000 m across"):
        estimate_corners(far, where="far.csv")


def test_any_real_world_offset_estimates_the_corners():
    """An offset off the origin's 10 m grid moves the local frame by metres: the corners are
    still found, as accurately as the unshifted synthetic ones are (< 2 m)."""
    sc = make_intersection(90.0, 160, seed=11)
    shift = np.array([512_345.6, 5_012_678.9])
    est, _, rep = estimate_corners(sc.tracks.assign(x=sc.tracks.x + shift[0], y=sc.tracks.y + shift[1]))
    origin = np.asarray(rep["local_origin"])
    assert np.all(origin % 10 == 0) and np.hypot(*(origin - shift)) < 15.0, origin  # at the junction
    back = [Corner.from_curbs(c.id, tuple(np.subtract(c.point, shift)), c.curb1, c.curb2) for c in est]
    err = corner_errors(back, sc.corners)
    assert len(err) == 4 and err.point_m.max() < 2.0 and err.angle_deg.max() < 1.0, err
