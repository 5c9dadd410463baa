"""Corners estimated from tracks alone (``tasnsc corners``): accuracy, file format, bad input."""

import json
from pathlib import Path

import numpy as np
import pytest

from experiments.cli import main
from tasnsc.data.adapters.csv import import_csv
from tasnsc.data.corners import corner_errors, estimate_corners
from tasnsc.data.scene import SceneError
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
    assert main(["corners", "--tracks", str(csv), "--t-col", "time", "--out", str(out)]) == 0
    meta = json.loads(out.read_text())
    assert len(meta["corners"]) == 4 and meta["estimated_from_tracks"]["walkers"] == sc.tracks.track_id.nunique()
    imported = import_csv(csv, out, t_col="time")
    assert len(imported.corners) == 4
    angles = np.sort([c.frame.angle_deg for c in imported.corners])
    assert np.abs(angles - [75, 75, 105, 105]).max() < 1.0, angles
    before = out.read_bytes()
    assert main(["corners", "--tracks", str(csv), "--t-col", "time", "--out", str(out)]) == 2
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
