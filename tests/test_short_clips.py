"""Short labelled clips (issue 25, items 3 and 4): every block of ``metrics.json`` states how many
tracks it covers and how many were too short, a horizon longer than every track is refused with
advice, and a label column kept by ``import-csv --label-col`` splits every block per label.

The scenes are hand-made CSVs written into ``tmp_path``: walkers along a straight sidewalk at a
corner, some for 10 s, some for 4 s (shorter than the default 2.5 s + 5 s).
"""

import json
import math

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from tasnsc import load_scene
from tasnsc.data.adapters.csv import import_csv
from tasnsc.data.scene import SceneError

DT = 0.1
CORNERS = [{"id": "sw", "point": [0, 0], "curb1": [1, 0], "curb2": [0, 1]}]


def _walker(tid: str, duration_s: float, y: float, x0: float = -8.0, speed: float = 1.2) -> pd.DataFrame:
    """One walker along ``y`` from ``x0`` at ``speed`` for ``duration_s``; labelled ``starting`` for
    its first 3 s, ``moving`` after (a 4 s clip is thus mostly starting)."""
    t = np.round(np.arange(0.0, duration_s + 1e-9, DT), 6)
    label = np.where(t < 3.0, "starting", "moving")
    return pd.DataFrame({"pid": tid, "time": t, "px": x0 + speed * t, "py": y, "situation": label})


def write_clips(tmp_path, long_ids=("a", "b", "c"), short_ids=("s1", "s2")) -> tuple:
    """A tracks CSV (columns pid, time, px, py, situation) and a corners JSON in ``tmp_path``."""
    # the last long walker comes along the block towards the corner and crosses (an entry event,
    # and a decision event with a short enough future); the others walk up to the corner
    parts = [_walker(k, 10.0, 2.0 + i) for i, k in enumerate(long_ids[:-1])]
    parts += [_walker(k, 10.0, 2.0, x0=8.0, speed=-1.2) for k in long_ids[-1:]]
    parts += [_walker(k, 4.0, 3.0 + 0.5 * i) for i, k in enumerate(short_ids)]
    csv = tmp_path / "clips.csv"
    pd.concat(parts).to_csv(csv, index=False)
    corners = tmp_path / "corners.json"
    corners.write_text(json.dumps({"corners": CORNERS, "dt": DT}))
    return csv, corners


def import_clips(tmp_path, *extra) -> str:
    """``tasnsc import-csv`` of :func:`write_clips` with ``extra`` options; the scene folder."""
    csv, corners = write_clips(tmp_path)
    out = tmp_path / "scene"
    assert main(["import-csv", "--tracks", str(csv), "--corners", str(corners), "--track-col", "pid",
                 "--t-col", "time", "--x-col", "px", "--y-col", "py", "--out", str(out), *extra]) == 0
    return str(out)


def evaluate_cv(tmp_path, scene: str, *extra) -> dict:
    """``tasnsc evaluate`` of constant velocity on all of ``scene``; the parsed ``metrics.json``
    (strict JSON: a NaN anywhere fails the parse)."""
    out = tmp_path / "res"
    assert main(["evaluate", "--model", "cv", "--scene", scene, "--split", "all", "--out", str(out), *extra]) == 0
    text = (out / "metrics.json").read_text()
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"metrics.json holds {c}; expected strict JSON"))


def blocks(m: dict):
    """Every (name, block) of a metrics dict that should state its coverage."""
    if "n_samples" in m:
        yield "entry events", {**m, "coverage": m["entry_coverage"]}
    if "windows" in m:
        yield "windows", m["windows"]
    for tau, b in m.get("decisions", {}).items():
        yield f"decisions {tau}", b
        yield f"decisions {tau} moving", b["moving"]


def test_coverage_counts_tracks_too_short_for_any_sample(tmp_path):
    m = evaluate_cv(tmp_path, import_clips(tmp_path))
    assert m["coverage"]["n_tracks"] == 5 and m["coverage"]["n_tracks_too_short"] == 2
    assert m["coverage"]["n_tracks_used"] == 3  # the three 10 s walkers give sliding windows
    assert m["coverage"]["needed_s"] == pytest.approx(7.5) and m["coverage"]["longest_track_s"] == pytest.approx(10)
    for name, b in blocks(m):
        c = b["coverage"]
        assert set(c) == {"n_tracks", "n_tracks_used", "n_tracks_too_short"}, name
        assert c["n_tracks"] == 5 and c["n_tracks_too_short"] == 2, name
        assert c["n_tracks_used"] <= c["n_tracks"] - c["n_tracks_too_short"], name
    assert m["windows"]["coverage"]["n_tracks_used"] == 3 == m["windows"]["n_tracks"]
    assert m["entry_coverage"]["n_tracks_used"] == 1 == m["n_samples"]  # the walker coming along the block
    assert "per_label" not in m and "per_label" not in m["windows"]  # no label column: no per_label key


def test_a_shorter_future_scores_the_short_clips(tmp_path):
    m = evaluate_cv(tmp_path, import_clips(tmp_path), "--future", "1", "--obs", "1")
    assert m["coverage"]["n_tracks_too_short"] == 0 and m["coverage"]["n_tracks_used"] == 5
    assert m["windows"]["coverage"]["n_tracks_used"] == 5


def test_a_horizon_longer_than_every_track_is_refused_with_advice(tmp_path, capsys):
    csv, corners = write_clips(tmp_path, long_ids=())  # only the 4 s clips
    scene = tmp_path / "scene"
    assert main(["import-csv", "--tracks", str(csv), "--corners", str(corners), "--track-col", "pid",
                 "--t-col", "time", "--x-col", "px", "--y-col", "py", "--out", str(scene)]) == 0
    out = tmp_path / "res"
    assert main(["evaluate", "--model", "cv", "--scene", str(scene), "--split", "all", "--out", str(out)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "every one of the 2 tracks is shorter than --obs 2.5 s + --future 5 s = 7.5 s" in err
    assert "the longest spans 4 s" in err and "shorter --future (at most 1.5 s" in err
    assert not (out / "metrics.json").exists()
    assert main(["evaluate", "--model", "cv", "--scene", str(scene), "--split", "all", "--out", str(out),
                 "--future", "1.5"]) == 0


def test_import_csv_keeps_the_label_column_through_save_and_load(tmp_path):
    for fmt in ("parquet", "csv"):
        sub = tmp_path / fmt
        sub.mkdir()
        csv, corners = write_clips(sub)
        sc = import_csv(csv, corners, track_col="pid", t_col="time", x_col="px", y_col="py", label_col="situation")
        from tasnsc.data.io import save_scene

        back = load_scene(save_scene(sc, sub / "scene", fmt=fmt))
        assert back.has_labels and back.tracks["label"].tolist() == sc.tracks["label"].tolist()
        tr = back.track_list[0]
        assert tr.label_at(0) == "starting" and tr.label_at(len(tr.t) - 1) == "moving"


def test_labels_survive_resampling_held_from_their_row(tmp_path):
    csv, corners = write_clips(tmp_path)
    sc = import_csv(csv, corners, track_col="pid", t_col="time", x_col="px", y_col="py", label_col="situation")
    coarse = sc.resampled(0.2)
    tr = coarse.track_list[0]
    assert list(tr.labels[tr.t < 2.95]) == ["starting"] * int((tr.t < 2.95).sum())
    assert set(tr.labels[tr.t > 3.05]) == {"moving"}
    assert coarse.tracks["label"].notna().all()


def test_per_label_blocks_add_up_to_their_block(tmp_path):
    m = evaluate_cv(tmp_path, import_clips(tmp_path, "--label-col", "situation"), "--future", "2", "--obs", "1")
    assert m["n_samples"] == 1 and m["decisions"]["2"]["n_samples"] == 1  # the crossing walker
    assert m["per_label"]["starting"]["n_samples"] == 0 and m["per_label"]["moving"]["n_samples"] == 1
    for name, b in blocks(m):
        per = b["per_label"]
        assert set(per) == {"moving", "starting"}, name
        assert sum(p["n_samples"] for p in per.values()) == b["n_samples"], name
        for lab, p in per.items():
            assert set(p["coverage"]) == {"n_tracks", "n_tracks_used", "n_tracks_too_short"}, (name, lab)
            assert p["coverage"]["n_tracks_used"] <= p["coverage"]["n_tracks"] == 5, (name, lab)
    w = m["windows"]["per_label"]
    assert w["starting"]["n_samples"] > 0 and w["moving"]["n_samples"] > 0
    # a window takes the label of its last observed row: with 1 s observed, windows ending before
    # 3 s are "starting"; the 4 s clips (windows ending at 1 and 2 s) give only "starting" windows
    assert w["starting"]["coverage"]["n_tracks_used"] == 5 and w["moving"]["coverage"]["n_tracks_used"] == 3
    assert math.isfinite(w["moving"]["ade"]) and set(w["moving"]) >= {"ade", "fde", "accuracy", "n_tracks"}


def test_a_missing_label_column_names_it_and_the_columns_present(tmp_path):
    csv, corners = write_clips(tmp_path)
    with pytest.raises(SceneError, match=r"missing label column 'phase' \(found \['pid', 'time', 'px', 'py', "
                                         r"'situation'\]\); name the column with --label-col"):
        import_csv(csv, corners, track_col="pid", t_col="time", x_col="px", y_col="py", label_col="phase")


def test_an_empty_label_is_refused_naming_the_line(tmp_path):
    csv, corners = write_clips(tmp_path)
    df = pd.read_csv(csv)
    df["situation"] = df["situation"].astype(object)
    df.loc[4, "situation"] = ""
    df.to_csv(csv, index=False)
    with pytest.raises(SceneError, match=r"line 6 \(data row 4\): label column 'situation' is empty"):
        import_csv(csv, corners, track_col="pid", t_col="time", x_col="px", y_col="py", label_col="situation")


def test_labels_are_names_not_numbers_or_nan(tmp_path):
    csv, corners = write_clips(tmp_path)
    df = pd.read_csv(csv)
    df["situation"] = np.where(df["time"] < 3.0, "NA", "01")
    df.to_csv(csv, index=False)
    sc = import_csv(csv, corners, track_col="pid", t_col="time", x_col="px", y_col="py", label_col="situation")
    assert set(sc.tracks["label"]) == {"NA", "01"}


def test_import_csv_cli_refuses_a_missing_label_column(tmp_path, capsys):
    csv, corners = write_clips(tmp_path)
    assert main(["import-csv", "--tracks", str(csv), "--corners", str(corners), "--track-col", "pid",
                 "--t-col", "time", "--x-col", "px", "--y-col", "py", "--label-col", "phase",
                 "--out", str(tmp_path / "scene")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "missing label column 'phase'" in err and "'situation'" in err and "--label-col" in err
    assert not (tmp_path / "scene").exists()


@pytest.mark.parametrize("command, fragments", [
    ("evaluate", ("below the model's horizon", "short clips", "coverage")),
    ("import-csv", ("--label-col", "per_label", "last observed row")),
])
def test_help_says_how_to_score_short_clips_and_labels(command, fragments, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split()).lower()
    for f in fragments:
        assert f.lower() in out, f


def test_too_short_is_exactly_shorter_than_obs_plus_future(tmp_path):
    from tasnsc.evaluation.evaluate import TrackCoverage
    from tasnsc.evaluation.protocol import ProtocolConfig, sliding_windows

    csv = tmp_path / "edge.csv"
    pd.concat([_walker("fits", 3.0, 2.0), _walker("short", 2.9, 3.0)]).to_csv(csv, index=False)
    corners = tmp_path / "corners.json"
    corners.write_text(json.dumps({"corners": CORNERS, "dt": DT}))
    sc = import_csv(csv, corners, track_col="pid", t_col="time", x_col="px", y_col="py")
    cfg = ProtocolConfig(obs_s=1.0, fut_s=2.0)
    cov = TrackCoverage.of(sc, sc, cfg)
    assert cov.too_short == {"short"} and cov.needed_s == pytest.approx(3.0)
    assert {w.track_id for w in sliding_windows(sc, cfg)} == {"fits"}  # the one track the coverage calls usable
