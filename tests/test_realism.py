"""The realism report (pass/fail per feature) and the learnability command on small scenes."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from experiments.realism import FEATURES, SINGLE_SITE_BAND, realism_report, to_markdown, walker_statistics
from tasnsc import save_scene
from tasnsc.data.scene import Crossing, Scene
from tasnsc.data.synthetic import make_intersection

REQUIRED = {"unit", "label", "sim", "real", "distance", "real_spread", "band", "pass", "n"}


def _strict(text: str):
    def refuse(c):
        raise ValueError(f"not strict JSON: {c}")

    return json.loads(text, parse_constant=refuse)


def _copy(sc: Scene, *, time_scale: float = 1.0, jitter_m: float = 0.0, name: str | None = None) -> Scene:
    """``sc`` with its clock stretched by ``time_scale`` (every speed divided by it) and its positions
    jittered by ``jitter_m`` (normal, m)."""
    tr = sc.tracks.copy()
    tr["t"] = tr["t"] * time_scale
    if jitter_m:
        rng = np.random.default_rng(0)
        tr["x"] += rng.normal(0, jitter_m, len(tr))
        tr["y"] += rng.normal(0, jitter_m, len(tr))
    sig = None if sc.signals is None else sc.signals.assign(t=sc.signals["t"] * time_scale)
    return Scene(name or sc.name, tr, sc.corners, sc.crossings, sig, sc.dt * time_scale, sc.source, dict(sc.meta))


@pytest.fixture(scope="module")
def scene():
    return make_intersection(90.0, 80, seed=1)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory, scene):
    root = tmp_path_factory.mktemp("realism")
    a, b = root / "a", root / "b"
    save_scene(scene, a)
    save_scene(make_intersection(60.0, 80, seed=2, cue=0.0), b)
    return a, b


def test_realism_files_and_strict_json(scenes, tmp_path, capsys):
    a, b = scenes
    out = tmp_path / "rep"
    assert main(["realism", "--sim", str(a), "--real", str(a), "--real", str(b), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    rep = _strict((out / "realism.json").read_text())
    assert (out / "realism.png").read_bytes()[:4] == b"\x89PNG"
    assert set(rep) >= {"sim", "real", "features", "n_pass", "n_features"}
    assert len(rep["real"]) == 2 and len(set(rep["real"])) == 2  # names made unique
    assert list(rep["features"]) == list(FEATURES) and len(FEATURES) == 12
    for k, row in rep["features"].items():
        assert REQUIRED <= set(row), k
        assert set(row["real"]) == set(row["distance"]) == set(rep["real"]), k
        assert set(row["n"]) == {"sim", *rep["real"]}, k
        assert row["band"] == ("real spread" if len(row["sites_used"]) > 1 else "stated"), k
        assert row["pass"] in (True, False, None), k
    assert rep["features"]["speed"]["band"] == "real spread"
    assert rep["features"]["speed"]["n"]["sim"] == 80
    assert rep["n_pass"] == sum(row["pass"] is True for row in rep["features"].values())
    md = (out / "realism.md").read_text()
    line = f"{rep['n_pass']} of {rep['n_features']} features pass"
    assert line in md and line in printed
    for k in FEATURES:
        assert f"| `{k}` |" in md, k
    assert "| `speed` | walking speed (track median) | m/s |" in md
    report = (out / "report.html").read_text()  # its report: the table of realism.md beside realism.png
    section = report.split('<section class="results" data-file="realism.md">')[1].split("</section>")[0]
    assert 'data-file="realism.png"' in section and section.count("<tr>") >= len(FEATURES) + 1
    assert rep["provenance"]["wall_s"] >= 0 and "wall time" in report


def test_scene_against_itself_and_a_copy_passes(scene):
    rep = realism_report(scene, [scene, _copy(scene)])
    rows = rep["features"]
    evaluated = [k for k, row in rows.items() if row["pass"] is not None]
    assert {"speed", "acceleration", "heading_rate", "corner_heading_change", "red_crossing_share",
            "stop_share", "readability_tau2"} <= set(evaluated), evaluated
    for k in evaluated:
        assert rows[k]["pass"] is True, k
        assert all(d == pytest.approx(0.0, abs=1e-9) for d in rows[k]["distance"].values()), k
        assert rows[k]["real_spread"] == pytest.approx(0.0, abs=1e-9), k
    assert rep["n_pass"] == rep["n_features"] == len(evaluated)


def test_slowed_walkers_fail_on_speed(scene):
    slow = _copy(scene, time_scale=2.0, name="slow")
    rep = realism_report(slow, [scene, _copy(scene, jitter_m=0.002, name="jittered")])
    row = rep["features"]["speed"]
    assert 0 < row["real_spread"] < 0.05
    assert row["sim"] == pytest.approx(row["real"][scene.name] / 2, rel=0.05)
    assert min(row["distance"].values()) > 0.3 and row["pass"] is False
    assert rep["n_pass"] < rep["n_features"]


def test_one_real_site_uses_the_stated_band(scene):
    slow = _copy(scene, time_scale=2.0, name="slow")
    rep = realism_report(slow, [scene])
    for k, row in rep["features"].items():
        assert row["band"] == "stated" and row["real_spread"] is None, k
        if row["real"][scene.name] is not None:
            assert row["threshold"] == SINGLE_SITE_BAND[k], k
        else:  # no value at the one site: nothing to compare with
            assert row["threshold"] is None and row["pass"] is None, k
    assert rep["features"]["speed"]["pass"] is False
    same = realism_report(scene, [scene])["features"]
    assert same["speed"]["pass"] is True and same["speed"]["band"] == "stated"


def _walker(tid: str, t0: float) -> pd.DataFrame:
    t = t0 + np.round(np.arange(0, 15.0, 0.1), 9)
    return pd.DataFrame({"track_id": tid, "t": t, "x": -5.0 + (t - t0), "y": 0.5})


def _signal_scene(starts) -> Scene:
    """One signalled crosswalk from x = 0 to 8 m; walkers at 1 m/s from x = -5 m step onto it 5 s
    after their start. The signal: red 0-10 s, green 10-30 s, yellow 30-33 s, then red."""
    tracks = pd.concat([_walker(f"w{i}", t0) for i, t0 in enumerate(starts)], ignore_index=True)
    xing = Crossing("x1", ((0.0, 0.0), (8.0, 0.0)), signal="s1",
                    polygon=((0.0, -2.0), (8.0, -2.0), (8.0, 2.0), (0.0, 2.0)))
    signals = pd.DataFrame({"t": [0.0, 10.0, 30.0, 33.0], "signal": "s1", "state": ["red", "green", "yellow", "red"]})
    return Scene("hand", tracks, [], [xing], signals, 0.1)


def test_red_crossing_share_on_a_hand_made_scene():
    sc = _signal_scene([0.0, 10.0])  # steps on at about 5 s (red) and 15 s (green)
    v = walker_statistics(sc, with_readability=False)
    assert list(v["red_crossing_share"]) == [1.0, 0.0]
    assert v["red_crossing_share"].mean() == 0.5
    assert np.allclose(v["crosswalk_entry_offset"], 0.5)
    yellow = walker_statistics(_signal_scene([0.0, 10.0, 26.0]), with_readability=False)  # third at 31 s: yellow
    assert yellow["red_crossing_share"].mean() == pytest.approx(1 / 3)
    rep = realism_report(sc, [sc], min_site_values=1)  # no corners: no corner events, no decision events
    rows = rep["features"]
    assert rows["red_crossing_share"]["sim"] == 0.5 and rows["red_crossing_share"]["pass"] is True
    for k in ("corner_heading_change", "readability_tau1", "readability_tau3"):
        assert rows[k]["pass"] is None and rows[k]["sim"] is None, k
    assert rep["n_features"] + rep["n_not_evaluated"] == len(FEATURES)
    from experiments.io import strict_jsonable

    text = json.dumps(strict_jsonable({k: v for k, v in rep.items() if k != "_values"}), allow_nan=False)
    assert not math.isnan(_strict(text)["features"]["speed"]["sim"])


def test_realism_out_keeps_the_users_files(scenes, tmp_path, capsys):
    a, b = scenes
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["realism", "--sim", str(a), "--real", str(b), "--out", str(out)]) == 2
    assert "holds files 'tasnsc realism' did not write (notes.txt)" in capsys.readouterr().err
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


def test_readability_is_the_skill_over_the_commonest_answer(scene):
    """Readability is the classifier's lift as a share of the largest lift the manoeuvre mix
    allows: a perfect classifier scores 100 whatever the mix (its lift in points does not), the
    commonest answer scores 0; the JSON row keeps each scene's accuracy, commonest answer and lift."""
    from experiments.realism_readability import skill

    assert skill(100.0, 89.0) == pytest.approx(100.0) and skill(100.0, 57.0) == pytest.approx(100.0)
    assert skill(89.0, 89.0) == 0.0 and skill(94.5, 89.0) == pytest.approx(50.0)
    assert skill(50.0, 60.0) == pytest.approx(-25.0)
    assert skill(100.0, 100.0) is None and skill(float("nan"), 50.0) is None
    rep = realism_report(scene, [scene])
    row = rep["features"]["readability_tau2"]
    d = row["detail"]["sim"]
    assert set(d) == {"accuracy", "commonest", "lift", "cues"}
    assert d["lift"] == pytest.approx(d["accuracy"] - d["commonest"])
    assert set(d["cues"]) == {"shape", "position", "velocity"}  # the classifier on each cue alone
    assert all(v is None or v <= 100.0 + 1e-9 for v in d["cues"].values())
    assert "Readability by cue" in to_markdown(rep) and "| `readability_tau2` |" in to_markdown(rep).split("by cue")[1]
    assert row["sim"] == pytest.approx(skill(d["accuracy"], d["commonest"]))
    assert row["detail"][scene.name] == d and row["unit"] == "%"


def test_readability_is_compared_at_matched_event_counts(scene):
    """Two scenes' readabilities are compared at the smaller one's number of decision events: the
    other is read on seeded random subsets of that size (all of its events: its own skill exactly)."""
    from experiments.realism_readability import readability, subsampled_skill

    value, n, detail = readability(scene)["readability_tau2"]
    assert len(detail["_design"][1]) == n
    mean, sd = subsampled_skill(detail["_design"], n, draws=3)
    assert mean == pytest.approx(value) and sd == pytest.approx(0.0)
    ids = sorted(scene.tracks["track_id"].unique())[::2]
    few = Scene("few", scene.tracks[scene.tracks["track_id"].isin(ids)].reset_index(drop=True), scene.corners,
                scene.crossings, scene.signals, scene.dt, scene.source, dict(scene.meta))
    rep = realism_report(scene, [few])
    row = rep["features"]["readability_tau2"]
    m = row["matched"]["few"]
    assert m["subsampled"] == "a" and m["n"] == row["n"]["few"] < row["n"]["sim"] == n
    assert m["draws"] == 20 and row["distance"]["few"] == pytest.approx(abs(m["skill"] - row["real"]["few"]))
    assert f"sim at {m['n']} events" in to_markdown(rep)
    assert realism_report(scene, [scene])["features"]["readability_tau2"].get("matched") is None  # equal counts


def test_a_site_without_a_value_is_left_out_of_that_feature(scene):
    """A real site with too few events for a feature (here: one without corners, so no decision
    events) is left out of it: the feature is compared with the other site, in the stated band."""
    bare = _signal_scene([0.0, 10.0])
    rep = realism_report(scene, [scene, bare], min_site_values=1)
    row = rep["features"]["readability_tau2"]
    assert row["real"]["hand"] is None and row["real"][scene.name] is not None
    assert row["sites_used"] == [scene.name] and row["band"] == "stated"
    assert row["threshold"] == SINGLE_SITE_BAND["readability_tau2"] and row["pass"] is True
    speed = rep["features"]["speed"]
    assert speed["sites_used"] == [scene.name, "hand"] and speed["band"] == "real spread"
    assert f"stated band 10 ({scene.name})" in to_markdown(rep)


def test_a_site_with_too_few_values_is_left_out(scene):
    """A real site with fewer than ``min_site_values`` walkers or entries for a distribution or share
    is left out of that feature (its value still shown), and the other site's stated band applies."""
    few = _signal_scene([0.0, 10.0])  # two walkers, two crosswalk entries
    rep = realism_report(scene, [scene, few])
    assert rep["min_site_values"] == 10
    for k in ("speed", "stop_share", "crosswalk_entry_offset"):
        row = rep["features"][k]
        assert row["real"]["hand"] is not None and row["sites_used"] == [scene.name], k
        assert row["band"] == "stated" and row["threshold"] == SINGLE_SITE_BAND[k], k
    assert rep["features"]["speed"]["pass"] is True  # the scene against itself, in the band
    assert "(2, too few)" in to_markdown(rep)
    # below the threshold the site counts again
    both = realism_report(scene, [scene, few], min_site_values=2)["features"]["speed"]
    assert both["sites_used"] == [scene.name, "hand"] and both["band"] == "real spread"


def test_realism_refuses_a_bad_minimum(scenes, tmp_path, capsys):
    a, b = scenes
    with pytest.raises(SystemExit):
        main(["realism", "--sim", str(a), "--real", str(b), "--out", str(tmp_path / "r"), "--min-site-values", "0"])
    assert "--min-site-values" in capsys.readouterr().err


def _line_scene(tracks: dict[str, np.ndarray], crossings=True) -> Scene:
    """Tracks (id -> (n, 2) positions at 0.1 s) beside one crosswalk whose centre line runs along x = 0."""
    rows = [pd.DataFrame({"track_id": tid, "t": 0.1 * np.arange(len(xy)), "x": xy[:, 0], "y": xy[:, 1]})
            for tid, xy in tracks.items()]
    cross = [Crossing("x0", ((0.0, -3.0), (0.0, 3.0)))] if crossings else []
    return Scene("line", pd.concat(rows, ignore_index=True), [], cross)


def test_the_real_view_cuts_simulated_tracks_where_the_real_ones_begin_and_end():
    from experiments.realism_view import RealView, ViewError, real_view, through_view

    walk = np.c_[np.linspace(-50.0, 50.0, 1001), np.zeros(1001)]  # 50 m up an arm, across, 50 m down the other
    far = np.c_[np.linspace(-50.0, -20.0, 301), np.zeros(301)]  # never nearer than 20 m
    sim = _line_scene({"walk": walk, "far": far})
    cut = through_view(sim, RealView(np.array([4.0]), np.array([6.0]), ("site",)))
    assert [tr.id for tr in cut.track_list] == ["walk"]  # "far" is never in view
    tr = cut.track_list[0]
    assert tr.xy[0, 0] == pytest.approx(-4.0) and tr.xy[-1, 0] == pytest.approx(6.0)  # first within 4 m, last within 6
    assert np.array_equal(tr.xy, walk[(walk[:, 0] >= -4.0 - 1e-9) & (walk[:, 0] <= 6.0 + 1e-9)])  # samples untouched
    view = real_view([_line_scene({"a": walk[460:571], "b": walk[420:531]})])  # starts 4 and 8 m out, ends 7 and 3
    assert sorted(view.starts) == pytest.approx([4.0, 8.0]) and sorted(view.ends) == pytest.approx([3.0, 7.0])
    drawn = [through_view(sim, view, seed=s).track_list[0] for s in range(12)]
    assert {round(float(t.xy[0, 0]), 6) for t in drawn} == {-4.0, -8.0}  # each start drawn from the real ones
    assert {round(float(t.xy[-1, 0]), 6) for t in drawn} == {3.0, 7.0}
    again = through_view(sim, view, seed=3).tracks
    assert through_view(sim, view, seed=3).tracks.equals(again)  # the same seed, the same cut
    with pytest.raises(ViewError, match="'line': no crosswalks"):
        through_view(_line_scene({"walk": walk}, crossings=False), view)


def test_realism_through_the_real_view(scene):
    rep = realism_report(scene, [scene, _copy(scene, jitter_m=0.002, name="jittered")], view="real")
    v = rep["view"]
    assert v["mode"] == "real" and v["sites"] == [scene.name, "jittered"] and v["n_tracks"] == 160
    assert 0 < v["sim_tracks_seen"] <= v["sim_tracks"] == 80
    assert rep["features"]["speed"]["n"]["sim"] == v["sim_tracks_seen"]
    assert "seen through the real view" in to_markdown(rep)
    assert realism_report(scene, [scene])["view"] == {"mode": "full"}
    with pytest.raises(ValueError, match="view: expected one of full, real, got 'drone'"):
        realism_report(scene, [scene], view="drone")


def test_realism_command_takes_the_view(scenes, tmp_path, capsys):
    a, b = scenes
    out = tmp_path / "viewed"
    assert main(["realism", "--sim", str(a), "--real", str(b), "--view", "real", "--out", str(out)]) == 0
    rep = _strict((out / "realism.json").read_text())
    assert rep["view"]["mode"] == "real" and rep["view"]["sim_tracks"] == 80
    assert "seen through the real view" in capsys.readouterr().out


def test_calibration_script_runs_seeds_and_views(scenes, capsys):
    """``benchmarks/calibrate_walkers.py``: each candidate simulated once per seed (a real SUMO and
    JuPedSim run) and reported through each view, one ratio per seed and feature."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "calibrate_walkers.py"
    spec = importlib.util.spec_from_file_location("calibrate_walkers", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    a, b = scenes
    assert mod.main(["--real", str(a), "--real", str(b), "--duration", "60", "--seed", "1,2",
                     "--view", "full,real", "--set", "noise.position_sd=0.1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 3 and out[0].startswith("noise.position_sd=0.1 | seed 1,2 | full: pass ")
    assert "| real: pass " in out[0]
    full, real = out[1].split(), out[2].split()
    assert full[0] == "full:" and real[0] == "real:" and len(full) == len(FEATURES) + 1
    speed = dict(c.split("=", 1) for c in full[1:])["speed"].rstrip("!")
    assert len(speed.split("/")) == 2 and all(float(x) >= 0 for x in speed.split("/"))  # one ratio per seed
    with pytest.raises(SystemExit):
        mod.main(["--real", str(a), "--seed", "1,x"])
